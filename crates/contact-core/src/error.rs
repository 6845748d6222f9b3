//! The errors of the crate: the input error of a configuration and its torques, which the model and the
//! estimator share, and [`Error`], into which every module's error converts, for callers that handle them
//! alike.

use std::fmt;

use crate::BatchError;
use crate::dynamics::DynamicsError;
use crate::estimator::ConfigError;
#[cfg(feature = "sim")]
use crate::evaluation::EvaluationError;
use crate::handling::{NatureError, NetworkFileError};
#[cfg(feature = "sim")]
use crate::interaction_episodes::EpisodeError;
use crate::model::{InertiaError, ModelError, RobotModel, SurfaceError};
use crate::observer::ObserverError;
use crate::planar::{PlanarArmError, PlanarConfigError, PlanarIiwaError};
#[cfg(feature = "sim")]
use crate::tracking_evaluation::TrackingEvaluationError;

/// What is wrong with a configuration or its torques: what `RobotModel::check_configuration` and one call
/// of the estimator refuse. The estimator's state is unchanged by a failed call.
///
/// The message gives the array's own index and the joint counted from 1 (`q[2] (joint 3) = NaN is not
/// finite`); [`naming_joints`](Self::naming_joints) adds the joint's name from the model.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum EstimateError {
    QLength {
        expected: usize,
        got: usize,
    },
    TauLength {
        expected: usize,
        got: usize,
    },
    QNotFinite {
        index: usize,
        value: f64,
    },
    TauNotFinite {
        index: usize,
        value: f64,
    },
    JointLimit {
        index: usize,
        value: f64,
        lower: f64,
        upper: f64,
    },
}

impl EstimateError {
    /// The message with the joint named as `model` names it: `q[2] (joint 3, iiwa_joint_3) = NaN is not
    /// finite`.
    pub fn naming_joints<'a>(&'a self, model: &'a RobotModel) -> impl fmt::Display + 'a {
        Named { error: self, model }
    }

    fn write(&self, f: &mut fmt::Formatter<'_>, model: Option<&RobotModel>) -> fmt::Result {
        let joint = |index: usize| {
            let name = model.and_then(|m| m.joints().get(index));
            match name {
                Some(joint) => format!("joint {}, {}", index + 1, joint.name),
                None => format!("joint {}", index + 1),
            }
        };
        match *self {
            Self::QLength { expected, got } => {
                write!(f, "q has {got} entries, the robot has {expected} joints")
            }
            Self::TauLength { expected, got } => {
                write!(
                    f,
                    "tau_ext has {got} entries, the robot has {expected} joints"
                )
            }
            Self::QNotFinite { index, value } => {
                write!(f, "q[{index}] ({}) = {value} is not finite", joint(index))
            }
            Self::TauNotFinite { index, value } => {
                write!(
                    f,
                    "tau_ext[{index}] ({}) = {value} is not finite",
                    joint(index)
                )
            }
            Self::JointLimit {
                index,
                value,
                lower,
                upper,
            } => write!(
                f,
                "q[{index}] ({}) = {value} is outside its limits [{lower}, {upper}]",
                joint(index)
            ),
        }
    }
}

impl fmt::Display for EstimateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.write(f, None)
    }
}

struct Named<'a> {
    error: &'a EstimateError,
    model: &'a RobotModel,
}

impl fmt::Display for Named<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.error.write(f, Some(self.model))
    }
}

/// Any error of the crate, with the module's own as its source and its message unchanged.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error(transparent)]
    Surface(#[from] SurfaceError),
    #[error(transparent)]
    Inertia(#[from] InertiaError),
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Estimate(#[from] EstimateError),
    #[error(transparent)]
    Batch(#[from] BatchError),
    #[error(transparent)]
    Dynamics(#[from] DynamicsError),
    #[error(transparent)]
    Observer(#[from] ObserverError),
    #[error(transparent)]
    Nature(#[from] NatureError),
    #[error(transparent)]
    NetworkFile(#[from] NetworkFileError),
    #[cfg(feature = "sim")]
    #[error(transparent)]
    Episode(#[from] EpisodeError),
    #[cfg(feature = "sim")]
    #[error(transparent)]
    Evaluation(#[from] EvaluationError),
    #[cfg(feature = "sim")]
    #[error(transparent)]
    TrackingEvaluation(#[from] TrackingEvaluationError),
    #[error(transparent)]
    PlanarArm(#[from] PlanarArmError),
    #[error(transparent)]
    PlanarConfig(#[from] PlanarConfigError),
    #[error(transparent)]
    PlanarIiwa(#[from] PlanarIiwaError),
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Estimator, RobotModel};

    /// `?` lifts a module's error into [`Error`] with its message, and the file behind a model that failed
    /// to load stays reachable through the source chain.
    #[test]
    fn module_errors_convert_with_their_message_and_source() {
        fn estimate(model: &RobotModel) -> Result<(), Error> {
            Estimator::new(model, crate::presets::iiwa::config())?
                .estimate(&[0.0; 6], &[0.0; 7])?;
            Ok(())
        }
        let model = RobotModel::iiwa14_2k().unwrap();
        let error = estimate(&model).unwrap_err();
        assert!(matches!(
            error,
            Error::Estimate(EstimateError::QLength { got: 6, .. })
        ));
        assert_eq!(error.to_string(), "q has 6 entries, the robot has 7 joints");

        fn load() -> Result<RobotModel, Error> {
            Ok(RobotModel::from_urdf(
                std::path::Path::new("/nonexistent/robot.urdf"),
                &Default::default(),
            )?)
        }
        let error = load().unwrap_err();
        assert!(matches!(error, Error::Model(_)), "{error:?}");
        let mut source: Option<&dyn std::error::Error> = Some(&error);
        let mut io = None;
        while let Some(e) = source {
            io = io.or(e.downcast_ref::<std::io::Error>());
            source = e.source();
        }
        assert_eq!(
            io.map(std::io::Error::kind),
            Some(std::io::ErrorKind::NotFound),
            "{error:?}"
        );
    }

    /// A user reads joints counted from 1 and by name; the array index stays for those who index it.
    #[test]
    fn joint_errors_count_from_one_and_name_the_joint() {
        let model = RobotModel::iiwa14_2k().unwrap();
        let limit = EstimateError::JointLimit {
            index: 1,
            value: 2.2,
            lower: -2.0,
            upper: 2.0,
        };
        assert_eq!(
            limit.to_string(),
            "q[1] (joint 2) = 2.2 is outside its limits [-2, 2]"
        );
        assert_eq!(
            limit.naming_joints(&model).to_string(),
            "q[1] (joint 2, iiwa_joint_2) = 2.2 is outside its limits [-2, 2]"
        );
        let torque = EstimateError::TauNotFinite {
            index: 6,
            value: f64::NAN,
        };
        assert_eq!(
            torque.naming_joints(&model).to_string(),
            "tau_ext[6] (joint 7, iiwa_joint_7) = NaN is not finite"
        );
        // An index the model does not have keeps the number alone.
        let beyond = EstimateError::QNotFinite {
            index: 9,
            value: f64::INFINITY,
        };
        assert_eq!(
            beyond.naming_joints(&model).to_string(),
            "q[9] (joint 10) = inf is not finite"
        );
    }
}
