//! The errors of the crate: the input error of a configuration and its torques, which the model and the
//! estimator share, and [`Error`], into which every module's error converts, for callers that handle them
//! alike.

use crate::BatchError;
use crate::dynamics::DynamicsError;
use crate::estimator::ConfigError;
use crate::evaluation::EvaluationError;
use crate::handling::{NatureError, NetworkFileError};
use crate::interaction_episodes::EpisodeError;
use crate::model::{InertiaError, ModelError, SurfaceError};
use crate::observer::ObserverError;
use crate::tracking_evaluation::TrackingEvaluationError;

/// What is wrong with a configuration or its torques: what `RobotModel::check_configuration` and one call
/// of the estimator refuse. The estimator's state is unchanged by a failed call.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum EstimateError {
    #[error("q has {got} entries, the robot has {expected} joints")]
    QLength { expected: usize, got: usize },
    #[error("tau_ext has {got} entries, the robot has {expected} joints")]
    TauLength { expected: usize, got: usize },
    #[error("q[{index}] = {value} is not finite")]
    QNotFinite { index: usize, value: f64 },
    #[error("tau_ext[{index}] = {value} is not finite")]
    TauNotFinite { index: usize, value: f64 },
    #[error("q[{index}] = {value} is outside the joint limits [{lower}, {upper}]")]
    JointLimit {
        index: usize,
        value: f64,
        lower: f64,
        upper: f64,
    },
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
    #[error(transparent)]
    Episode(#[from] EpisodeError),
    #[error(transparent)]
    Evaluation(#[from] EvaluationError),
    #[error(transparent)]
    TrackingEvaluation(#[from] TrackingEvaluationError),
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
}
