//! The `Estimator` class: single calls, batches and timing over the core's preallocated estimator.

use std::sync::{Arc, Mutex, PoisonError};

use contact_core::series::{PIECE_ROWS, estimate_series_map};
use contact_core::{
    BatchError, Config, EstimateError, Estimator, Method, RobotModel, estimate_batch_map,
};
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{ArrayArg, Out1, paired_rows, rows_array, vector};
use crate::errors::py_error;
use crate::estimate::PyEstimate;
use crate::robot::PyRobot;

self_cell::self_cell!(
    /// An `Arc<RobotModel>` and the `Estimator` borrowing it, kept together without `unsafe`.
    pub(crate) struct EstimatorCell {
        owner: Arc<RobotModel>,
        #[covariant]
        dependent: Estimator,
    }
);

/// Contact estimator over one robot (thesis §4.2/§4.4). Preallocated; thread-safe (calls are serialised).
#[pyclass(frozen, module = "contactid._core", name = "Estimator")]
pub struct PyEstimator {
    pub(crate) robot: Py<PyRobot>,
    pub(crate) cell: Mutex<EstimatorCell>,
}

impl PyEstimator {
    pub(crate) fn with_config<T>(&self, f: impl FnOnce(&Config) -> T) -> T {
        let cell = self.cell.lock().unwrap_or_else(PoisonError::into_inner);
        f(cell.borrow_dependent().config())
    }
}

