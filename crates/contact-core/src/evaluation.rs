//! The accuracy protocol (thesis §4.4, Tables 4.12–4.15, widened) on simulated contacts: configurations
//! inside the joint limits, |F| at a random touchable point of a link, optionally per-joint Gaussian torque
//! noise, the truth sampled on one model (a full-resolution mesh) and estimated on another (the estimator's
//! model mesh), no history between cases. Four families of cases, in turn:
//!
//! - **random**: q uniform, F uniform in the friction cone;
//! - **normal**: F along the inward normal;
//! - **through-axis**: F aimed at the nearest point of the touched link's own axis (its torque vanishes: the
//!   k-index ambiguity of §4.3.1), when that direction is inside the cone — otherwise the case is drawn anew;
//! - **stretched**: q₂ = q₄ = q₆ = 0 (the iiwa's candle pose: axes 1, 3, 5, 7 on one line), F in the cone.
//!
//! Per case (§4.3.2, and what a user of the answer needs): whether the selected candidate is on the touched
//! link; the errors of the selected point and force; |Δp| and |ΔF| from the truth to the nearest point and
//! force of the reported set (candidates, segments with their forces); whether the truth lies within
//! [`COVERAGE_RADIUS`] of the reported set (candidates, segments, faces); the set's size (members) and
//! extent (its bounding box's diagonal); every candidate's probability with whether it lies within
//! [`CALIBRATION_RADIUS`] of the truth on the right link (the reliability of the probabilities); and the
//! wall time of the call. A case "fails" when a detected contact gets no candidate and is "undetected" when
//! every torque stays under its detection threshold (Table 4.4). This is offline work that allocates freely;
//! the estimator inside it does not.

use std::time::Instant;

use nalgebra::{Point3, Vector3};

use crate::error::EstimateError;
use crate::estimate::{Estimate, FaceMember, Kind};
use crate::estimator::{Config, ConfigError, Estimator, Method};
use crate::kinematics::Kinematics;
use crate::model::RobotModel;
use crate::sim::{Contact, ForceDirection, Simulator};

// Defined in `error` with the crate's other errors, and offered here beside the family it names.
pub use crate::error::UnknownFamily;

/// The truth counts as covered when it lies this close to the reported set \[m\].
pub const COVERAGE_RADIUS: f64 = 0.005;
/// A candidate counts as right when it lies this close to the truth on the touched link \[m\].
pub const CALIBRATION_RADIUS: f64 = 0.01;
/// Probability bins of the reliability table.
pub const CALIBRATION_BINS: usize = 10;
/// Draws of a through-axis case before giving up on the link (its cone never admits the aim).
const AIM_ATTEMPTS: usize = 1000;

/// How a case is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Family {
    /// q uniform inside the joint limits, F uniform in the friction cone.
    Random,
    /// q uniform, F along the inward normal.
    Normal,
    /// F aimed at the nearest point of the touched link's own axis, so that its joint feels nothing (the
    /// k-index ambiguity of §4.3.1); redrawn until that direction is inside the cone.
    ThroughAxis,
    /// q₂ = q₄ = q₆ = 0, the iiwa's candle pose (axes 1, 3, 5, 7 on one line), F in the cone.
    Stretched,
}

impl Family {
    /// Every family, in the order of the module docs.
    pub const ALL: [Family; 4] = [
        Family::Random,
        Family::Normal,
        Family::ThroughAxis,
        Family::Stretched,
    ];

    /// The family's name as [`FromStr`](std::str::FromStr) parses it (`"through-axis"`).
    pub fn as_str(self) -> &'static str {
        match self {
            Family::Random => "random",
            Family::Normal => "normal",
            Family::ThroughAxis => "through-axis",
            Family::Stretched => "stretched",
        }
    }
}

impl std::str::FromStr for Family {
    type Err = UnknownFamily;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Family::ALL
            .into_iter()
            .find(|f| f.as_str() == s)
            .ok_or_else(|| UnknownFamily {
                given: s.to_string(),
            })
    }
}

