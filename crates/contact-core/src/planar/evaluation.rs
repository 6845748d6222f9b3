//! The simulation study of §3.5.1 (Tables 3.7 and 3.8): the accuracy, the non-intersection rate and the
//! time of single estimates on random contacts with Gaussian torque noise.
//!
//! **Cases.** Each case draws a configuration q, each joint uniform in [−2, 2] rad, redrawn while
//! |sin(q_2 + q⁰_2)| < 0.1 so that O_1, O_2, O_3 are never near collinear and the links from 3 on keep
//! rank(J^w_k) = 3 (Statement 2: the thesis's estimator requires it, §3.5.2). It touches the links of
//! [`PlanarProtocol::links`] in turn, case c the (c mod len)-th, at a point p uniform by length along the link's
//! polyline Ω_k, with a force of |F| = [`PlanarProtocol::force`] at an angle to the segment's inward normal n
//! uniform in [−atan μ, atan μ] (inside the cone (1.9), pushing into the surface: F·n > 0). The torques are
//! τ_i = (p − O_i) × F for i ≤ k and 0 past k (1.5)–(1.7), each with independent N(0, σ²) noise added;
//! §3.5.1 calls σ "the mean value of 0.1 − 2.0 N·m" of a normal distribution, read here as its standard
//! deviation. Every level estimates the same cases (one stream of cases from the seed, one stream of noise
//! per level), each alone: no history (Algorithms 6–7, not 8).
//!
//! **Estimator.** μ as drawn, and for σ > 0 the tolerances δ_τ = δ_w = 3σ ([`PlanarConfig::with_torque_sigma`]);
//! for σ = 0 those of exact torques.
//!
//! **Errors** (Table 3.8), as means over the cases with an estimate: the force amplitude ||F̂| − |F|| \[N\],
//! the direction ∠(F̂, F) \[deg\] and the position |p̂ − p| \[m\]. They are given over every estimated case
//! (the near-miss fallback of `resolution` included) and over the intersecting ones only.
//!
//! **Non-intersection rate** (Table 3.8's last column). §3.5.1 counts the cases "where the algorithm is
//! incapable to find the intersection between the force action line and the robot link surfaces", the
//! intersection being the application point of §3.2.2: where the estimated action line enters a link's
//! surface Ω_k with F̂ inside that segment's friction cone (3.17)–(3.22). Read here as the share of all cases
//! that were detected (some |τ_i| ≥ δ_τ) and whose solution set is empty — no link of k_min … k_max has a
//! point or interval ([`PlanarEstimator::candidates`]). Those are the cases the thesis's estimator leaves
//! without an answer; this one then answers with the fallback (the surface point nearest the line,
//! [`PlanarKind::Nearest`]) and leaves only [`PlanarRow::missing`] without. Separately,
//! [`PlanarRow::fallback`] counts the estimates that are the fallback, which with several links in the range
//! can also be a near miss whose misfit beats another link's member.
//!
//! **Time** (Table 3.7): the wall time of each [`PlanarEstimator::estimate`] call, read from the monotonic
//! clock either side of it (the clock reads add some tens of nanoseconds; the criterion bench `planar`
//! times the estimate alone).
//!
//! This is offline work: a level's cases are drawn first ([`PlanarProtocol::draw`], also what the bench
//! cycles over), then estimated in a loop that allocates nothing.

use std::time::Instant;

use nalgebra::{Point2, Vector2};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::arm::{LinkFrame, PlanarArm};
use super::estimator::{PlanarConfig, PlanarConfigError, PlanarEstimator, PlanarKind};
use crate::EstimateError;

/// The noise levels σ of Table 3.8 \[N·m\].
pub const TABLE_3_8_SIGMAS: [f64; 5] = [0.0, 0.1, 0.5, 1.0, 2.0];
/// Joint positions are drawn uniform in [−JOINT_RANGE, JOINT_RANGE] \[rad\].
const JOINT_RANGE: f64 = 2.0;
/// The least |sin(q_2 + q⁰_2)| of a drawn configuration: O_1, O_2, O_3 at least this far from collinear.
const MIN_ELBOW_SINE: f64 = 0.1;

