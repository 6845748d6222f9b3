//! `contactid._core`: the thin Python binding of `contact-core`.
//!
//! Translation only — argument checking, NumPy conversion and error mapping. Every computation is the core
//! crate's: kinematics come from [`contact_core::Kinematics`], estimates from [`contact_core::Estimator`],
//! surface samples from [`contact_core::model::LinkSurface`].
//!
//! Threading: `Robot` is immutable and shared through an `Arc`; `Estimator` guards its preallocated workspace
//! with a `Mutex`, so one estimator may be used from several Python threads (calls are serialised) and the
//! GIL is released while the Rust estimator runs.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex, PoisonError};

use contact_core::evaluation::{Family, Protocol};
use contact_core::handling::nature::NatureWorkspace;
use contact_core::handling::{
    Context, Duration, Handler, HandlerConfig, Intent, Location, Nature, NatureClassifier,
    NatureError, NatureNetwork, Sensed, StateMachine,
};
use contact_core::interaction_episodes::{
    EpisodeOptions, LabeledWindow, TorqueSensing, simulate_episodes,
};
use contact_core::model::{LinkSurface, MeshSource, SurfaceError};
use contact_core::sim::{Contact, ForceDirection, Simulator};
use contact_core::{
    BatchError, Config, ConfigError, Dynamics, DynamicsError, EstimateError, Estimator,
    ExternalTorqueSource, FaceMember, IIWA_TORQUE_SIGMA, JointFriction, JointMatrix, Kind,
    Kinematics, Method, ModelError, ModelOptions, MomentumObserver, ObserverError, RobotModel,
    Segment, estimate_batch_map,
};
use nalgebra::{Point3, Vector3};
use numpy::ndarray::{Array2, Array3};
use numpy::{AllowTypeChange, PyArray1, PyArray2, PyArray3, PyArrayLike1, PyArrayLike2};
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// A 1-D float64 argument: a NumPy array or anything `numpy.asarray(x, dtype=float)` accepts.
type Vector<'py> = PyArrayLike1<'py, f64, AllowTypeChange>;
/// A 2-D float64 argument (rows of a batch).
type Matrix<'py> = PyArrayLike2<'py, f64, AllowTypeChange>;
/// Returned NumPy arrays.
type Out1<'py> = Bound<'py, PyArray1<f64>>;
type Out2<'py> = Bound<'py, PyArray2<f64>>;

// ---------------------------------------------------------------------------------------------------------
// Errors

fn model_error(e: ModelError) -> PyErr {
    let io = match &e {
        ModelError::Io { source, .. } => Some(source),
        ModelError::Surface {
            source: SurfaceError::Io { source, .. },
            ..
        } => Some(source),
        _ => None,
    };
    match io {
        Some(source) if source.kind() == std::io::ErrorKind::NotFound => {
            PyFileNotFoundError::new_err(e.to_string())
        }
        Some(_) => PyOSError::new_err(e.to_string()),
        None => PyValueError::new_err(e.to_string()),
    }
}

fn config_error(e: ConfigError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn estimate_error(e: EstimateError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn dynamics_error(e: DynamicsError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

// ---------------------------------------------------------------------------------------------------------
// Conversions

/// Copies a 1-D array-like into a `Vec` (any strides, any numeric dtype NumPy can cast to float64).
fn to_vec(a: &Vector<'_>) -> Vec<f64> {
    a.as_array().iter().copied().collect()
}

fn point3<'py>(py: Python<'py>, p: &Point3<f64>) -> Out1<'py> {
    PyArray1::from_slice(py, &[p.x, p.y, p.z])
}

fn vector3<'py>(py: Python<'py>, v: &Vector3<f64>) -> Out1<'py> {
    PyArray1::from_slice(py, &[v.x, v.y, v.z])
}

fn rows3<'py>(py: Python<'py>, rows: impl Iterator<Item = [f64; 3]>) -> Out2<'py> {
    let flat: Vec<f64> = rows.flatten().collect();
    let n = flat.len() / 3;
    // Infallible: `flat` holds exactly n·3 entries.
    let array = Array2::from_shape_vec((n, 3), flat).unwrap_or_else(|_| Array2::zeros((n, 3)));
    PyArray2::from_owned_array(py, array)
}

fn matrix<'py, const R: usize, const C: usize>(
    py: Python<'py>,
    m: &nalgebra::SMatrix<f64, R, C>,
) -> Out2<'py> {
    PyArray2::from_owned_array(py, Array2::from_shape_fn((R, C), |(i, j)| m[(i, j)]))
}

// ---------------------------------------------------------------------------------------------------------
// Robot

/// An immutable robot model: an n-dof revolute serial chain with one triangle-mesh surface per link.
#[pyclass(frozen, module = "contactid._core", name = "Robot")]
pub struct PyRobot {
    model: Arc<RobotModel>,
}

impl PyRobot {
    fn n(&self) -> usize {
        self.model.n_joints()
    }

    /// Validates q (length n, finite; kinematics is defined outside the limits too) and runs forward
    /// kinematics at it.
    fn kinematics(&self, q: &Vector<'_>) -> PyResult<Kinematics> {
        let q = to_vec(q);
        self.model
            .check_configuration(&q, f64::INFINITY)
            .map_err(estimate_error)?;
        let mut kin = Kinematics::new(&self.model);
        kin.update(&self.model, &q);
        Ok(kin)
    }

    /// Checks a 1-based link index.
    fn link_index(&self, k: usize) -> PyResult<usize> {
        if (1..=self.n()).contains(&k) {
            Ok(k)
        } else {
            Err(PyValueError::new_err(format!(
                "link index k = {k} is outside 1..={}",
                self.n()
            )))
        }
    }

    /// The model's n × n corner of a joint-space matrix.
    fn joint_matrix<'py>(&self, py: Python<'py>, m: &JointMatrix) -> Out2<'py> {
        let n = self.n();
        PyArray2::from_owned_array(py, Array2::from_shape_fn((n, n), |(i, j)| m[(i, j)]))
    }

    fn surface(&self, k: usize) -> PyResult<Option<&LinkSurface>> {
        Ok(self.model.surface(self.link_index(k)?))
    }

    /// A bundled iiwa URDF: from the installed package's `data/iiwa` (the wheel carries the model), else from
    /// the checkout's `assets/iiwa` this extension was built in.
    fn bundled(py: Python<'_>, urdf: &str) -> PyResult<Self> {
        let path = bundled_iiwa_file(py, urdf)?;
        let model = py
            .detach(|| RobotModel::from_urdf(&path, &ModelOptions::default()))
            .map_err(model_error)?;
        Ok(Self {
            model: Arc::new(model),
        })
    }
}

