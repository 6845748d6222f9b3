//! The contact tracker: a touch holds its point fixed on its link while its force varies, so the torques of
//! every call since its onset constrain that one point, and their evidence adds up.
//!
//! **Model.** Hypothesis j is a contact on link k_j at a point p_j of Ω_k (link frame) with the force F_j
//! (link frame). Its state is x = (F, u), u the point's coordinates in the plane of its face (δp = T δu, as
//! in `surface_fit`), with covariance P (5×5). Between calls the force and the point walk randomly,
//! P̄ = P + Q, Q = diag(σ_F² I₃, σ_p² I₂) per call (`hypothesis_update`): a hand's push ramps and
//! turns, a sliding contact moves. The call's torques τ = J_k(p)ᵀF + ε (1.11) then update it by an extended
//! Kalman step — a Gauss–Newton step on r(p, F) + (x − x̄)ᵀP̄⁻¹(x − x̄), with the residual linearised as in
//! `evidence::linearised` (H = JᵀGJ, g = Jᵀ(h − GW)), and H taken again where the step lands:
//!
//! ```text
//! (H + P̄⁻¹) δ = g − P̄⁻¹(x − x̄),   P = (H + P̄⁻¹)⁻¹,
//! ```
//!
//! the point put back on the surface after each step and the force into the friction cone (1.17) at the end.
//!
//! **Weights.** The hypotheses are the components of a Gaussian sum over (k, p, F). A weight is multiplied by
//! the predictive density of the call's torques under its hypothesis, by Laplace's approximation
//!
//! ```text
//! ln p(τ | j) = −½ [r(x̂) + (x̂ − x̄)ᵀP̄⁻¹(x̂ − x̄)] − ½ ln det(I + P̄H),
//! ```
//!
//! which shares its constant with the per-point likelihood of `evidence` (where P̄ = σ_F² I over F alone).
//! So a wrong link whose residual exceeds the right one's by 0.7 per call loses a factor e^0.35 per call.
//!
//! **Births.** With probability [`BIRTH`] per call the touch ended and another began. The new contact's point
//! is uniform over the k-range's area, so the call's torques give it the density the single-sample
//! posterior normalises by (`Estimate::log_evidence`), shared among that posterior's candidates by their
//! probabilities. A candidate with no hypothesis on its link within a cell radius is born with the weight
//! β p(τ | new) P(candidate), against (1 − β) p(τ | j) w_j for each hypothesis carried on; at the onset the
//! candidates alone make the bank. Hypotheses of one link closer than [`MERGE_DISTANCE`] merge (the heavier
//! one's state, the summed weight); those below [`PRUNE`] are dropped once past a [`GRACE`] of calls in
//! which a newborn gathers its evidence.
//!
//! **Births where single samples cannot place the point.** On links whose samples leave a curve of points
//! (`face_filter`), no candidate of one sample need lie near the truth; there the face filter — the exact
//! posterior over the faces of those links under this model, one Kalman filter over the force per face —
//! gives birth at its most probable faces after each of its steps, with the weight of the most probable
//! hypothesis times the filter's posterior ratio of the newborn's face to that hypothesis's face (within
//! [`FACE_BIRTH`] and its inverse: the filter holds the force over blocks of calls and the point at the
//! centroid, so its ratio steers the bank and the bank's own calls decide).
//!
//! **The tracked set.** Where the calls leave the point free along a curve and the force does not turn
//! in the link frame (a still arm), no bank of Gaussians holds what they say: the set stays a curve. The
//! tracker therefore also publishes the χ²-thick set of the calls since the onset with the point and the
//! force fixed in the link frame (`tracked_set::TrackedSet`, `Estimate::tracked_set`), whose walk starts
//! from the call's candidates and the bank's hypotheses.
//!
//! **A second contact** (Algorithm 16, `two_contacts`). A settled hypothesis is snapshotted every
//! [`ANCHOR_EVERY`] calls; when a second contact joins, the first is held as the oldest of the last
//! [`ANCHORS`] snapshots of it — as it was before the second's rise, which the track's own drift would
//! otherwise partly absorb — and the bank starts over on the torques that remain.
//!
//! **Bounded work.** Per call: one update of each of at most [`MAX_HYPOTHESES`] hypotheses, the births of
//! at most `MAX_CANDIDATES` candidates and [`FACE_BIRTHS`] faces, the face filter's share of faces and
//! the tracked set's `SET_FITS` faces.

