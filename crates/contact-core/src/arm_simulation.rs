//! The arm in closed loop, for logs an observer must work on: a joint impedance controller (PD plus gravity
//! compensation, τ_c = K (q_d − q) + D (q̇_d − q̇) + g(q), held over each control period) tracks a trajectory
//! while spring–damper contacts push on points of the link surfaces, and the rigid-body dynamics
//! M q̈ + C q̇ + g = τ_c + Σ J_kᵀ F are integrated by semi-implicit Euler in substeps.
//!
//! A contact is an environment surface — a hand, an obstacle — that indents the link by a depth d(t),
//! ramped up and down around the episode, along a direction u into the link: the direction given in the link
//! frame as it was when the episode began, fixed in the world from then on, like the point p₀ where the link
//! point was. The force is F = u · max(0, k δ + c δ̇) with the indentation δ = d(t) − u·(p − p₀): soft
//! contacts (human tissue, ~1–10 kN/m) yield to the robot's motion, hard ones (≥ 100 kN/m) barely. An
//! obstacle imposes no indentation (d = 0): it is a wall tangent to the link surface at p₀, pushing along u
//! (the surface normal) only while the arm drives the point into it.

use nalgebra::{Point3, Vector3};

use crate::dynamics::{Dynamics, DynamicsError};
use crate::kinematics::Kinematics;
use crate::model::{MAX_JOINTS, RobotModel};
use crate::observer::JointFriction;
use crate::sim::{ForceDirection, Simulator};

/// A joint trajectory q(t) = q₀ + a ⊙ sin(2π f t + φ).
#[derive(Clone, Debug, PartialEq)]
pub struct SineTrajectory {
    /// q₀, one per joint \[rad\].
    pub center: Vec<f64>,
    /// a, one per joint \[rad\].
    pub amplitude: Vec<f64>,
    /// f, one per joint \[Hz\].
    pub frequency: Vec<f64>,
    /// φ, one per joint \[rad\].
    pub phase: Vec<f64>,
}

impl SineTrajectory {
    /// A centre inside the joint limits by 0.3 rad and per joint an amplitude up to `max_amplitude` \[rad\],
    /// a frequency in `frequencies` \[Hz\] and a phase, drawn in that order.
    pub fn random(sim: &mut Simulator<'_>, max_amplitude: f64, frequencies: (f64, f64)) -> Self {
        let center = sim.random_configuration(0.3);
        let n = center.len();
        let amplitude = (0..n).map(|_| max_amplitude * sim.uniform()).collect();
        let (low, high) = frequencies;
        let frequency = (0..n).map(|_| low + (high - low) * sim.uniform()).collect();
        let phase = (0..n)
            .map(|_| std::f64::consts::TAU * sim.uniform())
            .collect();
        Self {
            center,
            amplitude,
            frequency,
            phase,
        }
    }

    /// (q, q̇) at t.
    pub fn at(&self, t: f64) -> (Vec<f64>, Vec<f64>) {
        (0..self.center.len())
            .map(|j| {
                let w = std::f64::consts::TAU * self.frequency[j];
                let angle = w * t + self.phase[j];
                (
                    self.center[j] + self.amplitude[j] * angle.sin(),
                    self.amplitude[j] * w * angle.cos(),
                )
            })
            .unzip()
    }
}

/// A point of link k that the arm at (q, q̇) drives into its surface — the inward normal against the
/// point's velocity within 60°, else the best of 64 draws — and that normal, both in the link frame: where
/// an obstacle the arm runs into stands ([`SpringContact::obstacle`]). `None` if link k has no surface.
pub fn obstacle_in_path(
    sim: &mut Simulator<'_>,
    kin: &mut Kinematics,
    model: &RobotModel,
    link: usize,
    q: &[f64],
    v: &[f64],
) -> Option<(Point3<f64>, Vector3<f64>)> {
    kin.update(model, q);
    let mut best: Option<(f64, Point3<f64>, Vector3<f64>)> = None;
    for _ in 0..64 {
        let contact = sim.contact(q, link, 1.0, ForceDirection::Normal)?;
        let velocity: Vector3<f64> = (1..=link)
            .map(|i| kin.point_jacobian_column(i, &contact.point) * v[i - 1])
            .sum();
        let facing = -velocity.normalize().dot(&contact.inward_normal);
        if best.is_none_or(|(score, ..)| facing > score) {
            best = Some((facing, contact.point_local, contact.inward_normal));
        }
        if facing >= 0.5 {
            break;
        }
    }
    let (_, point_local, normal) = best?;
    Some((point_local, kin.link_pose(link).rotation.inverse() * normal))
}