/// What to simulate.
#[derive(Clone, Debug, PartialEq)]
pub struct Protocol {
    /// Number of cases in all: case i touches link `links[i mod L]` in family `families[(i / L) mod F]`.
    pub cases: usize,
    /// Links touched in turn, 1-based.
    pub links: Vec<usize>,
    /// Families in turn (each family takes a full round of the links).
    pub families: Vec<Family>,
    /// Per-joint torque noise σ_i [N·m], or `None` for exact torques.
    pub noise: Option<Vec<f64>>,
    /// |F| \[N\].
    pub force: f64,
    /// Friction coefficient of the cone the true force is drawn from.
    pub mu: f64,
    /// Seed of the [`Simulator`] the cases are drawn from.
    pub seed: u64,
}

/// Mean, standard deviation and maximum of one error over a link's cases.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ErrorStats {
    /// Arithmetic mean.
    pub mean: f64,
    /// Sample standard deviation (n − 1 in the denominator; 0 for fewer than two values).
    pub std: f64,
    /// Largest value.
    pub max: f64,
    /// 50 % quantile (nearest rank).
    pub median: f64,
    /// 99 % quantile (nearest rank).
    pub p99: f64,
}

impl ErrorStats {
    fn of(values: &[f64]) -> Self {
        let n = values.len();
        if n == 0 {
            return Self::default();
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        let std = if n < 2 {
            0.0
        } else {
            (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        };
        let mut sorted = values.to_vec();
        sorted.sort_by(f64::total_cmp);
        Self {
            mean,
            std,
            max: sorted[n - 1],
            median: quantile(&sorted, 0.5),
            p99: quantile(&sorted, 0.99),
        }
    }
}

/// The q-quantile of sorted values (nearest rank).
fn quantile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// One row of the tables: one method on one link (`link` 0: all links together).
#[derive(Clone, Debug, PartialEq)]
pub struct LinkSummary {
    /// The method the row evaluates.
    pub method: Method,
    /// The touched link, 1..=n, or 0 for the row of all links.
    pub link: usize,
    /// Number of cases of the row.
    pub cases: usize,
    /// Nearest |ΔF| \[N\] of the reported set, over the cases with a selected candidate.
    pub force_nearest: ErrorStats,
    /// Nearest |Δp| \[m\] of the reported set, over the same cases.
    pub point_nearest: ErrorStats,
    /// |Δp| \[m\] of the selected candidate.
    pub point_selected: ErrorStats,
    /// |ΔF| \[N\] of the selected candidate.
    pub force_selected: ErrorStats,
    /// Fraction of the cases (0..=1) whose selected candidate is on another link than the touched one.
    pub wrong_link: f64,
    /// Fraction of the cases (0..=1) detected but without a selected candidate.
    pub failed: f64,
    /// Fraction of the cases (0..=1) with every torque under its detection threshold (Table 4.4).
    pub undetected: f64,
    /// Of the detected cases, those whose truth lies within [`COVERAGE_RADIUS`] of the reported set.
    pub covered: f64,
    /// Mean members of the reported set (candidates, segments, faces), over the detected cases.
    pub set_members: f64,
    /// Mean extent of the reported set (its bounding box's diagonal) \[m\], over the detected cases.
    pub set_extent: f64,
    /// Of the detected cases, those the work budget truncated.
    pub truncated: f64,
    /// Wall time of one `estimate` call \[s\].
    pub time: ErrorStats,
}

/// The reliability of one method's probabilities: per bin of predicted probability, the candidates in it,
/// their mean probability and the fraction within [`CALIBRATION_RADIUS`] of the truth.
#[derive(Clone, Debug, PartialEq)]
pub struct Reliability {
    /// The method whose candidates are binned.
    pub method: Method,
    /// [`CALIBRATION_BINS`] equal bins of probability over [0, 1], in order.
    pub bins: Vec<ReliabilityBin>,
    /// Σ_b (n_b / N) |hit rate_b − mean probability_b|.
    pub expected_calibration_error: f64,
}

/// One bin of a [`Reliability`] table.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ReliabilityBin {
    /// n_b, the candidates whose probability falls in the bin.
    pub count: usize,
    /// Their mean probability (0 for an empty bin).
    pub mean_probability: f64,
    /// The fraction of them within [`CALIBRATION_RADIUS`] of the truth on the touched link (0 for an empty
    /// bin).
    pub hit_rate: f64,
}

/// The rows of every method (per link, then all links) and the reliability of each method.
#[derive(Clone, Debug, PartialEq)]
pub struct Evaluation {
    /// Per method in order: a row per link of the protocol, then the row of all links (link 0).
    pub rows: Vec<LinkSummary>,
    /// One per method, in order.
    pub reliability: Vec<Reliability>,
}

/// Why a protocol cannot run, or a case could not be drawn or estimated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EvaluationError {
    /// The configuration cannot drive an estimator.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The estimator's model and the truth model differ in their number of joints.
    #[error("the estimator's model has {model} joints and the truth's {truth}")]
    JointCounts {
        /// Joints of the estimator's model.
        model: usize,
        /// Joints of the truth model.
        truth: usize,
    },
    /// A link of the protocol (given) has no surface in the truth model.
    #[error("link {0} has no surface in the truth model")]
    NoSurface(usize),
    /// [`Protocol::noise`] does not have one σ per joint.
    #[error("noise has {got} entries, the robot has {expected} joints")]
    NoiseLength {
        /// The length of the noise given.
        got: usize,
        /// The model's number of joints n.
        expected: usize,
    },
    /// [`Protocol::links`] is empty.
    #[error("links must not be empty")]
    NoLinks,
    /// [`Protocol::families`] is empty.
    #[error("families must not be empty")]
    NoFamilies,
    /// A through-axis case on the link (given) found no aimed force inside the cone in
    /// `AIM_ATTEMPTS` (1000) draws.
    #[error(
        "no force aimed at axis {0} fits the friction cone of link {0} in {AIM_ATTEMPTS} draws (through-axis)"
    )]
    NoAim(usize),
    /// A stretched case on a robot of fewer than 6 joints (its number given).
    #[error("the stretched pose needs joints 2, 4 and 6; the robot has {0}")]
    NoStretchedPose(usize),
    /// The estimator refused a drawn case.
    #[error(transparent)]
    Estimate(#[from] EstimateError),
}

