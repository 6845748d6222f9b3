//! How well contacts are tracked over their lives, judged as contacts rather than samples: a push holds
//! its point on the link for its whole life, so the figure that matters is the tracked contact's error at
//! every sample from a little after the onset.
//!
//! **The pushes.** A contact on link k at a surface point p (drawn by area), pushing along a direction fixed
//! in the world, drawn inside the friction cone at the onset and kept inside it as the link turns under it
//! (turned onto the cone's boundary, at its magnitude, where it would leave: the hand slides its push along
//! the surface rather than pull). Its magnitude ramps up over [`RAMP`], holds its peak and ramps down over the last [`RAMP`]. The arm
//! swings meanwhile, q(t) = q₀ + a ⊙ sin(2π f t + φ) with a of 0.5–0.75 rad and f of 0.1–0.3 Hz per joint,
//! or stays at q₀ (`still`). τ = J_k(q, p)ᵀF (1.11) plus Table 4.8 noise, sampled at `rate`.
//!
//! **Two contacts** (`second_onset`, [`evaluate_two_contacts`]). A second push on another of the links joins
//! the first at `second_onset` and lasts to the end, while the first's force stays constant in the world —
//! Algorithm 16's assumption (§4.5.2): contacts appear one after another and the first does not change (the
//! thesis's example is a load's weight). The first is drawn within half the friction cone's angle of the
//! normal, so that the link's swing seldom turns the cone away from it, and is never turned into the cone.
//! τ = J_a(q, p_a)ᵀF_a + J_b(q, p_b)ᵀF_b. Each true contact is scored by the estimate's contact on its link
//! (the tracked one or the held one) nearest to it.

use nalgebra::{Point3, Vector3};
use rayon::prelude::*;

use crate::arm_simulation::SineTrajectory;
use crate::estimator::{Config, ConfigError, Estimator, leaves_the_point_free};
use crate::friction::turn_into_friction_cone;
use crate::kinematics::Kinematics;
use crate::model::RobotModel;
use crate::shoulder_information::ShoulderInformation;
use crate::sim::{ForceDirection, Simulator};

/// Rise and fall time of a push \[s\].
pub const RAMP: f64 = 0.1;
/// A hypothesis within this distance of the true point, on its link, holds the truth \[m\].
pub const HOLDS_TRUTH: f64 = 0.01;
/// Margin of q₀ inside the joint limits \[rad\]: the largest swing stays inside them.
const SWING_MARGIN: f64 = 0.8;

/// What to simulate.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackingProtocol {
    /// Links pushed, 1-based; each gets `contacts_per_link` pushes per seed.
    pub links: Vec<usize>,
    /// Pushes drawn per link and seed.
    pub contacts_per_link: usize,
    /// One draw of pushes per seed, pooled.
    pub seeds: Vec<u64>,
    /// Life of one push \[s\], ramps included.
    pub duration: f64,
    /// Samples per second.
    pub rate: f64,
    /// Samples from this long after the onset until the force begins to fall are scored \[s\] (the
    /// fall takes the force under the detection threshold, where no contact is seen at all).
    pub scored_from: f64,
    /// Peak |F| \[N\].
    pub peak: f64,
    /// Friction coefficient of the cone the push stays inside.
    pub mu: f64,
    /// The arm holds q₀ instead of swinging (the force then stays fixed in the link frame too).
    pub still: bool,
    /// Per-joint torque noise σ_i \[N·m\], `None` for exact torques.
    pub noise: Option<Vec<f64>>,
    /// Two contacts: the second joins at this time \[s\] (module docs), and samples are scored from
    /// `scored_from` after it.
    pub second_onset: Option<f64>,
}

impl Default for TrackingProtocol {
    fn default() -> Self {
        Self {
            links: vec![3, 4, 5, 6, 7],
            contacts_per_link: 20,
            seeds: vec![1, 2, 3],
            duration: 1.0,
            rate: 1000.0,
            scored_from: 0.3,
            peak: 60.0,
            mu: 0.5,
            still: false,
            noise: Some(crate::IIWA_TORQUE_SIGMA.to_vec()),
            second_onset: None,
        }
    }
}

impl TrackingProtocol {
    /// The two-contact protocol: 1.5 s pushes, the second joining at 0.5 s.
    pub fn two_contacts() -> Self {
        Self {
            duration: 1.5,
            second_onset: Some(0.5),
            ..Self::default()
        }
    }

