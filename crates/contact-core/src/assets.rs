//! Paths of the robot models in the repository's `assets/` folder, for the tests, benches and tools run from
//! a checkout. A crate built from crates.io has no such folder: there the iiwa comes compiled in
//! ([`RobotModel::iiwa14_2k`](crate::RobotModel::iiwa14_2k), [`RobotModel::iiwa14`](crate::RobotModel::iiwa14),
//! [`NatureNetwork::iiwa14`](crate::handling::NatureNetwork::iiwa14)), from the same files through crate
//! `contact-assets`; the Panda and the UR10e are not bundled.

use std::path::PathBuf;

/// The repository's `assets/` folder.
pub fn dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets"))
}

/// The iiwa 14's URDF with the full-resolution visual meshes: `assets/iiwa/iiwa14.urdf`.
pub fn iiwa14_urdf() -> PathBuf {
    dir().join("iiwa/iiwa14.urdf")
}

/// File name, in the iiwa folder, of the Soft/Hard network trained for the iiwa 14 at 1 kHz on the torques
/// its joint torque sensors report.
pub const IIWA14_NATURE_NETWORK: &str = "soft_hard_network.txt";
/// File name, in the iiwa folder, of the Soft/Hard network trained on the momentum observer's torques
/// (K_O = 50/s).
pub const IIWA14_NATURE_NETWORK_OBSERVER: &str = "soft_hard_network_observer.txt";

/// `assets/iiwa/soft_hard_network.txt` ([`IIWA14_NATURE_NETWORK`]).
pub fn iiwa14_nature_network() -> PathBuf {
    dir().join("iiwa").join(IIWA14_NATURE_NETWORK)
}

/// `assets/iiwa/soft_hard_network_observer.txt` ([`IIWA14_NATURE_NETWORK_OBSERVER`]).
pub fn iiwa14_nature_network_observer() -> PathBuf {
    dir().join("iiwa").join(IIWA14_NATURE_NETWORK_OBSERVER)
}

/// The iiwa 14's URDF with the ~2000-triangle visual meshes: `assets/iiwa/iiwa14_2k.urdf`.
pub fn iiwa14_2k_urdf() -> PathBuf {
    dir().join("iiwa/iiwa14_2k.urdf")
}

/// The Franka Emika Panda's URDF: `assets/panda/panda.urdf`.
pub fn panda_urdf() -> PathBuf {
    dir().join("panda/panda.urdf")
}

/// The Universal Robots UR10e's URDF: `assets/ur10e/ur10e.urdf`.
pub fn ur10e_urdf() -> PathBuf {
    dir().join("ur10e/ur10e.urdf")
}
