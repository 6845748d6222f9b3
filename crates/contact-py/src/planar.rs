//! `contactid.planar`: the planar estimator of thesis chapter 3 over [`contact_core::planar`] — the arm,
//! the estimator, one estimate and the members of its solution set.

use std::sync::{Arc, Mutex, PoisonError};

use contact_core::EstimateError;
use contact_core::planar::{
    Candidate, PlanarArm, PlanarArmError, PlanarConfig, PlanarContact, PlanarEstimate,
    PlanarEstimator, PlanarKind, Polyline,
};
use nalgebra::Point2;
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict};

use crate::convert::{
    ArrayArg, Out1, Out2, joint_values, paired_rows, point2, points2, rows_array, vector, vector2,
};
use crate::errors::py_error;
use crate::robot::bundled_iiwa_file;

/// A planar serial arm (thesis §1.3.1): link lengths, joint offsets and a surface polyline per link.
#[pyclass(frozen, module = "contactid._core", name = "PlanarArm")]
pub struct PyPlanarArm {
    pub(crate) arm: Arc<PlanarArm>,
}

#[pymethods]
impl PyPlanarArm {
    #[new]
    #[pyo3(signature = (link_lengths, surfaces, joint_offsets=None, *, closed=None))]
    fn new(
        link_lengths: ArrayArg<'_>,
        surfaces: ArrayArg<'_>,
        joint_offsets: Option<ArrayArg<'_>>,
        closed: Option<ArrayArg<'_>>,
    ) -> PyResult<Self> {
        let lengths = vector("link_lengths", &link_lengths)?;
        let offsets = joint_offsets
            .map(|o| vector("joint_offsets", &o))
            .transpose()?;
        let node_lists = surfaces
            .try_iter()
            .map_err(|_| {
                PyValueError::new_err(
                    "surfaces must be a sequence of (m, 2) arrays, one per link; got a non-sequence",
                )
            })?
            .enumerate()
            .map(|(i, surface)| surface_nodes(i, &surface?))
            .collect::<PyResult<Vec<_>>>()?;
        let closed = closed_flags(closed.as_ref(), node_lists.len())?;
        let polylines = node_lists
            .into_iter()
            .zip(closed)
            .map(|(nodes, closed)| {
                if closed {
                    Polyline::closed(nodes)
                } else {
                    Polyline::open(nodes)
                }
            })
            .collect();
        let arm = PlanarArm::new(&lengths, polylines, offsets.as_deref()).map_err(arm_error)?;
        Ok(Self { arm: Arc::new(arm) })
    }

    /// The planar KUKA iiwa 14 of Fig. 3.7, its outlines cut from the bundled meshes.
    #[staticmethod]
    fn iiwa(py: Python<'_>) -> PyResult<Self> {
        let urdf = bundled_iiwa_file(py, "iiwa14_2k.urdf")?;
        let arm = py
            .detach(|| PlanarArm::iiwa_from_urdf(&urdf))
            .map_err(py_error)?;
        Ok(Self { arm: Arc::new(arm) })
    }

    /// Number of joints n (= links).
    #[getter]
    fn joint_count(&self) -> usize {
        self.arm.joint_count()
    }
    /// L_1 … L_n [m], (n,).
    #[getter]
    fn link_lengths<'py>(&self, py: Python<'py>) -> Out1<'py> {
        PyArray1::from_slice(py, self.arm.link_lengths())
    }
    /// q⁰_1 … q⁰_n [rad], (n,).
    #[getter]
    fn joint_offsets<'py>(&self, py: Python<'py>) -> Out1<'py> {
        PyArray1::from_slice(py, self.arm.joint_offsets())
    }
    /// Each link's polyline nodes in its frame [m], (m, 2) each, as given.
    #[getter]
    fn surfaces<'py>(&self, py: Python<'py>) -> Vec<Out2<'py>> {
        self.polylines()
            .map(|p| rows_array(py, p.nodes().iter().map(|s| [s.x, s.y])))
            .collect()
    }
    /// Per link, whether its polyline is closed (its last node joined to the first).
    #[getter]
    fn closed(&self) -> Vec<bool> {
        self.polylines().map(Polyline::is_closed).collect()
    }

    fn __repr__(&self) -> String {
        format!(
            "PlanarArm(link_lengths={:?}, segments={})",
            self.arm.link_lengths(),
            self.arm.segment_count()
        )
    }
}

