//! What one call of the estimator returns: a fixed-capacity list of candidates, the kind of answer and the
//! selected candidate. Reused between calls, so producing it never allocates.

use nalgebra::{Isometry3, Matrix6, Point3, Vector3};

use crate::model::LinkSurface;

/// Probability from which a candidate or a tracker hypothesis counts as plausible for
/// [`Estimate::least_force`] (the candidates below it count only when none reaches it).
pub const PLAUSIBLE: f64 = 0.01;
/// Most candidates one estimate holds; further ones are counted in [`Estimate::dropped`].
pub const MAX_CANDIDATES: usize = 24;
/// Most solution-set segments one estimate holds; further ones are counted in [`Estimate::dropped`].
pub const MAX_SEGMENTS: usize = 512;
/// Most faces of surface-region sets one estimate holds; further ones are counted in [`Estimate::dropped`].
pub const MAX_FACES: usize = 2048;
/// Hypotheses the contact tracker keeps (`Config::tracking`).
pub const MAX_HYPOTHESES: usize = 16;
/// Most faces of the tracked set one estimate holds ([`Estimate::tracked_set`]), the most probable kept;
/// further ones are counted in [`Estimate::tracked_set_dropped`]. A still push on link 3 leaves a curve of some 50
/// faces; more would grow the estimate that every call fills past what threads' stacks hold.
pub const MAX_SET_MEMBERS: usize = 256;

/// The kind of answer the torques allow (thesis §4.3.1 "Resume of singular cases").
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// All torques under their detection threshold (1.12).
    NoContact,
    /// Exactly one feasible (F, p).
    Unique,
    /// Several isolated feasible (F, p): the action line pierces the surface more than once inside the cone,
    /// or several links of the k-range are feasible.
    Multiple,
    /// The action line is known (rank deficiency d = 1) but no feasible surface point lies on it; the
    /// candidates, if any, are the feasible points nearest to it and flagged approximate (Fig. 4.12c).
    NoIntersection,
    /// d = 2 (§4.3.1): the feasible (F, p) form a pencil of action lines in one plane; the set is
    /// [`Estimate::segments`] (plane ∩ surface, clipped to the friction cones), the force varying along each.
    PlanePencil,
    /// d = 3 (4.24)–(4.25): the feasible points lie in one plane and the force at each is not unique; each
    /// segment carries the range of forces its cone admits.
    AmbiguousForce,
    /// An exactly singular family with no line or plane of solutions (the stretched iiwa, q2 = q4 = q6 = 0:
    /// axes 1, 3, 5, 7 on one line; k = 4 on an arm without a shoulder point): the exact solutions are
    /// curves on the surface, reported as the faces near them where a force inside the friction cone
    /// explains the torques within the noise, [`Estimate::faces`].
    SurfaceRegion,
    /// d ≥ 4 (contact on links 1–2), or a singular case on an arm whose first three axes do not meet: the
    /// torques cannot place the contact. [`Estimate::k_range`] lists the candidate links.
    Unidentifiable,
}

impl Kind {
    /// The kind's snake_case name (`"plane_pencil"`), for output and logs.
    pub fn as_str(self) -> &'static str {
        match self {
            Kind::NoContact => "no_contact",
            Kind::Unique => "unique",
            Kind::Multiple => "multiple",
            Kind::NoIntersection => "no_intersection",
            Kind::PlanePencil => "plane_pencil",
            Kind::AmbiguousForce => "ambiguous_force",
            Kind::SurfaceRegion => "surface_region",
            Kind::Unidentifiable => "unidentifiable",
        }
    }

    /// Whether one sample's selected candidate carries *the* force of its contact: an isolated solution
    /// (unique, one of several, or the feasible point nearest a line that missed the surface). On a
    /// solution set (pencil, planar force range, surface region) the force varies along the set, so the
    /// selected member's is one of many, and no contact is known where the torques cannot place one.
    pub fn determines_force(self) -> bool {
        match self {
            Kind::Unique | Kind::Multiple | Kind::NoIntersection => true,
            Kind::NoContact
            | Kind::PlanePencil
            | Kind::AmbiguousForce
            | Kind::SurfaceRegion
            | Kind::Unidentifiable => false,
        }
    }
}

