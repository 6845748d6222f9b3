//! The `Robot` class: an immutable robot model shared by the estimators built on it.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::Arc;

use contact_core::model::{LinkSurface, MeshSource};
use contact_core::sim::Contact;
use contact_core::{Dynamics, JointMatrix, Kinematics, ModelOptions, RobotModel};
use nalgebra::Point3;
use numpy::ndarray::{Array2, Array3};
use numpy::{PyArray1, PyArray2, PyArray3};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::convert::{
    ArrayArg, Out1, Out2, finite3, joint_values, matrix, point3, rows_array, vector3,
};
use crate::errors::py_error;

/// An immutable robot model: an n-dof revolute serial chain with one triangle-mesh surface per link.
#[pyclass(frozen, module = "contactid._core", name = "Robot")]
pub struct PyRobot {
    pub(crate) model: Arc<RobotModel>,
}

impl PyRobot {
    pub(crate) fn n(&self) -> usize {
        self.model.n_joints()
    }

    /// Validates q (length n, finite; kinematics is defined outside the limits too) and runs forward
    /// kinematics at it.
    pub(crate) fn kinematics(&self, q: &ArrayArg<'_>) -> PyResult<Kinematics> {
        let q = self.configuration(q)?;
        let mut kin = Kinematics::new(&self.model);
        kin.update(&self.model, &q);
        Ok(kin)
    }

    /// q as n finite values (kinematics is defined outside the limits too).
    pub(crate) fn configuration(&self, q: &ArrayArg<'_>) -> PyResult<Vec<f64>> {
        let q = self.joints("q", q)?;
        self.model
            .check_configuration(&q, f64::INFINITY)
            .map_err(py_error)?;
        Ok(q)
    }

    /// One value per joint of this robot, from the argument `name`.
    pub(crate) fn joints(&self, name: &str, value: &ArrayArg<'_>) -> PyResult<Vec<f64>> {
        joint_values(name, value, self.n())
    }

    /// Checks a 1-based link index.
    pub(crate) fn link_index(&self, k: usize) -> PyResult<usize> {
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
    pub(crate) fn joint_matrix<'py>(&self, py: Python<'py>, m: &JointMatrix) -> Out2<'py> {
        let n = self.n();
        PyArray2::from_owned_array(py, Array2::from_shape_fn((n, n), |(i, j)| m[(i, j)]))
    }

    pub(crate) fn surface(&self, k: usize) -> PyResult<Option<&LinkSurface>> {
        Ok(self.model.surface(self.link_index(k)?))
    }

    /// A bundled iiwa URDF: from the installed package's `data/iiwa` (the wheel carries the model), else from
    /// the checkout's `assets/iiwa` this extension was built in.
    pub(crate) fn bundled(py: Python<'_>, urdf: &str) -> PyResult<Self> {
        let path = bundled_iiwa_file(py, urdf)?;
        let model = py
            .detach(|| RobotModel::from_urdf(&path, &ModelOptions::default()))
            .map_err(py_error)?;
        Ok(Self {
            model: Arc::new(model),
        })
    }
}

/// A file of the iiwa data shipped in the package (the checkout's `assets/iiwa` when run from source).
pub(crate) fn bundled_iiwa_file(py: Python<'_>, name: &str) -> PyResult<PathBuf> {
    let package: PathBuf = py.import("contactid")?.getattr("__file__")?.extract()?;
    Ok(package
        .parent()
        .map(|dir| dir.join("data").join("iiwa").join(name))
        .filter(|p| p.is_file())
        .unwrap_or_else(|| contact_core::assets::dir().join("iiwa").join(name)))
}

