//! The robot a command reads: its URDF (a file, or a folder holding exactly one) read with the package
//! folders of its meshes and the link its arm ends at, body inertias identified apart from the URDF, and
//! the noise σ of its joint torque sensors. The options are shared by every command that reads a robot.

use std::path::{Path, PathBuf};

use contact_core::{ModelOptions, RobotModel, presets};

use crate::Error;

/// How to read the user's URDF, for every command that takes one.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct UrdfReading {
    /// Where `package://NAME/…` meshes are, as NAME=DIR (repeatable). A package not given is looked for
    /// on ROS_PACKAGE_PATH, then beside the URDF.
    #[arg(long = "package-path", value_name = "NAME=DIR", value_parser = parse_package_path)]
    pub package_paths: Vec<(String, PathBuf)>,
    /// The link the arm ends at (default: the end of the one chain of moving joints from the base).
    #[arg(long)]
    pub tip_link: Option<String>,
}

impl UrdfReading {
    /// The core's options for reading a URDF, as these flags give them.
    pub fn options(&self) -> ModelOptions {
        ModelOptions {
            tip_link: self.tip_link.clone(),
            package_paths: self.package_paths.iter().cloned().collect(),
            ..ModelOptions::default()
        }
    }
}

fn parse_package_path(s: &str) -> Result<(String, PathBuf), Error> {
    match s.split_once('=') {
        Some((name, dir)) if !name.is_empty() && !dir.is_empty() => {
            Ok((name.to_owned(), PathBuf::from(dir)))
        }
        _ => Err(Error::PackagePath(s.to_string())),
    }
}

/// The robot's joint torque sensors, for the commands that simulate or estimate from them.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct SensorNoise {
    /// Noise σ of the joint torque sensors [N·m]: one value for every joint, or one per joint,
    /// comma-separated (default: the iiwa's Table 4.8, for a 7-joint arm).
    #[arg(long, value_delimiter = ',')]
    pub torque_sigma: Vec<f64>,
}

/// The robot at `target` (a URDF, or a folder holding exactly one), or the bundled full-resolution iiwa 14,
/// read with `options` (`--package-path`, `--tip-link`).
pub fn load_robot(target: Option<&Path>, options: &ModelOptions) -> Result<RobotModel, Error> {
    let urdf = match target {
        Some(target) => urdf_in(target)?,
        None => contact_core::assets::iiwa14_urdf(),
    };
    RobotModel::from_urdf(&urdf, options).map_err(|source| Error::Robot { urdf, source })
}

/// The noise σ \[N·m\] of `model`'s joint torque sensors from `--torque-sigma`: one value for every joint,
/// or one per joint; without it, the iiwa's Table 4.8 for the iiwa
/// ([`presets::iiwa::torque_sigma_for`]).
pub fn torque_sigma(model: &RobotModel, given: &[f64]) -> Result<Vec<f64>, Error> {
    let n = model.n_joints();
    let sigma = match given {
        [] => match presets::iiwa::torque_sigma_for(model) {
            Some(iiwa) => iiwa,
            None => {
                return Err(Error::TorqueSigmaRequired {
                    robot: model.name().to_string(),
                    joints: n,
                });
            }
        },
        [one] => vec![*one; n],
        values if values.len() == n => values.to_vec(),
        values => {
            return Err(Error::TorqueSigmaCount {
                given: values.len(),
                joints: n,
            });
        }
    };
    match sigma.iter().position(|s| !(s.is_finite() && *s > 0.0)) {
        Some(j) => Err(Error::TorqueSigmaValue {
            joint: j + 1,
            name: model.joints()[j].name.clone(),
            value: sigma[j],
        }),
        None => Ok(sigma),
    }
}

/// `model` with the body inertias of the URDF fragment at `path` (see [`RobotModel::override_inertias`]).
pub fn with_inertias(mut model: RobotModel, path: Option<&Path>) -> Result<RobotModel, Error> {
    if let Some(path) = path {
        let xml = std::fs::read_to_string(path).map_err(|source| Error::Read {
            path: path.to_path_buf(),
            source,
        })?;
        model
            .override_inertias(&xml)
            .map_err(|source| Error::Inertias {
                path: path.to_path_buf(),
                source,
            })?;
    }
    Ok(model)
}

/// The URDF `target` names: itself, or the one `.urdf` file of a folder.
pub fn urdf_in(target: &Path) -> Result<PathBuf, Error> {
    if !target.is_dir() {
        return Ok(target.to_path_buf());
    }
    let mut urdfs: Vec<PathBuf> = std::fs::read_dir(target)
        .map_err(|source| Error::Read {
            path: target.to_path_buf(),
            source,
        })?
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "urdf"))
        .collect();
    urdfs.sort();
    match urdfs.len() {
        1 => Ok(urdfs.remove(0)),
        0 => Err(Error::NoUrdf(target.to_path_buf())),
        _ => Err(Error::SeveralUrdfs {
            folder: target.to_path_buf(),
            urdfs,
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{iiwa_2k, scratch};

    #[test]
    fn inertias_come_from_a_urdf_fragment_file() {
        let dir = scratch("inertias");
        let file = dir.join("identified.urdf");
        std::fs::write(
            &file,
            r#"<robot name="identified"><link name="iiwa_link_6"><inertial><mass value="2.5"/>
            <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link></robot>"#,
        )
        .unwrap();
        let model = with_inertias(iiwa_2k(), Some(&file)).unwrap();
        assert_eq!(model.inertia(6).unwrap().mass, 2.5);
        assert_eq!(
            with_inertias(iiwa_2k(), None)
                .unwrap()
                .inertia(6)
                .unwrap()
                .mass,
            1.8
        );
        let missing = with_inertias(iiwa_2k(), Some(&dir.join("none.urdf"))).unwrap_err();
        assert!(matches!(missing, Error::Read { .. }), "{missing}");
        assert!(missing.to_string().contains("none.urdf"), "{missing}");
        std::fs::write(&file, "<robot").unwrap();
        assert!(with_inertias(iiwa_2k(), Some(&file)).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