#[pymethods]
impl PyEstimator {
    #[new]
    #[pyo3(signature = (robot, *, friction=0.6, torque_sigma=None, method="enhanced", history=8, multiple_contacts=false, tracking=true, search_every=1))]
    #[expect(
        clippy::too_many_arguments,
        reason = "the constructor's Python keyword arguments"
    )]
    fn new(
        robot: Bound<'_, PyRobot>,
        friction: f64,
        torque_sigma: Option<ArrayArg<'_>>,
        method: &str,
        history: usize,
        multiple_contacts: bool,
        tracking: bool,
        search_every: usize,
    ) -> PyResult<Self> {
        let model = Arc::clone(&robot.get().model);
        let n = model.n_joints();
        let method: Method = method.parse().map_err(py_error)?;
        let default = contact_core::presets::iiwa::torque_sigma_for(&model);
        let torque_sigma = match (torque_sigma, default) {
            (Some(s), _) => vector("torque_sigma", &s)?,
            (None, Some(iiwa)) => iiwa,
            (None, None) => {
                return Err(PyValueError::new_err(format!(
                    "torque_sigma is required for a robot with {n} joints other than the iiwa ({:?}): \
                     its sensors' noise [N·m], one value or one per joint (the default is the iiwa's \
                     Table 4.8)",
                    model.name()
                )));
            }
        };
        let config = Config {
            friction,
            method,
            history_length: history,
            multiple_contacts,
            tracking,
            search_every,
            ..Config::new(torque_sigma)
        };
        let cell =
            EstimatorCell::try_new(model, |m| Estimator::new(m, config)).map_err(py_error)?;
        Ok(Self {
            robot: robot.unbind(),
            cell: Mutex::new(cell),
        })
    }

    /// The robot this estimator works on.
    #[getter]
    fn robot(&self, py: Python<'_>) -> Py<PyRobot> {
        self.robot.clone_ref(py)
    }
    /// Coulomb coefficient μ of the friction cone.
    #[getter]
    fn friction(&self) -> f64 {
        self.with_config(|c| c.friction)
    }
    /// Per-joint torque noise σ_i [N·m], (n,).
    #[getter]
    fn torque_sigma<'py>(&self, py: Python<'py>) -> Out1<'py> {
        let sigma = self.with_config(|c| c.torque_sigma.clone());
        PyArray1::from_vec(py, sigma)
    }
    /// The method's canonical name ("approach2" reads back as "enhanced").
    #[getter]
    fn method(&self) -> &'static str {
        self.with_config(|c| c.method.as_str())
    }
    /// Selected contacts remembered to resolve ambiguous cases (Hypothesis 8).
    #[getter]
    fn history(&self) -> usize {
        self.with_config(|c| c.history_length)
    }
    /// Whether Algorithm 16 identifies a second contact next to a held one.
    #[getter]
    fn multiple_contacts(&self) -> bool {
        self.with_config(|c| c.multiple_contacts)
    }
    /// Whether each contact is tracked over the calls (the enhanced method): `Estimate.tracked`.
    #[getter]
    fn tracking(&self) -> bool {
        self.with_config(|c| c.tracking)
    }
    /// How often the single-sample search runs while the tracker explains the contact (1: every call).
    #[getter]
    fn search_every(&self) -> usize {
        self.with_config(|c| c.search_every)
    }
    /// Forgets the estimation history (Hypothesis 8) and the tracked contact: the next call starts a new
    /// contact.
    fn reset(&self) {
        self.cell
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .with_dependent_mut(|_, estimator| estimator.reset());
    }

    /// Estimates the contact explaining the external joint torques `tau_ext` [N·m] at `q` [rad].
    fn estimate(
        &self,
        py: Python<'_>,
        q: ArrayArg<'_>,
        tau_ext: ArrayArg<'_>,
    ) -> PyResult<PyEstimate> {
        let robot = self.robot.get();
        let (q, tau) = (robot.joints("q", &q)?, robot.joints("tau_ext", &tau_ext)?);
        py.detach(|| {
            let mut cell = self.cell.lock().unwrap_or_else(PoisonError::into_inner);
            cell.with_dependent_mut(|model, estimator| {
                estimator
                    .estimate(&q, &tau)
                    .map_err(|e| PyValueError::new_err(e.naming_joints(model).to_string()))?;
                Ok(PyEstimate::new(
                    estimator.last_estimate(),
                    model,
                    estimator.kinematics(),
                ))
            })
        })
    }

    /// Estimates every row of `q` and `tau_ext` ((N, n) each): a dict of arrays, see the stub.
    #[pyo3(signature = (q, tau_ext, independent=true))]
    fn estimate_batch<'py>(
        &self,
        py: Python<'py>,
        q: ArrayArg<'py>,
        tau_ext: ArrayArg<'py>,
        independent: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let n = self.robot.get().model.n_joints();
        let (q, tau) = paired_rows(&q, &tau_ext, n)?;
        let results: Result<Vec<Result<RowSummary, EstimateError>>, BatchError> = py.detach(|| {
            if independent {
                // Rows without history need only the settings: other threads keep using this estimator.
                let config = self.with_config(Config::clone);
                let model = &self.robot.get().model;
                return estimate_batch_map(model, &config, &q, &tau, |_, r| r.map(RowSummary::of));
            }
            // A time series: on all cores in pieces cut where no contact is felt, as one pass of this
            // estimator in order would, stopping at the first bad row.
            let mut cell = self.cell.lock().unwrap_or_else(PoisonError::into_inner);
            cell.with_dependent_mut(|_, estimator| {
                estimate_series_map(estimator, &q, &tau, PIECE_ROWS, |_, e| RowSummary::of(e))
            })
        });
        let results = results.map_err(|e| PyValueError::new_err(e.to_string()))?;
        let model = &self.robot.get().model;
        let mut summaries = Vec::with_capacity(results.len());
        for (i, result) in results.into_iter().enumerate() {
            summaries.push(result.map_err(|e| {
                PyValueError::new_err(format!("row {i}: {}", e.naming_joints(model)))
            })?);
        }
        RowSummary::into_dict(py, &summaries)
    }

    /// Seconds per `estimate` call measured inside Rust, one per row, with this estimator in row order
    /// (history as configured): the core's own latency, without the Python call around it.
    fn time_estimates<'py>(
        &self,
        py: Python<'py>,
        q: ArrayArg<'py>,
        tau_ext: ArrayArg<'py>,
    ) -> PyResult<Out1<'py>> {
        let n = self.robot.get().model.n_joints();
        let (q, tau) = paired_rows(&q, &tau_ext, n)?;
        let seconds: Result<Vec<f64>, (usize, EstimateError)> = py.detach(|| {
            let mut cell = self.cell.lock().unwrap_or_else(PoisonError::into_inner);
            cell.with_dependent_mut(|_, estimator| {
                q.chunks(n)
                    .zip(tau.chunks(n))
                    .enumerate()
                    .map(|(row, (q, tau))| {
                        let start = std::time::Instant::now();
                        estimator.estimate(q, tau).map_err(|e| (row, e))?;
                        Ok(start.elapsed().as_secs_f64())
                    })
                    .collect()
            })
        });
        let model = &self.robot.get().model;
        let seconds = seconds.map_err(|(row, e)| {
            PyValueError::new_err(format!("row {row}: {}", e.naming_joints(model)))
        })?;
        Ok(PyArray1::from_vec(py, seconds))
    }

    fn __repr__(&self) -> String {
        self.with_config(|c| {
            format!(
                "Estimator(friction={}, torque_sigma={:?}, method={:?})",
                c.friction,
                c.torque_sigma,
                c.method.as_str()
            )
        })
    }
}