use nalgebra::{Matrix3, Matrix6, Point3, SMatrix, SVector, Vector3};

use super::evidence::{ForceModel, LinkEvidence};
use super::face_filter::{FaceFilter, ScoredFace};
use super::hypothesis_update::{FORCE_DRIFT, advance};
use super::posterior::CELL_RADIUS;
use super::surface_fit::{face_tangents, weighted_residual};
use super::tracked_call::SearchedPoints;
use super::tracked_set::TrackedSet;
use super::two_contacts::HeldContact;
use crate::estimate::{Candidate, Estimate, Hypothesis, Kind, MAX_HYPOTHESES, Origin};
use crate::kinematics::Kinematics;
use crate::model::{MAX_JOINTS, RobotModel};

/// Chance per call that the tracked touch ended and another began elsewhere.
const BIRTH: f64 = 1e-3;
/// Hypotheses of one link closer than this are one \[m\].
const MERGE_DISTANCE: f64 = 2e-3;
/// Weight below which a hypothesis is dropped, once older than [`GRACE`].
const PRUNE: f64 = 1e-6;
/// Calls a newborn hypothesis is kept whatever its weight (while the bank has room): a contact elsewhere
/// starts with the small prior weight of a birth and needs calls to gather its evidence.
const GRACE: usize = 50;
/// Candidate probability below which no hypothesis is born.
const BIRTH_FLOOR: f64 = 1e-3;
/// Bound of the face filter's posterior ratio that a newborn of its faces is given against the most probable
/// hypothesis (and the share it is given against a hypothesis on a link the filter does not hold).
const FACE_BIRTH: f64 = 1e-3;
/// Faces of the face filter born per step, and their least spacing on a link \[m\].
const FACE_BIRTHS: usize = 3;
const FACE_SPACING: f64 = 0.02;
/// Probability from which the most probable hypothesis counts as settled (`Config::search_every`).
const SETTLED: f64 = 0.99;
/// Largest √trace of a settled hypothesis's point covariance \[m\]: a contact the calls have pinned, not one
/// left free along a curve of its link (there each sample's own set carries what the tracker cannot, the
/// smaller-force members the force limits read among them).
const SETTLED_SPREAD: f64 = 5e-3;
/// Calls between snapshots of a settled hypothesis, and snapshots kept (module docs): the first contact is
/// held as it was 16–32 calls before the second is recognised, ahead of the second's rise.
const ANCHOR_EVERY: usize = 16;
const ANCHORS: usize = 2;
/// Bounds of a newborn hypothesis's point standard deviation \[m\]: a candidate stands for its cell.
const ONSET_POINT_SIGMA: (f64, f64) = (1e-3, 2.0 * CELL_RADIUS);

/// One hypothesis in the link frame.
#[derive(Clone, Copy, Debug)]
pub(super) struct Track {
    pub link: usize,
    pub face: usize,
    pub point: Point3<f64>,
    pub force: Vector3<f64>,
    /// Of (F, u), u in the tangent basis of `face`.
    pub covariance: SMatrix<f64, 5, 5>,
    pub log_weight: f64,
    /// The call it was born in.
    pub born: usize,
}

const NO_TRACK: Track = Track {
    link: 0,
    face: 0,
    point: Point3::new(0.0, 0.0, 0.0),
    force: Vector3::new(0.0, 0.0, 0.0),
    covariance: SMatrix::from_array_storage(nalgebra::ArrayStorage([[0.0; 5]; 5])),
    log_weight: f64::NEG_INFINITY,
    born: 0,
};

/// What one call of the tracker reads.
pub(crate) struct TrackingInput<'a> {
    pub model: &'a RobotModel,
    pub kin: &'a Kinematics,
    pub tau: &'a [f64],
    pub weights: &'a [f64],
    pub force_model: ForceModel,
}

