//! NumPy in and out: array arguments read with their checks — None, bool arrays, the number of dimensions
//! and the shape each refused with a ValueError that names the argument and the shape expected — and the
//! arrays returned.

use nalgebra::{Point2, Point3, Vector2, Vector3};
use numpy::ndarray::Array2;
use numpy::{
    AllowTypeChange, PyArray1, PyArray2, PyArrayDescrMethods, PyArrayLikeDyn, PyUntypedArray,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// An array argument as Python passes it: a NumPy array or anything `numpy.asarray` accepts (a list, a
/// tuple), read by the functions below, which name the argument and the shape expected when it is not one.
pub(crate) type ArrayArg<'py> = Bound<'py, PyAny>;
/// Returned NumPy arrays.
pub(crate) type Out1<'py> = Bound<'py, PyArray1<f64>>;
pub(crate) type Out2<'py> = Bound<'py, PyArray2<f64>>;

/// `value` as float64 (any numeric dtype NumPy casts, any strides) with `ndim` dimensions, and its shape:
/// ValueError "`name` must be `expected`; got …" for None, a bool array (True would silently become 1.0)
/// or another number of dimensions.
fn numeric(
    name: &str,
    value: &ArrayArg<'_>,
    ndim: usize,
    expected: &str,
) -> PyResult<(Vec<f64>, Vec<usize>)> {
    let refuse = |got: &str| PyValueError::new_err(format!("{name} must be {expected}; got {got}"));
    if value.is_none() {
        return Err(refuse("None"));
    }
    let array = match value.cast::<PyUntypedArray>() {
        Ok(array) => array.clone(),
        Err(_) => value
            .py()
            .import("numpy")?
            .call_method1("asarray", (value,))?
            .cast_into::<PyUntypedArray>()?,
    };
    if array.dtype().kind() == b'b' {
        return Err(refuse("a bool array"));
    }
    let shape = array.shape().to_vec();
    if shape.len() != ndim {
        return Err(refuse(&format!("an array of shape {}", shape_text(&shape))));
    }
    let floats: PyArrayLikeDyn<'_, f64, AllowTypeChange> = array.as_any().extract()?;
    Ok((floats.as_array().iter().copied().collect(), shape))
}

/// A shape as NumPy prints it: (7,), (7, 1).
fn shape_text(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// A 1-D argument of any length (a per-joint parameter whose length the core checks).
pub(crate) fn vector(name: &str, value: &ArrayArg<'_>) -> PyResult<Vec<f64>> {
    Ok(numeric(name, value, 1, "a 1-D array of numbers")?.0)
}

/// One value per joint: shape (n,).
pub(crate) fn joint_values(name: &str, value: &ArrayArg<'_>, n: usize) -> PyResult<Vec<f64>> {
    let expected = format!("a 1-D array of shape ({n},), one value per joint");
    let (values, _) = numeric(name, value, 1, &expected)?;
    if values.len() != n {
        return Err(PyValueError::new_err(format!(
            "{name} has {} entries: expected {expected}",
            values.len()
        )));
    }
    Ok(values)
}

pub(crate) fn point3<'py>(py: Python<'py>, p: &Point3<f64>) -> Out1<'py> {
    PyArray1::from_slice(py, &[p.x, p.y, p.z])
}

pub(crate) fn vector3<'py>(py: Python<'py>, v: &Vector3<f64>) -> Out1<'py> {
    PyArray1::from_slice(py, &[v.x, v.y, v.z])
}

pub(crate) fn point2<'py>(py: Python<'py>, p: &Point2<f64>) -> Out1<'py> {
    PyArray1::from_slice(py, &[p.x, p.y])
}

pub(crate) fn vector2<'py>(py: Python<'py>, v: &Vector2<f64>) -> Out1<'py> {
    PyArray1::from_slice(py, &[v.x, v.y])
}