/// Joint impedance gains: stiffness \[N·m/rad\] and damping \[N·m·s/rad\] per joint.
#[derive(Clone, Debug, PartialEq)]
pub struct Impedance {
    /// K, one per joint \[N·m/rad\].
    pub stiffness: Vec<f64>,
    /// D, one per joint \[N·m·s/rad\].
    pub damping: Vec<f64>,
}

impl Impedance {
    /// Gains of a compliant joint impedance for the bundled iiwa 14: damping ratio ~0.6–0.7 for the link
    /// inertias its URDF gives (no rotor inertias: the wrist joints see ~10⁻³–10⁻² kg·m², so their gains
    /// must stay low for a 1 kHz controller to be stable).
    pub fn iiwa() -> Self {
        Self {
            stiffness: vec![1000.0, 1000.0, 500.0, 500.0, 100.0, 50.0, 20.0],
            damping: vec![60.0, 60.0, 20.0, 20.0, 2.0, 1.0, 0.2],
        }
    }
}

/// A spring–damper contact on link `link` at the surface point `point_local` (link frame).
#[derive(Clone, Debug, PartialEq)]
pub struct SpringContact {
    /// Link index k, 1..=n.
    pub link: usize,
    /// The contact point on link k's surface, in the link frame \[m\].
    pub point_local: Point3<f64>,
    /// Unit direction u along which the environment pushes, into the link, in the link frame at the start.
    pub direction_local: Vector3<f64>,
    /// k \[N/m\].
    pub stiffness: f64,
    /// c \[N·s/m\].
    pub damping: f64,
    /// Active over [start, end) \[s\]; the indentation ramps 0 → `depth` \[m\] over `ramp` \[s\] at both ends
    /// (a raised cosine).
    pub start: f64,
    /// End of the active interval, exclusive \[s\].
    pub end: f64,
    /// The plateau indentation d \[m\] (0 for an obstacle).
    pub depth: f64,
    /// Duration of each raised-cosine ramp of the indentation \[s\].
    pub ramp: f64,
    /// A fixed obstacle the arm runs into instead of an imposed indentation (`depth`, `ramp` unused).
    pub obstacle: bool,
}

impl SpringContact {
    /// The environment pressing the point `point_local` of link k along `direction_local` (link frame) over
    /// `active` = [start, end) with about `peak` newtons: the indentation a rigid arm would need plus the
    /// centimetre the compliant arm gives way, ramped over `ramp` \[s\]; damping 0.6 √k (ratio ~0.3 against
    /// 1 kg).
    pub fn pressing(
        link: usize,
        point_local: Point3<f64>,
        direction_local: Vector3<f64>,
        stiffness: f64,
        peak: f64,
        active: (f64, f64),
        ramp: f64,
    ) -> Self {
        Self {
            link,
            point_local,
            direction_local,
            stiffness,
            damping: 0.6 * stiffness.sqrt(),
            start: active.0,
            end: active.1,
            depth: peak / stiffness + 0.01,
            ramp,
            obstacle: false,
        }
    }

    /// A wall tangent to link k's surface at `point_local`, pushing along its inward normal
    /// `normal_local` (link frame, as where [`obstacle_in_path`] puts it) while the arm drives into it over
    /// `active`; damping as [`pressing`](Self::pressing).
    pub fn obstacle(
        link: usize,
        point_local: Point3<f64>,
        normal_local: Vector3<f64>,
        stiffness: f64,
        active: (f64, f64),
    ) -> Self {
        Self {
            obstacle: true,
            depth: 0.0,
            ramp: 0.0,
            ..Self::pressing(link, point_local, normal_local, stiffness, 0.0, active, 0.0)
        }
    }