    /// The first scored sample's time \[s\].
    fn scored_start(&self) -> f64 {
        self.second_onset.unwrap_or(0.0) + self.scored_from
    }
}

/// The figures of one link's pushes (`link` 0: all together), over their scored samples.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrackingRow {
    /// The pushed link, 1..=n, or 0 for the row of all links.
    pub link: usize,
    /// Number of pushes of the row.
    pub contacts: usize,
    /// Number of their scored samples.
    pub samples: usize,
    /// Share of samples in which a contact is detected at all (some |τ_i| over its threshold, Table 4.4).
    pub detected: f64,
    /// Share of samples whose tracked contact is on the pushed link.
    pub tracked_right_link: f64,
    /// Tracked point error |p̂ − p| \[m\], median.
    pub tracked_point_median: f64,
    /// Tracked point error \[m\], 90th percentile.
    pub tracked_point_p90: f64,
    /// |F̂ − F| of the tracked contact \[N\], median.
    pub tracked_force_median: f64,
    /// Share of samples in which some hypothesis on the pushed link lies within [`HOLDS_TRUTH`].
    pub held_truth: f64,
    /// The single-sample selection beside it, over the samples where it was searched
    /// (`Config::search_every`): the share on the pushed link.
    pub single_right_link: f64,
    /// The single-sample selection's point error \[m\], median over the searched samples.
    pub single_point_median: f64,
    /// Median over the pushes of trace(C_p) of the tracked contact at its onset (the first call that
    /// detects the push) over that 0.5 s into the push: how much the fused evidence narrowed the point.
    pub narrowing_median: f64,
    /// The yardstick on links whose single samples leave the point free, for arms with a shoulder point:
    /// the error \[m\] (median, 90th percentile) of the face centroid that best fits the moments about the
    /// shoulder since the onset with the force free from call to call (`shoulder_information`); `None`
    /// elsewhere.
    pub moments_alone: Option<(f64, f64)>,
}

/// One touch of a push as drawn.
#[derive(Clone, Debug)]
struct Touch {
    link: usize,
    face: usize,
    point_local: Point3<f64>,
    /// World frame.
    direction: Vector3<f64>,
    /// Kept as it is, not turned into the friction cone as the link turns (the first of two contacts).
    constant: bool,
    onset: f64,
}

/// One push as drawn, and the second contact joining it.
#[derive(Clone, Debug)]
struct Push {
    first: Touch,
    second: Option<Touch>,
    trajectory: SineTrajectory,
    noise_seed: u64,
}

/// What one push's samples gave.
#[derive(Clone, Debug, Default)]
struct PushScore {
    tracked_point: Vec<f64>,
    tracked_force: Vec<f64>,
    tracked_right: usize,
    detected: usize,
    held: usize,
    single_point: Vec<f64>,
    single_right: usize,
    single_samples: usize,
    samples: usize,
    narrowing: Option<f64>,
    /// Per scored sample, where the yardstick applies: its centroid's error \[m\].
    moments: Vec<f64>,
}

/// Why a tracking evaluation cannot run.
#[derive(Debug, thiserror::Error)]
pub enum TrackingEvaluationError {
    /// The configuration (with tracking on) cannot drive an estimator.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A link of the protocol (first) is outside 1..=n (n second) or has no surface in the truth model.
    #[error("link {0} has no surface to push on (links must be 1..={1} with a mesh)")]
    Link(usize, usize),
    /// A non-positive duration or rate, a negative `scored_from` or `second_onset`, or scoring that would
    /// start after the force begins to fall ([`RAMP`] before the end).
    #[error(
        "duration, rate and scored_from must be positive and scoring (scored_from after the onset, or after second_onset) start before the force begins to fall (duration − 0.1 s)"
    )]
    Timing,
    /// [`evaluate_two_contacts`] without `second_onset` or with fewer than two links, or
    /// [`evaluate_tracking`] with `second_onset`.
    #[error(
        "two contacts need second_onset and two links or more; one contact's evaluation needs no second_onset"
    )]
    TwoContacts,
    /// The truth model and the estimator's differ in their number of joints.
    #[error("the truth and the estimator's models must have the same joints")]
    Models,
}