/// The bank of hypotheses, allocated with the estimator.
pub(crate) struct ContactTracker {
    tracks: [Track; MAX_HYPOTHESES],
    len: usize,
    calls: usize,
    /// The call in which the bank was last born from empty: the contact's onset.
    onset: usize,
    faces: FaceFilter,
    /// The faces that explain every call since the onset (`tracked_set::TrackedSet`).
    set: TrackedSet,
    /// Snapshots of the settled hypothesis, oldest first (module docs).
    anchors: [Track; ANCHORS],
    n_anchors: usize,
}

impl ContactTracker {
    pub fn new(model: &RobotModel, force_model: ForceModel) -> Self {
        Self {
            tracks: [NO_TRACK; MAX_HYPOTHESES],
            len: 0,
            calls: 0,
            onset: 0,
            faces: FaceFilter::new(model, force_model),
            set: TrackedSet::new(model),
            anchors: [NO_TRACK; ANCHORS],
            n_anchors: 0,
        }
    }

    /// The touch ended: the next contact starts a new bank.
    pub fn clear(&mut self) {
        self.len = 0;
        self.n_anchors = 0;
        self.faces.clear();
        self.set.clear();
    }

    /// The most probable hypothesis if it is settled: probability at least [`SETTLED`], past its
    /// [`GRACE`], its point within [`SETTLED_SPREAD`].
    fn settled(&self) -> Option<&Track> {
        let top = self.tracks[..self.len].first()?;
        let spread = top.covariance.fixed_view::<2, 2>(3, 3).trace();
        let settled = top.log_weight >= SETTLED.ln()
            && self.calls - top.born > GRACE
            && spread <= SETTLED_SPREAD * SETTLED_SPREAD;
        settled.then_some(top)
    }

    /// The settled hypothesis to hold while a second contact is tracked: its oldest snapshot (module docs),
    /// or itself where none is kept; `None` while none is settled.
    pub fn hold(&self, kin: &Kinematics) -> Option<HeldContact> {
        let top = self.settled()?;
        let snapshot = self.anchors[..self.n_anchors]
            .iter()
            .find(|a| a.link == top.link && (a.point - top.point).norm() <= CELL_RADIUS);
        Some(HeldContact::new(snapshot.unwrap_or(top), kin))
    }

    /// The bank as the held contact alone, settled: the second contact ended and the first is followed
    /// again from where it was held.
    pub fn restore(&mut self, held: &HeldContact, kin: &Kinematics) {
        self.clear();
        self.tracks[0] = held.track(kin, self.calls.saturating_sub(GRACE + 1));
        self.len = 1;
    }

    /// The residual at this call's torques of the settled hypothesis — probability at least [`SETTLED`], past
    /// its [`GRACE`], its point within [`SETTLED_SPREAD`] — at the point and force carried from the call
    /// before; `None` while none is settled.
    pub fn settled_residual(&self, input: &TrackingInput) -> Option<f64> {
        residual_of(self.settled()?, input, &mut [None; MAX_JOINTS + 1])
    }

    /// The residual at this call's torques of the most probable hypothesis once the contact is past its first
    /// [`GRACE`] calls, whatever the hypothesis's probability, spread and age (`Config::search_every`): the
    /// bank is born from the first calls' searches, and from then on, while its most probable hypothesis
    /// explains the calls, it carries them without the single sample (the face filter's births go on) and
    /// its probabilities say how sure it is; a newer hypothesis taking the lead is the bank's own evidence.
    /// `None` before. The link's evidence joins the call's `evidence`, for [`answer_alone`](Self::answer_alone).
    pub fn followed_residual(
        &self,
        input: &TrackingInput,
        evidence: &mut EvidenceCache,
    ) -> Option<f64> {
        let top = self.tracks[..self.len].first()?;
        if self.calls - self.onset <= GRACE {
            return None;
        }
        residual_of(top, input, evidence)
    }