/// An (N, D) array of the rows.
pub(crate) fn rows_array<'py, const D: usize>(
    py: Python<'py>,
    rows: impl Iterator<Item = [f64; D]>,
) -> Out2<'py> {
    let flat: Vec<f64> = rows.flatten().collect();
    let n = flat.len() / D;
    // Infallible: `flat` holds exactly n·D entries.
    let array = Array2::from_shape_vec((n, D), flat).unwrap_or_else(|_| Array2::zeros((n, D)));
    PyArray2::from_owned_array(py, array)
}

pub(crate) fn matrix<'py, const R: usize, const C: usize>(
    py: Python<'py>,
    m: &nalgebra::SMatrix<f64, R, C>,
) -> Out2<'py> {
    PyArray2::from_owned_array(py, Array2::from_shape_fn((R, C), |(i, j)| m[(i, j)]))
}

/// A finite point or vector: shape (3,).
pub(crate) fn finite3(name: &str, value: &ArrayArg<'_>) -> PyResult<[f64; 3]> {
    let expected = "a 1-D array of shape (3,), [x, y, z]";
    let (values, _) = numeric(name, value, 1, expected)?;
    match <[f64; 3]>::try_from(values.as_slice()) {
        Ok(p) if p.iter().all(|x| x.is_finite()) => Ok(p),
        Ok(_) => Err(PyValueError::new_err(format!("{name} must be finite"))),
        Err(_) => Err(PyValueError::new_err(format!(
            "{name} has {} entries: expected {expected}",
            values.len()
        ))),
    }
}

/// The rows of an (m, 2) argument as points of the plane; `expected` says what they are.
pub(crate) fn points2(
    name: &str,
    value: &ArrayArg<'_>,
    expected: &str,
) -> PyResult<Vec<Point2<f64>>> {
    let (values, shape) = numeric(name, value, 2, expected)?;
    if shape[1] != 2 {
        return Err(PyValueError::new_err(format!(
            "{name} must be {expected}; got an array of shape {}",
            shape_text(&shape)
        )));
    }
    Ok(values
        .chunks_exact(2)
        .map(|p| Point2::new(p[0], p[1]))
        .collect())
}

/// The rows of an (N, n) argument, row-major.
pub(crate) fn rows(name: &str, value: &ArrayArg<'_>, n: usize) -> PyResult<Vec<f64>> {
    let expected = format!("a 2-D array of shape (N, {n}), one row of {n} joint values per sample");
    let (values, shape) = numeric(name, value, 2, &expected)?;
    if shape[1] != n {
        return Err(PyValueError::new_err(format!(
            "{name} must be {expected}; got an array of shape {}",
            shape_text(&shape)
        )));
    }
    Ok(values)
}

/// The rows of `q` and `tau_ext`, which must be (N, n) each with the same N.
pub(crate) fn paired_rows(
    q: &ArrayArg<'_>,
    tau_ext: &ArrayArg<'_>,
    n: usize,
) -> PyResult<(Vec<f64>, Vec<f64>)> {
    let (q, tau) = (rows("q", q, n)?, rows("tau_ext", tau_ext, n)?);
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
pub(crate) fn per_joint(name: &str, value: &ArrayArg<'_>, n: usize) -> PyResult<Vec<f64>> {
    match value.extract::<f64>() {
        Ok(x) if !value.is_instance_of::<pyo3::types::PyBool>() => Ok(vec![x; n]),
        _ => joint_values(name, value, n),
    }
}

/// A (W, n) window of torques, time-major as the core reads it, and its (W, n).
pub(crate) fn torque_window(
    name: &str,
    value: &ArrayArg<'_>,
) -> PyResult<(Vec<f64>, (usize, usize))> {
    let expected = "a 2-D array of shape (W, n), one row of n joint torques per sample";
    let (values, shape) = numeric(name, value, 2, expected)?;
    Ok((values, (shape[0], shape[1])))
}
