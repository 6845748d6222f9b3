//! The `Simulator` class: the core's seeded contact simulator.

use std::sync::{Arc, Mutex, PoisonError};

use contact_core::RobotModel;
use contact_core::sim::{ForceDirection, Simulator};
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::convert::{ArrayArg, Out1};
use crate::robot::PyRobot;
use crate::simulated_contact::PySimulatedContact;

self_cell::self_cell!(
    /// An `Arc<RobotModel>` and the seeded `Simulator` borrowing it.
    pub(crate) struct SimulatorCell {
        owner: Arc<RobotModel>,
        #[covariant]
        dependent: Simulator,
    }
);

/// The core's seeded contact simulator (the one the estimator's tests and `evaluate` use).
#[pyclass(frozen, module = "contactid._core", name = "Simulator")]
pub struct PySimulator {
    pub(crate) robot: Py<PyRobot>,
    pub(crate) cell: Mutex<SimulatorCell>,
}

#[pymethods]
impl PySimulator {
    #[new]
    #[pyo3(signature = (robot, seed=0))]
    fn new(robot: Bound<'_, PyRobot>, seed: u64) -> Self {
        let model = Arc::clone(&robot.get().model);
        Self {
            robot: robot.unbind(),
            cell: Mutex::new(SimulatorCell::new(model, |m| Simulator::new(m, seed))),
        }
    }

    /// Uniform q inside the joint limits (continuous joints: [−π, π]) shrunk by `margin` [rad] on each side.
    #[pyo3(signature = (margin=0.0))]
    fn random_configuration<'py>(&self, py: Python<'py>, margin: f64) -> Out1<'py> {
        let q = self.with(|sim| sim.random_configuration(margin));
        PyArray1::from_vec(py, q)
    }

    /// A point of link k's touchable surface sampled by area at q, with a force of `force` [N] along the
    /// inward normal ("normal") or uniform over the friction cone of coefficient `friction` ("cone").
    #[pyo3(signature = (q, k, force=100.0, direction="cone", friction=0.6))]
    fn contact(
        &self,
        q: ArrayArg<'_>,
        k: usize,
        force: f64,
        direction: &str,
        friction: f64,
    ) -> PyResult<PySimulatedContact> {
        let robot = self.robot.get();
        let k = robot.link_index(k)?;
        let q = robot.configuration(&q)?;
        let direction = match direction {
            "normal" => ForceDirection::Normal,
            "cone" if friction >= 0.0 => ForceDirection::FrictionCone { mu: friction },
            "cone" => {
                return Err(PyValueError::new_err(format!(
                    "friction = {friction}: must be ≥ 0"
                )));
            }
            other => {
                return Err(PyValueError::new_err(format!(
                    "direction '{other}': expected 'cone' or 'normal'"
                )));
            }
        };
        if !force.is_finite() {
            return Err(PyValueError::new_err("force must be finite"));
        }
        self.with(|sim| sim.contact(&q, k, force, direction))
            .map(|inner| PySimulatedContact { inner })
            .ok_or_else(|| PyValueError::new_err(format!("link {k} has no surface")))
    }

    /// τ = J_kᵀ F at q for `contact`, shape (n,).
    fn torques<'py>(
        &self,
        py: Python<'py>,
        q: ArrayArg<'py>,
        contact: &PySimulatedContact,
    ) -> PyResult<Out1<'py>> {
        let robot = self.robot.get();
        let q = robot.configuration(&q)?;
        let tau = self.with(|sim| sim.torques(&q, &contact.inner));
        Ok(PyArray1::from_vec(py, tau))
    }

    /// A copy of `tau` with independent N(0, σ_i²) noise added to each entry (σ: n values).
    fn add_noise<'py>(
        &self,
        py: Python<'py>,
        tau: ArrayArg<'py>,
        sigma: ArrayArg<'py>,
    ) -> PyResult<Out1<'py>> {
        let robot = self.robot.get();
        let (mut tau, sigma) = (robot.joints("tau", &tau)?, robot.joints("sigma", &sigma)?);
        if !sigma.iter().all(|s| s.is_finite() && *s >= 0.0) {
            return Err(PyValueError::new_err("sigma must be finite and ≥ 0"));
        }
        self.with(|sim| sim.add_noise(&mut tau, &sigma));
        Ok(PyArray1::from_vec(py, tau))
    }
}

impl PySimulator {
    pub(crate) fn with<T>(&self, f: impl FnOnce(&mut Simulator<'_>) -> T) -> T {
        let mut cell = self.cell.lock().unwrap_or_else(PoisonError::into_inner);
        cell.with_dependent_mut(|_, sim| f(sim))
    }
}