/// One drawn case: the configuration, the true contact and the (noisy) torques it gives.
#[derive(Clone, Debug, PartialEq)]
pub struct Case {
    /// Joint positions \[rad\].
    pub q: Vec<f64>,
    /// The true contact, world frame.
    pub contact: Contact,
    /// τ_ext = J_kᵀ F (1.11) with the protocol's noise \[N·m\].
    pub tau: Vec<f64>,
}

/// The cases of `protocol`, drawn on `truth` exactly as [`evaluate`] draws them (for benches and for
/// callers that time or inspect the estimator on the same mix).
pub fn draw_cases(truth: &RobotModel, protocol: &Protocol) -> Result<Vec<Case>, EvaluationError> {
    check(truth, truth, protocol)?;
    let mut sim = Simulator::new(truth, protocol.seed);
    let mut kin = Kinematics::new(truth);
    (0..protocol.cases)
        .map(|i| draw(truth, &mut sim, &mut kin, protocol, i))
        .collect()
}

/// Draws case `i` of the protocol.
fn draw(
    truth: &RobotModel,
    sim: &mut Simulator,
    kin: &mut Kinematics,
    protocol: &Protocol,
    i: usize,
) -> Result<Case, EvaluationError> {
    let link = protocol.links[i % protocol.links.len()];
    let family = protocol.families[(i / protocol.links.len()) % protocol.families.len()];
    let cone = ForceDirection::FrictionCone { mu: protocol.mu };
    let (q, contact) = match family {
        Family::Random | Family::Normal | Family::Stretched => {
            let mut q = sim.random_configuration(0.0);
            if family == Family::Stretched {
                if q.len() < 6 {
                    return Err(EvaluationError::NoStretchedPose(q.len()));
                }
                (q[1], q[3], q[5]) = (0.0, 0.0, 0.0);
            }
            let direction = if family == Family::Normal {
                ForceDirection::Normal
            } else {
                cone
            };
            let contact = sim
                .contact(&q, link, protocol.force, direction)
                .ok_or(EvaluationError::NoSurface(link))?;
            (q, contact)
        }
        Family::ThroughAxis => {
            let mut found = None;
            for _ in 0..AIM_ATTEMPTS {
                let q = sim.random_configuration(0.0);
                let mut contact = sim
                    .contact(&q, link, protocol.force, cone)
                    .ok_or(EvaluationError::NoSurface(link))?;
                kin.update(truth, &q);
                let (o, e) = (kin.joint_origin(link), kin.joint_axis(link));
                let foot = o + e * e.dot(&(contact.point - o));
                let Some(aim) = (foot - contact.point).try_normalize(1e-9) else {
                    continue;
                };
                let aim = aim * protocol.force;
                if crate::friction::in_friction_cone(&contact.inward_normal, &aim, protocol.mu) {
                    contact.force = aim;
                    found = Some((q, contact));
                    break;
                }
            }
            found.ok_or(EvaluationError::NoAim(link))?
        }
    };
    let mut tau = sim.torques(&q, &contact);
    if let Some(sigma) = &protocol.noise {
        sim.add_noise(&mut tau, sigma);
    }
    Ok(Case { q, contact, tau })
}

