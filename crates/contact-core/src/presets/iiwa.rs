//! The KUKA LBR iiwa 14 of the thesis.

use crate::Config;

/// Table 4.8: torque sensor noise of the iiwa \[N·m\].
pub const TORQUE_SIGMA: [f64; 7] = [0.8, 0.8, 0.5, 0.5, 0.1, 0.1, 0.1];

/// The torque noise to assume for an arm of `joints` joints given none: the iiwa's, for a 7-joint arm;
/// `None` for any other, whose noise must be given.
pub fn torque_sigma_for(joints: usize) -> Option<Vec<f64>> {
    (joints == TORQUE_SIGMA.len()).then(|| TORQUE_SIGMA.to_vec())
}

/// The estimator's settings for the iiwa: its Table 4.8 noise and [`Config::new`]'s thesis values.
pub fn config() -> Config {
    Config::new(TORQUE_SIGMA.to_vec())
}