/// A file of the iiwa data shipped in the package (the checkout's `assets/iiwa` when run from source).
fn bundled_iiwa_file(py: Python<'_>, name: &str) -> PyResult<PathBuf> {
    let package: PathBuf = py.import("contactid")?.getattr("__file__")?.extract()?;
    Ok(package
        .parent()
        .map(|dir| dir.join("data").join("iiwa").join(name))
        .filter(|p| p.is_file())
        .unwrap_or_else(|| contact_core::assets::dir().join("iiwa").join(name)))
}

fn finite3(name: &str, a: &Vector<'_>) -> PyResult<[f64; 3]> {
    let v = to_vec(a);
    match <[f64; 3]>::try_from(v.as_slice()) {
        Ok(p) if p.iter().all(|x| x.is_finite()) => Ok(p),
        Ok(_) => Err(PyValueError::new_err(format!("{name} must be finite"))),
        Err(_) => Err(PyValueError::new_err(format!(
            "{name} has {} entries, expected 3",
            v.len()
        ))),
    }
}

#[pymethods]
impl PyRobot {
    /// Loads a URDF; relative mesh paths resolve against its folder, `package://NAME/…` through `package_paths`.
    #[staticmethod]
    #[pyo3(signature = (path, package_paths=None, base_link=None, tip_link=None, mesh_source="visual"))]
    fn from_urdf(
        py: Python<'_>,
        path: PathBuf,
        package_paths: Option<HashMap<String, PathBuf>>,
        base_link: Option<String>,
        tip_link: Option<String>,
        mesh_source: &str,
    ) -> PyResult<Self> {
        let mesh_source = match mesh_source {
            "visual" => MeshSource::Visual,
            "collision" => MeshSource::Collision,
            other => {
                return Err(PyValueError::new_err(format!(
                    "mesh_source = {other:?}: expected \"visual\" or \"collision\""
                )));
            }
        };
        let options = ModelOptions {
            base_link,
            tip_link,
            package_paths: package_paths.unwrap_or_default(),
            mesh_source,
            ..ModelOptions::default()
        };
        let model = py
            .detach(|| RobotModel::from_urdf(&path, &options))
            .map_err(model_error)?;
        Ok(Self {
            model: Arc::new(model),
        })
    }

    /// The bundled KUKA LBR iiwa 14 R820 with its full-resolution visual meshes.
    #[staticmethod]
    fn iiwa14(py: Python<'_>) -> PyResult<Self> {
        Self::bundled(py, "iiwa14.urdf")
    }

    /// The bundled iiwa 14 with the ~2000-triangle meshes.
    #[staticmethod]
    fn iiwa14_2k(py: Python<'_>) -> PyResult<Self> {
        Self::bundled(py, "iiwa14_2k.urdf")
    }

