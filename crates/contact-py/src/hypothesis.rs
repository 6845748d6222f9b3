//! The `Hypothesis` class: one hypothesis of the contact tracker.

use pyo3::prelude::*;

use crate::convert::{Out1, Out2, matrix, point3, vector3};

/// A hypothesis of the contact tracker, world frame: a contact that has held its point on its link since
/// it was born.
#[pyclass(frozen, module = "contactid._core", name = "Hypothesis")]
pub struct PyHypothesis(pub(crate) contact_core::Hypothesis);

#[pymethods]
impl PyHypothesis {
    /// Link index k, 1..n.
    #[getter]
    fn link(&self) -> usize {
        self.0.link
    }
    /// Index of the surface triangle holding the point.
    #[getter]
    fn face(&self) -> usize {
        self.0.face
    }
    /// Contact point p [m], shape (3,).
    #[getter]
    fn point<'py>(&self, py: Python<'py>) -> Out1<'py> {
        point3(py, &self.0.point)
    }
    /// Force F [N], shape (3,).
    #[getter]
    fn force<'py>(&self, py: Python<'py>) -> Out1<'py> {
        vector3(py, &self.0.force)
    }
    /// 6×6 covariance of (F, p) [N, m] given every call since the hypothesis was born.
    #[getter]
    fn covariance<'py>(&self, py: Python<'py>) -> Out2<'py> {
        matrix(py, &self.0.covariance)
    }
    /// Posterior probability among the tracker's hypotheses.
    #[getter]
    fn probability(&self) -> f64 {
        self.0.probability
    }
    /// Calls since the hypothesis was born.
    #[getter]
    fn age(&self) -> usize {
        self.0.age
    }

    fn __repr__(&self) -> String {
        let (p, h) = (self.0.point, &self.0);
        format!(
            "Hypothesis(link={}, point=[{:.6}, {:.6}, {:.6}], probability={:.4}, age={})",
            h.link, p.x, p.y, p.z, h.probability, h.age
        )
    }
}