/// Pushes of `protocol` on `truth`, estimated with `config` on `model` (tracking on), scored per link.
pub fn evaluate_tracking(
    truth: &RobotModel,
    model: &RobotModel,
    config: &Config,
    protocol: &TrackingProtocol,
) -> Result<Vec<TrackingRow>, TrackingEvaluationError> {
    if protocol.second_onset.is_some() {
        return Err(TrackingEvaluationError::TwoContacts);
    }
    let config = checked(truth, model, config, protocol)?;
    let pushes = draw_pushes(truth, protocol);
    let scores: Vec<(usize, PushScore)> = pushes
        .par_iter()
        .map(|push| {
            (
                push.first.link,
                score(truth, model, &config, protocol, push),
            )
        })
        .collect();
    let mut rows: Vec<TrackingRow> = protocol
        .links
        .iter()
        .map(|&k| summarise(k, scores.iter().filter(|(l, _)| *l == k).map(|(_, s)| s)))
        .collect();
    rows.push(summarise(0, scores.iter().map(|(_, s)| s)));
    Ok(rows)
}

/// The figures of two-contact pushes whose first contact is on `link` (0: all), over their scored samples
/// (from `scored_from` after the second joins until the forces fall).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TwoContactRow {
    /// The link of the first contact, 1..=n, or 0 for the row of all links.
    pub link: usize,
    /// Number of two-contact pushes of the row.
    pub contacts: usize,
    /// Number of their scored samples.
    pub samples: usize,
    /// Share of samples that report two contacts (the tracked one and Algorithm 16's held one).
    pub both_reported: f64,
    /// Error \[m\] of the estimate's contact nearest to the first true one on its link (∞ when it has none
    /// there), median.
    pub first_median: f64,
    /// The first contact's error \[m\], 90th percentile.
    pub first_p90: f64,
    /// The second contact's error \[m\], median.
    pub second_median: f64,
    /// The second contact's error \[m\], 90th percentile.
    pub second_p90: f64,
    /// Share of samples with both true contacts within [`HOLDS_TRUTH`] of an estimated one.
    pub both_within: f64,
}

/// Two-contact pushes of `protocol` (`second_onset` set; module docs) on `truth`, estimated with `config`
/// on `model` (tracking and `multiple_contacts` on), scored per link of the first contact.
pub fn evaluate_two_contacts(
    truth: &RobotModel,
    model: &RobotModel,
    config: &Config,
    protocol: &TrackingProtocol,
) -> Result<Vec<TwoContactRow>, TrackingEvaluationError> {
    if protocol.second_onset.is_none() || protocol.links.len() < 2 {
        return Err(TrackingEvaluationError::TwoContacts);
    }
    let config = Config {
        multiple_contacts: true,
        ..checked(truth, model, config, protocol)?
    };
    let pushes = draw_pushes(truth, protocol);
    let scores: Vec<(usize, TwoContactScore)> = pushes
        .par_iter()
        .map(|push| {
            let score = score_two_contacts(truth, model, &config, protocol, push);
            (push.first.link, score)
        })
        .collect();
    let summarise = |link: usize| {
        let mut row = TwoContactRow {
            link,
            ..TwoContactRow::default()
        };
        let (mut first, mut second) = (Vec::new(), Vec::new());
        let (mut both_reported, mut both_within) = (0, 0);
        for (_, s) in scores.iter().filter(|(l, _)| link == 0 || *l == link) {
            row.contacts += 1;
            first.extend(&s.first);
            second.extend(&s.second);
            both_reported += s.both_reported;
            both_within += s.both_within;
        }
        row.samples = first.len();
        let share = |count: usize| count as f64 / row.samples.max(1) as f64;
        row.both_reported = share(both_reported);
        row.both_within = share(both_within);
        row.first_median = quantile(&mut first, 0.5);
        row.first_p90 = quantile(&mut first, 0.9);
        row.second_median = quantile(&mut second, 0.5);
        row.second_p90 = quantile(&mut second, 0.9);
        row
    };
    let mut rows: Vec<TwoContactRow> = protocol.links.iter().map(|&k| summarise(k)).collect();
    rows.push(summarise(0));
    Ok(rows)
}