    /// The URDF's robot name.
    #[getter]
    fn name(&self) -> &str {
        self.model.name()
    }
    /// URDF name of the fixed base link the chain starts from.
    #[getter]
    fn base_link(&self) -> &str {
        self.model.base_link()
    }
    /// URDF name of the last link of the chain.
    #[getter]
    fn tip_link(&self) -> &str {
        self.model.tip_link()
    }
    /// Number of moving joints n.
    #[getter]
    fn n_joints(&self) -> usize {
        self.n()
    }
    /// URDF names of the moving links 1..n (index 0 is link 1).
    #[getter]
    fn link_names(&self) -> Vec<String> {
        self.model.link_names().to_vec()
    }
    /// URDF names of the moving joints 1..n.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.model.joints().iter().map(|j| j.name.clone()).collect()
    }
    /// (n, 2) array of [lower, upper] position limits [rad]; ±inf for continuous joints.
    #[getter]
    fn joint_limits<'py>(&self, py: Python<'py>) -> Out2<'py> {
        let joints = self.model.joints();
        PyArray2::from_owned_array(
            py,
            Array2::from_shape_fn((joints.len(), 2), |(i, j)| {
                if j == 0 {
                    joints[i].lower
                } else {
                    joints[i].upper
                }
            }),
        )
    }

    /// World-frame joint origins p_i and unit axes e_i at q: two (n, 3) arrays.
    fn joint_frames<'py>(
        &self,
        py: Python<'py>,
        q: Vector<'py>,
    ) -> PyResult<(Out2<'py>, Out2<'py>)> {
        let kin = self.kinematics(&q)?;
        let n = self.n();
        let origins = rows3(py, (1..=n).map(|i| kin.joint_origin(i).coords.into()));
        let axes = rows3(py, (1..=n).map(|i| kin.joint_axis(i).into()));
        Ok((origins, axes))
    }

    /// (4, 4) homogeneous world pose of link k (1-based) at q.
    fn link_pose<'py>(&self, py: Python<'py>, q: Vector<'py>, k: usize) -> PyResult<Out2<'py>> {
        let k = self.link_index(k)?;
        let kin = self.kinematics(&q)?;
        Ok(matrix(py, &kin.link_pose(k).to_homogeneous()))
    }

    /// (3, n) point Jacobian J_k(q, p) (1.13) of world point p on link k: columns e_i × (p − p_i) for
    /// i ≤ k, zeros after.
    fn point_jacobian<'py>(
        &self,
        py: Python<'py>,
        q: Vector<'py>,
        k: usize,
        p: Vector<'py>,
    ) -> PyResult<Out2<'py>> {
        let k = self.link_index(k)?;
        let p = Point3::from(finite3("p", &p)?);
        let kin = self.kinematics(&q)?;
        let n = self.n();
        let mut jac = Array2::zeros((3, n));
        for i in 1..=k {
            let c = kin.point_jacobian_column(i, &p);
            for r in 0..3 {
                jac[(r, i - 1)] = c[r];
            }
        }
        Ok(PyArray2::from_owned_array(py, jac))
    }

    /// A copy of this robot whose body inertias are those of `xml`, a URDF fragment of `<link>` elements
    /// with `<inertial>` only (each a moving link, its whole body's inertia in its frame).
    fn with_inertias(&self, py: Python<'_>, xml: &str) -> PyResult<Self> {
        let mut model = (*self.model).clone();
        py.detach(|| model.override_inertias(xml))
            .map_err(model_error)?;
        Ok(Self {
            model: Arc::new(model),
        })
    }

    /// Body k's inertia in its own frame: (mass [kg], centre of mass (3,) [m], rotational inertia about the
    /// centre of mass (3, 3) [kg·m²]).
    fn body_inertia<'py>(
        &self,
        py: Python<'py>,
        k: usize,
    ) -> PyResult<(f64, Out1<'py>, Out2<'py>)> {
        let k = self.link_index(k)?;
        let inertia = self
            .model
            .inertia(k)
            .copied()
            .unwrap_or(contact_core::Inertia::ZERO);
        Ok((
            inertia.mass,
            vector3(py, &inertia.com),
            matrix(py, &inertia.rotational),
        ))
    }

    /// Inverse dynamics τ = M(q) a + C(q, v) v + g(q) (RNEA), (n,).
    fn inverse_dynamics<'py>(
        &self,
        py: Python<'py>,
        q: Vector<'py>,
        v: Vector<'py>,
        a: Vector<'py>,
    ) -> PyResult<Out1<'py>> {
        let (q, v, a) = (to_vec(&q), to_vec(&v), to_vec(&a));
        let mut tau = vec![0.0; self.n()];
        Dynamics::new(&self.model)
            .inverse_dynamics(&self.model, &q, &v, &a, &mut tau)
            .map_err(dynamics_error)?;
        Ok(PyArray1::from_vec(py, tau))
    }

    /// Gravity torques g(q), (n,).
    fn gravity<'py>(&self, py: Python<'py>, q: Vector<'py>) -> PyResult<Out1<'py>> {
        let mut tau = vec![0.0; self.n()];
        Dynamics::new(&self.model)
            .gravity(&self.model, &to_vec(&q), &mut tau)
            .map_err(dynamics_error)?;
        Ok(PyArray1::from_vec(py, tau))
    }

    /// Joint-space mass matrix M(q) (CRBA), (n, n).
    fn mass_matrix<'py>(&self, py: Python<'py>, q: Vector<'py>) -> PyResult<Out2<'py>> {
        let m = Dynamics::new(&self.model)
            .mass_matrix(&self.model, &to_vec(&q))
            .map_err(dynamics_error)?;
        Ok(self.joint_matrix(py, &m))
    }

    /// Coriolis matrix C(q, v) of the Christoffel symbols (C v: Coriolis and centrifugal torques;
    /// Ṁ = C + Cᵀ), (n, n).
    fn coriolis<'py>(
        &self,
        py: Python<'py>,
        q: Vector<'py>,
        v: Vector<'py>,
    ) -> PyResult<Out2<'py>> {
        let c = Dynamics::new(&self.model)
            .coriolis_matrix(&self.model, &to_vec(&q), &to_vec(&v))
            .map_err(dynamics_error)?;
        Ok(self.joint_matrix(py, &c))
    }

    /// Forward dynamics a = M(q)⁻¹ (τ − C(q, v) v − g(q)), (n,).
    fn forward_dynamics<'py>(
        &self,
        py: Python<'py>,
        q: Vector<'py>,
        v: Vector<'py>,
        tau: Vector<'py>,
    ) -> PyResult<Out1<'py>> {
        let mut a = vec![0.0; self.n()];
        Dynamics::new(&self.model)
            .forward_dynamics(&self.model, &to_vec(&q), &to_vec(&v), &to_vec(&tau), &mut a)
            .map_err(dynamics_error)?;
        Ok(PyArray1::from_vec(py, a))
    }

    /// Number of triangles of link k's surface (0 if the link has no mesh).
    fn surface_face_count(&self, k: usize) -> PyResult<usize> {
        Ok(self.surface(k)?.map_or(0, |s| s.face_count()))
    }

    /// The touchable triangles of link k at q in the world frame, shape (F, 3, 3): face, vertex, coordinate
    /// (F = 0 if the link has no mesh). Face f is the `Candidate.face` index f.
    fn surface_triangles<'py>(
        &self,
        py: Python<'py>,
        q: Vector<'py>,
        k: usize,
    ) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let kin = self.kinematics(&q)?;
        let Some(surface) = self.surface(k)? else {
            return Ok(PyArray3::zeros(py, [0, 3, 3], false));
        };
        let pose = kin.link_pose(k);
        let mut triangles = Array3::zeros((surface.face_count(), 3, 3));
        for face in 0..surface.face_count() {
            for (v, vertex) in surface.vertices(face).iter().enumerate() {
                let world = pose * vertex;
                for c in 0..3 {
                    triangles[(face, v, c)] = world[c];
                }
            }
        }
        Ok(PyArray3::from_owned_array(py, triangles))
    }

    /// Number of triangles of link k's mesh excluded from the touchable surface (0 if the link has no mesh).
    fn excluded_face_count(&self, k: usize) -> PyResult<usize> {
        Ok(self.surface(k)?.map_or(0, |s| s.excluded_face_count()))
    }

    /// A point of link k's touchable surface sampled by area from three uniforms in [0, 1), at q:
    /// (point (3,), inward unit normal (3,)), both in the world frame.
    fn sample_surface_point<'py>(
        &self,
        py: Python<'py>,
        q: Vector<'py>,
        k: usize,
        u1: f64,
        u2: f64,
        u3: f64,
    ) -> PyResult<(Out1<'py>, Out1<'py>)> {
        let u = [u1, u2, u3];
        if !u.iter().all(|x| (0.0..1.0).contains(x)) {
            return Err(PyValueError::new_err(format!(
                "u = {u:?}: each sample must lie in [0, 1)"
            )));
        }
        let k = self.link_index(k)?;
        let kin = self.kinematics(&q)?;
        let contact = Contact::at_sample(&self.model, &kin, k, u).ok_or_else(|| {
            PyValueError::new_err(format!(
                "link {k} ('{}') has no surface",
                self.model.link_names()[k - 1]
            ))
        })?;
        Ok((
            point3(py, &contact.point),
            vector3(py, &contact.inward_normal),
        ))
    }

    fn __repr__(&self) -> String {
        format!(
            "Robot(name={:?}, n_joints={}, base_link={:?}, tip_link={:?})",
            self.model.name(),
            self.n(),
            self.model.base_link(),
            self.model.tip_link()
        )
    }
}

// ---------------------------------------------------------------------------------------------------------
// Estimator

self_cell::self_cell!(
    /// An `Arc<RobotModel>` and the `Estimator` borrowing it, kept together without `unsafe`.
    struct EstimatorCell {
        owner: Arc<RobotModel>,
        #[covariant]
        dependent: Estimator,
    }
);

/// Contact estimator over one robot (thesis §4.2/§4.4). Preallocated; thread-safe (calls are serialised).
#[pyclass(frozen, module = "contactid._core", name = "Estimator")]
pub struct PyEstimator {
    robot: Py<PyRobot>,
    cell: Mutex<EstimatorCell>,
}

