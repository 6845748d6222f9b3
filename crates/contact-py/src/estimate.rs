//! The `Estimate` class: an owned copy of one call's estimate.

use contact_core::handling::Sensed;
use contact_core::{Kind, Kinematics, RobotModel};
use nalgebra::Point3;
use pyo3::prelude::*;

use crate::candidate::{Member, PyCandidate};
use crate::convert::{ArrayArg, Out1, finite3, point3, vector3};
use crate::hypothesis::PyHypothesis;
use crate::set_member::PySetMember;

/// The result of one `Estimator.estimate` call: an owned copy of the used part of the core's fixed-capacity
/// estimate, with the faces of a surface region already in world coordinates.
#[pyclass(frozen, module = "contactid._core", name = "Estimate")]
pub struct PyEstimate {
    pub(crate) kind: Kind,
    pub(crate) selected: Option<contact_core::Candidate>,
    pub(crate) held: Option<contact_core::Candidate>,
    pub(crate) members: Vec<Member>,
    pub(crate) k_range: Option<(usize, usize)>,
    pub(crate) rank_deficiency: Option<usize>,
    pub(crate) dropped: usize,
    pub(crate) truncated: bool,
    pub(crate) least_force: Option<f64>,
    pub(crate) hypotheses: Vec<contact_core::Hypothesis>,
    pub(crate) tracked_set: Vec<contact_core::SetMember>,
    pub(crate) searched: bool,
    /// What the interaction handler reads of the estimate (the core's reading, taken with the snapshot).
    pub(crate) sensed: Sensed,
}

impl PyEstimate {
    pub(crate) fn new(e: &contact_core::Estimate, model: &RobotModel, kin: &Kinematics) -> Self {
        let points = e.candidates().iter().map(|&c| Member::Point(Box::new(c)));
        let segments = e.segments().iter().map(|&s| Member::Segment(s));
        let faces = e.faces().iter().filter_map(|&f| {
            let surface = model.surface(f.link)?;
            let pose = kin.link_pose(f.link);
            let faces: Vec<usize> = f.faces(surface).collect();
            let vertices = f.triangles(surface, pose).flatten().collect();
            Some(Member::Face(f, faces, vertices))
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
            tracked_set: e.tracked_set().to_vec(),
            searched: e.searched(),
        }
    }

    pub(crate) fn point_candidates(&self) -> impl Iterator<Item = &contact_core::Candidate> {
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
    /// Whether this call ran the single-sample search (with tracking, a contact the tracker explains is
    /// followed by the tracker alone between searches: the candidates are then the tracked contact and the
    /// last search's candidates refitted at this call's torques).
    #[getter]
    fn searched(&self) -> bool {
        self.searched
    }
    /// The contact tracker's hypotheses, most probable first (their probabilities sum to 1).
    #[getter]
    fn hypotheses(&self) -> Vec<PyHypothesis> {
        self.hypotheses.iter().map(|&h| PyHypothesis(h)).collect()
    }
    /// The tracked set, most probable first: the faces that explain every call since the contact's onset
    /// within the χ² test at 99.9 %, with one point fixed on the link and one force fixed in the link frame;
    /// empty until the tracker's first round of it ends, and with tracking off.
    #[getter]
    fn tracked_set(&self) -> Vec<PySetMember> {
        self.tracked_set.iter().map(|&m| PySetMember(m)).collect()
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
    fn nearest_to(&self, p: ArrayArg<'_>) -> PyResult<Option<PyCandidate>> {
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