/// Which computation produced a candidate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Origin {
    /// Action line ∩ mesh (Algorithm 9).
    Conventional,
    /// Constrained Gauss–Newton on the face plane (Algorithm 13).
    Enhanced,
    /// Algorithm 13 started from the contact that history predicts, with a weak prior on it (Hypothesis 8):
    /// the member of the solution set nearest to the prediction.
    History,
    /// A face centre fitted by Approach 1 (Algorithm 14).
    Approach1,
    /// The member of a solution set chosen by Hypotheses 6–7: the segment centre whose force is closest to
    /// the surface normal.
    SolutionSet,
    /// The constrained fit on the link surface (Algorithm 13 walked across faces, with the force prior where
    /// the torques leave the force free) from a face of the thick set that no other hypothesis explains.
    SurfaceFit,
    /// A candidate of the last single-sample search, its force refitted at this call's torques: on a call the
    /// tracker answers alone (`Config::search_every`), after the tracked contact.
    LastSearch,
}

impl Origin {
    /// The origin's snake_case name (`"solution_set"`), for output and logs.
    pub fn as_str(self) -> &'static str {
        match self {
            Origin::Conventional => "conventional",
            Origin::Enhanced => "enhanced",
            Origin::History => "history",
            Origin::SolutionSet => "solution_set",
            Origin::Approach1 => "approach1",
            Origin::SurfaceFit => "surface_fit",
            Origin::LastSearch => "last_search",
        }
    }
}

/// One feasible contact hypothesis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    /// Link index k, 1..=n (the thesis's k).
    pub link: usize,
    /// Application point p in the world frame \[m\].
    pub point: Point3<f64>,
    /// Force F in the world frame \[N\], pushing into the link.
    pub force: Vector3<f64>,
    /// Face of the link surface holding p.
    pub face: usize,
    /// Σ_τ⁻²-weighted squared torque residual over all n joints: Σ_i (τ_i − \[J_kᵀF\]_i)² / σ_i².
    pub residual: f64,
    /// Covariance of (F, p) [N, m], 6×6, where the linearisation defines one: (4.32)+(4.34) for the
    /// conventional method, (4.42) for the enhanced one.
    pub covariance: Option<Matrix6<f64>>,
    /// Which computation produced the candidate.
    pub origin: Origin,
    /// The action line met no feasible surface point; this is the feasible point nearest to it (Fig. 4.12c).
    pub approximate: bool,
    /// Posterior probability that the contact lies within about 1 cm of this point (on this link), given the
    /// torques and, with history, the calls before: the candidates of one estimate sum to at most 1 (less
    /// when hypotheses beyond [`MAX_CANDIDATES`] were dropped).
    pub probability: f64,
}

/// A hypothesis of the contact tracker (`Config::tracking`): a contact that has held its point on its link
/// since it was born, with the force and point that every call since explain best together.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hypothesis {
    /// Link index k, 1..=n.
    pub link: usize,
    /// Face of link k's surface holding `point`.
    pub face: usize,
    /// World frame \[m\].
    pub point: Point3<f64>,
    /// World frame \[N\].
    pub force: Vector3<f64>,
    /// Covariance of (F, p) \[N, m\], world frame, given every call since the hypothesis was born.
    pub covariance: Matrix6<f64>,
    /// Posterior probability of the hypothesis among the tracker's (they sum to 1).
    pub probability: f64,
    /// Calls since the hypothesis was born (the contact's onset, or the call whose torques first asked
    /// for this point).
    pub age: usize,
}

/// A face of the tracked set ([`Estimate::tracked_set`]): the calls summed since the contact's onset, with
/// one point fixed on the link and one force fixed in the link frame, are explained at a point of this face
/// within the χ² test of the set (`estimator/tracked_set`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SetMember {
    /// Link index k, 1..=n.
    pub link: usize,
    /// Face of link k's surface.
    pub face: usize,
    /// The face's point that explains the summed calls best, world frame \[m\].
    pub point: Point3<f64>,
    /// The force inside the friction cone that explains them best there, world frame \[N\].
    pub force: Vector3<f64>,
    /// The test's statistic: the summed penalised residual there less the least over the set's links.
    pub statistic: f64,
    /// Posterior mass of the face among the members (they sum to 1, less the mass of those dropped).
    pub probability: f64,
}

pub(crate) const EMPTY_MEMBER: SetMember = SetMember {
    link: 0,
    face: 0,
    point: Point3::new(0.0, 0.0, 0.0),
    force: Vector3::new(0.0, 0.0, 0.0),
    statistic: 0.0,
    probability: 0.0,
};

