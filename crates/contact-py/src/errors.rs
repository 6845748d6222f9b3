//! The core's errors as Python exceptions: `FileNotFoundError` and `OSError` where a file could not be
//! read, `ValueError` for everything else (bad input), the core's message unchanged.

use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyValueError};
use pyo3::prelude::*;

/// Any error of the core as the Python exception it is: decided by the `std::io::Error` in its source
/// chain, if any.
pub(crate) fn py_error(e: impl Into<contact_core::Error>) -> PyErr {
    let e = e.into();
    let mut source: Option<&dyn std::error::Error> = Some(&e);
    while let Some(inner) = source {
        if let Some(io) = inner.downcast_ref::<std::io::Error>() {
            return if io.kind() == std::io::ErrorKind::NotFound {
                PyFileNotFoundError::new_err(e.to_string())
            } else {
                PyOSError::new_err(e.to_string())
            };
        }
        source = inner.source();
    }
    PyValueError::new_err(e.to_string())
}