/// Whether `protocol` can run with these models.
fn check(
    model: &RobotModel,
    truth: &RobotModel,
    protocol: &Protocol,
) -> Result<(), EvaluationError> {
    let n = model.n_joints();
    if truth.n_joints() != n {
        return Err(EvaluationError::JointCounts {
            model: n,
            truth: truth.n_joints(),
        });
    }
    if protocol.links.is_empty() {
        return Err(EvaluationError::NoLinks);
    }
    if protocol.families.is_empty() {
        return Err(EvaluationError::NoFamilies);
    }
    if let Some(&k) = protocol.links.iter().find(|&&k| truth.surface(k).is_none()) {
        return Err(EvaluationError::NoSurface(k));
    }
    if let Some(noise) = protocol.noise.as_ref().filter(|s| s.len() != n) {
        return Err(EvaluationError::NoiseLength {
            got: noise.len(),
            expected: n,
        });
    }
    Ok(())
}

/// Runs `protocol` for each of `methods` (same cases for every method: the simulator restarts from the
/// seed) with `config` otherwise, without history. Rows in method order, then link order, then one row of
/// all links (link 0).
pub fn evaluate(
    model: &RobotModel,
    truth: &RobotModel,
    config: &Config,
    methods: &[Method],
    protocol: &Protocol,
) -> Result<Evaluation, EvaluationError> {
    check(model, truth, protocol)?;
    let mut rows = Vec::new();
    let mut reliability = Vec::new();
    for &method in methods {
        // Independent cases: neither history nor a track carried from one to the next.
        let config = Config {
            method,
            history_length: 0,
            tracking: false,
            ..config.clone()
        };
        let mut estimator = Estimator::new(model, config)?;
        let mut sim = Simulator::new(truth, protocol.seed);
        let mut kin = Kinematics::new(truth);
        let mut tallies: Vec<Tally> = protocol.links.iter().map(|_| Tally::default()).collect();
        let mut calibration = Vec::new();
        for i in 0..protocol.cases {
            let case = draw(truth, &mut sim, &mut kin, protocol, i)?;
            let start = Instant::now();
            estimator.estimate(&case.q, &case.tau)?;
            let seconds = start.elapsed().as_secs_f64();
            let estimate = estimator.last_estimate();
            let slot = i % protocol.links.len();
            let set = SetView {
                model,
                kin: estimator.kinematics(),
                estimate,
            };
            tallies[slot].add(&set, &case.contact, seconds);
            calibration.extend(estimate.candidates().iter().map(|c| {
                let hit = c.link == case.contact.link
                    && (c.point - case.contact.point).norm() <= CALIBRATION_RADIUS;
                (c.probability, hit)
            }));
        }
        let mut all = Tally::default();
        for (tally, &link) in tallies.iter().zip(&protocol.links) {
            rows.push(tally.summary(method, link));
            all.merge(tally);
        }
        rows.push(all.summary(method, 0));
        reliability.push(Reliability::of(method, &calibration));
    }
    Ok(Evaluation { rows, reliability })
}