/// `config` with tracking on, once `protocol` and the models are checked.
fn checked(
    truth: &RobotModel,
    model: &RobotModel,
    config: &Config,
    protocol: &TrackingProtocol,
) -> Result<Config, TrackingEvaluationError> {
    let n = truth.n_joints();
    if model.n_joints() != n {
        return Err(TrackingEvaluationError::Models);
    }
    if let Some(&k) = protocol
        .links
        .iter()
        .find(|&&k| !(1..=n).contains(&k) || truth.surface(k).is_none())
    {
        return Err(TrackingEvaluationError::Link(k, n));
    }
    let timing = protocol.duration > 0.0
        && protocol.rate > 0.0
        && protocol.scored_from >= 0.0
        && protocol.second_onset.is_none_or(|t| t >= 0.0)
        && protocol.scored_start() < protocol.duration - RAMP;
    if !timing {
        return Err(TrackingEvaluationError::Timing);
    }
    let config = Config {
        tracking: true,
        ..config.clone()
    };
    Estimator::new(model, config.clone())?;
    Ok(config)
}

fn draw_pushes(truth: &RobotModel, protocol: &TrackingProtocol) -> Vec<Push> {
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
struct TrueContact {
    link: usize,
    point: Point3<f64>,
    force: Vector3<f64>,
}

/// One sample of a push: its index, q, τ (with noise) and the true contacts (the second, once joined).
struct Sample {
    index: usize,
    q: Vec<f64>,
    tau: Vec<f64>,
    first: TrueContact,
    second: Option<TrueContact>,
}

/// One push's samples in time order.
struct PushSamples<'a> {
    truth: &'a RobotModel,
    protocol: &'a TrackingProtocol,
    push: &'a Push,
    sim: Simulator<'a>,
    kin: Kinematics,
    next: usize,
    samples: usize,
}