impl PyPlanarArm {
    fn polylines(&self) -> impl Iterator<Item = &Polyline> {
        (1..=self.arm.joint_count()).filter_map(|link| self.arm.surface(link))
    }
}

/// Link `index + 1`'s nodes: an (m, 2) array; the core checks their count and values.
fn surface_nodes(index: usize, value: &ArrayArg<'_>) -> PyResult<Vec<Point2<f64>>> {
    points2(
        &format!("surfaces[{index}] (link {})", index + 1),
        value,
        "an (m, 2) array of polyline nodes [x, y] in the link frame",
    )
}

/// `closed`: None (every polyline closed), one bool for every link, or one per link.
fn closed_flags(closed: Option<&ArrayArg<'_>>, links: usize) -> PyResult<Vec<bool>> {
    let refuse = || {
        PyValueError::new_err(format!(
            "closed must be a bool or a sequence of {links} bools, one per link"
        ))
    };
    match closed {
        None => Ok(vec![true; links]),
        Some(flag) if flag.is_instance_of::<PyBool>() => Ok(vec![flag.extract()?; links]),
        Some(flags) => match flags.extract::<Vec<bool>>() {
            Ok(flags) if flags.len() == links => Ok(flags),
            _ => Err(refuse()),
        },
    }
}

/// The core's message, led by the constructor argument at fault.
fn arm_error(e: PlanarArmError) -> PyErr {
    let argument = match e {
        PlanarArmError::NoLinks | PlanarArmError::LinkLength { .. } => "link_lengths",
        PlanarArmError::OffsetCount { .. } | PlanarArmError::JointOffset { .. } => "joint_offsets",
        PlanarArmError::SurfaceCount { .. }
        | PlanarArmError::TooFewNodes { .. }
        | PlanarArmError::TooManySegments { .. }
        | PlanarArmError::NodeNotFinite { .. }
        | PlanarArmError::ZeroLengthSegment { .. }
        | PlanarArmError::ZeroArea { .. } => "surfaces",
    };
    PyValueError::new_err(format!("{argument}: {e}"))
}

self_cell::self_cell!(
    /// An `Arc<PlanarArm>` and the `PlanarEstimator` borrowing it, kept together without `unsafe`.
    pub(crate) struct PlanarEstimatorCell {
        owner: Arc<PlanarArm>,
        #[covariant]
        dependent: PlanarEstimator,
    }
);

/// The planar estimator of chapter 3 over one arm. Preallocated; thread-safe (calls are serialised).
#[pyclass(frozen, module = "contactid._core", name = "PlanarEstimator")]
pub struct PyPlanarEstimator {
    arm: Py<PyPlanarArm>,
    /// As given: the core keeps only the tolerances 3σ derived from it.
    torque_sigma: Option<f64>,
    history: usize,
    cell: Mutex<PlanarEstimatorCell>,
}

#[pymethods]
impl PyPlanarEstimator {
    #[new]
    #[pyo3(signature = (arm, *, friction=0.5, torque_sigma=None, history=2))]
    fn new(
        arm: Bound<'_, PyPlanarArm>,
        friction: f64,
        torque_sigma: Option<f64>,
        history: i64,
    ) -> PyResult<Self> {
        let config = PlanarConfig::new(friction)
            .map_err(|e| PyValueError::new_err(format!("friction: {e}")))?;
        let config = match torque_sigma {
            None => config,
            Some(sigma) => config
                .with_torque_sigma(sigma)
                .map_err(|e| PyValueError::new_err(format!("torque_sigma: {e}")))?,
        };
        let history = match usize::try_from(history) {
            Ok(h @ 0..=2) => h,
            _ => {
                return Err(PyValueError::new_err(format!(
                    "history must be 0, 1 or 2 (2 keeps the two-sample history of §3.4); got {history}"
                )));
            }
        };
        let cell = PlanarEstimatorCell::new(Arc::clone(&arm.get().arm), |arm| {
            PlanarEstimator::new(arm, config)
        });
        Ok(Self {
            arm: arm.unbind(),
            torque_sigma,
            history,
            cell: Mutex::new(cell),
        })
    }

