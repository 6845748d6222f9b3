//! Shared fixtures of the integration tests.
#![allow(dead_code)] // each test binary uses a different subset

pub mod planar;
pub mod shoulder;

use std::sync::OnceLock;

use contact_core::RobotModel;

pub fn iiwa_2k() -> &'static RobotModel {
    static MODEL: OnceLock<RobotModel> = OnceLock::new();
    MODEL.get_or_init(|| RobotModel::iiwa14_2k().expect("bundled iiwa 2k model loads"))
}

pub fn iiwa_full() -> &'static RobotModel {
    static MODEL: OnceLock<RobotModel> = OnceLock::new();
    MODEL.get_or_init(|| RobotModel::iiwa14().expect("bundled iiwa model loads"))
}

/// Settings for tests whose calls are independent contacts: no history (Hypothesis 8) nor track carried
/// between them.
pub fn independent() -> contact_core::Config {
    contact_core::Config {
        history_length: 0,
        tracking: false,
        ..contact_core::presets::iiwa::config()
    }
}