/// What to simulate.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanarProtocol {
    /// Cases per noise level.
    pub cases: usize,
    /// Noise levels σ \[N·m\], one row each.
    pub sigmas: Vec<f64>,
    /// |F| \[N\].
    pub force: f64,
    /// The friction coefficient of the cone the forces are drawn from and the estimator's.
    pub mu: f64,
    /// Links touched in turn, from 1.
    pub links: Vec<usize>,
    /// Seed of the ChaCha8 streams of cases and of noise.
    pub seed: u64,
}

impl PlanarProtocol {
    /// §3.5.1 and Table 3.8: 10⁴ cases per level σ = 0, 0.1, 0.5, 1.0, 2.0 N·m, |F| = 100 N, μ = 0.5, links
    /// 3 and 4.
    pub fn thesis(seed: u64) -> Self {
        Self {
            cases: 10_000,
            sigmas: TABLE_3_8_SIGMAS.to_vec(),
            force: 100.0,
            mu: 0.5,
            links: vec![3, 4],
            seed,
        }
    }
}

/// Why a protocol was refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PlanarEvaluationError {
    /// [`PlanarProtocol::cases`] is 0.
    #[error("no cases to evaluate")]
    NoCases,
    /// [`PlanarProtocol::links`] is empty.
    #[error("no links to touch")]
    NoLinks,
    /// A link of the protocol is 0 or beyond the arm's last.
    #[error("link {link} is not a link of the {joints}-joint arm")]
    Link {
        /// The offending link.
        link: usize,
        /// The arm's number of joints n.
        joints: usize,
    },
    /// A noise level σ is negative or not finite.
    #[error("noise level {value} N·m is not a finite non-negative number")]
    Sigma {
        /// The σ given \[N·m\].
        value: f64,
    },
    /// A noise level was asked for by an index past [`PlanarProtocol::sigmas`].
    #[error("no noise level {level}: the protocol has {levels}, numbered from 0")]
    Level {
        /// The index asked for.
        level: usize,
        /// The protocol's number of levels.
        levels: usize,
    },
    /// |F| is not finite and positive.
    #[error("force amplitude {value} N is not a finite positive number")]
    Force {
        /// The |F| given \[N\].
        value: f64,
    },
    /// μ (or the tolerances it implies) refused by [`PlanarConfig`].
    #[error(transparent)]
    Config(#[from] PlanarConfigError),
    /// The estimator refused a drawn case.
    #[error(transparent)]
    Estimate(#[from] EstimateError),
}

/// Mean errors over a set of estimated cases (Table 3.8's columns 2–4).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlanarErrors {
    /// How many cases the means are over.
    pub cases: usize,
    /// ||F̂| − |F|| \[N\].
    pub force: f64,
    /// ∠(F̂, F) \[deg\].
    pub direction: f64,
    /// |p̂ − p| \[m\].
    pub position: f64,
}

/// One noise level: Table 3.8's row and Table 3.7's times.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanarRow {
    /// σ \[N·m\].
    pub sigma: f64,
    /// Number of cases drawn at this level.
    pub cases: usize,
    /// Over every case with an estimate, the fallback's included.
    pub errors: PlanarErrors,
    /// Over the cases whose estimate is a member of the solution set (not the fallback).
    pub intersecting: PlanarErrors,
    /// Detected cases with an empty solution set, as a fraction of all cases (see the module docs).
    pub non_intersection: f64,
    /// Estimates that are the fallback ([`PlanarKind::Nearest`]), as a fraction of all cases.
    pub fallback: f64,
    /// Cases with every |τ_i| below δ_τ, as a fraction of all cases.
    pub undetected: f64,
    /// Detected cases without an estimate ([`PlanarKind::NoSolution`]), as a fraction of all cases.
    pub missing: f64,
    /// Wall time of one estimate, least \[s\].
    pub time_min: f64,
    /// Wall time of one estimate, mean \[s\].
    pub time_mean: f64,
    /// Wall time of one estimate, largest \[s\].
    pub time_max: f64,
}

/// Sums of one [`PlanarErrors`].
#[derive(Default)]
struct ErrorSums {
    cases: usize,
    force: f64,
    direction: f64,
    position: f64,
}

impl ErrorSums {
    fn add(&mut self, force: f64, direction: f64, position: f64) {
        self.cases += 1;
        self.force += force;
        self.direction += direction;
        self.position += position;
    }

