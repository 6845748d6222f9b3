//! The thesis's accuracy protocol (§4.4, Tables 4.12–4.15) on simulated contacts: random configurations
//! inside the joint limits, |F| at a random touchable point of a link inside the friction cone, optionally
//! per-joint Gaussian torque noise, the truth sampled on one model (a full-resolution mesh) and estimated on
//! another (the estimator's model mesh), no history between cases.
//!
//! Errors per case, as the thesis measures them (§4.3.2): |Δp| from the true point to the nearest point of the
//! reported set (point candidates and solution-set segments) and, separately, |ΔF| from the true force to the
//! nearest force of the set (a segment's forces interpolated along it); and both errors of the selected
//! candidate. A case "fails" when a detected contact gets no candidate (the thesis's empty solution sets) and
//! is "undetected" when every torque stays under its detection threshold (Table 4.4). This is offline work
//! that allocates freely; the estimator inside it does not.

use std::time::Instant;

use nalgebra::Vector3;

use crate::estimate::{Estimate, Kind};
use crate::estimator::{Config, ConfigError, EstimateError, Estimator, Method};
use crate::model::RobotModel;
use crate::sim::{Contact, ForceDirection, Simulator};

/// What to simulate.
#[derive(Clone, Debug, PartialEq)]
pub struct Protocol {
    pub cases: usize,
    /// Links touched in turn, 1-based.
    pub links: Vec<usize>,
    /// Per-joint torque noise σ_i [N·m], or `None` for exact torques.
    pub noise: Option<Vec<f64>>,
    /// |F| \[N\].
    pub force: f64,
    /// Friction coefficient of the cone the true force is drawn from.
    pub mu: f64,
    pub seed: u64,
}

/// Mean, standard deviation and maximum of one error over a link's cases.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ErrorStats {
    pub mean: f64,
    pub std: f64,
    pub max: f64,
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
        Self {
            mean,
            std,
            max: values.iter().copied().fold(0.0, f64::max),
        }
    }
}

/// One row of the tables: one method on one link.
#[derive(Clone, Debug, PartialEq)]
pub struct LinkSummary {
    pub method: Method,
    pub link: usize,
    pub cases: usize,
    /// Nearest |ΔF| \[N\] and |Δp| \[m\] over the cases with a selected candidate.
    pub force_nearest: ErrorStats,
    pub point_nearest: ErrorStats,
    /// Mean |Δp| \[m\] and |ΔF| \[N\] of the selected candidate.
    pub point_selected: f64,
    pub force_selected: f64,
    /// Fractions of the cases (0..=1).
    pub wrong_link: f64,
    pub failed: f64,
    pub undetected: f64,
    /// Mean wall time of one `estimate` call \[s\].
    pub mean_time: f64,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EvaluationError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("the estimator's model has {model} joints and the truth's {truth}")]
    JointCounts { model: usize, truth: usize },
    #[error("link {0} has no surface in the truth model")]
    NoSurface(usize),
    #[error("noise has {got} entries, the robot has {expected} joints")]
    NoiseLength { got: usize, expected: usize },
    #[error(transparent)]
    Estimate(#[from] EstimateError),
}