/// The contact an application acts on ([`Estimate::reported`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reported {
    /// Link index k, 1..=n.
    pub link: usize,
    /// Face of link k's surface holding `point`.
    pub face: usize,
    /// World frame \[m\].
    pub point: Point3<f64>,
    /// World frame \[N\].
    pub force: Vector3<f64>,
    /// The hypothesis's or the candidate's posterior probability ([`Hypothesis::probability`],
    /// [`Candidate::probability`]).
    pub probability: f64,
    /// The tracked contact (else the single sample's selection).
    pub tracked: bool,
}

pub(crate) const EMPTY_HYPOTHESIS: Hypothesis = Hypothesis {
    link: 0,
    face: 0,
    point: Point3::new(0.0, 0.0, 0.0),
    force: Vector3::new(0.0, 0.0, 0.0),
    covariance: Matrix6::from_array_storage(nalgebra::ArrayStorage([[0.0; 6]; 6])),
    probability: 0.0,
    age: 0,
};

/// A piece of a solution set on one face: the points a → b, with the force at each end (pencil, d = 2:
/// the force of the pencil line through that point) or, for d = 3, the two extreme forces the friction
/// cone admits at the segment's centre (capped at 10 kN where the range is unbounded).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    /// Link index k, 1..=n.
    pub link: usize,
    /// Face of link k's surface the segment lies on.
    pub face: usize,
    /// Start point a, world frame \[m\].
    pub a: Point3<f64>,
    /// End point b, world frame \[m\].
    pub b: Point3<f64>,
    /// World frame \[N\]: the force at a (d = 2), one extreme force at the centre (d = 3), or the force at
    /// the centre (d = 1: the noise band of an action line that missed the surface).
    pub force_a: Vector3<f64>,
    /// World frame \[N\]: the force at b (d = 2), the other extreme force at the centre (d = 3), or
    /// `force_a` (d = 1).
    pub force_b: Vector3<f64>,
    /// 2 for a pencil, 3 for a plane of ambiguous forces (1 for the noise band of a missed action line).
    pub rank_deficiency: usize,
}

/// A face of the reported set: it holds a point whose best force inside the friction cone explains the
/// torques within the noise (the χ² test at 99.9 %); `force` is that force, `residual` its
/// Σ_τ⁻²-weighted residual. The enhanced method reports every such face of the k-range (the χ²-thick set)
/// with its `probability`, the posterior mass of the face; the published methods report the faces of a
/// surface-region set ([`Kind::SurfaceRegion`]) with probability 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FaceMember {
    /// Link index k, 1..=n.
    pub link: usize,
    /// Face of link k's surface: for a patch, its representative, at whose centroid the force was fitted.
    pub face: usize,
    /// The patch of link k's surface the member stands for (the enhanced method's χ²-thick set, grown patch
    /// by patch: [`LinkSurface::patch_faces`](crate::LinkSurface::patch_faces)); `None` for the face alone
    /// (a published method's surface region). On a surface of at most 2048 faces a patch is one face.
    pub patch: Option<usize>,
    /// The point of the face that admitted it, world frame \[m\]: the centroid, or where the centroid lies
    /// off a set narrower than the face, the face's best point.
    pub point: Point3<f64>,
    /// The best force inside the friction cone at that point, world frame \[N\].
    pub force: Vector3<f64>,
    /// Σ_τ⁻²-weighted squared torque residual of that force, as [`Candidate::residual`].
    pub residual: f64,
    /// Posterior mass of the face (enhanced method); 0 for a published method's surface region.
    pub probability: f64,
}

impl FaceMember {
    /// The faces of link k's `surface` the member covers: its patch's, or its face alone.
    pub fn faces<'s>(&self, surface: &'s LinkSurface) -> impl Iterator<Item = usize> + 's {
        let patch = self.patch.map_or(&[][..], |p| surface.patch_faces(p));
        let alone = self.patch.is_none().then_some(self.face);
        patch.iter().map(|&f| f as usize).chain(alone)
    }

    /// The vertices of those faces, each face's three, moved by `pose` (link k's, for world coordinates).
    pub fn triangles<'s>(
        &self,
        surface: &'s LinkSurface,
        pose: &Isometry3<f64>,
    ) -> impl Iterator<Item = [Point3<f64>; 3]> + 's {
        let pose = *pose;
        self.faces(surface)
            .map(move |f| surface.vertices(f).map(|v| pose * v))
    }
}

const EMPTY_FACE: FaceMember = FaceMember {
    link: 0,
    face: 0,
    patch: None,
    point: Point3::new(0.0, 0.0, 0.0),
    force: Vector3::new(0.0, 0.0, 0.0),
    residual: 0.0,
    probability: 0.0,
};

