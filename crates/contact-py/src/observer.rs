//! The `MomentumObserver` class: external joint torques from joint positions, velocities and motor torques.

use std::sync::{Arc, Mutex, PoisonError};

use contact_core::{ExternalTorqueSource, JointFriction, MomentumObserver, RobotModel};
use numpy::PyArray1;
use pyo3::prelude::*;

use crate::convert::{ArrayArg, Out1, per_joint};
use crate::errors::py_error;
use crate::robot::PyRobot;

self_cell::self_cell!(
    /// An `Arc<RobotModel>` and the `MomentumObserver` borrowing it.
    pub(crate) struct ObserverCell {
        owner: Arc<RobotModel>,
        #[covariant]
        dependent: MomentumObserver,
    }
);

/// The generalized-momentum observer (De Luca & Mattone): external joint torques from joint positions,
/// velocities and measured torques. Thread-safe (calls are serialised).
#[pyclass(frozen, module = "contactid._core", name = "MomentumObserver")]
pub struct PyMomentumObserver {
    pub(crate) robot: Py<PyRobot>,
    pub(crate) dt: f64,
    pub(crate) cell: Mutex<ObserverCell>,
}

#[pymethods]
impl PyMomentumObserver {
    #[new]
    #[pyo3(signature = (robot, gain, dt, *, viscous_friction=None, coulomb_friction=None, friction_smoothing=0.01))]
    fn new(
        robot: Bound<'_, PyRobot>,
        gain: Bound<'_, PyAny>,
        dt: f64,
        viscous_friction: Option<Bound<'_, PyAny>>,
        coulomb_friction: Option<Bound<'_, PyAny>>,
        friction_smoothing: f64,
    ) -> PyResult<Self> {
        let model = Arc::clone(&robot.get().model);
        let n = model.n_joints();
        let gain = per_joint("gain", &gain, n)?;
        let friction = match (viscous_friction, coulomb_friction) {
            (None, None) => None,
            (viscous, coulomb) => {
                let values = |v: Option<Bound<'_, PyAny>>, name| match v {
                    Some(v) => per_joint(name, &v, n),
                    None => Ok(vec![0.0; n]),
                };
                Some(JointFriction {
                    viscous: values(viscous, "viscous_friction")?,
                    coulomb: values(coulomb, "coulomb_friction")?,
                    smoothing: friction_smoothing,
                })
            }
        };
        let cell = ObserverCell::try_new(model, |m| {
            let observer = MomentumObserver::new(m, &gain, dt)?;
            match friction {
                Some(f) => observer.with_friction(f),
                None => Ok(observer),
            }
        })
        .map_err(py_error)?;
        Ok(Self {
            robot: robot.unbind(),
            dt,
            cell: Mutex::new(cell),
        })
    }

    /// The residual r after this sample: τ_ext seen through each joint's lag 1/(1 + s/K_O), (n,). The first
    /// call starts the observer (r = 0).
    fn update<'py>(
        &self,
        py: Python<'py>,
        q: ArrayArg<'py>,
        v: ArrayArg<'py>,
        tau_measured: ArrayArg<'py>,
    ) -> PyResult<Out1<'py>> {
        let robot = self.robot.get();
        let (q, v, tau) = (
            robot.joints("q", &q)?,
            robot.joints("v", &v)?,
            robot.joints("tau_measured", &tau_measured)?,
        );
        let mut cell = self.cell.lock().unwrap_or_else(PoisonError::into_inner);
        let r = cell
            .with_dependent_mut(|_, observer| observer.update(&q, &v, &tau).map(<[f64]>::to_vec))
            .map_err(py_error)?;
        Ok(PyArray1::from_vec(py, r))
    }

    /// Starts over at (q, v), assumed free of contact.
    fn reset(&self, q: ArrayArg<'_>, v: ArrayArg<'_>) -> PyResult<()> {
        let robot = self.robot.get();
        let (q, v) = (robot.joints("q", &q)?, robot.joints("v", &v)?);
        let mut cell = self.cell.lock().unwrap_or_else(PoisonError::into_inner);
        cell.with_dependent_mut(|_, observer| observer.reset(&q, &v))
            .map_err(py_error)
    }

    /// The residual of the last update, (n,).
    #[getter]
    fn residual<'py>(&self, py: Python<'py>) -> Out1<'py> {
        let cell = self.cell.lock().unwrap_or_else(PoisonError::into_inner);
        PyArray1::from_slice(py, cell.borrow_dependent().residual())
    }

    /// The diagonal gain K_O [1/s], (n,).
    #[getter]
    fn gain<'py>(&self, py: Python<'py>) -> Out1<'py> {
        let cell = self.cell.lock().unwrap_or_else(PoisonError::into_inner);
        PyArray1::from_slice(py, cell.borrow_dependent().gain())
    }

    /// The sample period [s].
    #[getter]
    fn dt(&self) -> f64 {
        self.dt
    }

    /// The robot whose dynamics the observer uses.
    #[getter]
    fn robot(&self, py: Python<'_>) -> Py<PyRobot> {
        self.robot.clone_ref(py)
    }

    fn __repr__(&self) -> String {
        let cell = self.cell.lock().unwrap_or_else(PoisonError::into_inner);
        format!(
            "MomentumObserver(gain={:?}, dt={})",
            cell.borrow_dependent().gain(),
            self.dt
        )
    }
}