    /// The estimate of a call the tracker answers alone (`Config::search_every`): the call's torques update
    /// the bank, the tracked contact is the estimate's first candidate, selected (no set), and the last
    /// search's points, refitted, follow it; `k_range` is the call's, `evidence` its links' evidence so far.
    pub fn answer_alone(
        &mut self,
        input: &TrackingInput,
        k_range: (usize, usize),
        searched: &SearchedPoints,
        evidence: &mut EvidenceCache,
        estimate: &mut Estimate,
    ) {
        estimate.clear();
        estimate.searched = false;
        estimate.k_range = Some(k_range);
        self.update_with(input, estimate, evidence);
        // The bank has taken this call's torques: whatever it holds now is the answer.
        let Some(h) = estimate.tracked().copied() else {
            estimate.kind = Kind::Unidentifiable;
            return;
        };
        estimate.kind = Kind::Unique;
        estimate.push(Candidate {
            link: h.link,
            point: h.point,
            force: h.force,
            face: h.face,
            residual: weighted_residual(
                input.kin,
                h.link,
                &h.point,
                &h.force,
                input.tau,
                input.weights,
            ),
            covariance: Some(h.covariance),
            origin: Origin::History,
            approximate: false,
            probability: h.probability,
        });
        estimate.selected = Some(0);
        searched.refit(input, evidence, estimate);
    }

    /// One call: carries every hypothesis through the call's torques, gives birth to the estimate's
    /// candidates that no hypothesis explains, merges and prunes, and writes the bank into `estimate`.
    pub fn update(&mut self, input: &TrackingInput, estimate: &mut Estimate) {
        self.update_with(input, estimate, &mut [None; MAX_JOINTS + 1]);
    }

    /// [`update`](Self::update) with the call's links' evidence computed so far.
    fn update_with(
        &mut self,
        input: &TrackingInput,
        estimate: &mut Estimate,
        evidence: &mut EvidenceCache,
    ) {
        self.calls += 1;
        let onset = self.len == 0;
        if onset {
            self.onset = self.calls;
        }
        let carried = (1.0 - BIRTH).ln();
        let mut kept = 0;
        for j in 0..self.len {
            let mut track = self.tracks[j];
            let (Some(surface), Some(link_evidence)) = (
                input.model.surface(track.link),
                link_evidence(evidence, input, track.link),
            ) else {
                continue;
            };
            let Some(log_predictive) = advance(&mut track, &link_evidence, surface) else {
                continue;
            };
            track.log_weight += carried + log_predictive;
            self.tracks[kept] = track;
            kept += 1;
        }
        self.len = kept;
        self.give_birth(input, estimate, onset);
        if let Some(k_range) = estimate.k_range() {
            self.faces
                .add(input.model, k_range, |k| link_evidence(evidence, input, k));
            if self.faces.step_ended() {
                self.give_birth_from_faces(input, k_range);
            }
            // The walk starts where the call's candidates and the hypotheses are (besides the set itself).
            let starts = estimate
                .candidates()
                .iter()
                .map(|c| (c.link, c.face))
                .chain(self.tracks[..self.len].iter().map(|t| (t.link, t.face)));
            self.set.add(
                input.model,
                k_range,
                |k| link_evidence(evidence, input, k),
                starts,
            );
        }
        self.normalise();
        self.merge();
        self.normalise();
        if self.calls.is_multiple_of(ANCHOR_EVERY) {
            self.snapshot();
        }
        self.write(input, estimate);
    }

    /// The settled hypothesis into the snapshots, the oldest dropped when they are full; a hypothesis other
    /// than the snapshots' starts them over.
    fn snapshot(&mut self) {
        let Some(top) = self.settled().copied() else {
            return;
        };
        let same = self.anchors[..self.n_anchors]
            .last()
            .is_some_and(|a| a.link == top.link && (a.point - top.point).norm() <= CELL_RADIUS);
        if !same {
            self.n_anchors = 0;
        }
        if self.n_anchors == ANCHORS {
            self.anchors.copy_within(1.., 0);
            self.n_anchors -= 1;
        }
        self.anchors[self.n_anchors] = top;
        self.n_anchors += 1;
    }