const EMPTY_SEGMENT: Segment = Segment {
    link: 0,
    face: 0,
    a: Point3::new(0.0, 0.0, 0.0),
    b: Point3::new(0.0, 0.0, 0.0),
    force_a: Vector3::new(0.0, 0.0, 0.0),
    force_b: Vector3::new(0.0, 0.0, 0.0),
    rank_deficiency: 0,
};

/// Result of [`crate::Estimator::estimate`].
#[derive(Clone)]
pub struct Estimate {
    pub(crate) kind: Kind,
    pub(crate) k_range: Option<(usize, usize)>,
    pub(crate) rank_deficiency: Option<usize>,
    pub(crate) candidates: [Candidate; MAX_CANDIDATES],
    pub(crate) len: usize,
    pub(crate) segments: [Segment; MAX_SEGMENTS],
    pub(crate) n_segments: usize,
    /// On the heap, allocated once with the estimate: 2048 members of 96 bytes would make an estimator too
    /// large for a thread's stack where it is built (`estimate_batch` builds one per task).
    pub(crate) faces: Box<[FaceMember; MAX_FACES]>,
    pub(crate) n_faces: usize,
    pub(crate) dropped: usize,
    pub(crate) truncated: bool,
    pub(crate) selected: Option<usize>,
    pub(crate) held: Option<Candidate>,
    pub(crate) hypotheses: [Hypothesis; MAX_HYPOTHESES],
    pub(crate) n_hypotheses: usize,
    pub(crate) tracked_set: [SetMember; MAX_SET_MEMBERS],
    pub(crate) n_tracked_set: usize,
    pub(crate) tracked_set_dropped: usize,
    /// ln p(τ | one contact somewhere on the k-range's links), uniform prior by area, up to the constant
    /// every likelihood of the call shares (the enhanced method; −∞ for the published ones).
    pub(crate) log_evidence: f64,
    pub(crate) searched: bool,
}

const EMPTY: Candidate = Candidate {
    link: 0,
    point: Point3::new(0.0, 0.0, 0.0),
    force: Vector3::new(0.0, 0.0, 0.0),
    face: 0,
    residual: 0.0,
    covariance: None,
    origin: Origin::Conventional,
    approximate: false,
    probability: 0.0,
};

impl Default for Estimate {
    fn default() -> Self {
        Self {
            kind: Kind::NoContact,
            k_range: None,
            rank_deficiency: None,
            candidates: [EMPTY; MAX_CANDIDATES],
            len: 0,
            segments: [EMPTY_SEGMENT; MAX_SEGMENTS],
            n_segments: 0,
            faces: vec![EMPTY_FACE; MAX_FACES]
                .into_boxed_slice()
                .try_into()
                .expect("MAX_FACES members"),
            n_faces: 0,
            dropped: 0,
            truncated: false,
            selected: None,
            held: None,
            hypotheses: [EMPTY_HYPOTHESIS; MAX_HYPOTHESES],
            n_hypotheses: 0,
            tracked_set: [EMPTY_MEMBER; MAX_SET_MEMBERS],
            n_tracked_set: 0,
            tracked_set_dropped: 0,
            log_evidence: f64::NEG_INFINITY,
            searched: false,
        }
    }
}

impl std::fmt::Debug for Estimate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Estimate")
            .field("kind", &self.kind)
            .field("k_range", &self.k_range)
            .field("rank_deficiency", &self.rank_deficiency)
            .field("selected", &self.selected)
            .field("candidates", &self.candidates())
            .field("segments", &self.segments())
            .field("faces", &self.faces())
            .field("dropped", &self.dropped)
            .field("truncated", &self.truncated)
            .field("held", &self.held)
            .field("hypotheses", &self.hypotheses())
            .field("tracked_set", &self.tracked_set())
            .finish()
    }
}

