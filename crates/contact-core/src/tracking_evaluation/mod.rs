//! How well contacts are tracked over their lives, judged as contacts rather than samples: a push holds
//! its point on the link for its whole life, so the figure that matters is the tracked contact's error at
//! every sample from a little after the onset.
//!
//! **The pushes** (drawn and sampled in `pushes`): a contact at a fixed point of a link, pushing along a
//! direction fixed in the world and kept inside the friction cone, ramped up and down, while the arm swings
//! or holds still.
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

use crate::estimator::{Config, ConfigError, Estimator, leaves_the_point_free};
use crate::kinematics::Kinematics;
use crate::model::RobotModel;
use crate::shoulder_information::ShoulderInformation;

mod pushes;
use pushes::{Push, PushSamples, TrueContact, draw_pushes};

/// Rise and fall time of a push \[s\].
pub const RAMP: f64 = 0.1;
/// A hypothesis within this distance of the true point, on its link, holds the truth \[m\].
pub const HOLDS_TRUTH: f64 = 0.01;
/// The tracked set holds the truth when a member's face on the pushed link (its triangle, as a member
/// stands for a face holding an admitted point) lies within this distance of the true point \[m\]: the
/// radius the single-sample sets are scored by (`evaluation::COVERAGE_RADIUS`), so that both kinds of set
/// answer the same question, and tighter than [`HOLDS_TRUTH`], which gives a point hypothesis the slack of
/// its cell.
pub const SET_HOLDS_TRUTH: f64 = crate::evaluation::COVERAGE_RADIUS;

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

    /// The indices of the first and the last scored sample: from [`scored_start`](Self::scored_start)
    /// until the force begins to fall.
    fn scored_samples(&self) -> (usize, usize) {
        (
            (self.scored_start() * self.rate).ceil() as usize,
            ((self.duration - RAMP) * self.rate).floor() as usize,
        )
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
    /// Share of samples whose tracked set (`Estimate::tracked_set`) has a member face on the pushed link
    /// within [`SET_HOLDS_TRUTH`] of the truth.
    pub set_held_truth: f64,
    /// The tracked set's members, median over the scored samples.
    pub set_members_median: f64,
    /// The tracked set's extent \[m\] (the diagonal of its members' bounding box), median over the scored
    /// samples.
    pub set_extent_median: f64,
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

/// What one push's samples gave.
#[derive(Clone, Debug, Default)]
struct PushScore {
    tracked_point: Vec<f64>,
    tracked_force: Vec<f64>,
    tracked_right: usize,
    detected: usize,
    held: usize,
    set_held: usize,
    set_members: Vec<f64>,
    set_extent: Vec<f64>,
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

/// One push's true contact over its samples, for tests that check the physics against it.
#[derive(Clone, Debug)]
pub struct PushTruth {
    /// The pushed link, 1..=n.
    pub link: usize,
    /// The face of the truth model's surface holding the point.
    pub face: usize,
    /// The point, fixed in the link frame \[m\].
    pub point_local: Point3<f64>,
    /// Per sample in time order: q, τ (with the protocol's noise) and the true force, world frame \[N\].
    pub samples: Vec<(Vec<f64>, Vec<f64>, Vector3<f64>)>,
}

/// The pushes of `protocol` (one contact each) with their true contacts.
pub fn push_truths(truth: &RobotModel, protocol: &TrackingProtocol) -> Vec<PushTruth> {
    draw_pushes(truth, protocol)
        .iter()
        .map(|push| PushTruth {
            link: push.first.link,
            face: push.first.face,
            point_local: push.first.point_local,
            samples: PushSamples::new(truth, protocol, push)
                .map(|sample| (sample.q, sample.tau, sample.first.force))
                .collect(),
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
    let (first_scored, last_scored) = protocol.scored_samples();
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
        let set = estimate.tracked_set();
        let surface = model.surface(truth.link);
        let set_held = set.iter().any(|m| {
            m.link == truth.link
                && surface.is_some_and(|s| {
                    let local = push.first.point_local;
                    (s.closest_point_on_face(m.face, &local) - local).norm() <= SET_HOLDS_TRUTH
                })
        });
        out.set_held += usize::from(set_held);
        out.set_members.push(set.len() as f64);
        out.set_extent.push(extent(set.iter().map(|m| m.point)));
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
    let (first_scored, last_scored) = protocol.scored_samples();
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
    let (mut set_held, mut set_members, mut set_extent) = (0, Vec::new(), Vec::new());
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
        set_held += s.set_held;
        set_members.extend(&s.set_members);
        set_extent.extend(&s.set_extent);
        single_right += s.single_right;
        single_samples += s.single_samples;
    }
    let share = |count: usize| count as f64 / row.samples.max(1) as f64;
    row.tracked_right_link = share(tracked_right);
    row.detected = share(detected);
    row.held_truth = share(held);
    row.set_held_truth = share(set_held);
    row.set_members_median = quantile(&mut set_members, 0.5);
    row.set_extent_median = quantile(&mut set_extent, 0.5);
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

/// The diagonal of the bounding box of `points` \[m\], 0 for none.
fn extent(points: impl Iterator<Item = Point3<f64>>) -> f64 {
    let (lo, hi) = points.fold(
        (
            Vector3::repeat(f64::INFINITY),
            Vector3::repeat(f64::NEG_INFINITY),
        ),
        |(lo, hi), p| (lo.inf(&p.coords), hi.sup(&p.coords)),
    );
    if lo.x <= hi.x { (hi - lo).norm() } else { 0.0 }
}

/// The q-quantile (nearest rank) of `values`, NaN for none.
fn quantile(values: &mut [f64], q: f64) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    values.sort_by(f64::total_cmp);
    values[((values.len() - 1) as f64 * q).round() as usize]
}