impl Reliability {
    fn of(method: Method, samples: &[(f64, bool)]) -> Self {
        let mut sums = vec![(0usize, 0.0f64, 0usize); CALIBRATION_BINS];
        for &(p, hit) in samples {
            let bin = ((p * CALIBRATION_BINS as f64) as usize).min(CALIBRATION_BINS - 1);
            sums[bin].0 += 1;
            sums[bin].1 += p;
            sums[bin].2 += usize::from(hit);
        }
        let total = samples.len().max(1) as f64;
        let bins: Vec<ReliabilityBin> = sums
            .iter()
            .map(|&(count, p, hits)| ReliabilityBin {
                count,
                mean_probability: if count > 0 { p / count as f64 } else { 0.0 },
                hit_rate: if count > 0 {
                    hits as f64 / count as f64
                } else {
                    0.0
                },
            })
            .collect();
        let expected_calibration_error = bins
            .iter()
            .map(|b| b.count as f64 / total * (b.hit_rate - b.mean_probability).abs())
            .sum();
        Self {
            method,
            bins,
            expected_calibration_error,
        }
    }
}

/// An estimate with what it takes to place its faces in the world.
struct SetView<'a> {
    model: &'a RobotModel,
    kin: &'a Kinematics,
    estimate: &'a Estimate,
}

impl SetView<'_> {
    /// The world-frame triangles of a face member (its patch's).
    fn triangles(&self, member: &FaceMember) -> impl Iterator<Item = [Point3<f64>; 3]> {
        let surface = self.model.surface(member.link);
        let pose = self.kin.link_pose(member.link);
        surface
            .into_iter()
            .flat_map(move |s| member.triangles(s, pose))
    }

    /// Distance from `x` to the nearest member of the reported set (∞ for an empty set).
    fn distance(&self, x: &Point3<f64>) -> f64 {
        let e = self.estimate;
        let points = e.candidates().iter().map(|c| (c.point - x).norm());
        let segments = e
            .segments()
            .iter()
            .map(|s| distance_to_segment(&s.a.coords, &s.b.coords, &x.coords));
        let faces = e
            .faces()
            .iter()
            .flat_map(|f| self.triangles(f))
            .map(|[a, b, c]| distance_to_triangle(&a, &b, &c, x));
        points
            .chain(segments)
            .chain(faces)
            .fold(f64::INFINITY, f64::min)
    }

    /// Members (candidates, segments, faces) and the diagonal of their bounding box \[m\].
    fn size(&self) -> (usize, f64) {
        let e = self.estimate;
        let mut lo = Vector3::repeat(f64::INFINITY);
        let mut hi = Vector3::repeat(f64::NEG_INFINITY);
        let mut grow = |p: &Point3<f64>| {
            lo = lo.inf(&p.coords);
            hi = hi.sup(&p.coords);
        };
        e.candidates().iter().for_each(|c| grow(&c.point));
        e.segments().iter().for_each(|s| {
            grow(&s.a);
            grow(&s.b);
        });
        for [a, b, c] in e.faces().iter().flat_map(|f| self.triangles(f)) {
            grow(&nalgebra::center(&nalgebra::center(&a, &b), &c));
        }
        let members = e.candidates().len() + e.segments().len() + e.faces().len();
        let extent = if members > 0 { (hi - lo).norm() } else { 0.0 };
        (members, extent)
    }
}