impl PyEstimator {
    fn with_config<T>(&self, f: impl FnOnce(&Config) -> T) -> T {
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
        torque_sigma: Option<Vector<'_>>,
        method: &str,
        history: usize,
        multiple_contacts: bool,
        tracking: bool,
        search_every: usize,
    ) -> PyResult<Self> {
        let model = Arc::clone(&robot.get().model);
        let n = model.n_joints();
        let method: Method = method.parse().map_err(PyValueError::new_err)?;
        let defaults = Config::default();
        let torque_sigma = match torque_sigma {
            Some(s) => to_vec(&s),
            None if defaults.torque_sigma.len() == n => defaults.torque_sigma.clone(),
            None => {
                return Err(PyValueError::new_err(format!(
                    "torque_sigma is required for a robot with {n} joints (the default is the iiwa's \
                     Table 4.8, {} joints)",
                    defaults.torque_sigma.len()
                )));
            }
        };
        let config = Config {
            torque_sigma,
            friction,
            method,
            history_length: history,
            multiple_contacts,
            tracking,
            search_every,
            ..defaults
        };
        let cell =
            EstimatorCell::try_new(model, |m| Estimator::new(m, config)).map_err(config_error)?;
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
    /// How often the single-sample search runs while a settled contact is tracked (1: every call).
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
    fn estimate(&self, py: Python<'_>, q: Vector<'_>, tau_ext: Vector<'_>) -> PyResult<PyEstimate> {
        let q = to_vec(&q);
        let tau = to_vec(&tau_ext);
        py.detach(|| {
            let mut cell = self.cell.lock().unwrap_or_else(PoisonError::into_inner);
            cell.with_dependent_mut(|model, estimator| {
                estimator.estimate(&q, &tau).map_err(estimate_error)?;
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
        q: Matrix<'py>,
        tau_ext: Matrix<'py>,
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
            // In order, stopping at the first bad row: the history has seen the rows before it only.
            let mut cell = self.cell.lock().unwrap_or_else(PoisonError::into_inner);
            cell.with_dependent_mut(|_, estimator| {
                let mut results = Vec::with_capacity(q.len() / n);
                for (q, tau) in q.chunks(n).zip(tau.chunks(n)) {
                    let result = estimator.estimate(q, tau).map(RowSummary::of);
                    let failed = result.is_err();
                    results.push(result);
                    if failed {
                        break;
                    }
                }
                Ok(results)
            })
        });
        let results = results.map_err(|e| PyValueError::new_err(e.to_string()))?;
        let mut summaries = Vec::with_capacity(results.len());
        for (i, result) in results.into_iter().enumerate() {
            summaries.push(
                result.map_err(|e| {
                    PyValueError::new_err(format!("row {i}: {}", estimate_error(e)))
                })?,
            );
        }
        RowSummary::into_dict(py, &summaries)
    }

    /// Seconds per `estimate` call measured inside Rust, one per row, with this estimator in row order
    /// (history as configured): the core's own latency, without the Python call around it.
    fn time_estimates<'py>(
        &self,
        py: Python<'py>,
        q: Matrix<'py>,
        tau_ext: Matrix<'py>,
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
        let seconds = seconds.map_err(|(row, e)| {
            PyValueError::new_err(format!("row {row}: {}", estimate_error(e)))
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

/// The rows of an (N, n) array-like, row-major; ValueError for another shape.
fn rows(a: &Matrix<'_>, name: &str, n: usize) -> PyResult<Vec<f64>> {
    let view = a.as_array();
    if view.ncols() != n {
        return Err(PyValueError::new_err(format!(
            "{name} has shape {:?}: expected (N, {n}), one row of {n} joint values per sample",
            view.shape()
        )));
    }
    Ok(view.iter().copied().collect())
}

/// The rows of `q` and `tau_ext`, which must be (N, n) each with the same N.
fn paired_rows(q: &Matrix<'_>, tau_ext: &Matrix<'_>, n: usize) -> PyResult<(Vec<f64>, Vec<f64>)> {
    let (q, tau) = (rows(q, "q", n)?, rows(tau_ext, "tau_ext", n)?);
    if q.len() != tau.len() {
        return Err(PyValueError::new_err(format!(
            "q has {} rows and tau_ext {}: one row of each per sample",
            q.len() / n,
            tau.len() / n
        )));
    }
    Ok((q, tau))
}

/// What `estimate_batch` keeps of one row.
struct RowSummary {
    point: [f64; 3],
    force: [f64; 3],
    link: i64,
    kind: &'static str,
    members: usize,
    probability: f64,
    tracked: Option<contact_core::Hypothesis>,
}

impl RowSummary {
    fn of(e: &contact_core::Estimate) -> Self {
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

    fn into_dict<'py>(py: Python<'py>, rows: &[Self]) -> PyResult<Bound<'py, PyDict>> {
        let dict = PyDict::new(py);
        dict.set_item("point", rows3(py, rows.iter().map(|r| r.point)))?;
        dict.set_item("force", rows3(py, rows.iter().map(|r| r.force)))?;
        let links: Vec<i64> = rows.iter().map(|r| r.link).collect();
        dict.set_item("link", PyArray1::from_vec(py, links))?;
        let kinds: Vec<&str> = rows.iter().map(|r| r.kind).collect();
        dict.set_item("kind", py.import("numpy")?.call_method1("array", (kinds,))?)?;
        let members: Vec<i64> = rows.iter().map(|r| r.members as i64).collect();
        dict.set_item("n_candidates", PyArray1::from_vec(py, members))?;
        let probability: Vec<f64> = rows.iter().map(|r| r.probability).collect();
        dict.set_item("probability", PyArray1::from_vec(py, probability))?;
        let tracked = |f: &dyn Fn(&contact_core::Hypothesis) -> [f64; 3]| {
            rows3(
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

// ---------------------------------------------------------------------------------------------------------
// Results

/// What one Python `Candidate` stands for: a point hypothesis, a solution-set segment, or a face of a surface
/// region (with its world-frame vertices, which the core does not store).
#[derive(Clone)]
enum Member {
    /// Boxed: its covariance makes it three times the size of the others.
    Point(Box<contact_core::Candidate>),
    Segment(Segment),
    Face(FaceMember, [Point3<f64>; 3]),
}

/// One feasible contact hypothesis, world frame: a point, a segment of a solution set, or a face of a
/// surface region.
#[pyclass(frozen, module = "contactid._core", name = "Candidate")]
pub struct PyCandidate {
    member: Member,
}

impl PyCandidate {
    fn point(inner: contact_core::Candidate) -> Self {
        Self {
            member: Member::Point(Box::new(inner)),
        }
    }

    fn points(&self) -> Vec<Point3<f64>> {
        match &self.member {
            Member::Point(c) => vec![c.point],
            Member::Segment(s) => vec![s.a, s.b],
            Member::Face(_, vertices) => vertices.to_vec(),
        }
    }

    fn forces(&self) -> Vec<Vector3<f64>> {
        match &self.member {
            Member::Point(c) => vec![c.force],
            Member::Segment(s) => vec![s.force_a, s.force_b],
            Member::Face(f, _) => vec![f.force],
        }
    }
}

#[pymethods]
impl PyCandidate {
    /// "point", "segment" or "face".
    #[getter]
    fn shape(&self) -> &'static str {
        match &self.member {
            Member::Point(_) => "point",
            Member::Segment(_) => "segment",
            Member::Face(..) => "face",
        }
    }
    /// Link index k, 1..n.
    #[getter]
    fn link(&self) -> usize {
        match &self.member {
            Member::Point(c) => c.link,
            Member::Segment(s) => s.link,
            Member::Face(f, _) => f.link,
        }
    }
    /// Application point p [m], shape (3,): the point, a segment's centre, a face's centroid.
    #[getter]
    #[pyo3(name = "point")]
    fn py_point<'py>(&self, py: Python<'py>) -> Out1<'py> {
        let points = self.points();
        let centre = points.iter().map(|p| p.coords).sum::<Vector3<f64>>() / points.len() as f64;
        vector3(py, &centre)
    }
    /// Application points [m]: (1, 3) for a point, (2, 3) for a segment's ends, (3, 3) for a face's vertices.
    #[getter]
    #[pyo3(name = "points")]
    fn py_points<'py>(&self, py: Python<'py>) -> Out2<'py> {
        rows3(py, self.points().iter().map(|p| p.coords.into()))
    }
    /// Force F [N], shape (3,), pushing into the link: for a segment the mean of its end forces.
    #[getter]
    fn force<'py>(&self, py: Python<'py>) -> Out1<'py> {
        let forces = self.forces();
        vector3(
            py,
            &(forces.iter().sum::<Vector3<f64>>() / forces.len() as f64),
        )
    }
    /// Forces [N] row by row with `points`: (1, 3), or (2, 3) for a segment (the force at each end; for a
    /// d = 3 segment the two ends of the force range). A face carries one force, (1, 3).
    #[getter]
    #[pyo3(name = "forces")]
    fn py_forces<'py>(&self, py: Python<'py>) -> Out2<'py> {
        rows3(py, self.forces().iter().map(|f| (*f).into()))
    }
    /// Index of the surface triangle holding the point.
    #[getter]
    fn face(&self) -> usize {
        match &self.member {
            Member::Point(c) => c.face,
            Member::Segment(s) => s.face,
            Member::Face(f, _) => f.face,
        }
    }
    /// Σ_i (τ_i − [J_kᵀF]_i)² / σ_i² (over all n joints for a point, the first k for a face); None for a
    /// segment, whose force varies along it.
    #[getter]
    fn residual(&self) -> Option<f64> {
        match &self.member {
            Member::Point(c) => Some(c.residual),
            Member::Segment(_) => None,
            Member::Face(f, _) => Some(f.residual),
        }
    }
    /// 6×6 covariance of (F, p) [N, m], or None.
    #[getter]
    fn covariance<'py>(&self, py: Python<'py>) -> Option<Out2<'py>> {
        match &self.member {
            Member::Point(c) => c.covariance.as_ref().map(|c| matrix(py, c)),
            _ => None,
        }
    }
    /// Posterior probability: for a point, that the contact lies within about 1 cm of it on its link; for
    /// a face of the reported set, that it holds the contact; 0 for segments and for the published methods'
    /// region faces.
    #[getter]
    fn probability(&self) -> f64 {
        match &self.member {
            Member::Point(c) => c.probability,
            Member::Segment(_) => 0.0,
            Member::Face(f, _) => f.probability,
        }
    }
    /// Rank deficiency d of the solution set a segment belongs to; None for points and faces.
    #[getter]
    fn rank_deficiency(&self) -> Option<usize> {
        match &self.member {
            Member::Segment(s) => Some(s.rank_deficiency),
            _ => None,
        }
    }
    /// Which computation produced the candidate; segments and faces are "solution_set".
    #[getter]
    fn origin(&self) -> &'static str {
        match &self.member {
            Member::Point(c) => c.origin.as_str(),
            _ => "solution_set",
        }
    }
    /// True when the hypothesis is not on the estimated action line: the feasible point nearest to a line
    /// that met none (Fig. 4.12c), or a segment of such a line's noise band (d = 1).
    #[getter]
    fn approximate(&self) -> bool {
        match &self.member {
            Member::Point(c) => c.approximate,
            Member::Segment(s) => s.rank_deficiency == 1,
            Member::Face(..) => false,
        }
    }

    fn __repr__(&self) -> String {
        let points = self.points();
        let force = self.forces()[0];
        format!(
            "Candidate(shape={:?}, link={}, point=[{:.6}, {:.6}, {:.6}], force=[{:.4}, {:.4}, {:.4}], face={})",
            self.shape(),
            self.link(),
            points[0].x,
            points[0].y,
            points[0].z,
            force.x,
            force.y,
            force.z,
            self.face(),
        )
    }
}