#[pymethods]
impl PyRobot {
    /// Loads a URDF; relative mesh paths resolve against its folder, `package://NAME/…` through
    /// `package_paths`, `ROS_PACKAGE_PATH`, then beside the URDF; the tip defaults to the arm's end.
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
            .map_err(py_error)?;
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
        q: ArrayArg<'py>,
    ) -> PyResult<(Out2<'py>, Out2<'py>)> {
        let kin = self.kinematics(&q)?;
        let n = self.n();
        let origins = rows_array(py, (1..=n).map(|i| kin.joint_origin(i).coords.into()));
        let axes = rows_array(py, (1..=n).map(|i| kin.joint_axis(i).into()));
        Ok((origins, axes))
    }

    /// (4, 4) homogeneous world pose of link k (1-based) at q.
    fn link_pose<'py>(&self, py: Python<'py>, q: ArrayArg<'py>, k: usize) -> PyResult<Out2<'py>> {
        let k = self.link_index(k)?;
        let kin = self.kinematics(&q)?;
        Ok(matrix(py, &kin.link_pose(k).to_homogeneous()))
    }

    /// (3, n) point Jacobian J_k(q, p) (1.13) of world point p on link k: columns e_i × (p − p_i) for
    /// i ≤ k, zeros after.
    fn point_jacobian<'py>(
        &self,
        py: Python<'py>,
        q: ArrayArg<'py>,
        k: usize,
        p: ArrayArg<'py>,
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
            .map_err(py_error)?;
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
        q: ArrayArg<'py>,
        v: ArrayArg<'py>,
        a: ArrayArg<'py>,
    ) -> PyResult<Out1<'py>> {
        let (q, v, a) = (
            self.joints("q", &q)?,
            self.joints("v", &v)?,
            self.joints("a", &a)?,
        );
        let mut tau = vec![0.0; self.n()];
        Dynamics::new(&self.model)
            .inverse_dynamics(&self.model, &q, &v, &a, &mut tau)
            .map_err(py_error)?;
        Ok(PyArray1::from_vec(py, tau))
    }

    /// Gravity torques g(q), (n,).
    fn gravity<'py>(&self, py: Python<'py>, q: ArrayArg<'py>) -> PyResult<Out1<'py>> {
        let mut tau = vec![0.0; self.n()];
        Dynamics::new(&self.model)
            .gravity(&self.model, &self.joints("q", &q)?, &mut tau)
            .map_err(py_error)?;
        Ok(PyArray1::from_vec(py, tau))
    }

    /// Joint-space mass matrix M(q) (CRBA), (n, n).
    fn mass_matrix<'py>(&self, py: Python<'py>, q: ArrayArg<'py>) -> PyResult<Out2<'py>> {
        let m = Dynamics::new(&self.model)
            .mass_matrix(&self.model, &self.joints("q", &q)?)
            .map_err(py_error)?;
        Ok(self.joint_matrix(py, &m))
    }

    /// Coriolis matrix C(q, v) of the Christoffel symbols (C v: Coriolis and centrifugal torques;
    /// Ṁ = C + Cᵀ), (n, n).
    fn coriolis<'py>(
        &self,
        py: Python<'py>,
        q: ArrayArg<'py>,
        v: ArrayArg<'py>,
    ) -> PyResult<Out2<'py>> {
        let c = Dynamics::new(&self.model)
            .coriolis_matrix(&self.model, &self.joints("q", &q)?, &self.joints("v", &v)?)
            .map_err(py_error)?;
        Ok(self.joint_matrix(py, &c))
    }

    /// Forward dynamics a = M(q)⁻¹ (τ − C(q, v) v − g(q)), (n,).
    fn forward_dynamics<'py>(
        &self,
        py: Python<'py>,
        q: ArrayArg<'py>,
        v: ArrayArg<'py>,
        tau: ArrayArg<'py>,
    ) -> PyResult<Out1<'py>> {
        let (q, v, tau) = (
            self.joints("q", &q)?,
            self.joints("v", &v)?,
            self.joints("tau", &tau)?,
        );
        let mut a = vec![0.0; self.n()];
        Dynamics::new(&self.model)
            .forward_dynamics(&self.model, &q, &v, &tau, &mut a)
            .map_err(py_error)?;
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
        q: ArrayArg<'py>,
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
        q: ArrayArg<'py>,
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