impl Estimate {
    /// The kind of answer the torques allow (§4.3.1).
    pub fn kind(&self) -> Kind {
        self.kind
    }
    /// (k_min, k_max) of (4.26); `None` when no contact was detected.
    pub fn k_range(&self) -> Option<(usize, usize)> {
        self.k_range
    }
    /// Smallest rank deficiency d of D_k over the links of the k-range (§4.3.1): 1 when a link has one
    /// action line, 2–3 for the solution sets, 4 when the range ends at link 2. `None` when no contact was
    /// detected, and for Approach 1, which fits faces without classifying.
    pub fn rank_deficiency(&self) -> Option<usize> {
        self.rank_deficiency
    }
    /// The feasible contact hypotheses, at most [`MAX_CANDIDATES`]; empty without a contact.
    pub fn candidates(&self) -> &[Candidate] {
        &self.candidates[..self.len]
    }
    /// The solution set when the torques leave one (kinds `PlanePencil`, `AmbiguousForce`), as surface
    /// segments; empty otherwise.
    pub fn segments(&self) -> &[Segment] {
        &self.segments[..self.n_segments]
    }
    /// The faces of the reported set (see [`FaceMember`]).
    pub fn faces(&self) -> &[FaceMember] {
        &self.faces[..self.n_faces]
    }
    /// Candidates, segments and faces that did not fit in the fixed capacity.
    pub fn dropped(&self) -> usize {
        self.dropped
    }
    /// Whether the work budget of the call cut the thick set short: the set holds the faces nearest its
    /// best points, the probabilities are those of what was examined.
    pub fn truncated(&self) -> bool {
        self.truncated
    }
    /// The candidate the method selects: the most probable for the enhanced method, by Hypotheses 5–8 for
    /// the published ones; `None` without candidates.
    pub fn selected(&self) -> Option<&Candidate> {
        self.selected.map(|i| &self.candidates[i])
    }
    /// Algorithm 16: the earlier contact — carried over unchanged from the previous call, or with tracking the
    /// settled track as it was before the second rose, its force fixed in the world — whose torques were
    /// subtracted before this estimate's candidates were identified (its `residual` is that of both
    /// contacts together). `None` for a single contact.
    pub fn held(&self) -> Option<&Candidate> {
        self.held.as_ref()
    }
    /// The contact tracker's hypotheses (`Config::tracking`), most probable first — while a first contact is
    /// [`held`](Self::held), of the second; empty when tracking is off and without a contact.
    pub fn hypotheses(&self) -> &[Hypothesis] {
        &self.hypotheses[..self.n_hypotheses]
    }
    /// Whether this call ran the single-sample search. With tracking, a contact the tracker explains is
    /// followed by the tracker alone between searches (`Config::search_every`): the candidates are then the
    /// tracked contact (selected) and the last search's plausible candidates refitted at this call's torques
    /// ([`Origin::LastSearch`]), with no solution set of the sample (the hypotheses and the tracked set stay).
    pub fn searched(&self) -> bool {
        self.searched
    }
    /// The tracked set (`Config::tracking`): the faces that explain every call since the contact's onset
    /// within the χ² test at 99.9 %, with one point fixed on the link and one force fixed in the link frame
    /// (see [`SetMember`]), most probable first. Where the torques leave the point free along a curve
    /// (links 3–4 of the iiwa, the arm still) it is that curve's faces and stays so, narrowing only as the
    /// noise averages; where they fix it, the faces around it. Refreshed once per round of the tracker's
    /// bounded evaluation (so built from the calls up to at most two rounds back); empty until the first
    /// round ends, while a first contact is [`held`](Self::held), and when tracking is off.
    pub fn tracked_set(&self) -> &[SetMember] {
        &self.tracked_set[..self.n_tracked_set]
    }
    /// Faces of the tracked set beyond [`MAX_SET_MEMBERS`], the least probable, left out of
    /// [`tracked_set`](Self::tracked_set) (apart from [`dropped`](Self::dropped), which counts the
    /// single sample's).
    pub fn tracked_set_dropped(&self) -> usize {
        self.tracked_set_dropped
    }
    /// The tracked contact: the most probable hypothesis.
    pub fn tracked(&self) -> Option<&Hypothesis> {
        self.hypotheses().first()
    }
    /// The contact an application acts on: the tracked one while the tracker runs (`Config::tracking`), the
    /// single sample's selection otherwise.
    pub fn reported(&self) -> Option<Reported> {
        let tracked = self.tracked().map(|h| Reported {
            link: h.link,
            face: h.face,
            point: h.point,
            force: h.force,
            probability: h.probability,
            tracked: true,
        });
        tracked.or_else(|| {
            self.selected().map(|c| Reported {
                link: c.link,
                face: c.face,
                point: c.point,
                force: c.force,
                probability: c.probability,
                tracked: false,
            })
        })
    }
    /// The smallest |F| \[N\] among the plausible hypotheses — the candidates of probability at least
    /// [`PLAUSIBLE`] (all of them when none is), the contact tracker's hypotheses of that probability (the
    /// tracked one always), the end forces of set segments, the forces of a published method's region faces
    /// (the enhanced method's thick-set faces are represented by the candidates of their cells: a member
    /// whose mass is negligible next to the set's, and whose probability may round to 0, can carry any small
    /// force the cone admits); `None` with none. Where the torques fix the force it is that force; where
    /// they leave it open along a set, members far from the contact carry large forces (up to the 10 kN cap)
    /// and this is the level the torques demand at least (up to the variation inside a segment): what a
    /// safety limit compares against without alarms from far or improbable members.
    pub fn least_force(&self) -> Option<f64> {
        // The tracker's hypotheses join the sample's own rather than replace them: where one sample leaves
        // the point free along a curve (links 3–4 of the iiwa), a hypothesis fused over the calls can sit
        // on the wrong part of it with a force the sample's smaller-force members do not need.
        let tracked = self
            .hypotheses()
            .iter()
            .enumerate()
            .filter(|(i, h)| *i == 0 || h.probability >= PLAUSIBLE)
            .map(|(_, h)| h.force.norm());
        let plausible = self.candidates().iter().any(|c| c.probability >= PLAUSIBLE);
        let points = self
            .candidates()
            .iter()
            .filter(|c| !plausible || c.probability >= PLAUSIBLE)
            .map(|c| c.force.norm());
        let segments = self
            .segments()
            .iter()
            .flat_map(|s| [s.force_a.norm(), s.force_b.norm()]);
        // Only the published methods leave the evidence at −∞; their faces are their set.
        let published = self.log_evidence == f64::NEG_INFINITY;
        let faces = self
            .faces()
            .iter()
            .filter(|_| published)
            .map(|f| f.force.norm());
        points
            .chain(segments)
            .chain(faces)
            .chain(tracked)
            .reduce(f64::min)
    }