/// A hypothesis of the contact tracker, world frame: a contact that has held its point on its link since
/// it was born.
#[pyclass(frozen, module = "contactid._core", name = "Hypothesis")]
pub struct PyHypothesis(contact_core::Hypothesis);

#[pymethods]
impl PyHypothesis {
    /// Link index k, 1..n.
    #[getter]
    fn link(&self) -> usize {
        self.0.link
    }
    /// Index of the surface triangle holding the point.
    #[getter]
    fn face(&self) -> usize {
        self.0.face
    }
    /// Contact point p [m], shape (3,).
    #[getter]
    fn point<'py>(&self, py: Python<'py>) -> Out1<'py> {
        point3(py, &self.0.point)
    }
    /// Force F [N], shape (3,).
    #[getter]
    fn force<'py>(&self, py: Python<'py>) -> Out1<'py> {
        vector3(py, &self.0.force)
    }
    /// 6×6 covariance of (F, p) [N, m] given every call since the hypothesis was born.
    #[getter]
    fn covariance<'py>(&self, py: Python<'py>) -> Out2<'py> {
        matrix(py, &self.0.covariance)
    }
    /// Posterior probability among the tracker's hypotheses.
    #[getter]
    fn probability(&self) -> f64 {
        self.0.probability
    }
    /// Calls since the hypothesis was born.
    #[getter]
    fn age(&self) -> usize {
        self.0.age
    }

    fn __repr__(&self) -> String {
        let (p, h) = (self.0.point, &self.0);
        format!(
            "Hypothesis(link={}, point=[{:.6}, {:.6}, {:.6}], probability={:.4}, age={})",
            h.link, p.x, p.y, p.z, h.probability, h.age
        )
    }
}