    /// Births from the estimate's candidates (see the module docs).
    fn give_birth(&mut self, input: &TrackingInput, estimate: &Estimate, onset: bool) {
        let birth = BIRTH.ln() + estimate.log_evidence;
        if !onset && !birth.is_finite() {
            return;
        }
        for candidate in estimate.candidates() {
            if candidate.probability < BIRTH_FLOOR {
                continue;
            }
            let explained = self.tracks[..self.len].iter().any(|t| {
                t.link == candidate.link
                    && (input.kin.link_pose(t.link) * t.point - candidate.point).norm()
                        <= CELL_RADIUS
            });
            if explained {
                continue;
            }
            let log_weight = candidate.probability.ln() + if onset { 0.0 } else { birth };
            if let Some(track) = newborn(input, candidate, log_weight, self.calls) {
                self.place(track);
            }
        }
    }

    /// Births at the faces of largest posterior under the face filter (see the module docs).
    fn give_birth_from_faces(&mut self, input: &TrackingInput, (k_min, k_max): (usize, usize)) {
        let mut best = [ScoredFace {
            link: 0,
            face: 0,
            score: f64::NEG_INFINITY,
            force: Vector3::zeros(),
        }; FACE_BIRTHS];
        let tracks = &self.tracks[..self.len];
        // Links the call's torques still allow.
        let unexplained = |k: usize, face: usize| {
            (k_min..=k_max).contains(&k)
                && input.model.surface(k).is_some_and(|s| {
                    let centroid = s.centroid(face);
                    !tracks
                        .iter()
                        .any(|t| t.link == k && (t.point - centroid).norm() <= CELL_RADIUS)
                })
        };
        let found = self
            .faces
            .best(input.model, FACE_SPACING, unexplained, &mut best);
        // The filter's posterior of a newborn against that of the most probable hypothesis's face, where
        // the filter scores it (a hypothesis on a link it does not filter: a small share).
        let top = tracks
            .iter()
            .max_by(|a, b| a.log_weight.total_cmp(&b.log_weight))
            .map(|t| (t.log_weight, self.faces.score(t.link, t.face)));
        let (_, most) = ONSET_POINT_SIGMA;
        let covariance = isotropic(1.0 / input.force_model.prior_information, most * most);
        let bound = -FACE_BIRTH.ln();
        for scored in &best[..found] {
            let Some(surface) = input.model.surface(scored.link) else {
                continue;
            };
            let log_weight = match top {
                Some((weight, Some(score))) => weight + (scored.score - score).clamp(-bound, bound),
                Some((weight, None)) => weight - bound,
                None => 0.0,
            };
            self.place(Track {
                link: scored.link,
                face: scored.face,
                point: surface.centroid(scored.face),
                force: scored.force,
                covariance,
                log_weight,
                born: self.calls,
            });
        }
    }

    /// A newborn into a free slot, or in place of the lightest hypothesis if it is heavier.
    fn place(&mut self, track: Track) {
        if self.len < MAX_HYPOTHESES {
            self.tracks[self.len] = track;
            self.len += 1;
        } else if let Some(lightest) = self
            .lightest()
            .filter(|&i| self.tracks[i].log_weight < track.log_weight)
        {
            self.tracks[lightest] = track;
        }
    }

    fn lightest(&self) -> Option<usize> {
        (0..self.len).min_by(|&a, &b| {
            self.tracks[a]
                .log_weight
                .total_cmp(&self.tracks[b].log_weight)
        })
    }

