//! Many independent estimates on all cores (rayon), for offline work — logs, evaluations, and Approach 1,
//! whose ~0.5 ms per call (every face of the k-range) is what Algorithm 14 parallelises. The real-time loop
//! keeps one [`Estimator`] per thread and calls it directly; nothing here is on that path.
//!
//! Rows are independent contacts: each is estimated without history (Hypothesis 8 and the contact tracker
//! link consecutive samples of one contact; for a time series call [`Estimator::estimate`] in order
//! instead), a tracker's hypotheses being those born of the row alone.

use rayon::prelude::*;

use crate::error::EstimateError;
use crate::estimate::Estimate;
use crate::estimator::{Config, ConfigError, Estimator};
use crate::model::RobotModel;

/// Rows per rayon task: enough to amortise one estimator's set-up (its ~70 KB workspace).
const ROWS_PER_TASK: usize = 64;

/// What makes a batch unusable as a whole; a bad row only fails its own entry.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BatchError {
    /// The configuration cannot drive an estimator.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// `q` and `tau_ext` are not both whole rows of n joints, equally many (or the model has no joint).
    #[error(
        "q has {q_len} values and tau_ext {tau_len}: both must hold the same number of rows of {n} joints"
    )]
    Shape {
        /// The length of `q`.
        q_len: usize,
        /// The length of `tau_ext`.
        tau_len: usize,
        /// The model's number of joints, the row length.
        n: usize,
    },
}

/// Estimates every row of `q` and `tau_ext` (row-major, `model.n_joints()` values per row) in parallel,
/// with `config` but no history. Entry i is row i's estimate or its input error.
pub fn estimate_batch(
    model: &RobotModel,
    config: &Config,
    q: &[f64],
    tau_ext: &[f64],
) -> Result<Vec<Result<Estimate, EstimateError>>, BatchError> {
    estimate_batch_map(model, config, q, tau_ext, |_, result| result.cloned())
}

/// [`estimate_batch`] keeping of each row only what `summarise` extracts from its result (and the
/// estimator's state after it, e.g. its kinematics): a whole [`Estimate`] is a fixed-capacity block of some
/// 100 KB, too much to keep per row of a long log.
pub fn estimate_batch_map<T: Send>(
    model: &RobotModel,
    config: &Config,
    q: &[f64],
    tau_ext: &[f64],
    summarise: impl Fn(&Estimator<'_>, Result<&Estimate, EstimateError>) -> T + Sync,
) -> Result<Vec<T>, BatchError> {
    let n = model.n_joints();
    if n == 0 || q.len() != tau_ext.len() || !q.len().is_multiple_of(n) {
        return Err(BatchError::Shape {
            q_len: q.len(),
            tau_len: tau_ext.len(),
            n,
        });
    }
    let config = Config {
        history_length: 0,
        ..config.clone()
    };
    // Fails here, before any work, if the settings do not fit the model.
    Estimator::new(model, config.clone())?;
    let chunk = ROWS_PER_TASK * n;
    let parts: Vec<Vec<T>> = q
        .par_chunks(chunk)
        .zip(tau_ext.par_chunks(chunk))
        .map(|(q, tau)| {
            let mut estimator = Estimator::new(model, config.clone())?;
            Ok(q.chunks(n)
                .zip(tau.chunks(n))
                .map(|(q, tau)| {
                    // Each row its own contact: no track carried over from the row before.
                    estimator.reset();
                    let result = estimator.estimate(q, tau).map(|_| ());
                    summarise(&estimator, result.map(|()| estimator.last_estimate()))
                })
                .collect())
        })
        .collect::<Result<_, ConfigError>>()?;
    Ok(parts.into_iter().flatten().collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Method;
    use crate::sim::{ForceDirection, Simulator};

    /// An estimator is built on the stack of each batch task (2 MiB on a rayon or test thread): its
    /// fixed-capacity buffers beyond a few kilobytes live on the heap, allocated once, so that it and the
    /// temporaries of its construction fit (with the thick set's 2048 members inline it was 378 KB, and this
    /// file's batch test overflowed its thread's stack).
    #[test]
    fn an_estimator_is_small_enough_to_build_on_a_thread_s_stack() {
        let size = std::mem::size_of::<Estimator>();
        assert!(size <= 256 * 1024, "{size} bytes");
    }

    #[test]
    fn a_batch_equals_the_serial_estimates_row_by_row() {
        let model = RobotModel::iiwa14_2k().expect("bundled model");
        let mut sim = Simulator::new(&model, 21);
        let (mut q, mut tau) = (Vec::new(), Vec::new());
        for i in 0..150 {
            let qi = sim.random_configuration(0.0);
            let c = sim
                .contact(
                    &qi,
                    3 + i % 5,
                    100.0,
                    ForceDirection::FrictionCone { mu: 0.6 },
                )
                .expect("surface");
            let mut ti = sim.torques(&qi, &c);
            sim.add_noise(&mut ti, &crate::IIWA_TORQUE_SIGMA);
            if i == 70 {
                ti[2] = f64::NAN; // one bad row fails alone
            }
            q.extend(qi);
            tau.extend(ti);
        }
        for method in [Method::Enhanced, Method::Approach1] {
            let config = Config {
                method,
                ..crate::presets::iiwa::config()
            };
            let batch = estimate_batch(&model, &config, &q, &tau).expect("valid batch");
            assert_eq!(batch.len(), 150);
            let mut serial = Estimator::new(
                &model,
                Config {
                    history_length: 0,
                    ..config.clone()
                },
            )
            .unwrap();
            for (i, row) in batch.iter().enumerate() {
                let expected = serial.estimate(&q[7 * i..7 * i + 7], &tau[7 * i..7 * i + 7]);
                match (row, expected) {
                    (Ok(a), Ok(b)) => {
                        assert_eq!(a.kind(), b.kind(), "row {i}");
                        let points = |e: &Estimate| e.selected().map(|c| c.point);
                        assert_eq!(points(a), points(b), "row {i}");
                    }
                    // Compared as text: the NaN of a bad row is not equal to itself.
                    (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string(), "row {i}"),
                    (a, b) => panic!("row {i}: {a:?} vs {b:?}"),
                }
            }
            assert!(matches!(
                batch[70],
                Err(EstimateError::TauNotFinite { index: 2, .. })
            ));
        }
        assert!(matches!(
            estimate_batch(
                &model,
                &crate::presets::iiwa::config(),
                &q[..10],
                &tau[..10]
            ),
            Err(BatchError::Shape { .. })
        ));
        let bad = Config {
            friction: -1.0,
            ..crate::presets::iiwa::config()
        };
        assert!(matches!(
            estimate_batch(&model, &bad, &q, &tau),
            Err(BatchError::Config(ConfigError::Friction(_)))
        ));
    }
}
