//! Paths of the robot models bundled in the repository's `assets/` folder (used by tests, benches and tools
//! run from a checkout).

use std::path::PathBuf;

/// The repository's `assets/` folder.
pub fn dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets"))
}

pub fn iiwa14_urdf() -> PathBuf {
    dir().join("iiwa/iiwa14.urdf")
}

/// File names, in the iiwa folder, of the Soft/Hard networks trained for the iiwa 14 at 1 kHz: on the torques
/// its joint torque sensors report, and on the momentum observer's (K_O = 50/s).
pub const IIWA14_NATURE_NETWORK: &str = "soft_hard_network.txt";
pub const IIWA14_NATURE_NETWORK_OBSERVER: &str = "soft_hard_network_observer.txt";

pub fn iiwa14_nature_network() -> PathBuf {
    dir().join("iiwa").join(IIWA14_NATURE_NETWORK)
}

pub fn iiwa14_nature_network_observer() -> PathBuf {
    dir().join("iiwa").join(IIWA14_NATURE_NETWORK_OBSERVER)
}

pub fn iiwa14_2k_urdf() -> PathBuf {
    dir().join("iiwa/iiwa14_2k.urdf")
}

pub fn panda_urdf() -> PathBuf {
    dir().join("panda/panda.urdf")
}

pub fn ur10e_urdf() -> PathBuf {
    dir().join("ur10e/ur10e.urdf")
}