    /// Weights to sum 1, the most probable first; those under [`PRUNE`] past their [`GRACE`] go.
    fn normalise(&mut self) {
        let tracks = &mut self.tracks[..self.len];
        let top = tracks
            .iter()
            .map(|t| t.log_weight)
            .fold(f64::NEG_INFINITY, f64::max);
        if !top.is_finite() {
            self.len = 0;
            return;
        }
        let total = top
            + tracks
                .iter()
                .map(|t| (t.log_weight - top).exp())
                .sum::<f64>()
                .ln();
        for t in tracks.iter_mut() {
            t.log_weight -= total;
        }
        tracks.sort_unstable_by(|a, b| b.log_weight.total_cmp(&a.log_weight));
        let (floor, calls) = (PRUNE.ln(), self.calls);
        let mut kept = 0;
        for j in 0..self.len {
            let track = self.tracks[j];
            if track.log_weight >= floor || calls - track.born <= GRACE {
                self.tracks[kept] = track;
                kept += 1;
            }
        }
        self.len = kept;
    }

    /// Hypotheses of one link within [`MERGE_DISTANCE`] become the heavier one, with both weights.
    fn merge(&mut self) {
        let mut j = 0;
        while j < self.len {
            let heavier = (0..j).find(|&i| {
                let (a, b) = (&self.tracks[i], &self.tracks[j]);
                a.link == b.link && (a.point - b.point).norm() < MERGE_DISTANCE
            });
            match heavier {
                Some(i) => {
                    let absorbed = self.tracks[j].log_weight;
                    let w = &mut self.tracks[i].log_weight;
                    *w = w.max(absorbed) + (-(*w - absorbed).abs()).exp().ln_1p();
                    self.tracks.copy_within(j + 1..self.len, j);
                    self.len -= 1;
                }
                None => j += 1,
            }
        }
    }

    /// The bank as the estimate's hypotheses, in the world frame.
    fn write(&self, input: &TrackingInput, estimate: &mut Estimate) {
        estimate.n_hypotheses = 0;
        for track in &self.tracks[..self.len] {
            let Some(surface) = input.model.surface(track.link) else {
                continue;
            };
            let pose = input.kin.link_pose(track.link);
            estimate.hypotheses[estimate.n_hypotheses] = Hypothesis {
                link: track.link,
                face: track.face,
                point: pose * track.point,
                force: pose.rotation * track.force,
                covariance: world_covariance(
                    &track.covariance,
                    &face_tangents(surface, track.face),
                    &pose.rotation.to_rotation_matrix().into_inner(),
                ),
                probability: track.log_weight.exp(),
                age: self.calls - track.born,
            };
            estimate.n_hypotheses += 1;
        }
        self.set.write(input.kin, estimate);
    }
}

/// The residual at the call's torques of `track`'s point and force, as carried from the call before.
fn residual_of(track: &Track, input: &TrackingInput, evidence: &mut EvidenceCache) -> Option<f64> {
    let link_evidence = link_evidence(evidence, input, track.link)?;
    Some(link_evidence.residual(&track.point, &track.force))
}

/// The evidence of each link at one call (index k), computed once per call and link.
pub(super) type EvidenceCache = [Option<LinkEvidence>; MAX_JOINTS + 1];

/// The evidence of link k at this call, computed once per call and link.
pub(super) fn link_evidence(
    cache: &mut EvidenceCache,
    input: &TrackingInput,
    k: usize,
) -> Option<LinkEvidence> {
    let slot = cache.get_mut(k)?;
    Some(*slot.get_or_insert_with(|| {
        LinkEvidence::new(input.kin, input.tau, input.weights, k, input.force_model)
    }))
}

/// diag(σ_F² I₃, σ_p² I₂) over (F, u).
fn isotropic(force_variance: f64, point_variance: f64) -> SMatrix<f64, 5, 5> {
    SMatrix::from_diagonal(&SVector::<f64, 5>::new(
        force_variance,
        force_variance,
        force_variance,
        point_variance,
        point_variance,
    ))
}

/// cov(F, p) in the world frame of a covariance of (F, u) in the tangent basis `tangents` of a link whose
/// rotation is `rotation`.
fn world_covariance(
    covariance: &SMatrix<f64, 5, 5>,
    tangents: &[Vector3<f64>; 2],
    rotation: &Matrix3<f64>,
) -> Matrix6<f64> {
    let mut lift = SMatrix::<f64, 6, 5>::zeros();
    lift.fixed_view_mut::<3, 3>(0, 0).copy_from(rotation);
    for (j, t) in tangents.iter().enumerate() {
        lift.fixed_view_mut::<3, 1>(3, 3 + j)
            .copy_from(&(rotation * t));
    }
    lift * covariance * lift.transpose()
}