    /// The imposed indentation d(t) and its rate.
    fn indentation(&self, t: f64) -> (f64, f64) {
        if t < self.start || t >= self.end {
            return (0.0, 0.0);
        }
        let ramp = self.ramp.max(1e-6);
        let (edge, sign) = if t - self.start < self.end - t {
            (t - self.start, 1.0)
        } else {
            (self.end - t, -1.0)
        };
        if edge >= ramp {
            return (self.depth, 0.0);
        }
        let phase = std::f64::consts::PI * edge / ramp;
        let depth = self.depth * 0.5 * (1.0 - phase.cos());
        let rate = sign * self.depth * 0.5 * phase.sin() * std::f64::consts::PI / ramp;
        (depth, rate)
    }
}

/// Measurement noise: standard deviations of q \[rad\], q̇ \[rad/s\] and the measured torque \[N·m\].
#[derive(Clone, Debug, PartialEq)]
pub struct MeasurementNoise {
    /// σ of each joint position \[rad\].
    pub position: f64,
    /// σ of each joint velocity \[rad/s\].
    pub velocity: f64,
    /// σ of the measured torque, one per joint \[N·m\].
    pub torque: Vec<f64>,
}

/// One control period's outcome: the true state and forces at its end, and what the sensors report.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmSample {
    /// Time at the end of the period \[s\].
    pub time: f64,
    /// True joint positions \[rad\].
    pub q: Vec<f64>,
    /// True joint velocities q̇ \[rad/s\].
    pub v: Vec<f64>,
    /// The motor torque the controller applied over the period \[N·m\].
    pub tau_motor: Vec<f64>,
    /// τ_ext = Σ J_kᵀ F at the end of the period \[N·m\].
    pub tau_external: Vec<f64>,
    /// Active contacts at the end of the period: link, world point, world force.
    pub contacts: Vec<(usize, Point3<f64>, Vector3<f64>)>,
    /// q with measurement noise \[rad\] (the true q without [`ArmSimulator::with_noise`]).
    pub q_measured: Vec<f64>,
    /// q̇ with measurement noise \[rad/s\].
    pub v_measured: Vec<f64>,
    /// τ_motor with measurement noise \[N·m\].
    pub tau_measured: Vec<f64>,
}

/// The closed-loop arm.
pub struct ArmSimulator<'m> {
    model: &'m RobotModel,
    dynamics: Dynamics,
    kin: Kinematics,
    impedance: Impedance,
    contacts: Vec<SpringContact>,
    /// Where each contact's link point was when its episode began, and its push direction in the world.
    anchors: Vec<Option<(Point3<f64>, Vector3<f64>)>>,
    noise: Option<(MeasurementNoise, Simulator<'m>)>,
    friction: Option<JointFriction>,
    q: Vec<f64>,
    v: Vec<f64>,
    time: f64,
    period: f64,
    substeps: usize,
}

impl<'m> ArmSimulator<'m> {
    /// The arm at rest at `q0`, controlled every `period` \[s\], integrated in `substeps` steps per period.
    pub fn new(
        model: &'m RobotModel,
        impedance: Impedance,
        q0: &[f64],
        period: f64,
        substeps: usize,
    ) -> Self {
        Self {
            model,
            dynamics: Dynamics::new(model),
            kin: Kinematics::new(model),
            impedance,
            contacts: Vec::new(),
            anchors: Vec::new(),
            noise: None,
            friction: None,
            q: q0.to_vec(),
            v: vec![0.0; q0.len()],
            time: 0.0,
            period,
            substeps: substeps.max(1),
        }
    }

    /// Adds a spring–damper contact; it acts over its own active interval.
    pub fn add_contact(&mut self, contact: SpringContact) {
        self.contacts.push(contact);
        self.anchors.push(None);
    }

    /// Adds seeded Gaussian noise to the measurements.
    pub fn with_noise(mut self, noise: MeasurementNoise, seed: u64) -> Self {
        self.noise = Some((noise, Simulator::new(self.model, seed)));
        self
    }