    /// The arm this estimator works on.
    #[getter]
    fn arm(&self, py: Python<'_>) -> Py<PyPlanarArm> {
        self.arm.clone_ref(py)
    }
    /// Coulomb coefficient μ of the friction cone.
    #[getter]
    fn friction(&self) -> f64 {
        self.with_estimator(|e| e.config().friction())
    }
    /// Torque noise σ [N·m] the tolerances are 3σ of, or None for exact torques.
    #[getter]
    fn torque_sigma(&self) -> Option<f64> {
        self.torque_sigma
    }
    /// 2: the history is kept between calls; 0 or 1: it is cleared before every call.
    #[getter]
    fn history(&self) -> usize {
        self.history
    }
    /// Forgets the history: the next estimate starts afresh.
    fn clear_history(&self) {
        self.with_estimator(|estimator| estimator.clear_history());
    }

    /// The contact from joint positions `q` [rad] and external torques `tau_ext` [N·m], (n,) each.
    fn estimate(
        &self,
        py: Python<'_>,
        q: ArrayArg<'_>,
        tau_ext: ArrayArg<'_>,
    ) -> PyResult<PyPlanarEstimate> {
        let n = self.arm.get().arm.joint_count();
        let (q, tau) = (
            joint_values("q", &q, n)?,
            joint_values("tau_ext", &tau_ext, n)?,
        );
        let estimate: Result<PyPlanarEstimate, EstimateError> = py.detach(|| {
            self.with_estimator(|estimator| {
                let estimate = self.estimate_with_history(estimator, &q, &tau)?;
                Ok(PyPlanarEstimate::new(&estimate, estimator.candidates()))
            })
        });
        estimate.map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// Every row of `q` and `tau_ext` ((N, n) each) in order, as a loop of `estimate` would: a dict of
    /// arrays, see the stub.
    fn estimate_batch<'py>(
        &self,
        py: Python<'py>,
        q: ArrayArg<'py>,
        tau_ext: ArrayArg<'py>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let n = self.arm.get().arm.joint_count();
        let (q, tau) = paired_rows(&q, &tau_ext, n)?;
        let rows: Result<Vec<RowSummary>, (usize, EstimateError)> = py.detach(|| {
            self.with_estimator(|estimator| {
                q.chunks(n)
                    .zip(tau.chunks(n))
                    .enumerate()
                    .map(|(row, (q, tau))| {
                        self.estimate_with_history(estimator, q, tau)
                            .map(|e| RowSummary::of(&e))
                            .map_err(|e| (row, e))
                    })
                    .collect()
            })
        });
        let rows = rows.map_err(|(row, e)| PyValueError::new_err(format!("row {row}: {e}")))?;
        RowSummary::into_dict(py, &rows)
    }

    fn __repr__(&self) -> String {
        format!(
            "PlanarEstimator(friction={}, torque_sigma={:?}, history={})",
            self.friction(),
            self.torque_sigma,
            self.history
        )
    }
}

