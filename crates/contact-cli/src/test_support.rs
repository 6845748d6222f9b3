//! Fixtures shared by the command tests.

use std::path::PathBuf;

use contact_core::{RobotModel, assets};

/// The bundled iiwa 14 with its 2k-triangle meshes.
pub fn iiwa_2k() -> RobotModel {
    crate::inspect::load_robot(Some(&assets::iiwa14_2k_urdf())).expect("bundled model")
}

/// A fresh scratch folder for one test, named after it and this process.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("contactid-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp folder");
    dir
}
