//! Soft/Hard classification: the `NatureClassifier` class, its network input and simulated episodes.

use std::path::PathBuf;
use std::sync::{Mutex, PoisonError};

use contact_core::handling::nature::NatureWorkspace;
use contact_core::handling::{Nature, NatureClassifier, NatureError, NatureNetwork};
use contact_core::interaction_episodes::{
    EpisodeOptions, LabeledWindow, TorqueSensing, simulate_episodes,
};
use contact_core::{Config, IIWA_TORQUE_SIGMA};
use numpy::ndarray::{Array2, Array3};
use numpy::{PyArray1, PyArray2, PyArray3};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{ArrayArg, Out2, torque_window, vector};
use crate::errors::py_error;
use crate::robot::{PyRobot, bundled_iiwa_file};

/// The Soft/Hard network on each contact (thesis §5.2.3): it collects the window of external torques from
/// the first sample a torque reaches its detection threshold and classifies it, holding the verdict until
/// the torques have stayed under their thresholds for `release` samples. Thread-safe (calls are
/// serialised).
#[pyclass(frozen, module = "contactid._core", name = "NatureClassifier")]
pub struct PyNatureClassifier {
    pub(crate) cell: Mutex<NatureClassifier>,
}

#[pymethods]
impl PyNatureClassifier {
    /// The network in `path` (the text form of `contact_core::handling::nature`), detecting at
    /// `detection_sigmas` · `torque_sigma` (default Table 4.8, 4σ).
    #[new]
    #[pyo3(signature = (path, *, torque_sigma=None, detection_sigmas=4.0, release=50))]
    fn new(
        path: PathBuf,
        torque_sigma: Option<ArrayArg<'_>>,
        detection_sigmas: f64,
        release: usize,
    ) -> PyResult<Self> {
        let network = NatureNetwork::from_file(&path).map_err(py_error)?;
        let config = Config {
            detection_sigmas,
            ..Config::new(match torque_sigma {
                Some(s) => vector("torque_sigma", &s)?,
                None => IIWA_TORQUE_SIGMA.to_vec(),
            })
        };
        let classifier = NatureClassifier::new(network, &config.detection_thresholds(), release)
            .map_err(py_error)?;
        Ok(Self {
            cell: Mutex::new(classifier),
        })
    }

    /// The network trained for the bundled iiwa 14 at 1 kHz on simulated contacts, as `torques`
    /// ("sensors": joint torque sensors; "observer": the momentum observer at K_O = 50/s) report them.
    #[staticmethod]
    #[pyo3(signature = (*, torques="sensors", release=50))]
    fn iiwa14(py: Python<'_>, torques: &str, release: usize) -> PyResult<Self> {
        let file = match torques {
            "sensors" => contact_core::assets::IIWA14_NATURE_NETWORK,
            "observer" => contact_core::assets::IIWA14_NATURE_NETWORK_OBSERVER,
            other => {
                return Err(PyValueError::new_err(format!(
                    "torques '{other}': expected 'sensors' or 'observer'"
                )));
            }
        };
        Self::new(bundled_iiwa_file(py, file)?, None, 4.0, release)
    }

    /// One sample of external torques (n,): "soft" or "hard" once the current contact's window is
    /// complete, else None.
    fn update(&self, tau_ext: ArrayArg<'_>) -> PyResult<Option<&'static str>> {
        let tau = vector("tau_ext", &tau_ext)?;
        let mut classifier = self.cell.lock().unwrap_or_else(PoisonError::into_inner);
        let nature = classifier.update(&tau).map_err(py_error)?;
        Ok(nature.map(Nature::as_str))
    }

    /// P(hard) of a (window, n) array of torques taken from a contact's onset.
    fn probability_hard(&self, window: ArrayArg<'_>) -> PyResult<f64> {
        let (samples, (_, joints)) = torque_window("window", &window)?;
        let classifier = self.cell.lock().unwrap_or_else(PoisonError::into_inner);
        let network = classifier.network();
        if joints != network.joints() {
            return Err(py_error(NatureError::Joints {
                got: joints,
                expected: network.joints(),
            }));
        }
        network
            .probability_hard(&samples, &mut NatureWorkspace::default())
            .map_err(py_error)
    }

    /// Forgets the current contact.
    fn reset(&self) {
        self.cell
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .reset();
    }

    /// The current contact's nature, once classified.
    #[getter]
    fn nature(&self) -> Option<&'static str> {
        let classifier = self.cell.lock().unwrap_or_else(PoisonError::into_inner);
        classifier.nature().map(Nature::as_str)
    }

    /// P(hard) of the current contact, once classified.
    #[getter]
    fn p_hard(&self) -> Option<f64> {
        let classifier = self.cell.lock().unwrap_or_else(PoisonError::into_inner);
        classifier.probability_hard()
    }

