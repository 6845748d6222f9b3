//! The KUKA LBR iiwa 14 of the thesis.

use crate::Config;

/// Table 4.8: torque sensor noise of the iiwa \[N·m\].
pub const TORQUE_SIGMA: [f64; 7] = [0.8, 0.8, 0.5, 0.5, 0.1, 0.1, 0.1];

/// The estimator's settings for the iiwa: its Table 4.8 noise and [`Config::new`]'s thesis values.
pub fn config() -> Config {
    Config::new(TORQUE_SIGMA.to_vec())
}