impl PyPlanarEstimator {
    fn with_estimator<T>(&self, f: impl FnOnce(&mut PlanarEstimator<'_>) -> T) -> T {
        let mut cell = self.cell.lock().unwrap_or_else(PoisonError::into_inner);
        cell.with_dependent_mut(|_, estimator| f(estimator))
    }

    /// One core estimate; below 2 the core's two-sample history is cleared first, as it has no shorter one.
    fn estimate_with_history(
        &self,
        estimator: &mut PlanarEstimator<'_>,
        q: &[f64],
        tau: &[f64],
    ) -> Result<PlanarEstimate, EstimateError> {
        if self.history < 2 {
            estimator.clear_history();
        }
        estimator.estimate(q, tau)
    }
}

/// The result of one `PlanarEstimator.estimate` call: the chosen contact and a copy of its solution set.
#[pyclass(frozen, module = "contactid._core", name = "PlanarEstimate")]
pub struct PyPlanarEstimate {
    kind: PlanarKind,
    contact: Option<PlanarContact>,
    links: Option<(usize, usize)>,
    candidates: Vec<Candidate>,
}

impl PyPlanarEstimate {
    fn new(estimate: &PlanarEstimate, candidates: &[Candidate]) -> Self {
        Self {
            kind: estimate.kind,
            contact: estimate.contact,
            links: estimate.links,
            candidates: candidates.to_vec(),
        }
    }
}

#[pymethods]
impl PyPlanarEstimate {
    /// What the solution set looks like, see the stub.
    #[getter]
    fn kind(&self) -> &'static str {
        self.kind.as_str()
    }
    /// The application point [m], base frame, (2,), or None.
    #[getter]
    fn point<'py>(&self, py: Python<'py>) -> Option<Out1<'py>> {
        self.contact.map(|c| point2(py, &c.point))
    }
    /// The force [N] the link feels, base frame, (2,), or None.
    #[getter]
    fn force<'py>(&self, py: Python<'py>) -> Option<Out1<'py>> {
        self.contact.map(|c| vector2(py, &c.force))
    }
    /// The touched link, 1..n, or None.
    #[getter]
    fn link(&self) -> Option<usize> {
        self.contact.map(|c| c.link)
    }
    /// The solution set on every link of `links`: points and intervals of the surfaces.
    #[getter]
    fn candidates(&self) -> Vec<PyPlanarCandidate> {
        self.candidates
            .iter()
            .map(|&c| PyPlanarCandidate(c))
            .collect()
    }
    /// (k_min, k_max) of (3.35), or None when undetected.
    #[getter]
    fn links(&self) -> Option<(usize, usize)> {
        self.links
    }

    fn __len__(&self) -> usize {
        self.candidates.len()
    }

    fn __repr__(&self) -> String {
        let or_none = |v: Option<String>| v.unwrap_or_else(|| "None".into());
        format!(
            "PlanarEstimate(kind={:?}, link={}, candidates={}, links={})",
            self.kind(),
            or_none(self.link().map(|k| k.to_string())),
            self.candidates.len(),
            or_none(self.links.map(|(a, b)| format!("({a}, {b})")))
        )
    }
}

/// One piece of a planar solution set, base frame: a point (start = end) or an interval of one segment.
#[pyclass(frozen, module = "contactid._core", name = "PlanarCandidate")]
pub struct PyPlanarCandidate(Candidate);

#[pymethods]
impl PyPlanarCandidate {
    /// The link, 1..n.
    #[getter]
    fn link(&self) -> usize {
        self.0.link
    }
    /// The segment of the link's polyline, from 1.
    #[getter]
    fn segment(&self) -> usize {
        self.0.segment
    }
    /// The piece's first end [m], base frame, (2,).
    #[getter]
    fn start<'py>(&self, py: Python<'py>) -> Out1<'py> {
        point2(py, &self.0.start)
    }
    /// The piece's last end [m], base frame, (2,).
    #[getter]
    fn end<'py>(&self, py: Python<'py>) -> Out1<'py> {
        point2(py, &self.0.end)
    }
    /// rank(J^w_k) of the link hypothesis it belongs to: 3, 2 (a pencil) or 1 (pencils).
    #[getter]
    fn rank(&self) -> u8 {
        self.0.rank
    }

    fn __repr__(&self) -> String {
        let (a, b) = (self.0.start, self.0.end);
        format!(
            "PlanarCandidate(link={}, segment={}, start=[{:.6}, {:.6}], end=[{:.6}, {:.6}], rank={})",
            self.0.link, self.0.segment, a.x, a.y, b.x, b.y, self.0.rank
        )
    }
}

/// What `estimate_batch` keeps of one row.
struct RowSummary {
    kind: PlanarKind,
    point: [f64; 2],
    force: [f64; 2],
    link: i64,
}

impl RowSummary {
    fn of(e: &PlanarEstimate) -> Self {
        Self {
            kind: e.kind,
            point: e.contact.map_or([f64::NAN; 2], |c| c.point.coords.into()),
            force: e.contact.map_or([f64::NAN; 2], |c| c.force.into()),
            link: e.contact.map_or(0, |c| c.link as i64),
        }
    }

    fn into_dict<'py>(py: Python<'py>, rows: &[Self]) -> PyResult<Bound<'py, PyDict>> {
        let dict = PyDict::new(py);
        let kinds: Vec<&str> = rows.iter().map(|r| r.kind.as_str()).collect();
        dict.set_item("kind", py.import("numpy")?.call_method1("array", (kinds,))?)?;
        dict.set_item("point", rows_array(py, rows.iter().map(|r| r.point)))?;
        dict.set_item("force", rows_array(py, rows.iter().map(|r| r.force)))?;
        let links: Vec<i64> = rows.iter().map(|r| r.link).collect();
        dict.set_item("link", PyArray1::from_vec(py, links))?;
        Ok(dict)
    }
}
