//! The `evaluate` function: the accuracy protocol of `contactid eval`.

use contact_core::evaluation::{Family, Protocol};
use contact_core::{Config, Method};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{ArrayArg, vector};
use crate::errors::py_error;
use crate::robot::PyRobot;

/// The thesis's accuracy protocol (Tables 4.12–4.15) on simulated contacts: see the stub.
#[pyfunction]
#[pyo3(signature = (robot, truth=None, *, cases=1000, links=vec![3, 4, 5, 6, 7], families=vec!["random".to_string(), "normal".to_string(), "through-axis".to_string(), "stretched".to_string()], methods=vec!["conventional".to_string(), "enhanced".to_string()], noise=true, torque_sigma=None, force=100.0, friction=0.6, seed=1))]
#[expect(
    clippy::too_many_arguments,
    reason = "keyword arguments of one Python function"
)]
pub(crate) fn evaluate<'py>(
    py: Python<'py>,
    robot: &PyRobot,
    truth: Option<&PyRobot>,
    cases: usize,
    links: Vec<usize>,
    families: Vec<String>,
    methods: Vec<String>,
    noise: bool,
    torque_sigma: Option<ArrayArg<'py>>,
    force: f64,
    friction: f64,
    seed: u64,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let model = &robot.model;
    let truth = truth.map_or(model, |t| &t.model);
    let n = model.n_joints();
    let default = contact_core::presets::iiwa::torque_sigma_for(model);
    let sigma = match (torque_sigma, default) {
        (Some(s), _) => vector("torque_sigma", &s)?,
        (None, Some(iiwa)) => iiwa,
        (None, None) => {
            return Err(PyValueError::new_err(format!(
                "torque_sigma is required for a robot with {n} joints other than the iiwa ({:?})",
                model.name()
            )));
        }
    };
    let methods = methods
        .iter()
        .map(|m| m.parse::<Method>())
        .collect::<Result<Vec<_>, _>>()
        .map_err(py_error)?;
    if links.is_empty() || !(force.is_finite() && force > 0.0) {
        return Err(PyValueError::new_err(
            "links must not be empty and force must be finite and > 0",
        ));
    }
    let families = families
        .iter()
        .map(|f| f.parse::<Family>())
        .collect::<Result<Vec<_>, _>>()
        .map_err(py_error)?;
    let protocol = Protocol {
        cases,
        links,
        families,
        noise: noise.then(|| sigma.clone()),
        force,
        mu: friction,
        seed,
    };
    let config = Config {
        friction,
        ..Config::new(sigma)
    };
    let evaluation = py
        .detach(|| contact_core::evaluation::evaluate(model, truth, &config, &methods, &protocol))
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    evaluation
        .rows
        .iter()
        .map(|r| {
            let d = PyDict::new(py);
            d.set_item("method", r.method.as_str())?;
            d.set_item("link", r.link)?;
            d.set_item("cases", r.cases)?;
            for (name, stats) in [
                ("force_nearest", r.force_nearest),
                ("point_nearest", r.point_nearest),
                ("point_selected", r.point_selected),
                ("force_selected", r.force_selected),
            ] {
                d.set_item(format!("{name}_mean"), stats.mean)?;
                d.set_item(format!("{name}_std"), stats.std)?;
                d.set_item(format!("{name}_median"), stats.median)?;
                d.set_item(format!("{name}_p99"), stats.p99)?;
                d.set_item(format!("{name}_max"), stats.max)?;
            }
            d.set_item("wrong_link", r.wrong_link)?;
            d.set_item("failed", r.failed)?;
            d.set_item("undetected", r.undetected)?;
            d.set_item("covered", r.covered)?;
            d.set_item("set_members", r.set_members)?;
            d.set_item("set_extent", r.set_extent)?;
            d.set_item("truncated", r.truncated)?;
            d.set_item("mean_time", r.time.mean)?;
            d.set_item("median_time", r.time.median)?;
            Ok(d)
        })
        .collect()
}
