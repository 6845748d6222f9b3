//! `contactid._core`: the thin Python binding of `contact-core`.
//!
//! Translation only — argument checking, NumPy conversion and error mapping. Every computation is the core
//! crate's: kinematics come from [`contact_core::Kinematics`], estimates from [`contact_core::Estimator`],
//! surface samples from [`contact_core::model::LinkSurface`], the log pipeline of `contactid estimate` from
//! [`contact_logs`].
//!
//! Threading: `Robot` is immutable and shared through an `Arc`; `Estimator` guards its preallocated workspace
//! with a `Mutex`, so one estimator may be used from several Python threads (calls are serialised) and the
//! GIL is released while the Rust estimator runs.

#![warn(missing_docs)]

mod candidate;
mod convert;
mod errors;
mod estimate;
mod estimator;
mod evaluation;
mod handler;
mod hypothesis;
mod logs;
mod nature;
mod observer;
mod planar;
mod robot;
mod set_member;
mod simulated_contact;
mod simulator;

use pyo3::prelude::*;

use crate::candidate::PyCandidate;
use crate::estimate::PyEstimate;
use crate::estimator::PyEstimator;
use crate::evaluation::evaluate;
use crate::handler::PyHandler;
use crate::hypothesis::PyHypothesis;
use crate::logs::{check_estimate_options, episodes, estimate_mcap};
use crate::nature::{PyNatureClassifier, nature_input, simulate_nature_episodes};
use crate::observer::PyMomentumObserver;
use crate::planar::{PyPlanarArm, PyPlanarCandidate, PyPlanarEstimate, PyPlanarEstimator};
use crate::robot::PyRobot;
use crate::set_member::PySetMember;
use crate::simulated_contact::PySimulatedContact;
use crate::simulator::PySimulator;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyRobot>()?;
    m.add_class::<PyEstimator>()?;
    m.add_class::<PyEstimate>()?;
    m.add_class::<PyCandidate>()?;
    m.add_class::<PyHypothesis>()?;
    m.add_class::<PySetMember>()?;
    m.add_class::<PySimulator>()?;
    m.add_class::<PyMomentumObserver>()?;
    m.add_class::<PyHandler>()?;
    m.add_class::<PySimulatedContact>()?;
    m.add_class::<PyNatureClassifier>()?;
    m.add_class::<PyPlanarArm>()?;
    m.add_class::<PyPlanarEstimator>()?;
    m.add_class::<PyPlanarEstimate>()?;
    m.add_class::<PyPlanarCandidate>()?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(nature_input, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_nature_episodes, m)?)?;
    m.add_function(wrap_pyfunction!(estimate_mcap, m)?)?;
    m.add_function(wrap_pyfunction!(episodes, m)?)?;
    m.add_function(wrap_pyfunction!(check_estimate_options, m)?)?;
    m.add(
        "IIWA_TORQUE_SIGMA",
        contact_core::IIWA_TORQUE_SIGMA.to_vec(),
    )?;
    m.add("MAX_CANDIDATES", contact_core::MAX_CANDIDATES)?;
    m.add("MAX_JOINTS", contact_core::model::MAX_JOINTS)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