/// The result of one `Estimator.estimate` call: an owned copy of the used part of the core's fixed-capacity
/// estimate, with the faces of a surface region already in world coordinates.
#[pyclass(frozen, module = "contactid._core", name = "Estimate")]
pub struct PyEstimate {
    kind: Kind,
    selected: Option<contact_core::Candidate>,
    held: Option<contact_core::Candidate>,
    members: Vec<Member>,
    k_range: Option<(usize, usize)>,
    rank_deficiency: Option<usize>,
    dropped: usize,
    truncated: bool,
    least_force: Option<f64>,
    hypotheses: Vec<contact_core::Hypothesis>,
    searched: bool,
    /// What the interaction handler reads of the estimate (the core's reading, taken with the snapshot).
    sensed: Sensed,
}

impl PyEstimate {
    fn new(e: &contact_core::Estimate, model: &RobotModel, kin: &Kinematics) -> Self {
        let points = e.candidates().iter().map(|&c| Member::Point(Box::new(c)));
        let segments = e.segments().iter().map(|&s| Member::Segment(s));
        let faces = e.faces().iter().filter_map(|&f| {
            let surface = model.surface(f.link)?;
            let pose = kin.link_pose(f.link);
            Some(Member::Face(f, surface.vertices(f.face).map(|v| pose * v)))
        });
        Self {
            kind: e.kind(),
            selected: e.selected().copied(),
            held: e.held().copied(),
            members: points.chain(segments).chain(faces).collect(),
            k_range: e.k_range(),
            rank_deficiency: e.rank_deficiency(),
            least_force: e.least_force(),
            sensed: Sensed::from(e),
            dropped: e.dropped(),
            truncated: e.truncated(),
            hypotheses: e.hypotheses().to_vec(),
            searched: e.searched(),
        }
    }

    fn point_candidates(&self) -> impl Iterator<Item = &contact_core::Candidate> {
        self.members.iter().filter_map(|m| match m {
            Member::Point(c) => Some(c.as_ref()),
            _ => None,
        })
    }
}

#[pymethods]
impl PyEstimate {
    /// "no_contact", "unique", "multiple", "no_intersection", "plane_pencil", "ambiguous_force",
    /// "surface_region" or "unidentifiable".
    #[getter]
    fn kind(&self) -> &'static str {
        self.kind.as_str()
    }
    /// Point of the selected candidate, shape (3,), or None.
    #[getter]
    fn point<'py>(&self, py: Python<'py>) -> Option<Out1<'py>> {
        self.selected.as_ref().map(|c| point3(py, &c.point))
    }
    /// Force of the selected candidate, shape (3,), or None.
    #[getter]
    fn force<'py>(&self, py: Python<'py>) -> Option<Out1<'py>> {
        self.selected.as_ref().map(|c| vector3(py, &c.force))
    }
    /// Link of the selected candidate, or None.
    #[getter]
    fn link(&self) -> Option<usize> {
        self.selected.as_ref().map(|c| c.link)
    }
    /// The selected candidate, or None.
    #[getter]
    fn selected(&self) -> Option<PyCandidate> {
        self.selected.map(PyCandidate::point)
    }
    /// Algorithm 16: the earlier contact held (from the previous call, or with tracking the settled track as
    /// it was before the second rose), whose torques were subtracted before this estimate's candidates were
    /// identified; None for a single contact.
    #[getter]
    fn held(&self) -> Option<PyCandidate> {
        self.held.map(PyCandidate::point)
    }
    /// Every member of the reported set: the point hypotheses first (most probable first for the enhanced
    /// method), then the solution-set segments, then the faces (the χ²-thick set for the enhanced method, a
    /// surface region's faces for the published ones).
    #[getter]
    fn candidates(&self) -> Vec<PyCandidate> {
        self.members
            .iter()
            .map(|member| PyCandidate {
                member: member.clone(),
            })
            .collect()
    }
    /// The tracked contact (`Estimator(tracking=True)`): the most probable hypothesis of the contact
    /// tracker (while a first contact is held, of the second), or None (tracking off, no contact, a
    /// published method).
    #[getter]
    fn tracked(&self) -> Option<PyHypothesis> {
        self.hypotheses.first().map(|&h| PyHypothesis(h))
    }
    /// Whether this call ran the single-sample search (with tracking, a settled contact is followed by the
    /// tracker alone between searches: the candidates are then the tracked contact only).
    #[getter]
    fn searched(&self) -> bool {
        self.searched
    }
    /// The contact tracker's hypotheses, most probable first (their probabilities sum to 1).
    #[getter]
    fn hypotheses(&self) -> Vec<PyHypothesis> {
        self.hypotheses.iter().map(|&h| PyHypothesis(h)).collect()
    }
    /// (k_min, k_max) of (4.26), or None when no contact was detected.
    #[getter]
    fn k_range(&self) -> Option<(usize, usize)> {
        self.k_range
    }
    /// Smallest rank deficiency d of D_k over the links tried, or None when no contact was detected.
    #[getter]
    fn rank_deficiency(&self) -> Option<usize> {
        self.rank_deficiency
    }
    /// Candidates, segments and faces that did not fit in the core's fixed capacity.
    #[getter]
    fn dropped(&self) -> usize {
        self.dropped
    }
    /// Whether the call's work budget cut the reported set short (it then holds the faces nearest its best
    /// points).
    #[getter]
    fn truncated(&self) -> bool {
        self.truncated
    }
    /// The smallest |F| [N] among the plausible hypotheses, the tracker's while it runs (what the Handler's
    /// force limits compare against); None without any.
    #[getter]
    fn least_force(&self) -> Option<f64> {
        self.least_force
    }
    /// The point candidate nearest to world point p, or None if there is none.
    fn nearest_to(&self, p: Vector<'_>) -> PyResult<Option<PyCandidate>> {
        let p = Point3::from(finite3("p", &p)?);
        Ok(self
            .point_candidates()
            .min_by(|a, b| (a.point - p).norm().total_cmp(&(b.point - p).norm()))
            .map(|&c| PyCandidate::point(c)))
    }

    fn __len__(&self) -> usize {
        self.members.len()
    }

    fn __repr__(&self) -> String {
        let or_none = |v: Option<String>| v.unwrap_or_else(|| "None".into());
        format!(
            "Estimate(kind={:?}, link={}, candidates={}, k_range={}, rank_deficiency={})",
            self.kind(),
            or_none(self.link().map(|k| k.to_string())),
            self.members.len(),
            or_none(self.k_range.map(|(a, b)| format!("({a}, {b})"))),
            or_none(self.rank_deficiency.map(|d| d.to_string()))
        )
    }
}