#[derive(Default)]
struct Tally {
    cases: usize,
    failed: usize,
    undetected: usize,
    wrong_link: usize,
    covered: usize,
    truncated: usize,
    members: usize,
    extent: f64,
    force_nearest: Vec<f64>,
    point_nearest: Vec<f64>,
    point_selected: Vec<f64>,
    force_selected: Vec<f64>,
    seconds: Vec<f64>,
}

impl Tally {
    fn add(&mut self, set: &SetView, truth: &Contact, seconds: f64) {
        let estimate = set.estimate;
        self.cases += 1;
        self.seconds.push(seconds);
        if estimate.kind() == Kind::NoContact {
            self.undetected += 1;
            return;
        }
        self.covered += usize::from(set.distance(&truth.point) <= COVERAGE_RADIUS);
        self.truncated += usize::from(estimate.truncated());
        let (members, extent) = set.size();
        self.members += members;
        self.extent += extent;
        match (nearest_in_set(estimate, truth), estimate.selected()) {
            (Some((dp, df)), Some(selected)) => {
                self.point_nearest.push(dp);
                self.force_nearest.push(df);
                self.point_selected
                    .push((selected.point - truth.point).norm());
                self.force_selected
                    .push((selected.force - truth.force).norm());
                if selected.link != truth.link {
                    self.wrong_link += 1;
                }
            }
            _ => self.failed += 1,
        }
    }

    fn merge(&mut self, other: &Tally) {
        self.cases += other.cases;
        self.failed += other.failed;
        self.undetected += other.undetected;
        self.wrong_link += other.wrong_link;
        self.covered += other.covered;
        self.truncated += other.truncated;
        self.members += other.members;
        self.extent += other.extent;
        self.force_nearest.extend(&other.force_nearest);
        self.point_nearest.extend(&other.point_nearest);
        self.point_selected.extend(&other.point_selected);
        self.force_selected.extend(&other.force_selected);
        self.seconds.extend(&other.seconds);
    }

    fn summary(&self, method: Method, link: usize) -> LinkSummary {
        let fraction = |count: usize| count as f64 / self.cases.max(1) as f64;
        let detected = (self.cases - self.undetected).max(1) as f64;
        LinkSummary {
            method,
            link,
            cases: self.cases,
            force_nearest: ErrorStats::of(&self.force_nearest),
            point_nearest: ErrorStats::of(&self.point_nearest),
            point_selected: ErrorStats::of(&self.point_selected),
            force_selected: ErrorStats::of(&self.force_selected),
            wrong_link: fraction(self.wrong_link),
            failed: fraction(self.failed),
            undetected: fraction(self.undetected),
            covered: self.covered as f64 / detected,
            set_members: self.members as f64 / detected,
            set_extent: self.extent / detected,
            truncated: self.truncated as f64 / detected,
            time: ErrorStats::of(&self.seconds),
        }
    }
}

/// (|Δp|, |ΔF|) from the truth to the nearest point and, separately, the nearest force of the reported set:
/// candidate points with their forces, and solution-set segments with the forces along them (a pencil
/// segment's force interpolated between its ends, a d = 3 segment's force range). `None` for an empty set.
fn nearest_in_set(estimate: &Estimate, truth: &Contact) -> Option<(f64, f64)> {
    let points = estimate.candidates().iter().map(|c| {
        (
            (c.point - truth.point).norm(),
            (c.force - truth.force).norm(),
        )
    });
    let segments = estimate.segments().iter().map(|s| {
        (
            distance_to_segment(&s.a.coords, &s.b.coords, &truth.point.coords),
            distance_to_segment(&s.force_a, &s.force_b, &truth.force),
        )
    });
    points
        .chain(segments)
        .reduce(|a, b| (a.0.min(b.0), a.1.min(b.1)))
}

