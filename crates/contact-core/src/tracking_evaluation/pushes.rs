//! The pushes of a tracking protocol, drawn and sampled: a contact on link k at a surface point p (drawn
//! by area), pushing along a direction fixed in the world, drawn inside the friction cone at the onset and
//! kept inside it as the link turns under it (turned onto the cone's boundary, at its magnitude, where it
//! would leave: the hand slides its push along the surface rather than pull). Its magnitude ramps up over
//! [`RAMP`], holds its peak and ramps down over the last [`RAMP`]. The arm swings meanwhile,
//! q(t) = q₀ + a ⊙ sin(2π f t + φ) with a of 0.5–0.75 rad and f of 0.1–0.3 Hz per joint, or stays at q₀
//! (`still`). τ = J_k(q, p)ᵀF (1.11) plus Table 4.8 noise, sampled at `rate`.

use nalgebra::{Point3, Vector3};

use super::{RAMP, TrackingProtocol};
use crate::arm_simulation::SineTrajectory;
use crate::friction::turn_into_friction_cone;
use crate::kinematics::Kinematics;
use crate::model::RobotModel;
use crate::sim::{ForceDirection, Simulator};

/// Margin of q₀ inside the joint limits \[rad\]: the largest swing stays inside them.
const SWING_MARGIN: f64 = 0.8;

/// One touch of a push as drawn.
#[derive(Clone, Debug)]
pub(super) struct Touch {
    pub(super) link: usize,
    pub(super) face: usize,
    pub(super) point_local: Point3<f64>,
    /// World frame.
    pub(super) direction: Vector3<f64>,
    /// Kept as it is, not turned into the friction cone as the link turns (the first of two contacts).
    pub(super) constant: bool,
    pub(super) onset: f64,
}

/// One push as drawn, and the second contact joining it.
#[derive(Clone, Debug)]
pub(super) struct Push {
    pub(super) first: Touch,
    pub(super) second: Option<Touch>,
    pub(super) trajectory: SineTrajectory,
    pub(super) noise_seed: u64,
}

pub(super) fn draw_pushes(truth: &RobotModel, protocol: &TrackingProtocol) -> Vec<Push> {
    let mut pushes = Vec::new();
    for &seed in &protocol.seeds {
        draw_seed(truth, protocol, seed, &mut pushes);
    }
    pushes
}

fn draw_seed(truth: &RobotModel, protocol: &TrackingProtocol, seed: u64, pushes: &mut Vec<Push>) {
    let mut sim = Simulator::new(truth, seed);
    let direction = ForceDirection::FrictionCone { mu: protocol.mu };
    for (index, &link) in protocol.links.iter().enumerate() {
        for _ in 0..protocol.contacts_per_link {
            let mut trajectory = SineTrajectory::random(&mut sim, 1.0, (0.1, 0.3));
            trajectory.center = sim.random_configuration(SWING_MARGIN);
            for a in &mut trajectory.amplitude {
                *a = if protocol.still { 0.0 } else { 0.5 + 0.25 * *a };
            }
            let (q0, _) = trajectory.at(0.0);
            let constant = protocol.second_onset.is_some();
            let first_direction = if constant {
                ForceDirection::FrictionCone {
                    mu: (0.5 * protocol.mu.atan()).tan(),
                }
            } else {
                direction
            };
            let Some(contact) = sim.contact(&q0, link, 1.0, first_direction) else {
                continue;
            };
            let first = Touch {
                link,
                face: contact.face,
                point_local: contact.point_local,
                direction: contact.force,
                constant,
                onset: 0.0,
            };
            let mut second = None;
            if let Some(onset) = protocol.second_onset {
                // Another link of the list, its push drawn where the arm is when it joins.
                let others = protocol.links.len().saturating_sub(1).max(1);
                let pick = (sim.uniform() * others as f64) as usize % others;
                let other = protocol.links[(index + 1 + pick) % protocol.links.len()];
                let (q, _) = trajectory.at(onset);
                let Some(contact) = sim.contact(&q, other, 1.0, direction) else {
                    continue;
                };
                second = Some(Touch {
                    link: other,
                    face: contact.face,
                    point_local: contact.point_local,
                    direction: contact.force,
                    constant: false,
                    onset,
                });
            }
            pushes.push(Push {
                first,
                second,
                trajectory,
                noise_seed: (sim.uniform() * u32::MAX as f64) as u64,
            });
        }
    }
}

