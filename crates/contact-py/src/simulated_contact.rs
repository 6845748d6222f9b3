//! The `SimulatedContact` class: a contact the simulator drew, world frame.

use contact_core::sim::Contact;
use pyo3::prelude::*;

use crate::convert::{Out1, point3, vector3};

/// A simulated contact, world frame.
#[pyclass(frozen, module = "contactid._core", name = "SimulatedContact")]
pub struct PySimulatedContact {
    pub(crate) inner: Contact,
}

#[pymethods]
impl PySimulatedContact {
    /// Link index k, 1..n.
    #[getter]
    fn link(&self) -> usize {
        self.inner.link
    }
    /// Touchable face of link k holding the point.
    #[getter]
    fn face(&self) -> usize {
        self.inner.face
    }
    /// Contact point [m], (3,).
    #[getter]
    fn point<'py>(&self, py: Python<'py>) -> Out1<'py> {
        point3(py, &self.inner.point)
    }
    /// Force [N], (3,), pushing into the link.
    #[getter]
    fn force<'py>(&self, py: Python<'py>) -> Out1<'py> {
        vector3(py, &self.inner.force)
    }
    /// Inward unit surface normal at the point, (3,).
    #[getter]
    fn inward_normal<'py>(&self, py: Python<'py>) -> Out1<'py> {
        vector3(py, &self.inner.inward_normal)
    }

    fn __repr__(&self) -> String {
        let (p, f) = (self.inner.point, self.inner.force);
        format!(
            "SimulatedContact(link={}, point=[{:.6}, {:.6}, {:.6}], force=[{:.4}, {:.4}, {:.4}])",
            self.inner.link, p.x, p.y, p.z, f.x, f.y, f.z
        )
    }
}