    /// Samples per window.
    #[getter]
    fn window(&self) -> usize {
        let classifier = self.cell.lock().unwrap_or_else(PoisonError::into_inner);
        classifier.network().window()
    }

    /// The sample period the network was trained at [s].
    #[getter]
    fn period(&self) -> f64 {
        let classifier = self.cell.lock().unwrap_or_else(PoisonError::into_inner);
        classifier.network().period()
    }

    fn __repr__(&self) -> String {
        let classifier = self.cell.lock().unwrap_or_else(PoisonError::into_inner);
        let network = classifier.network();
        format!(
            "NatureClassifier(joints={}, window={}, period={})",
            network.joints(),
            network.window(),
            network.period()
        )
    }
}

/// The network's input for a (window, n) array of torques: (n + 1, window), τ_i(t)/S and ‖τ(t)‖/S with
/// S the window's largest torque norm — the normalisation training must share.
#[pyfunction]
pub(crate) fn nature_input<'py>(py: Python<'py>, window: ArrayArg<'py>) -> PyResult<Out2<'py>> {
    let (samples, (w, n)) = torque_window("window", &window)?;
    if n == 0 || w == 0 {
        return Err(PyValueError::new_err(
            "the window must have samples and joints",
        ));
    }
    let mut input = vec![0.0; (n + 1) * w];
    contact_core::handling::nature::network_input(&samples, n, &mut input).map_err(py_error)?;
    let array = Array2::from_shape_vec((n + 1, w), input)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(PyArray2::from_owned_array(py, array))
}

/// Simulated Soft/Hard episodes `start .. start + count` (seeds) of the closed-loop arm
/// (`contact_core::interaction_episodes`): a dict of `torques` (N, window, n) — τ_ext from the contact's
/// onset, as the joint torque sensors report it or, given `observer_gain`, the momentum observer's — `hard` (N,) bool, `approach` (N,) str ("pressing"/"collision"),
/// `link`, `stiffness` [N/m], `delay` [s], `peak_force` [N], and `undetected` (episodes never felt).
#[pyfunction]
#[pyo3(signature = (robot, start, count, *, window=64, observer_gain=None, links=None))]
pub(crate) fn simulate_nature_episodes<'py>(
    py: Python<'py>,
    robot: &PyRobot,
    start: u64,
    count: u64,
    window: usize,
    observer_gain: Option<f64>,
    links: Option<Vec<usize>>,
) -> PyResult<Bound<'py, PyDict>> {
    let model = &robot.model;
    if model.n_joints() != IIWA_TORQUE_SIGMA.len() {
        return Err(PyValueError::new_err(
            "the episodes use the iiwa's noise and gains and need a 7-joint arm",
        ));
    }
    let mut options = EpisodeOptions::iiwa(window);
    if let Some(gain) = observer_gain {
        options.sensing = TorqueSensing::Observer { gain };
    }
    if let Some(links) = links {
        options.links = links;
    }
    let end = start
        .checked_add(count)
        .ok_or_else(|| PyValueError::new_err("start + count overflows"))?;
    let results = py.detach(|| simulate_episodes(model, &options, start..end));
    let mut windows = Vec::new();
    let mut undetected = 0;
    for result in results {
        match result.map_err(|e| PyValueError::new_err(e.to_string()))? {
            Some(w) => windows.push(w),
            None => undetected += 1,
        }
    }
    let n = model.n_joints();
    let flat: Vec<f64> = windows
        .iter()
        .flat_map(|w| w.torques.iter().copied())
        .collect();
    let torques = Array3::from_shape_vec((windows.len(), window, n), flat)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let out = PyDict::new(py);
    out.set_item("torques", PyArray3::from_owned_array(py, torques))?;
    let column =
        |f: &dyn Fn(&LabeledWindow) -> f64| -> Vec<f64> { windows.iter().map(f).collect() };
    out.set_item(
        "hard",
        windows
            .iter()
            .map(|w| w.nature == Nature::Hard)
            .collect::<Vec<bool>>(),
    )?;
    out.set_item(
        "approach",
        windows
            .iter()
            .map(|w| w.approach.as_str())
            .collect::<Vec<_>>(),
    )?;
    out.set_item("link", windows.iter().map(|w| w.link).collect::<Vec<_>>())?;
    out.set_item(
        "stiffness",
        PyArray1::from_vec(py, column(&|w| w.stiffness)),
    )?;
    out.set_item("delay", PyArray1::from_vec(py, column(&|w| w.delay)))?;
    out.set_item(
        "peak_force",
        PyArray1::from_vec(py, column(&|w| w.peak_force)),
    )?;
    out.set_item("undetected", undetected)?;
    Ok(out)
}