/// The force of `touch` at t, world frame, at the configuration `kin` holds; zero before its onset.
fn touch_force(
    truth: &RobotModel,
    kin: &Kinematics,
    protocol: &TrackingProtocol,
    touch: &Touch,
    t: f64,
) -> Vector3<f64> {
    let edge = ((t - touch.onset).min(protocol.duration - t) / RAMP).clamp(0.0, 1.0);
    let magnitude = protocol.peak * (0.5 - 0.5 * (std::f64::consts::PI * edge).cos());
    if touch.constant {
        return touch.direction * magnitude;
    }
    let pose = kin.link_pose(touch.link);
    let normal = truth
        .surface(touch.link)
        .map_or(Vector3::z(), |s| s.normal(touch.face));
    let direction =
        turn_into_friction_cone(&-(pose.rotation * normal), &touch.direction, protocol.mu);
    direction * magnitude
}

/// A true contact at one sample: link, point and force (world frame).
#[derive(Clone, Copy, Debug)]
pub(super) struct TrueContact {
    pub(super) link: usize,
    pub(super) point: Point3<f64>,
    pub(super) force: Vector3<f64>,
}

/// One sample of a push: its index, q, τ (with noise) and the true contacts (the second, once joined).
pub(super) struct Sample {
    pub(super) index: usize,
    pub(super) q: Vec<f64>,
    pub(super) tau: Vec<f64>,
    pub(super) first: TrueContact,
    pub(super) second: Option<TrueContact>,
}

/// One push's samples in time order.
pub(super) struct PushSamples<'a> {
    truth: &'a RobotModel,
    protocol: &'a TrackingProtocol,
    push: &'a Push,
    sim: Simulator<'a>,
    kin: Kinematics,
    next: usize,
    samples: usize,
}

impl<'a> PushSamples<'a> {
    pub(super) fn new(
        truth: &'a RobotModel,
        protocol: &'a TrackingProtocol,
        push: &'a Push,
    ) -> Self {
        Self {
            truth,
            protocol,
            push,
            sim: Simulator::new(truth, push.noise_seed),
            kin: Kinematics::new(truth),
            next: 0,
            samples: (protocol.duration * protocol.rate).floor() as usize,
        }
    }

    fn true_contact(&self, touch: &Touch, t: f64) -> TrueContact {
        TrueContact {
            link: touch.link,
            point: self.kin.link_pose(touch.link) * touch.point_local,
            force: touch_force(self.truth, &self.kin, self.protocol, touch, t),
        }
    }
}

impl Iterator for PushSamples<'_> {
    type Item = Sample;

    fn next(&mut self) -> Option<Sample> {
        let index = self.next;
        if index >= self.samples {
            return None;
        }
        self.next += 1;
        let t = index as f64 / self.protocol.rate;
        let (q, _) = self.push.trajectory.at(t);
        self.kin.update(self.truth, &q);
        let first = self.true_contact(&self.push.first, t);
        let second = self
            .push
            .second
            .as_ref()
            .filter(|touch| t >= touch.onset)
            .map(|touch| self.true_contact(touch, t));
        let n = self.truth.n_joints();
        let mut tau = vec![0.0; n];
        let mut part = vec![0.0; n];
        for contact in std::iter::once(&first).chain(&second) {
            self.kin
                .joint_torques(contact.link, &contact.point, &contact.force, &mut part);
            for (t, p) in tau.iter_mut().zip(&part) {
                *t += p;
            }
        }
        if let Some(sigma) = &self.protocol.noise {
            self.sim.add_noise(&mut tau, sigma);
        }
        Some(Sample {
            index,
            q,
            tau,
            first,
            second,
        })
    }
}