    fn means(&self) -> PlanarErrors {
        let n = self.cases.max(1) as f64;
        PlanarErrors {
            cases: self.cases,
            force: self.force / n,
            direction: self.direction / n,
            position: self.position / n,
        }
    }
}

/// One drawn case: the truth and what the estimator is given.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanarCase {
    /// The touched link, from 1.
    pub link: usize,
    /// The application point p, base frame \[m\].
    pub point: Point2<f64>,
    /// The force F, base frame \[N\].
    pub force: Vector2<f64>,
    /// Joint positions \[rad\], n entries.
    pub q: Vec<f64>,
    /// The torques τ with their noise \[N·m\], n entries.
    pub tau: Vec<f64>,
}

impl PlanarProtocol {
    /// Refuses a protocol that cannot run on `arm`.
    fn check(&self, arm: &PlanarArm) -> Result<(), PlanarEvaluationError> {
        let n = arm.joint_count();
        if self.cases == 0 {
            return Err(PlanarEvaluationError::NoCases);
        }
        if self.links.is_empty() {
            return Err(PlanarEvaluationError::NoLinks);
        }
        if let Some(&link) = self.links.iter().find(|&&k| k == 0 || k > n) {
            return Err(PlanarEvaluationError::Link { link, joints: n });
        }
        if !(self.force.is_finite() && self.force > 0.0) {
            return Err(PlanarEvaluationError::Force { value: self.force });
        }
        if let Some(&value) = self.sigmas.iter().find(|s| !(s.is_finite() && **s >= 0.0)) {
            return Err(PlanarEvaluationError::Sigma { value });
        }
        PlanarConfig::new(self.mu)?;
        Ok(())
    }

    /// The estimator's configuration at noise σ \[N·m\]: μ, and δ_τ = δ_w = 3σ when σ > 0.
    pub fn config(&self, sigma: f64) -> Result<PlanarConfig, PlanarConfigError> {
        let config = PlanarConfig::new(self.mu)?;
        if sigma > 0.0 {
            config.with_torque_sigma(sigma)
        } else {
            Ok(config)
        }
    }

    /// The cases of noise level `level` (an index into [`Self::sigmas`]): every level has the same
    /// configurations and contacts, and its own noise.
    pub fn draw(
        &self,
        arm: &PlanarArm,
        level: usize,
    ) -> Result<Vec<PlanarCase>, PlanarEvaluationError> {
        self.check(arm)?;
        let sigma = *self.sigmas.get(level).ok_or(PlanarEvaluationError::Level {
            level,
            levels: self.sigmas.len(),
        })?;
        let n = arm.joint_count();
        let mut frames = vec![LinkFrame::default(); n + 1];
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let mut noise = ChaCha8Rng::seed_from_u64(self.seed);
        noise.set_stream(level as u64 + 1);
        let perimeters: Vec<f64> = (1..=n)
            .map(|k| {
                arm.segments(k)
                    .iter()
                    .map(|s| (s.end - s.start).norm())
                    .sum()
            })
            .collect();
        let cases = (0..self.cases)
            .map(|case| {
                let link = self.links[case % self.links.len()];
                let mut q = vec![0.0; n];
                draw_configuration(arm, &mut rng, &mut q);
                arm.frames(&q, &mut frames);
                let (point, force) = draw_contact(
                    arm,
                    &frames,
                    link,
                    perimeters[link - 1],
                    self.force,
                    self.mu,
                    &mut rng,
                );
                let tau = (0..n)
                    .map(|i| {
                        let exact = if i < link {
                            (point - frames[i].origin).perp(&force)
                        } else {
                            0.0
                        };
                        exact + sigma * standard_normal(&mut noise)
                    })
                    .collect();
                PlanarCase {
                    link,
                    point,
                    force,
                    q,
                    tau,
                }
            })
            .collect();
        Ok(cases)
    }
}

