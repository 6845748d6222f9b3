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

use nalgebra::{Point3, Vector3};
use rayon::prelude::*;

use crate::arm_simulation::SineTrajectory;
use crate::estimator::{Config, ConfigError, Estimator};
use crate::friction::turn_into_friction_cone;
use crate::kinematics::Kinematics;
use crate::model::RobotModel;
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
        }
    }
}

/// The figures of one link's pushes (`link` 0: all together), over their scored samples.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrackingRow {
    pub link: usize,
    pub contacts: usize,
    pub samples: usize,
    /// Share of samples in which a contact is detected at all (some |τ_i| over its threshold, Table 4.4).
    pub detected: f64,
    /// Share of samples whose tracked contact is on the pushed link.
    pub tracked_right_link: f64,
    /// Tracked point error \[m\]: median and 90th percentile.
    pub tracked_point_median: f64,
    pub tracked_point_p90: f64,
    /// |F̂ − F| of the tracked contact \[N\], median.
    pub tracked_force_median: f64,
    /// Share of samples in which some hypothesis on the pushed link lies within [`HOLDS_TRUTH`].
    pub held_truth: f64,
    /// The single-sample selection beside it, over the samples where it was searched
    /// (`Config::search_every`): right link share, point error median \[m\].
    pub single_right_link: f64,
    pub single_point_median: f64,
    /// Median over the pushes of trace(C_p) of the tracked contact at its onset (the first call that
    /// detects the push) over that 0.5 s into the push: how much the fused evidence narrowed the point.
    pub narrowing_median: f64,
}

/// One push as drawn.
#[derive(Clone, Debug)]
struct Push {
    link: usize,
    face: usize,
    point_local: Point3<f64>,
    direction: Vector3<f64>,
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
}

/// Why a tracking evaluation cannot run.
#[derive(Debug, thiserror::Error)]
pub enum TrackingEvaluationError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("link {0} has no surface to push on (links must be 1..={1} with a mesh)")]
    Link(usize, usize),
    #[error(
        "duration, rate and scored_from must be positive and scored_from end before the force begins to fall (duration − 0.1 s)"
    )]
    Timing,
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
        && protocol.scored_from < protocol.duration - RAMP;
    if !timing {
        return Err(TrackingEvaluationError::Timing);
    }
    let config = Config {
        tracking: true,
        ..config.clone()
    };
    Estimator::new(model, config.clone())?;
    let pushes = draw_pushes(truth, protocol);
    let scores: Vec<(usize, PushScore)> = pushes
        .par_iter()
        .map(|push| (push.link, score(truth, model, &config, protocol, push)))
        .collect();
    let mut rows: Vec<TrackingRow> = protocol
        .links
        .iter()
        .map(|&k| summarise(k, scores.iter().filter(|(l, _)| *l == k).map(|(_, s)| s)))
        .collect();
    rows.push(summarise(0, scores.iter().map(|(_, s)| s)));
    Ok(rows)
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
    for &link in &protocol.links {
        for _ in 0..protocol.contacts_per_link {
            let mut trajectory = SineTrajectory::random(&mut sim, 1.0, (0.1, 0.3));
            trajectory.center = sim.random_configuration(SWING_MARGIN);
            for a in &mut trajectory.amplitude {
                *a = if protocol.still { 0.0 } else { 0.5 + 0.25 * *a };
            }
            let (q0, _) = trajectory.at(0.0);
            let direction = ForceDirection::FrictionCone { mu: protocol.mu };
            let Some(contact) = sim.contact(&q0, link, 1.0, direction) else {
                continue;
            };
            pushes.push(Push {
                link,
                face: contact.face,
                point_local: contact.point_local,
                direction: contact.force,
                trajectory,
                noise_seed: (sim.uniform() * u32::MAX as f64) as u64,
            });
        }
    }
}

/// The force of `push` at t, world frame, at the configuration `kin` holds.
fn push_force(
    truth: &RobotModel,
    kin: &Kinematics,
    protocol: &TrackingProtocol,
    push: &Push,
    t: f64,
) -> Vector3<f64> {
    let edge = (t.min(protocol.duration - t) / RAMP).clamp(0.0, 1.0);
    let magnitude = protocol.peak * (0.5 - 0.5 * (std::f64::consts::PI * edge).cos());
    let pose = kin.link_pose(push.link);
    let normal = truth
        .surface(push.link)
        .map_or(Vector3::z(), |s| s.normal(push.face));
    let direction =
        turn_into_friction_cone(&-(pose.rotation * normal), &push.direction, protocol.mu);
    direction * magnitude
}

/// One push's samples in time order: index, q, τ (with noise) and the true point and force (world).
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
}

impl Iterator for PushSamples<'_> {
    type Item = (usize, Vec<f64>, Vec<f64>, Point3<f64>, Vector3<f64>);

    fn next(&mut self) -> Option<Self::Item> {
        let i = self.next;
        if i >= self.samples {
            return None;
        }
        self.next += 1;
        let t = i as f64 / self.protocol.rate;
        let (q, _) = self.push.trajectory.at(t);
        self.kin.update(self.truth, &q);
        let point = self.kin.link_pose(self.push.link) * self.push.point_local;
        let force = push_force(self.truth, &self.kin, self.protocol, self.push, t);
        let mut tau = vec![0.0; self.truth.n_joints()];
        self.kin
            .joint_torques(self.push.link, &point, &force, &mut tau);
        if let Some(sigma) = &self.protocol.noise {
            self.sim.add_noise(&mut tau, sigma);
        }
        Some((i, q, tau, point, force))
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
                .map(|(_, q, tau, ..)| (q, tau))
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
    let first_scored = (protocol.scored_from * protocol.rate).ceil() as usize;
    let last_scored = ((protocol.duration - RAMP) * protocol.rate).floor() as usize;
    let narrowed_at = (0.5 * protocol.rate).round() as usize;
    let mut out = PushScore::default();
    let mut first_trace = None;
    for (i, q, tau, point, force) in PushSamples::new(truth, protocol, push) {
        let Ok(estimate) = estimator.estimate(&q, &tau) else {
            continue;
        };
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
        // The single sample where it was searched (`Config::search_every`).
        if estimate.searched() {
            out.single_samples += 1;
            match estimate.selected() {
                Some(selected) => {
                    out.single_point.push((selected.point - point).norm());
                    out.single_right += usize::from(selected.link == push.link);
                }
                None => out.single_point.push(f64::INFINITY),
            }
        }
        let held = estimate
            .hypotheses()
            .iter()
            .any(|h| h.link == push.link && (h.point - point).norm() <= HOLDS_TRUTH);
        out.held += usize::from(held);
        let Some(tracked) = estimate.tracked() else {
            out.tracked_point.push(f64::INFINITY);
            out.tracked_force.push(f64::INFINITY);
            continue;
        };
        out.tracked_point.push((tracked.point - point).norm());
        out.tracked_force.push((tracked.force - force).norm());
        out.tracked_right += usize::from(tracked.link == push.link);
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
    for s in scores {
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