// ---------------------------------------------------------------------------------------------------------
// Momentum observer

self_cell::self_cell!(
    /// An `Arc<RobotModel>` and the `MomentumObserver` borrowing it.
    struct ObserverCell {
        owner: Arc<RobotModel>,
        #[covariant]
        dependent: MomentumObserver,
    }
);

/// The generalized-momentum observer (De Luca & Mattone): external joint torques from joint positions,
/// velocities and measured torques. Thread-safe (calls are serialised).
#[pyclass(frozen, module = "contactid._core", name = "MomentumObserver")]
pub struct PyMomentumObserver {
    robot: Py<PyRobot>,
    dt: f64,
    cell: Mutex<ObserverCell>,
}

/// A per-joint parameter given as one number for every joint or as n values.
fn per_joint(name: &str, value: &Bound<'_, PyAny>, n: usize) -> PyResult<Vec<f64>> {
    if let Ok(x) = value.extract::<f64>() {
        return Ok(vec![x; n]);
    }
    let values = to_vec(&value.extract::<Vector<'_>>()?);
    if values.len() != n {
        return Err(PyValueError::new_err(format!(
            "{name} has {} entries, the robot has {n} joints",
            values.len()
        )));
    }
    Ok(values)
}

fn observer_error(e: ObserverError) -> PyErr {
    PyValueError::new_err(e.to_string())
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
        .map_err(observer_error)?;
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
        q: Vector<'py>,
        v: Vector<'py>,
        tau_measured: Vector<'py>,
    ) -> PyResult<Out1<'py>> {
        let (q, v, tau) = (to_vec(&q), to_vec(&v), to_vec(&tau_measured));
        let mut cell = self.cell.lock().unwrap_or_else(PoisonError::into_inner);
        let r = cell
            .with_dependent_mut(|_, observer| observer.update(&q, &v, &tau).map(<[f64]>::to_vec))
            .map_err(dynamics_error)?;
        Ok(PyArray1::from_vec(py, r))
    }

    /// Starts over at (q, v), assumed free of contact.
    fn reset(&self, q: Vector<'_>, v: Vector<'_>) -> PyResult<()> {
        let (q, v) = (to_vec(&q), to_vec(&v));
        let mut cell = self.cell.lock().unwrap_or_else(PoisonError::into_inner);
        cell.with_dependent_mut(|_, observer| observer.reset(&q, &v))
            .map_err(dynamics_error)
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

// ---------------------------------------------------------------------------------------------------------
// Interaction handling

/// The interaction handler of thesis ch. 5: the behaviour state machine (Fig. 5.1) over the estimates.
/// Thread-safe (calls are serialised).
#[pyclass(frozen, module = "contactid._core", name = "Handler")]
pub struct PyHandler {
    cell: Mutex<Handler>,
}

fn intent_arg(intent: &str) -> PyResult<Intent> {
    match intent {
        "accidental" => Ok(Intent::Accidental),
        "intentional" => Ok(Intent::Intentional),
        other => Err(PyValueError::new_err(format!(
            "intent '{other}': expected 'accidental' or 'intentional'"
        ))),
    }
}

fn nature_arg(nature: Option<&str>) -> PyResult<Option<Nature>> {
    match nature {
        None => Ok(None),
        Some("soft") => Ok(Some(Nature::Soft)),
        Some("hard") => Ok(Some(Nature::Hard)),
        Some(other) => Err(PyValueError::new_err(format!(
            "nature '{other}': expected 'soft', 'hard' or None"
        ))),
    }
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

// ---------------------------------------------------------------------------------------------------------
// Simulation and evaluation

self_cell::self_cell!(
    /// An `Arc<RobotModel>` and the seeded `Simulator` borrowing it.
    struct SimulatorCell {
        owner: Arc<RobotModel>,
        #[covariant]
        dependent: Simulator,
    }
);

/// The core's seeded contact simulator (the one the estimator's tests and `evaluate` use).
#[pyclass(frozen, module = "contactid._core", name = "Simulator")]
pub struct PySimulator {
    robot: Py<PyRobot>,
    cell: Mutex<SimulatorCell>,
}

/// A simulated contact, world frame.
#[pyclass(frozen, module = "contactid._core", name = "SimulatedContact")]
pub struct PySimulatedContact {
    inner: Contact,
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
        q: Vector<'_>,
        k: usize,
        force: f64,
        direction: &str,
        friction: f64,
    ) -> PyResult<PySimulatedContact> {
        let robot = self.robot.get();
        let k = robot.link_index(k)?;
        robot.kinematics(&q)?; // q: n finite values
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
        let q = to_vec(&q);
        self.with(|sim| sim.contact(&q, k, force, direction))
            .map(|inner| PySimulatedContact { inner })
            .ok_or_else(|| PyValueError::new_err(format!("link {k} has no surface")))
    }

    /// τ = J_kᵀ F at q for `contact`, shape (n,).
    fn torques<'py>(
        &self,
        py: Python<'py>,
        q: Vector<'py>,
        contact: &PySimulatedContact,
    ) -> PyResult<Out1<'py>> {
        self.robot.get().kinematics(&q)?; // q: n finite values
        let q = to_vec(&q);
        let tau = self.with(|sim| sim.torques(&q, &contact.inner));
        Ok(PyArray1::from_vec(py, tau))
    }

    /// A copy of `tau` with independent N(0, σ_i²) noise added to each entry (σ: n values).
    fn add_noise<'py>(
        &self,
        py: Python<'py>,
        tau: Vector<'py>,
        sigma: Vector<'py>,
    ) -> PyResult<Out1<'py>> {
        let (mut tau, sigma) = (to_vec(&tau), to_vec(&sigma));
        let n = self.robot.get().n();
        if tau.len() != n || sigma.len() != n {
            return Err(PyValueError::new_err(format!(
                "tau has {} and sigma {} entries: both need {n}",
                tau.len(),
                sigma.len()
            )));
        }
        if !sigma.iter().all(|s| s.is_finite() && *s >= 0.0) {
            return Err(PyValueError::new_err("sigma must be finite and ≥ 0"));
        }
        self.with(|sim| sim.add_noise(&mut tau, &sigma));
        Ok(PyArray1::from_vec(py, tau))
    }
}

