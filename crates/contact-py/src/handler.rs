//! The `Handler` class: the interaction handler of thesis ch. 5.

use std::sync::{Mutex, PoisonError};

use contact_core::handling::{
    Context, Duration, Handler, HandlerConfig, Intent, Location, Nature, StateMachine, UnknownClass,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::point3;
use crate::errors::py_error;
use crate::estimate::PyEstimate;

/// The interaction handler of thesis ch. 5: the behaviour state machine (Fig. 5.1) over the estimates.
/// Thread-safe (calls are serialised).
#[pyclass(frozen, module = "contactid._core", name = "Handler")]
pub struct PyHandler {
    pub(crate) cell: Mutex<Handler>,
}

pub(crate) fn intent_arg(intent: &str) -> PyResult<Intent> {
    intent.parse().map_err(py_error)
}

pub(crate) fn nature_arg(nature: Option<&str>) -> PyResult<Option<Nature>> {
    nature
        .map(|n| {
            n.parse()
                .map_err(|e: UnknownClass| PyValueError::new_err(format!("{e} or None")))
        })
        .transpose()
}

#[pymethods]
impl PyHandler {
    #[new]
    #[pyo3(signature = (machine=None, *, long_after=0.5, guiding_force=30.0, force_limit=150.0, tool_link=7, min_contact=0.01, release_after=0.05))]
    fn new(
        machine: Option<&str>,
        long_after: f64,
        guiding_force: f64,
        force_limit: f64,
        tool_link: usize,
        min_contact: f64,
        release_after: f64,
    ) -> PyResult<Self> {
        let machine = match machine {
            Some(text) => {
                StateMachine::parse(text).map_err(|e| PyValueError::new_err(e.to_string()))?
            }
            None => StateMachine::thesis(),
        };
        let config = HandlerConfig {
            long_after,
            guiding_force,
            force_limit,
            tool_link,
            min_contact,
            release_after,
        };
        Ok(Self {
            cell: Mutex::new(Handler::new(machine, config)),
        })
    }

    /// One control step on `estimate` at `time` [s]: returns the reaction as a dict (state, mode, stop,
    /// follow_trajectory, stiffness_scale, use_redundancy, obstacle, requires_operator, and the classes
    /// duration, nature, location, intent seen at this step).
    #[pyo3(signature = (estimate, time, *, intent="accidental", nature=None, operator_clear=false, contact_operation=false))]
    #[allow(clippy::too_many_arguments)] // the Python keyword arguments of one call
    fn step<'py>(
        &self,
        py: Python<'py>,
        estimate: &PyEstimate,
        time: f64,
        intent: &str,
        nature: Option<&str>,
        operator_clear: bool,
        contact_operation: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let context = Context {
            time,
            intent: intent_arg(intent)?,
            nature: nature_arg(nature)?,
            operator_clear,
            contact_operation,
        };
        let mut handler = self.cell.lock().unwrap_or_else(PoisonError::into_inner);
        let reaction = handler.step_sensed(&estimate.sensed, &context);
        let classes = handler.last_step().map(|s| s.classes).unwrap_or_default();
        let out = PyDict::new(py);
        out.set_item("state", handler.machine().name(reaction.state))?;
        out.set_item("mode", reaction.mode.as_str())?;
        out.set_item("stop", reaction.stop)?;
        out.set_item("follow_trajectory", reaction.follow_trajectory)?;
        out.set_item("stiffness_scale", reaction.stiffness_scale)?;
        out.set_item("use_redundancy", reaction.use_redundancy)?;
        out.set_item("obstacle", reaction.obstacle.map(|p| point3(py, &p)))?;
        out.set_item("requires_operator", reaction.requires_operator)?;
        out.set_item("duration", classes.duration.map(Duration::as_str))?;
        out.set_item("nature", classes.nature.map(Nature::as_str))?;
        out.set_item("location", classes.location.map(Location::as_str))?;
        out.set_item("intent", classes.intent.map(Intent::as_str))?;
        Ok(out)
    }

    /// The current state's name.
    #[getter]
    fn state(&self) -> String {
        let handler = self.cell.lock().unwrap_or_else(PoisonError::into_inner);
        handler.machine().name(handler.state()).to_string()
    }

    /// The current state's behaviour mode.
    #[getter]
    fn mode(&self) -> &'static str {
        let handler = self.cell.lock().unwrap_or_else(PoisonError::into_inner);
        handler.machine().mode(handler.state()).as_str()
    }

    fn __repr__(&self) -> String {
        format!(
            "Handler(state=\"{}\", mode=\"{}\")",
            self.state(),
            self.mode()
        )
    }
}
