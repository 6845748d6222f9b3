//! The `Candidate` class: a point hypothesis, a solution-set segment or a face of a surface region.

use contact_core::{FaceMember, Segment};
use nalgebra::{Point3, Vector3};
use pyo3::prelude::*;

use crate::convert::{Out1, Out2, matrix, rows_array, vector3};

/// What one Python `Candidate` stands for: a point hypothesis, a solution-set segment, or a face of a surface
/// region — a patch of faces in the enhanced method's set on a fine mesh — with its faces and their
/// world-frame vertices (three per face, the representative face's first), which the core does not store.
#[derive(Clone)]
pub(crate) enum Member {
    /// Boxed: its covariance makes it three times the size of the others.
    Point(Box<contact_core::Candidate>),
    Segment(Segment),
    Face(FaceMember, Vec<usize>, Vec<Point3<f64>>),
}

/// One feasible contact hypothesis, world frame: a point, a segment of a solution set, or a face of a
/// surface region.
#[pyclass(frozen, module = "contactid._core", name = "Candidate")]
pub struct PyCandidate {
    pub(crate) member: Member,
}

impl PyCandidate {
    pub(crate) fn point(inner: contact_core::Candidate) -> Self {
        Self {
            member: Member::Point(Box::new(inner)),
        }
    }

    pub(crate) fn points(&self) -> Vec<Point3<f64>> {
        match &self.member {
            Member::Point(c) => vec![c.point],
            Member::Segment(s) => vec![s.a, s.b],
            Member::Face(_, _, vertices) => vertices.clone(),
        }
    }

    pub(crate) fn forces(&self) -> Vec<Vector3<f64>> {
        match &self.member {
            Member::Point(c) => vec![c.force],
            Member::Segment(s) => vec![s.force_a, s.force_b],
            Member::Face(f, ..) => vec![f.force],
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
            Member::Face(f, ..) => f.link,
        }
    }
    /// Application point p [m], shape (3,): the point, a segment's centre, a face's admitted point (where
    /// its force was fitted: its representative face's centroid, or where the set is narrower than the face,
    /// the face's best point).
    #[getter]
    #[pyo3(name = "point")]
    fn py_point<'py>(&self, py: Python<'py>) -> Out1<'py> {
        if let Member::Face(f, ..) = &self.member {
            return vector3(py, &f.point.coords);
        }
        let points = self.points();
        let centre = points.iter().map(|p| p.coords).sum::<Vector3<f64>>() / points.len() as f64;
        vector3(py, &centre)
    }
    /// Application points [m]: (1, 3) for a point, (2, 3) for a segment's ends, (3m, 3) for the vertices of a
    /// face member's m faces (m = 1 but on fine meshes, whose sets are grown in patches of faces; see `faces`).
    #[getter]
    #[pyo3(name = "points")]
    fn py_points<'py>(&self, py: Python<'py>) -> Out2<'py> {
        rows_array(py, self.points().iter().map(|p| p.coords.into()))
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
        rows_array(py, self.forces().iter().map(|f| (*f).into()))
    }
    /// The surface triangles the member covers: the one holding a point or a segment, a face member's face,
    /// or the faces of its patch, the representative (`face`) first.
    #[getter]
    fn faces(&self) -> Vec<usize> {
        match &self.member {
            Member::Point(c) => vec![c.face],
            Member::Segment(s) => vec![s.face],
            Member::Face(_, faces, _) => faces.clone(),
        }
    }
    /// Index of the surface triangle holding the point (for a patch of faces, its representative, at whose
    /// centroid the force was fitted).
    #[getter]
    fn face(&self) -> usize {
        match &self.member {
            Member::Point(c) => c.face,
            Member::Segment(s) => s.face,
            Member::Face(f, ..) => f.face,
        }
    }
    /// Σ_i (τ_i − [J_kᵀF]_i)² / σ_i² (over all n joints for a point, the first k for a face); None for a
    /// segment, whose force varies along it.
    #[getter]
    fn residual(&self) -> Option<f64> {
        match &self.member {
            Member::Point(c) => Some(c.residual),
            Member::Segment(_) => None,
            Member::Face(f, ..) => Some(f.residual),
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
            Member::Face(f, ..) => f.probability,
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