impl<'a> PushSamples<'a> {
    fn new(truth: &'a RobotModel, protocol: &'a TrackingProtocol, push: &'a Push) -> Self {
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

/// The pushes of `protocol` as time series of (q, τ), one per push (for timing the tracker on them).
pub fn push_series(
    truth: &RobotModel,
    protocol: &TrackingProtocol,
) -> Vec<Vec<(Vec<f64>, Vec<f64>)>> {
    draw_pushes(truth, protocol)
        .iter()
        .map(|push| {
            PushSamples::new(truth, protocol, push)
                .map(|sample| (sample.q, sample.tau))
                .collect()
        })
        .collect()
}

fn score(
    truth: &RobotModel,
    model: &RobotModel,
    config: &Config,
    protocol: &TrackingProtocol,
    push: &Push,
) -> PushScore {
    let Ok(mut estimator) = Estimator::new(model, config.clone()) else {
        return PushScore::default();
    };
    let first_scored = (protocol.scored_start() * protocol.rate).ceil() as usize;
    let last_scored = ((protocol.duration - RAMP) * protocol.rate).floor() as usize;
    let narrowed_at = (0.5 * protocol.rate).round() as usize;
    let mut out = PushScore::default();
    let mut first_trace = None;
    let link = push.first.link;
    let mut moments = (link >= 3 && leaves_the_point_free(link))
        .then(|| model.surface(link))
        .flatten()
        .map(|surface| ShoulderInformation::new(link, surface, push.first.point_local));
    let mut kin = Kinematics::new(model);
    for sample in PushSamples::new(truth, protocol, push) {
        if let Some(information) = &mut moments {
            kin.update(model, &sample.q);
            information.add(&kin, &sample.tau, &config.torque_sigma);
        }
        let Ok(estimate) = estimator.estimate(&sample.q, &sample.tau) else {
            continue;
        };
        let (i, truth) = (sample.index, sample.first);
        if let Some(tracked) = estimate.tracked() {
            let trace = tracked.covariance.fixed_view::<3, 3>(3, 3).trace();
            first_trace.get_or_insert(trace);
            if i == narrowed_at {
                out.narrowing = first_trace.map(|first| first / trace);
            }
        }
        if i < first_scored || i >= last_scored {
            continue;
        }
        out.samples += 1;
        out.detected += usize::from(estimate.kind() != crate::Kind::NoContact);
        if let Some(information) = &moments {
            out.moments.extend(information.least_error());
        }
        // The single sample where it was searched (`Config::search_every`).
        if estimate.searched() {
            out.single_samples += 1;
            match estimate.selected() {
                Some(selected) => {
                    out.single_point.push((selected.point - truth.point).norm());
                    out.single_right += usize::from(selected.link == truth.link);
                }
                None => out.single_point.push(f64::INFINITY),
            }
        }
        let held = estimate
            .hypotheses()
            .iter()
            .any(|h| h.link == truth.link && (h.point - truth.point).norm() <= HOLDS_TRUTH);
        out.held += usize::from(held);
        let Some(tracked) = estimate.tracked() else {
            out.tracked_point.push(f64::INFINITY);
            out.tracked_force.push(f64::INFINITY);
            continue;
        };
        out.tracked_point.push((tracked.point - truth.point).norm());
        out.tracked_force.push((tracked.force - truth.force).norm());
        out.tracked_right += usize::from(tracked.link == truth.link);
    }
    out
}

/// What one two-contact push's samples gave.
#[derive(Clone, Debug, Default)]
struct TwoContactScore {
    first: Vec<f64>,
    second: Vec<f64>,
    both_reported: usize,
    both_within: usize,
}

fn score_two_contacts(
    truth: &RobotModel,
    model: &RobotModel,
    config: &Config,
    protocol: &TrackingProtocol,
    push: &Push,
) -> TwoContactScore {
    let Ok(mut estimator) = Estimator::new(model, config.clone()) else {
        return TwoContactScore::default();
    };
    let first_scored = (protocol.scored_start() * protocol.rate).ceil() as usize;
    let last_scored = ((protocol.duration - RAMP) * protocol.rate).floor() as usize;
    let mut out = TwoContactScore::default();
    for sample in PushSamples::new(truth, protocol, push) {
        let estimate = estimator.estimate(&sample.q, &sample.tau);
        let Some(second) = sample.second else {
            continue;
        };
        if sample.index < first_scored || sample.index >= last_scored {
            continue;
        }
        let estimated: Vec<(usize, Point3<f64>)> = estimate
            .iter()
            .flat_map(|e| {
                let tracked = e.reported().map(|r| (r.link, r.point));
                tracked
                    .into_iter()
                    .chain(e.held().map(|h| (h.link, h.point)))
            })
            .collect();
        let error = |truth: &TrueContact| {
            estimated
                .iter()
                .filter(|(link, _)| *link == truth.link)
                .map(|(_, p)| (p - truth.point).norm())
                .fold(f64::INFINITY, f64::min)
        };
        let (first, second) = (error(&sample.first), error(&second));
        out.first.push(first);
        out.second.push(second);
        out.both_reported += usize::from(estimate.is_ok_and(|e| e.held().is_some()));
        out.both_within += usize::from(first.max(second) <= HOLDS_TRUTH);
    }
    out
}

fn summarise<'a>(link: usize, scores: impl Iterator<Item = &'a PushScore>) -> TrackingRow {
    let mut row = TrackingRow {
        link,
        ..TrackingRow::default()
    };
    let (mut tracked_point, mut tracked_force, mut single_point, mut narrowing) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut tracked_right, mut held, mut single_right, mut detected) = (0, 0, 0, 0);
    let mut single_samples = 0;
    let mut moments = Vec::new();
    for s in scores {
        moments.extend(&s.moments);
        row.contacts += 1;
        row.samples += s.samples;
        tracked_point.extend(&s.tracked_point);
        tracked_force.extend(&s.tracked_force);
        single_point.extend(&s.single_point);
        narrowing.extend(s.narrowing);
        tracked_right += s.tracked_right;
        detected += s.detected;
        held += s.held;
        single_right += s.single_right;
        single_samples += s.single_samples;
    }
    let share = |count: usize| count as f64 / row.samples.max(1) as f64;
    row.tracked_right_link = share(tracked_right);
    row.detected = share(detected);
    row.held_truth = share(held);
    row.single_right_link = single_right as f64 / single_samples.max(1) as f64;
    row.tracked_point_median = quantile(&mut tracked_point, 0.5);
    row.tracked_point_p90 = quantile(&mut tracked_point, 0.9);
    row.tracked_force_median = quantile(&mut tracked_force, 0.5);
    row.single_point_median = quantile(&mut single_point, 0.5);
    row.narrowing_median = quantile(&mut narrowing, 0.5);
    row.moments_alone =
        (!moments.is_empty()).then(|| (quantile(&mut moments, 0.5), quantile(&mut moments, 0.9)));
    row
}

/// The q-quantile (nearest rank) of `values`, NaN for none.
fn quantile(values: &mut [f64], q: f64) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    values.sort_by(f64::total_cmp);
    values[((values.len() - 1) as f64 * q).round() as usize]
}