fn distance_to_segment(a: &Vector3<f64>, b: &Vector3<f64>, x: &Vector3<f64>) -> f64 {
    let ab = b - a;
    let u = if ab.norm_squared() > 0.0 {
        ((x - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + ab * u - x).norm()
}

/// Distance from `x` to the triangle abc: to its plane where the foot lies inside, else to its nearest edge.
fn distance_to_triangle(a: &Point3<f64>, b: &Point3<f64>, c: &Point3<f64>, x: &Point3<f64>) -> f64 {
    let normal = (b - a).cross(&(c - a));
    let n2 = normal.norm_squared();
    if n2 > 0.0 {
        let foot = x - normal * (normal.dot(&(x - a)) / n2);
        let inside = [(a, b), (b, c), (c, a)]
            .iter()
            .all(|(u, v)| (*v - *u).cross(&(foot - *u)).dot(&normal) >= 0.0);
        if inside {
            return (x - foot).norm();
        }
    }
    [(a, b), (b, c), (c, a)]
        .iter()
        .map(|(u, v)| distance_to_segment(&u.coords, &v.coords, &x.coords))
        .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn protocol(links: Vec<usize>, noise: Option<Vec<f64>>) -> Protocol {
        Protocol {
            cases: 60,
            links,
            families: vec![Family::Random],
            noise,
            force: 100.0,
            mu: 0.6,
            seed: 3,
        }
    }

    #[test]
    fn noise_free_contacts_are_recovered_and_noise_degrades_them() {
        let model = RobotModel::iiwa14_2k().expect("bundled model");
        let methods = [Method::Enhanced];
        // The same mesh for truth and estimate: without noise the recovery is then exact.
        let exact = evaluate(
            &model,
            &model,
            &crate::presets::iiwa::config(),
            &methods,
            &protocol(vec![5, 6, 7], None),
        )
        .unwrap();
        let sigma = crate::IIWA_TORQUE_SIGMA.to_vec();
        let noisy = evaluate(
            &model,
            &model,
            &crate::presets::iiwa::config(),
            &methods,
            &protocol(vec![5, 6, 7], Some(sigma)),
        )
        .unwrap();
        assert_eq!(exact.rows.len(), 4);
        for (e, n) in exact.rows.iter().zip(&noisy.rows).take(3) {
            assert_eq!(e.cases, 20);
            assert_eq!(e.failed, 0.0, "{e:?}");
            assert!(e.point_nearest.max < 1e-6, "{e:?}");
            assert!(e.force_nearest.max < 1e-6, "{e:?}");
            assert_eq!(e.covered, 1.0, "{e:?}");
            // Table 4.8 noise moves the point by millimetres, not by nothing and not by the link size.
            let dp = n.point_nearest.mean;
            assert!(dp > 5e-5 && dp < 0.05, "{n:?}");
        }
        assert_eq!(exact.rows[3].link, 0);
        assert_eq!(exact.rows[3].cases, 60);
        // The probabilities are reported: every bin's mean lies inside the bin.
        for (b, bin) in noisy.reliability[0].bins.iter().enumerate() {
            if bin.count > 0 {
                let lo = b as f64 / CALIBRATION_BINS as f64;
                assert!(bin.mean_probability >= lo && bin.mean_probability <= lo + 0.1 + 1e-12);
            }
        }
    }

    #[test]
    fn every_family_draws_what_it_says() {
        let model = RobotModel::iiwa14_2k().expect("bundled model");
        let protocol = Protocol {
            cases: 40,
            families: Family::ALL.to_vec(),
            ..protocol(vec![4, 6], None)
        };
        let mut sim = Simulator::new(&model, protocol.seed);
        let mut kin = Kinematics::new(&model);
        for i in 0..protocol.cases {
            let case = draw(&model, &mut sim, &mut kin, &protocol, i).unwrap();
            let family = protocol.families[(i / 2) % 4];
            let c = &case.contact;
            assert_eq!(c.link, [4, 6][i % 2]);
            assert!((c.force.norm() - 100.0).abs() < 1e-9);
            let angle = c.force.angle(&c.inward_normal);
            assert!(angle <= 0.6f64.atan() + 1e-9, "{family:?}: {angle}");
            match family {
                Family::Normal => assert!(angle < 1e-9),
                Family::ThroughAxis => assert!(case.tau[c.link - 1].abs() < 1e-9, "{:?}", case.tau),
                Family::Stretched => {
                    assert_eq!((case.q[1], case.q[3], case.q[5]), (0.0, 0.0, 0.0))
                }
                Family::Random => {}
            }
        }
        assert_eq!("through-axis".parse::<Family>(), Ok(Family::ThroughAxis));
        assert!("sideways".parse::<Family>().is_err());
    }

    #[test]
    fn a_perfect_and_a_lying_forecaster_are_told_apart() {
        // Probabilities 0.25 that come true a quarter of the time: no calibration error. Probability 0.9
        // that never comes true: an error of 0.9.
        let honest: Vec<(f64, bool)> = (0..400).map(|i| (0.25, i % 4 == 0)).collect();
        let r = Reliability::of(Method::Enhanced, &honest);
        assert!(r.expected_calibration_error < 1e-12);
        assert_eq!(r.bins[2].count, 400);
        let liar: Vec<(f64, bool)> = (0..100).map(|_| (0.9, false)).collect();
        let r = Reliability::of(Method::Enhanced, &liar);
        assert!((r.expected_calibration_error - 0.9).abs() < 1e-12);
    }

    #[test]
    fn bad_protocols_are_rejected() {
        let model = RobotModel::iiwa14_2k().expect("bundled model");
        let run = |p: &Protocol| {
            evaluate(
                &model,
                &model,
                &crate::presets::iiwa::config(),
                &[Method::Enhanced],
                p,
            )
        };
        let base = Protocol {
            cases: 1,
            ..protocol(vec![7], Some(vec![0.1; 3]))
        };
        assert!(matches!(
            run(&base),
            Err(EvaluationError::NoiseLength {
                got: 3,
                expected: 7
            })
        ));
        let nowhere = Protocol {
            links: vec![9],
            noise: None,
            ..base.clone()
        };
        assert!(matches!(run(&nowhere), Err(EvaluationError::NoSurface(9))));
        let no_family = Protocol {
            families: vec![],
            noise: None,
            ..base
        };
        assert!(matches!(run(&no_family), Err(EvaluationError::NoFamilies)));
    }

    #[test]
    fn nearest_distances_measure_points_segments_and_triangles() {
        let (a, b) = (Vector3::new(0.0, 0.0, 0.0), Vector3::new(2.0, 0.0, 0.0));
        assert_eq!(
            distance_to_segment(&a, &b, &Vector3::new(1.0, 1.0, 0.0)),
            1.0
        );
        assert_eq!(
            distance_to_segment(&a, &b, &Vector3::new(3.0, 0.0, 0.0)),
            1.0
        );
        assert_eq!(
            distance_to_segment(&a, &a, &Vector3::new(0.0, 0.0, 2.0)),
            2.0
        );
        let (p, q, r) = (
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(0.0, 1.0, 0.0),
        );
        assert_eq!(
            distance_to_triangle(&p, &q, &r, &Point3::new(0.2, 0.2, 3.0)),
            3.0
        );
        assert_eq!(
            distance_to_triangle(&p, &q, &r, &Point3::new(-1.0, 0.5, 0.0)),
            1.0
        );
    }
}
