//! The KUKA LBR iiwa 14 of the thesis.

use crate::{Config, RobotModel};

/// Table 4.8: torque sensor noise of the iiwa \[N·m\].
pub const TORQUE_SIGMA: [f64; 7] = [0.8, 0.8, 0.5, 0.5, 0.1, 0.1, 0.1];

/// The torque noise to assume for `model` given none: the iiwa's, for a 7-joint arm whose joints are all
/// named as an iiwa's are (`iiwa_joint_1`, `lbr_iiwa_joint_1`, …); `None` for any other arm, a Panda's
/// seven joints included, whose sensors' noise must be given.
pub fn torque_sigma_for(model: &RobotModel) -> Option<Vec<f64>> {
    let iiwa = model.n_joints() == TORQUE_SIGMA.len()
        && model.joints().iter().all(|j| j.name.contains("iiwa"));
    iiwa.then(|| TORQUE_SIGMA.to_vec())
}

/// The estimator's settings for the iiwa: its Table 4.8 noise and [`Config::new`]'s thesis values.
pub fn config() -> Config {
    Config::new(TORQUE_SIGMA.to_vec())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::assets;
    use crate::model::ModelOptions;

    /// The iiwa's noise is assumed for the iiwa alone: not for the Panda's seven joints, nor for a part of
    /// the iiwa's chain.
    #[test]
    fn only_the_iiwa_gets_the_iiwas_noise() {
        let load = |path: std::path::PathBuf| {
            RobotModel::from_urdf(&path, &ModelOptions::default()).unwrap()
        };
        assert_eq!(
            torque_sigma_for(&load(assets::iiwa14_2k_urdf())),
            Some(TORQUE_SIGMA.to_vec())
        );
        assert_eq!(torque_sigma_for(&load(assets::panda_urdf())), None);
        let part = ModelOptions {
            tip_link: Some("iiwa_link_5".into()),
            ..ModelOptions::default()
        };
        let part = RobotModel::from_urdf(&assets::iiwa14_2k_urdf(), &part).unwrap();
        assert_eq!(torque_sigma_for(&part), None);
    }
}
