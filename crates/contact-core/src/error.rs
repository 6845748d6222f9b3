//! The errors of the crate: the input error of a configuration and its torques, which the model and the
//! estimator share, and [`Error`], into which every module's error converts, for callers that handle them
//! alike.

use std::fmt;

use crate::BatchError;
use crate::dynamics::DynamicsError;
use crate::estimator::ConfigError;
#[cfg(feature = "sim")]
use crate::evaluation::EvaluationError;
use crate::handling::{NatureError, NetworkFileError, UnknownClass};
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
    /// `q` does not have one entry per joint.
    QLength {
        /// The model's number of joints n.
        expected: usize,
        /// The length of the `q` passed.
        got: usize,
    },
    /// `tau_ext` does not have one entry per joint.
    TauLength {
        /// The model's number of joints n.
        expected: usize,
        /// The length of the `tau_ext` passed.
        got: usize,
    },
    /// A joint position is NaN or infinite.
    QNotFinite {
        /// The index into `q` (joint `index + 1`).
        index: usize,
        /// The offending value \[rad\].
        value: f64,
    },
    /// An external joint torque is NaN or infinite.
    TauNotFinite {
        /// The index into `tau_ext` (joint `index + 1`).
        index: usize,
        /// The offending value \[N·m\].
        value: f64,
    },
    /// A joint position lies outside the joint's limits in the model.
    JointLimit {
        /// The index into `q` (joint `index + 1`).
        index: usize,
        /// The position given \[rad\].
        value: f64,
        /// The joint's lower limit \[rad\].
        lower: f64,
        /// The joint's upper limit \[rad\].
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

/// A name that is none of [`Method`](crate::Method)'s, as [`FromStr`](std::str::FromStr) refuses it.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "unknown method '{given}': expected one of conventional, enhanced (alias approach2), approach1"
)]
pub struct UnknownMethod {
    /// The name given.
    pub given: String,
}

/// A name that is none of [`Family`](crate::evaluation::Family)'s, as [`FromStr`](std::str::FromStr)
/// refuses it.
#[cfg(feature = "sim")]
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown family '{given}': expected random, normal, through-axis or stretched")]
pub struct UnknownFamily {
    /// The name given.
    pub given: String,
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
    /// A robot model could not be built ([`ModelError`]).
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A mesh could not become a link surface ([`SurfaceError`]).
    #[error(transparent)]
    Surface(#[from] SurfaceError),
    /// A set of inertial parameters is not physical ([`InertiaError`]).
    #[error(transparent)]
    Inertia(#[from] InertiaError),
    /// A configuration cannot drive an estimator ([`ConfigError`]).
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A configuration or its torques were refused ([`EstimateError`]).
    #[error(transparent)]
    Estimate(#[from] EstimateError),
    /// A batch is unusable as a whole ([`BatchError`]).
    #[error(transparent)]
    Batch(#[from] BatchError),
    /// A dynamics call was refused ([`DynamicsError`]).
    #[error(transparent)]
    Dynamics(#[from] DynamicsError),
    /// An observer could not be set up ([`ObserverError`]).
    #[error(transparent)]
    Observer(#[from] ObserverError),
    /// A network file or the torques given to a classifier are wrong ([`NatureError`]).
    #[error(transparent)]
    Nature(#[from] NatureError),
    /// A network file gave no network ([`NetworkFileError`]).
    #[error(transparent)]
    NetworkFile(#[from] NetworkFileError),
    /// A name that is none of an interaction class's ([`UnknownClass`]).
    #[error(transparent)]
    UnknownClass(#[from] UnknownClass),
    /// A name that is none of the estimator's methods ([`UnknownMethod`]).
    #[error(transparent)]
    UnknownMethod(#[from] UnknownMethod),
    /// A name that is none of the evaluation's case families ([`UnknownFamily`]).
    #[cfg(feature = "sim")]
    #[error(transparent)]
    UnknownFamily(#[from] UnknownFamily),
    /// A simulated episode gave no window ([`EpisodeError`]).
    #[cfg(feature = "sim")]
    #[error(transparent)]
    Episode(#[from] EpisodeError),
    /// An evaluation protocol cannot run ([`EvaluationError`]).
    #[cfg(feature = "sim")]
    #[error(transparent)]
    Evaluation(#[from] EvaluationError),
    /// A tracking evaluation cannot run ([`TrackingEvaluationError`]).
    #[cfg(feature = "sim")]
    #[error(transparent)]
    TrackingEvaluation(#[from] TrackingEvaluationError),
    /// A planar arm could not be built ([`PlanarArmError`]).
    #[error(transparent)]
    PlanarArm(#[from] PlanarArmError),
    /// A planar estimator configuration was refused ([`PlanarConfigError`]).
    #[error(transparent)]
    PlanarConfig(#[from] PlanarConfigError),
    /// The planar iiwa could not be cut from its URDF ([`PlanarIiwaError`]).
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

    /// A refused name comes back with the name given and every name accepted, each of which parses, and
    /// lifts into [`Error`] with that message.
    #[test]
    fn unknown_names_say_what_was_given_and_what_is_accepted() {
        use crate::Method;
        let error = "foo".parse::<Method>().unwrap_err();
        assert_eq!(
            error,
            UnknownMethod {
                given: "foo".into()
            }
        );
        let message = error.to_string();
        assert_eq!(
            message,
            "unknown method 'foo': expected one of conventional, enhanced (alias approach2), approach1"
        );
        for method in Method::ALL {
            assert!(message.contains(method.as_str()), "{message}");
            assert_eq!(method.as_str().parse(), Ok(method));
        }
        assert_eq!("approach2".parse(), Ok(Method::Enhanced));
        assert_eq!(Error::from(error).to_string(), message);

        #[cfg(feature = "sim")]
        {
            use crate::evaluation::Family;
            let error = "Random".parse::<Family>().unwrap_err();
            let message = error.to_string();
            assert_eq!(
                message,
                "unknown family 'Random': expected random, normal, through-axis or stretched"
            );
            for family in Family::ALL {
                assert!(message.contains(family.as_str()), "{message}");
                assert_eq!(family.as_str().parse(), Ok(family));
            }
            assert!(matches!(Error::from(error), Error::UnknownFamily(e) if e.given == "Random"));
        }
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
