//! The core's errors as Python exceptions: `ValueError` for bad input, `FileNotFoundError` and `OSError` for
//! files.

use contact_core::handling::NatureError;
use contact_core::model::SurfaceError;
use contact_core::{ConfigError, DynamicsError, EstimateError, ModelError, ObserverError};
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyValueError};
use pyo3::prelude::*;

pub(crate) fn model_error(e: ModelError) -> PyErr {
    let io = match &e {
        ModelError::Io { source, .. } => Some(source),
        ModelError::Surface {
            source: SurfaceError::Io { source, .. },
            ..
        } => Some(source),
        _ => None,
    };
    match io {
        Some(source) if source.kind() == std::io::ErrorKind::NotFound => {
            PyFileNotFoundError::new_err(e.to_string())
        }
        Some(_) => PyOSError::new_err(e.to_string()),
        None => PyValueError::new_err(e.to_string()),
    }
}

pub(crate) fn config_error(e: ConfigError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

pub(crate) fn estimate_error(e: EstimateError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

pub(crate) fn dynamics_error(e: DynamicsError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

pub(crate) fn observer_error(e: ObserverError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

pub(crate) fn nature_error(e: NatureError) -> PyErr {
    PyValueError::new_err(e.to_string())
}