    /// Joint friction the motors have to overcome (the measured motor torque includes it).
    pub fn with_friction(mut self, friction: JointFriction) -> Self {
        self.friction = Some(friction);
        self
    }

    /// The contact forces and their joint torques at the current state and time t.
    fn contact_forces(
        &mut self,
        t: f64,
        tau_external: &mut [f64],
    ) -> Vec<(usize, Point3<f64>, Vector3<f64>)> {
        self.kin.update(self.model, &self.q);
        tau_external.iter_mut().for_each(|x| *x = 0.0);
        let mut active = Vec::new();
        let mut one = [0.0; MAX_JOINTS];
        let n = self.model.n_joints();
        for (contact, anchor) in self.contacts.iter().zip(&mut self.anchors) {
            let (depth, depth_rate) = if contact.obstacle {
                (0.0, 0.0)
            } else {
                contact.indentation(t)
            };
            if t < contact.start || t >= contact.end {
                *anchor = None;
                continue;
            }
            let pose = self.kin.link_pose(contact.link);
            let point = pose * contact.point_local;
            let (start, u) =
                *anchor.get_or_insert_with(|| (point, pose.rotation * contact.direction_local));
            let mut velocity = Vector3::zeros();
            for i in 1..=contact.link {
                velocity += self.kin.point_jacobian_column(i, &point) * self.v[i - 1];
            }
            let indentation = depth - u.dot(&(point - start));
            let rate = depth_rate - u.dot(&velocity);
            let magnitude = (contact.stiffness * indentation + contact.damping * rate).max(0.0);
            if magnitude == 0.0 {
                continue;
            }
            let force = u * magnitude;
            self.kin
                .joint_torques(contact.link, &point, &force, &mut one[..n]);
            for (total, o) in tau_external.iter_mut().zip(&one[..n]) {
                *total += o;
            }
            active.push((contact.link, point, force));
        }
        active
    }

    /// One control period tracking (q_d, q̇_d): the controller reads the state at the period's start.
    pub fn step(
        &mut self,
        q_desired: &[f64],
        v_desired: &[f64],
    ) -> Result<ArmSample, DynamicsError> {
        let n = self.model.n_joints();
        let mut gravity = vec![0.0; n];
        self.dynamics.gravity(self.model, &self.q, &mut gravity)?;
        let tau_motor: Vec<f64> = (0..n)
            .map(|i| {
                self.impedance.stiffness[i] * (q_desired[i] - self.q[i])
                    + self.impedance.damping[i] * (v_desired[i] - self.v[i])
                    + gravity[i]
            })
            .collect();
        let h = self.period / self.substeps as f64;
        let (mut tau_external, mut total, mut a) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for _ in 0..self.substeps {
            self.contact_forces(self.time, &mut tau_external);
            for i in 0..n {
                let friction = self
                    .friction
                    .as_ref()
                    .map_or(0.0, |f| f.torque(i, self.v[i]));
                total[i] = tau_motor[i] + tau_external[i] - friction;
            }
            self.dynamics
                .forward_dynamics(self.model, &self.q, &self.v, &total, &mut a)?;
            for ((q, v), a) in self.q.iter_mut().zip(&mut self.v).zip(&a) {
                *v += a * h;
                *q += *v * h;
            }
            self.time += h;
        }
        let contacts = self.contact_forces(self.time, &mut tau_external);
        let (mut q_measured, mut v_measured, mut tau_measured) =
            (self.q.clone(), self.v.clone(), tau_motor.clone());
        if let Some((noise, rng)) = &mut self.noise {
            rng.add_noise(&mut q_measured, &vec![noise.position; n]);
            rng.add_noise(&mut v_measured, &vec![noise.velocity; n]);
            rng.add_noise(&mut tau_measured, &noise.torque);
        }
        Ok(ArmSample {
            time: self.time,
            q: self.q.clone(),
            v: self.v.clone(),
            tau_motor,
            tau_external,
            contacts,
            q_measured,
            v_measured,
            tau_measured,
        })
    }
}
