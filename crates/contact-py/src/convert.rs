//! NumPy in and out: the array-like argument types, their checks (shape, finiteness) and the arrays
//! returned.

use nalgebra::{Point3, Vector3};
use numpy::ndarray::Array2;
use numpy::{AllowTypeChange, PyArray1, PyArray2, PyArrayLike1, PyArrayLike2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// A 1-D float64 argument: a NumPy array or anything `numpy.asarray(x, dtype=float)` accepts.
pub(crate) type Vector<'py> = PyArrayLike1<'py, f64, AllowTypeChange>;
/// A 2-D float64 argument (rows of a batch).
pub(crate) type Matrix<'py> = PyArrayLike2<'py, f64, AllowTypeChange>;
/// Returned NumPy arrays.
pub(crate) type Out1<'py> = Bound<'py, PyArray1<f64>>;
pub(crate) type Out2<'py> = Bound<'py, PyArray2<f64>>;

/// Copies a 1-D array-like into a `Vec` (any strides, any numeric dtype NumPy can cast to float64).
pub(crate) fn to_vec(a: &Vector<'_>) -> Vec<f64> {
    a.as_array().iter().copied().collect()
}

pub(crate) fn point3<'py>(py: Python<'py>, p: &Point3<f64>) -> Out1<'py> {
    PyArray1::from_slice(py, &[p.x, p.y, p.z])
}

pub(crate) fn vector3<'py>(py: Python<'py>, v: &Vector3<f64>) -> Out1<'py> {
    PyArray1::from_slice(py, &[v.x, v.y, v.z])
}

pub(crate) fn rows3<'py>(py: Python<'py>, rows: impl Iterator<Item = [f64; 3]>) -> Out2<'py> {
    let flat: Vec<f64> = rows.flatten().collect();
    let n = flat.len() / 3;
    // Infallible: `flat` holds exactly n·3 entries.
    let array = Array2::from_shape_vec((n, 3), flat).unwrap_or_else(|_| Array2::zeros((n, 3)));
    PyArray2::from_owned_array(py, array)
}

pub(crate) fn matrix<'py, const R: usize, const C: usize>(
    py: Python<'py>,
    m: &nalgebra::SMatrix<f64, R, C>,
) -> Out2<'py> {
    PyArray2::from_owned_array(py, Array2::from_shape_fn((R, C), |(i, j)| m[(i, j)]))
}

pub(crate) fn finite3(name: &str, a: &Vector<'_>) -> PyResult<[f64; 3]> {
    let v = to_vec(a);
    match <[f64; 3]>::try_from(v.as_slice()) {
        Ok(p) if p.iter().all(|x| x.is_finite()) => Ok(p),
        Ok(_) => Err(PyValueError::new_err(format!("{name} must be finite"))),
        Err(_) => Err(PyValueError::new_err(format!(
            "{name} has {} entries, expected 3",
            v.len()
        ))),
    }
}

/// The rows of an (N, n) array-like, row-major; ValueError for another shape.
pub(crate) fn rows(a: &Matrix<'_>, name: &str, n: usize) -> PyResult<Vec<f64>> {
    let view = a.as_array();
    if view.ncols() != n {
        return Err(PyValueError::new_err(format!(
            "{name} has shape {:?}: expected (N, {n}), one row of {n} joint values per sample",
            view.shape()
        )));
    }
    Ok(view.iter().copied().collect())
}

/// The rows of `q` and `tau_ext`, which must be (N, n) each with the same N.
pub(crate) fn paired_rows(
    q: &Matrix<'_>,
    tau_ext: &Matrix<'_>,
    n: usize,
) -> PyResult<(Vec<f64>, Vec<f64>)> {
    let (q, tau) = (rows(q, "q", n)?, rows(tau_ext, "tau_ext", n)?);
    if q.len() != tau.len() {
        return Err(PyValueError::new_err(format!(
            "q has {} rows and tau_ext {}: one row of each per sample",
            q.len() / n,
            tau.len() / n
        )));
    }
    Ok((q, tau))
}

/// A per-joint parameter given as one number for every joint or as n values.
pub(crate) fn per_joint(name: &str, value: &Bound<'_, PyAny>, n: usize) -> PyResult<Vec<f64>> {
    if let Ok(x) = value.extract::<f64>() {
        return Ok(vec![x; n]);
    }
    let values = to_vec(&value.extract::<Vector<'_>>()?);
    if values.len() != n {
        return Err(PyValueError::new_err(format!(
            "{name} has {} entries, the robot has {n} joints",
            values.len()
        )));
    }
    Ok(values)
}

/// A (W, n) window of torques as the time-major slice the core reads.
pub(crate) fn window_arg(window: &Matrix<'_>) -> Vec<f64> {
    window.as_array().iter().copied().collect()
}