/// The rows of `protocol` on `arm`, one per noise level, in its order.
pub fn evaluate_planar(
    arm: &PlanarArm,
    protocol: &PlanarProtocol,
) -> Result<Vec<PlanarRow>, PlanarEvaluationError> {
    protocol.check(arm)?;
    let mut rows = Vec::with_capacity(protocol.sigmas.len());
    for (level, &sigma) in protocol.sigmas.iter().enumerate() {
        let cases = protocol.draw(arm, level)?;
        let mut estimator = PlanarEstimator::new(arm, protocol.config(sigma)?);
        let (mut all, mut intersecting) = (ErrorSums::default(), ErrorSums::default());
        let (mut empty, mut fallback, mut undetected, mut missing) = (0, 0, 0, 0);
        let (mut time_min, mut time_sum, mut time_max) = (f64::INFINITY, 0.0, 0.0_f64);
        for case in &cases {
            estimator.clear_history();
            let start = Instant::now();
            let estimate = estimator.estimate(&case.q, &case.tau)?;
            let time = start.elapsed().as_secs_f64();
            time_min = time_min.min(time);
            time_max = time_max.max(time);
            time_sum += time;
            match estimate.kind {
                PlanarKind::Undetected => undetected += 1,
                PlanarKind::NoSolution => missing += 1,
                PlanarKind::Nearest => fallback += 1,
                _ => {}
            }
            let detected = estimate.kind != PlanarKind::Undetected;
            empty += usize::from(detected && estimator.candidates().is_empty());
            let Some(contact) = estimate.contact else {
                continue;
            };
            let errors = (
                (contact.force.norm() - case.force.norm()).abs(),
                case.force
                    .perp(&contact.force)
                    .atan2(case.force.dot(&contact.force))
                    .abs()
                    .to_degrees(),
                (contact.point - case.point).norm(),
            );
            all.add(errors.0, errors.1, errors.2);
            if estimate.kind != PlanarKind::Nearest {
                intersecting.add(errors.0, errors.1, errors.2);
            }
        }
        let share = |count: usize| count as f64 / protocol.cases as f64;
        rows.push(PlanarRow {
            sigma,
            cases: protocol.cases,
            errors: all.means(),
            intersecting: intersecting.means(),
            non_intersection: share(empty),
            fallback: share(fallback),
            undetected: share(undetected),
            missing: share(missing),
            time_min,
            time_mean: time_sum / protocol.cases as f64,
            time_max,
        });
    }
    Ok(rows)
}

/// q uniform in [−JOINT_RANGE, JOINT_RANGE]ⁿ, q_2 redrawn while O_1, O_2, O_3 are within MIN_ELBOW_SINE of
/// collinear.
fn draw_configuration(arm: &PlanarArm, rng: &mut ChaCha8Rng, q: &mut [f64]) {
    for (i, (qi, offset)) in q.iter_mut().zip(arm.joint_offsets()).enumerate() {
        *qi = loop {
            let value = rng.random_range(-JOINT_RANGE..JOINT_RANGE);
            if i != 1 || (value + offset).sin().abs() >= MIN_ELBOW_SINE {
                break value;
            }
        };
    }
}

/// A point uniform by length along link `link`'s polyline (of total length `perimeter`) and a force of
/// amplitude `amplitude` at an angle to its segment's inward normal uniform within ±atan μ, base frame.
fn draw_contact(
    arm: &PlanarArm,
    frames: &[LinkFrame],
    link: usize,
    perimeter: f64,
    amplitude: f64,
    mu: f64,
    rng: &mut ChaCha8Rng,
) -> (Point2<f64>, Vector2<f64>) {
    let segments = arm.segments(link);
    let mut along = rng.random_range(0.0..perimeter);
    let mut chosen = segments[segments.len() - 1];
    for segment in segments {
        let length = (segment.end - segment.start).norm();
        if along < length {
            chosen = *segment;
            break;
        }
        along -= length;
    }
    let length = (chosen.end - chosen.start).norm();
    let local = chosen.start + (chosen.end - chosen.start) * (along / length).min(1.0);
    let angle = mu.atan() * rng.random_range(-1.0..1.0);
    let (sin, cos) = angle.sin_cos();
    let n = chosen.inward;
    let direction = Vector2::new(cos * n.x - sin * n.y, sin * n.x + cos * n.y);
    let frame = &frames[link - 1];
    (
        frame.to_world(&local),
        frame.rotate(&(amplitude * direction)),
    )
}

/// A standard normal sample (Box–Muller).
fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1 = 1.0 - rng.random::<f64>(); // (0, 1]: ln is finite
    let u2 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}