    /// The candidate nearest to `p` (the thesis's accuracy metric measures this one).
    pub fn nearest_to(&self, p: &Point3<f64>) -> Option<&Candidate> {
        self.candidates()
            .iter()
            .min_by(|a, b| (a.point - p).norm().total_cmp(&(b.point - p).norm()))
    }

    pub(crate) fn clear(&mut self) {
        self.kind = Kind::NoContact;
        self.k_range = None;
        self.rank_deficiency = None;
        self.len = 0;
        self.n_segments = 0;
        self.n_faces = 0;
        self.dropped = 0;
        self.truncated = false;
        self.selected = None;
        self.held = None;
        self.n_hypotheses = 0;
        self.n_tracked_set = 0;
        self.tracked_set_dropped = 0;
        self.log_evidence = f64::NEG_INFINITY;
        self.searched = true;
    }

    pub(crate) fn push_segment(&mut self, s: Segment) {
        if self.n_segments < MAX_SEGMENTS {
            self.segments[self.n_segments] = s;
            self.n_segments += 1;
        } else {
            self.dropped += 1;
        }
    }

    pub(crate) fn push_face(&mut self, f: FaceMember) {
        if self.n_faces < MAX_FACES {
            self.faces[self.n_faces] = f;
            self.n_faces += 1;
        } else {
            self.dropped += 1;
        }
    }

    /// Adds a candidate unless one at the same point already exists (a line through a shared mesh edge hits
    /// both faces).
    pub(crate) fn push(&mut self, c: Candidate) {
        if self
            .candidates()
            .iter()
            .any(|o| o.link == c.link && (o.point - c.point).norm() < 1e-9)
        {
            return;
        }
        if self.len < MAX_CANDIDATES {
            self.candidates[self.len] = c;
            self.len += 1;
        } else {
            self.dropped += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn face(force: f64, probability: f64) -> FaceMember {
        FaceMember {
            force: Vector3::new(0.0, 0.0, force),
            probability,
            ..EMPTY_FACE
        }
    }

    #[test]
    fn the_least_force_skips_improbable_thick_set_faces_but_not_a_published_region() {
        let mut estimate = Estimate::default();
        estimate.push(Candidate {
            force: Vector3::new(40.0, 0.0, 0.0),
            probability: 0.96,
            ..EMPTY
        });
        // A thick-set member of the enhanced method whose mass underflowed: its 5.8 N do not lower the
        // 40 N the torques demand (a 20 N force limit must still trip).
        estimate.push_face(face(5.8, 0.0));
        estimate.push_face(face(41.0, 0.3));
        estimate.log_evidence = -12.0;
        assert_eq!(estimate.least_force(), Some(40.0));
        // A published method's surface-region faces are its set.
        estimate.log_evidence = f64::NEG_INFINITY;
        assert_eq!(estimate.least_force(), Some(5.8));
    }
}