/// A hypothesis born from a candidate of this call: its point and force, an isotropic force spread of the
/// candidate's mean force variance (within [`FORCE_DRIFT`]² and the prior's σ_F²; σ_F² where the candidate
/// has no covariance or a non-finite one) and a point spread within [`ONSET_POINT_SIGMA`]. Isotropic: a
/// single sample's covariance can be singular along a direction the torques do not see, and the track's
/// updates must stay regular.
fn newborn(
    input: &TrackingInput,
    candidate: &Candidate,
    log_weight: f64,
    call: usize,
) -> Option<Track> {
    input.model.surface(candidate.link)?;
    let pose = input.kin.link_pose(candidate.link);
    let prior_variance = 1.0 / input.force_model.prior_information;
    let (least, most) = ONSET_POINT_SIGMA;
    let (force_variance, point_variance) = candidate
        .covariance
        .filter(|c| c.iter().all(|x| x.is_finite()))
        .map_or((prior_variance, most * most), |c| {
            let force = c.fixed_view::<3, 3>(0, 0).trace() / 3.0;
            let point = 0.5 * c.fixed_view::<3, 3>(3, 3).trace();
            (
                force.clamp(FORCE_DRIFT * FORCE_DRIFT, prior_variance),
                point.clamp(least * least, most * most),
            )
        });
    let covariance = isotropic(force_variance, point_variance);
    let finite = candidate
        .point
        .iter()
        .chain(candidate.force.iter())
        .all(|x| x.is_finite())
        && log_weight.is_finite();
    finite.then(|| Track {
        link: candidate.link,
        face: candidate.face,
        point: pose.inverse_transform_point(&candidate.point),
        force: pose.inverse_transform_vector(&candidate.force),
        covariance,
        log_weight,
        born: call,
    })
}

#[cfg(test)]
mod tests {
    use std::time::Instant;

    use crate::RobotModel;
    use crate::estimator::Estimator;
    use crate::tracking_evaluation::{TrackingProtocol, push_series};

    /// The tracker's own cost per call, apart from the single-sample search it is fed by: every call of 1 kHz
    /// push series (two 1 s pushes per link 3–7, a swinging arm, Table 4.8 noise, the latency example's),
    /// `ContactTracker::update` timed alone. A measurement: run alone, in release
    /// (`cargo test --release -p contact-core tracker_cost -- --ignored --nocapture`); it fails if a call
    /// takes a millisecond, as the round-end choice of births did while it tested every face of links 1–4
    /// against every hypothesis (1.4 ms).
    #[test]
    #[ignore = "timing: run alone, in release"]
    fn tracker_cost_per_call() {
        let truth = RobotModel::iiwa14().expect("bundled model");
        let model = RobotModel::iiwa14_2k().expect("bundled model");
        let protocol = TrackingProtocol {
            contacts_per_link: 2,
            seeds: vec![1],
            ..TrackingProtocol::default()
        };
        let mut estimator =
            Estimator::new(&model, crate::presets::iiwa::config()).expect("valid config");
        let mut micros = Vec::new();
        for push in push_series(&truth, &protocol) {
            estimator.reset();
            for (q, tau) in &push {
                estimator.kin.update(&model, q);
                if !estimator.identify(tau, false) {
                    estimator.tracker.clear();
                    continue;
                }
                let start = Instant::now();
                estimator.update_tracker(tau);
                micros.push(start.elapsed().as_secs_f64() * 1e6);
            }
        }

        micros.sort_by(f64::total_cmp);
        let at = |q: f64| micros[((micros.len() - 1) as f64 * q).round() as usize];
        println!(
            "tracker alone: {} calls, p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs",
            micros.len(),
            at(0.5),
            at(0.99),
            at(1.0)
        );
        assert!(at(1.0) < 1000.0, "{:.1} µs", at(1.0));
    }
}
