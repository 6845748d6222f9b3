//! The `SetMember` class: one face of the contact tracker's tracked set.

use pyo3::prelude::*;

use crate::convert::{Out1, point3, vector3};

/// A face of the tracked set, world frame: the calls since the contact's onset, with one point fixed on the
/// link and one force fixed in the link frame, are explained at a point of this face within the χ² test of
/// the set.
#[pyclass(frozen, module = "contactid._core", name = "SetMember")]
pub struct PySetMember(pub(crate) contact_core::SetMember);

#[pymethods]
impl PySetMember {
    /// Link index k, 1..n.
    #[getter]
    fn link(&self) -> usize {
        self.0.link
    }
    /// Index of the surface triangle.
    #[getter]
    fn face(&self) -> usize {
        self.0.face
    }
    /// The face's point that explains the calls best [m], shape (3,).
    #[getter]
    fn point<'py>(&self, py: Python<'py>) -> Out1<'py> {
        point3(py, &self.0.point)
    }
    /// The force inside the friction cone that explains them best there [N], shape (3,).
    #[getter]
    fn force<'py>(&self, py: Python<'py>) -> Out1<'py> {
        vector3(py, &self.0.force)
    }
    /// The test's statistic: the summed penalised residual there less the least over the set's links.
    #[getter]
    fn statistic(&self) -> f64 {
        self.0.statistic
    }
    /// Posterior mass of the face among the members.
    #[getter]
    fn probability(&self) -> f64 {
        self.0.probability
    }

    fn __repr__(&self) -> String {
        let (p, m) = (self.0.point, &self.0);
        format!(
            "SetMember(link={}, face={}, point=[{:.6}, {:.6}, {:.6}], probability={:.4})",
            m.link, m.face, p.x, p.y, p.z, m.probability
        )
    }
}