/// What `estimate_batch` keeps of one row.
pub(crate) struct RowSummary {
    pub(crate) point: [f64; 3],
    pub(crate) force: [f64; 3],
    pub(crate) link: i64,
    pub(crate) kind: &'static str,
    pub(crate) members: usize,
    pub(crate) probability: f64,
    pub(crate) tracked: Option<contact_core::Hypothesis>,
}

impl RowSummary {
    pub(crate) fn of(e: &contact_core::Estimate) -> Self {
        let selected = e.selected();
        Self {
            point: selected.map_or([f64::NAN; 3], |c| c.point.coords.into()),
            force: selected.map_or([f64::NAN; 3], |c| c.force.into()),
            link: selected.map_or(0, |c| c.link as i64),
            kind: e.kind().as_str(),
            members: e.candidates().len() + e.segments().len() + e.faces().len(),
            probability: selected.map_or(f64::NAN, |c| c.probability),
            tracked: e.tracked().copied(),
        }
    }

    pub(crate) fn into_dict<'py>(py: Python<'py>, rows: &[Self]) -> PyResult<Bound<'py, PyDict>> {
        let dict = PyDict::new(py);
        dict.set_item("point", rows_array(py, rows.iter().map(|r| r.point)))?;
        dict.set_item("force", rows_array(py, rows.iter().map(|r| r.force)))?;
        let links: Vec<i64> = rows.iter().map(|r| r.link).collect();
        dict.set_item("link", PyArray1::from_vec(py, links))?;
        let kinds: Vec<&str> = rows.iter().map(|r| r.kind).collect();
        dict.set_item("kind", py.import("numpy")?.call_method1("array", (kinds,))?)?;
        let members: Vec<i64> = rows.iter().map(|r| r.members as i64).collect();
        dict.set_item("n_candidates", PyArray1::from_vec(py, members))?;
        let probability: Vec<f64> = rows.iter().map(|r| r.probability).collect();
        dict.set_item("probability", PyArray1::from_vec(py, probability))?;
        let tracked = |f: &dyn Fn(&contact_core::Hypothesis) -> [f64; 3]| {
            rows_array(
                py,
                rows.iter()
                    .map(|r| r.tracked.as_ref().map_or([f64::NAN; 3], f)),
            )
        };
        dict.set_item("tracked_point", tracked(&|h| h.point.coords.into()))?;
        dict.set_item("tracked_force", tracked(&|h| h.force.into()))?;
        let links: Vec<i64> = rows
            .iter()
            .map(|r| r.tracked.map_or(0, |h| h.link as i64))
            .collect();
        dict.set_item("tracked_link", PyArray1::from_vec(py, links))?;
        let probability: Vec<f64> = rows
            .iter()
            .map(|r| r.tracked.map_or(f64::NAN, |h| h.probability))
            .collect();
        dict.set_item("tracked_probability", PyArray1::from_vec(py, probability))?;
        Ok(dict)
    }
}