impl PySimulator {
    fn with<T>(&self, f: impl FnOnce(&mut Simulator<'_>) -> T) -> T {
        let mut cell = self.cell.lock().unwrap_or_else(PoisonError::into_inner);
        cell.with_dependent_mut(|_, sim| f(sim))
    }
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

/// The thesis's accuracy protocol (Tables 4.12–4.15) on simulated contacts: see the stub.
#[pyfunction]
#[pyo3(signature = (robot, truth=None, *, cases=1000, links=vec![3, 4, 5, 6, 7], families=vec!["random".to_string(), "normal".to_string(), "through-axis".to_string(), "stretched".to_string()], methods=vec!["conventional".to_string(), "enhanced".to_string()], noise=true, torque_sigma=None, force=100.0, friction=0.6, seed=1))]
#[expect(
    clippy::too_many_arguments,
    reason = "keyword arguments of one Python function"
)]
fn evaluate<'py>(
    py: Python<'py>,
    robot: &PyRobot,
    truth: Option<&PyRobot>,
    cases: usize,
    links: Vec<usize>,
    families: Vec<String>,
    methods: Vec<String>,
    noise: bool,
    torque_sigma: Option<Vector<'py>>,
    force: f64,
    friction: f64,
    seed: u64,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let model = &robot.model;
    let truth = truth.map_or(model, |t| &t.model);
    let n = model.n_joints();
    let sigma = match torque_sigma {
        Some(s) => to_vec(&s),
        None if n == contact_core::IIWA_TORQUE_SIGMA.len() => {
            contact_core::IIWA_TORQUE_SIGMA.to_vec()
        }
        None => {
            return Err(PyValueError::new_err(format!(
                "torque_sigma is required for a robot with {n} joints"
            )));
        }
    };
    let methods = methods
        .iter()
        .map(|m| m.parse::<Method>())
        .collect::<Result<Vec<_>, _>>()
        .map_err(PyValueError::new_err)?;
    if links.is_empty() || !(force.is_finite() && force > 0.0) {
        return Err(PyValueError::new_err(
            "links must not be empty and force must be finite and > 0",
        ));
    }
    let families = families
        .iter()
        .map(|f| f.parse::<Family>())
        .collect::<Result<Vec<_>, _>>()
        .map_err(PyValueError::new_err)?;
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
        torque_sigma: sigma,
        friction,
        ..Config::default()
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

// ---------------------------------------------------------------------------------------------------------
// Soft/Hard classification

fn nature_error(e: NatureError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A (W, n) window of torques as the time-major slice the core reads.
fn window_arg(window: &Matrix<'_>) -> Vec<f64> {
    window.as_array().iter().copied().collect()
}

/// The Soft/Hard network on each contact (thesis §5.2.3): it collects the window of external torques from
/// the first sample a torque reaches its detection threshold and classifies it, holding the verdict until
/// the torques have stayed under their thresholds for `release` samples. Thread-safe (calls are
/// serialised).
#[pyclass(frozen, module = "contactid._core", name = "NatureClassifier")]
pub struct PyNatureClassifier {
    cell: Mutex<NatureClassifier>,
}

#[pymethods]
impl PyNatureClassifier {
    /// The network in `path` (the text form of `contact_core::handling::nature`), detecting at
    /// `detection_sigmas` · `torque_sigma` (default Table 4.8, 4σ).
    #[new]
    #[pyo3(signature = (path, *, torque_sigma=None, detection_sigmas=4.0, release=50))]
    fn new(
        path: PathBuf,
        torque_sigma: Option<Vector<'_>>,
        detection_sigmas: f64,
        release: usize,
    ) -> PyResult<Self> {
        let network = NatureNetwork::from_file(&path).map_err(|e| match e {
            NatureError::Io(what) if !path.is_file() => PyFileNotFoundError::new_err(what),
            e => nature_error(e),
        })?;
        let config = Config {
            torque_sigma: torque_sigma.map_or_else(|| IIWA_TORQUE_SIGMA.to_vec(), |s| to_vec(&s)),
            detection_sigmas,
            ..Config::default()
        };
        let classifier = NatureClassifier::new(network, &config.detection_thresholds(), release)
            .map_err(nature_error)?;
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
    fn update(&self, tau_ext: Vector<'_>) -> PyResult<Option<&'static str>> {
        let tau = to_vec(&tau_ext);
        let mut classifier = self.cell.lock().unwrap_or_else(PoisonError::into_inner);
        let nature = classifier.update(&tau).map_err(nature_error)?;
        Ok(nature.map(Nature::as_str))
    }

    /// P(hard) of a (window, n) array of torques taken from a contact's onset.
    fn probability_hard(&self, window: Matrix<'_>) -> PyResult<f64> {
        let samples = window_arg(&window);
        let classifier = self.cell.lock().unwrap_or_else(PoisonError::into_inner);
        let network = classifier.network();
        if window.as_array().ncols() != network.joints() {
            return Err(nature_error(NatureError::Joints {
                got: window.as_array().ncols(),
                expected: network.joints(),
            }));
        }
        network
            .probability_hard(&samples, &mut NatureWorkspace::default())
            .map_err(nature_error)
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
fn nature_input<'py>(py: Python<'py>, window: Matrix<'py>) -> PyResult<Out2<'py>> {
    let (w, n) = window.as_array().dim();
    if n == 0 || w == 0 {
        return Err(PyValueError::new_err(
            "the window must have samples and joints",
        ));
    }
    let samples = window_arg(&window);
    let mut input = vec![0.0; (n + 1) * w];
    contact_core::handling::nature::network_input(&samples, n, &mut input).map_err(nature_error)?;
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
fn simulate_nature_episodes<'py>(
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

// ---------------------------------------------------------------------------------------------------------

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyRobot>()?;
    m.add_class::<PyEstimator>()?;
    m.add_class::<PyEstimate>()?;
    m.add_class::<PyCandidate>()?;
    m.add_class::<PyHypothesis>()?;
    m.add_class::<PySimulator>()?;
    m.add_class::<PyMomentumObserver>()?;
    m.add_class::<PyHandler>()?;
    m.add_class::<PySimulatedContact>()?;
    m.add_class::<PyNatureClassifier>()?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(nature_input, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_nature_episodes, m)?)?;
    m.add(
        "IIWA_TORQUE_SIGMA",
        contact_core::IIWA_TORQUE_SIGMA.to_vec(),
    )?;
    m.add("MAX_CANDIDATES", contact_core::MAX_CANDIDATES)?;
    m.add("MAX_JOINTS", contact_core::model::MAX_JOINTS)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