/// Runs `protocol` for each of `methods` (same cases for every method: the simulator restarts from the
/// seed) with `config` otherwise, without history. Rows in method order, then link order.
pub fn evaluate(
    model: &RobotModel,
    truth: &RobotModel,
    config: &Config,
    methods: &[Method],
    protocol: &Protocol,
) -> Result<Vec<LinkSummary>, EvaluationError> {
    let n = model.n_joints();
    if truth.n_joints() != n {
        return Err(EvaluationError::JointCounts {
            model: n,
            truth: truth.n_joints(),
        });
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
    let mut rows = Vec::new();
    for &method in methods {
        let config = Config {
            method,
            history_length: 0,
            ..config.clone()
        };
        let mut estimator = Estimator::new(model, config)?;
        let mut sim = Simulator::new(truth, protocol.seed);
        let mut tallies: Vec<Tally> = protocol.links.iter().map(|_| Tally::default()).collect();
        for i in 0..protocol.cases {
            let slot = i % protocol.links.len();
            let link = protocol.links[slot];
            let q = sim.random_configuration(0.0);
            let direction = ForceDirection::FrictionCone { mu: protocol.mu };
            let contact = sim
                .contact(&q, link, protocol.force, direction)
                .ok_or(EvaluationError::NoSurface(link))?;
            let mut tau = sim.torques(&q, &contact);
            if let Some(sigma) = &protocol.noise {
                sim.add_noise(&mut tau, sigma);
            }
            let start = Instant::now();
            let estimate = estimator.estimate(&q, &tau)?;
            tallies[slot].add(estimate, &contact, start.elapsed().as_secs_f64());
        }
        for (tally, &link) in tallies.iter().zip(&protocol.links) {
            rows.push(tally.summary(method, link));
        }
    }
    Ok(rows)
}

#[derive(Default)]
struct Tally {
    cases: usize,
    failed: usize,
    undetected: usize,
    wrong_link: usize,
    force_nearest: Vec<f64>,
    point_nearest: Vec<f64>,
    point_selected: Vec<f64>,
    force_selected: Vec<f64>,
    seconds: f64,
}

impl Tally {
    fn add(&mut self, estimate: &Estimate, truth: &Contact, seconds: f64) {
        self.cases += 1;
        self.seconds += seconds;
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
            _ if estimate.kind() == Kind::NoContact => self.undetected += 1,
            _ => self.failed += 1,
        }
    }

    fn summary(&self, method: Method, link: usize) -> LinkSummary {
        let fraction = |count: usize| count as f64 / self.cases.max(1) as f64;
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        LinkSummary {
            method,
            link,
            cases: self.cases,
            force_nearest: ErrorStats::of(&self.force_nearest),
            point_nearest: ErrorStats::of(&self.point_nearest),
            point_selected: mean(&self.point_selected),
            force_selected: mean(&self.force_selected),
            wrong_link: fraction(self.wrong_link),
            failed: fraction(self.failed),
            undetected: fraction(self.undetected),
            mean_time: self.seconds / self.cases.max(1) as f64,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_free_contacts_are_recovered_and_noise_degrades_them() {
        let model = RobotModel::iiwa14_2k().expect("bundled model");
        let protocol = Protocol {
            cases: 60,
            links: vec![5, 6, 7],
            noise: None,
            force: 100.0,
            mu: 0.6,
            seed: 3,
        };
        let methods = [Method::Enhanced];
        // The same mesh for truth and estimate: without noise the recovery is then exact.
        let exact = evaluate(&model, &model, &Config::default(), &methods, &protocol).unwrap();
        let noisy = Protocol {
            noise: Some(crate::IIWA_TORQUE_SIGMA.to_vec()),
            ..protocol
        };
        let noisy = evaluate(&model, &model, &Config::default(), &methods, &noisy).unwrap();
        assert_eq!(exact.len(), 3);
        for (e, n) in exact.iter().zip(&noisy) {
            assert_eq!(e.cases, 20);
            assert_eq!(e.failed, 0.0, "{e:?}");
            assert!(e.point_nearest.max < 1e-6, "{e:?}");
            assert!(e.force_nearest.max < 1e-6, "{e:?}");
            // Table 4.8 noise moves the point by millimetres, not by nothing and not by the link size.
            let dp = n.point_nearest.mean;
            assert!(dp > 5e-5 && dp < 0.05, "{n:?}");
        }
    }

    #[test]
    fn bad_protocols_are_rejected() {
        let model = RobotModel::iiwa14_2k().expect("bundled model");
        let protocol = Protocol {
            cases: 1,
            links: vec![7],
            noise: Some(vec![0.1; 3]),
            force: 100.0,
            mu: 0.6,
            seed: 1,
        };
        let run =
            |p: &Protocol| evaluate(&model, &model, &Config::default(), &[Method::Enhanced], p);
        assert!(matches!(
            run(&protocol),
            Err(EvaluationError::NoiseLength {
                got: 3,
                expected: 7
            })
        ));
        let nowhere = Protocol {
            links: vec![9],
            noise: None,
            ..protocol
        };
        assert!(matches!(run(&nowhere), Err(EvaluationError::NoSurface(9))));
    }

    #[test]
    fn nearest_distances_measure_points_and_segments() {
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
    }
}
