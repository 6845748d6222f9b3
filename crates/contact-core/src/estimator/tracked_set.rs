//! The tracked set: the faces that explain every call since the contact's onset, with one point fixed on
//! the link and one force fixed in the link frame, by the χ² test of the evidence summed over those calls
//! (the prior and the Occam factor counted once, where a sum of single-sample likelihoods would count them
//! once per call); see [`TrackedSet`].

use nalgebra::{Point3, Vector3};

use super::evidence::LinkEvidence;
use super::face_filter::CONTACT_PARAMETERS;
use super::surface_fit::face_tangents;
use crate::estimate::{Estimate, MAX_SET_MEMBERS, SetMember};
use crate::kinematics::Kinematics;
use crate::model::{LinkSurface, MAX_JOINTS, RobotModel};
use crate::numerics::Spd;
use crate::wrench::chi2_bound;

/// Faces of the tracked set fitted per call (each a few Gauss–Newton steps on the summed evidence).
pub(crate) const SET_FITS: usize = 16;
/// A round starts over once the window holds [`SET_NARROWING`] times the snapshot's calls and
/// [`SET_PATIENCE`] more: by then the calls since have narrowed the set it is judging (at the onset one call
/// of a small force admits thousands of faces). Patient enough that the onset's round (a walk of some 430
/// faces on link 3, 27 calls) and the next (some 700 faces of a 20-call window) end.
const SET_NARROWING: usize = 4;
const SET_PATIENCE: usize = 32;
/// After a published set, the next round starts once the window holds the calls that set was judged on
/// and this share of them again: while one force explains the calls the set narrows as the noise averages,
/// as 1/√t, so a round on barely more calls would publish nearly the same set, and the rounds of a long
/// contact then cost a number of calls logarithmic in its length instead of [`SET_FITS`] fits on every call.
const SET_REFRESH_SHARE: f64 = 0.5;
/// A fitted face whose statistic is within this many times the set's bound opens its neighbours to the walk:
/// a face that fails narrowly may lie between members (the friction cone cuts the torques' own set into
/// pieces a face or two apart, as in `thick_set`).
const SET_REACH: f64 = 4.0;
/// Gauss–Newton steps of one face's fit from its centroid, and halvings of a step that does not lower the
/// penalised residual: the summed residual is quadratic in the point at a fixed force (the moment p × F is
/// linear in p), so a face of a centimetre is crossed in a step or two.
const SET_STEPS: usize = 3;
const SET_HALVINGS: usize = 2;
/// Degrees of freedom of the tracked set's test: the point's two coordinates on the surface (see
/// [`TrackedSet`]).
const SET_DOF: usize = 2;

/// One face's fit to the summed calls: its best point (link frame), the force there, the penalised
/// residual and the log-likelihood of the batch.
#[derive(Clone, Copy, Debug)]
struct FaceFit {
    point: Point3<f64>,
    force: Vector3<f64>,
    penalised: f64,
    log_likelihood: f64,
}

const NO_FIT: FaceFit = FaceFit {
    point: Point3::new(0.0, 0.0, 0.0),
    force: Vector3::new(0.0, 0.0, 0.0),
    penalised: f64::INFINITY,
    log_likelihood: f64::NEG_INFINITY,
};

/// The tracked set: the faces that explain every call since the contact's onset, under one point fixed on
/// the link and one force fixed in the link frame (the arm still under a steady push, a grasp: the case in
/// which issue 15 asks for the set and its mass), over the window of calls in which that model holds.
///
/// **Evidence.** The residual of (p, F) over calls s = 1..t is Σ_s r_s(p, F), and r_s is a quadratic form
/// in the wrench with the call's G_s, h_s, t_s (`evidence`, eq. (1.11) weighted by Σ_τ⁻²): so the sums
/// G = Σ G_s, h = Σ h_s, t = Σ t_s in the link frame are sufficient, and one [`LinkEvidence`] per link
/// carries every call at the cost of one per call. On it, the penalised residual
/// P(p, F) = Σ_s r_s(p, F) + |F|²/σ_F² counts the force prior once per contact and its likelihood
/// ln p(τ_1..t | k, p) = −½ min_F P − ½ ln det(N + λI) + const counts the Occam factor once — not once per
/// call, as a sum of single-sample likelihoods would, which would favour the long lever
/// and small force of a curve's far end by a factor growing with the calls.
///
/// **The test.** Face f of link k is fitted as P_f = min over p in the face (its triangle) and F in the
/// friction cone (1.17) of P(p, F), by Gauss–Newton in (F, u) from the centroid, the point kept on the
/// triangle and the force refitted exactly at each point. It is a member when
///
/// ```text
/// P_f − min_g P_g ≤ χ²₂(0.999) = 13.82,
/// ```
///
/// the likelihood-ratio test of the point with the force profiled out: under the model the statistic at
/// the true point is asymptotically χ² with as many degrees of freedom as the null fixes — the point's two
/// coordinates on the surface (F, three more, is free under both). The link is a discrete choice inside
/// the same two-dimensional union of surfaces and adds none. Where the torques leave the point free along a
/// curve (links 3–4, the force not turning in the link frame) the likelihood is flat along it and only the
/// coordinate across it is tested: the statistic is then χ²₁ and the bound conservative. The prior's
/// share, |F|²/σ_F² once, moves the statistic by 0.36 at 60 N against σ_F = 100 N. Member f's mass is
/// A_f exp(ln p(τ_1..t | k, p_f)), normalised over the members (the likelihood taken at the face's best
/// point over its area A_f, under the uniform prior by area).
///
/// **The model's check.** The least P over the faces is the residual of the best fixed point and force,
/// χ² with n·t − 5 degrees of freedom when one force explains the t calls (n torques each, five
/// parameters). Where it exceeds that distribution's 99.9 % quantile — the force ramped or turned in the link
/// frame, as it does when the arm swings under a push fixed in the world — the window starts over from the
/// calls of the round just ended and the set published before is kept: the point has not moved, and it was
/// a valid set for it. So the set narrows with the calls while one force explains them, and holds while
/// none does.
///
/// **Bounded work.** A call adds its evidence to the sums of every link (one 6×6 rank-k update each) and
/// fits at most [`SET_FITS`] faces. The faces are fitted in rounds, each against a snapshot of the sums
/// taken at its first call, so that every face of a round is judged on the same calls: a walk over the
/// faces that share an edge, on the links of that call's k-range (4.26), from the members published before,
/// the call's candidates and the tracker's hypotheses, entering a face's neighbours only where the face is
/// within [`SET_REACH`] bounds of the least so far (the work follows the set's size, not the mesh's, as in
/// `thick_set`). After a published set the next round waits until the window has grown by half
/// ([`SET_REFRESH_SHARE`]). The set is published when the walk ends; its points are fixed on their links, so the
/// current pose places them.
pub(crate) struct TrackedSet {
    /// Per link: the calls of the window (since the onset, or since the model's check last failed), and
    /// those since the round began; how many calls each holds.
    sums: [Option<LinkEvidence>; MAX_JOINTS + 1],
    recent: [Option<LinkEvidence>; MAX_JOINTS + 1],
    window_calls: usize,
    recent_calls: usize,
    /// The window at the round's first call, and its calls.
    snapshot: [Option<LinkEvidence>; MAX_JOINTS + 1],
    snapshot_calls: usize,
    /// The k-range of the round's first call; whether a round is under way.
    links: (usize, usize),
    in_round: bool,
    /// Per link and face: its fit in the current round, and the round that last queued it.
    fits: Vec<Vec<FaceFit>>,
    queued: Vec<Vec<u32>>,
    round: u32,
    /// The walk's faces (link, face) in order; those before `head` are fitted.
    walk: Vec<(usize, usize)>,
    head: usize,
    /// The least penalised residual fitted in the round so far.
    least: f64,
    /// The published set, link frame, most probable first; the least probable beyond [`MAX_SET_MEMBERS`]
    /// are counted.
    members: Vec<SetMember>,
    /// The window's calls the published set was judged on (0: none, or the window started over since).
    published_calls: usize,
    dropped: usize,
}

impl TrackedSet {
    pub fn new(model: &RobotModel) -> Self {
        // `surface(k)` is `None` off 1..=n: those links get no faces.
        let faces = |k: usize| model.surface(k).map_or(0, |s| s.face_count());
        let total: usize = (0..=MAX_JOINTS).map(faces).sum();
        Self {
            sums: [None; MAX_JOINTS + 1],
            recent: [None; MAX_JOINTS + 1],
            window_calls: 0,
            recent_calls: 0,
            snapshot: [None; MAX_JOINTS + 1],
            snapshot_calls: 0,
            links: (1, 0),
            in_round: false,
            fits: (0..=MAX_JOINTS).map(|k| vec![NO_FIT; faces(k)]).collect(),
            queued: (0..=MAX_JOINTS).map(|k| vec![0; faces(k)]).collect(),
            round: 0,
            walk: Vec::with_capacity(total),
            head: 0,
            least: f64::INFINITY,
            members: Vec::with_capacity(MAX_SET_MEMBERS),
            published_calls: 0,
            dropped: 0,
        }
    }

    /// The contact ended: the next one sums from nothing.
    pub fn clear(&mut self) {
        self.sums = [None; MAX_JOINTS + 1];
        self.window_calls = 0;
        self.in_round = false;
        self.members.clear();
        self.published_calls = 0;
        self.dropped = 0;
    }

    /// Adds the call's evidence of every link with a surface and fits this call's share of the round's
    /// walk, which starts, when no round is under way, from `starts` (link, face) — the call's candidates
    /// and the tracker's hypotheses — and the members published before; `k_range` is the call's.
    pub fn add(
        &mut self,
        model: &RobotModel,
        k_range: (usize, usize),
        mut evidence: impl FnMut(usize) -> Option<LinkEvidence>,
        starts: impl Iterator<Item = (usize, usize)>,
    ) {
        // A round judging a set the calls since have narrowed starts over.
        if self.in_round && self.window_calls >= SET_NARROWING * self.snapshot_calls + SET_PATIENCE
        {
            self.in_round = false;
        }
        if !self.in_round {
            self.recent = [None; MAX_JOINTS + 1];
            self.recent_calls = 0;
        }
        for k in 1..=model.n_joints().min(MAX_JOINTS) {
            if model.surface(k).is_none() {
                continue;
            }
            let Some(call) = evidence(k) else {
                continue;
            };
            for sums in [&mut self.sums, &mut self.recent] {
                match &mut sums[k] {
                    Some(sum) => sum.add(&call),
                    empty => *empty = Some(call),
                }
            }
        }
        self.window_calls += 1;
        self.recent_calls += 1;
        if !self.in_round {
            if (self.window_calls as f64) < (1.0 + SET_REFRESH_SHARE) * self.published_calls as f64
            {
                return;
            }
            self.start_round(model, k_range, starts);
        }
        self.walk_on(model);
        if self.head == self.walk.len() {
            self.publish(model);
            self.in_round = false;
        }
    }

    /// A new round: the snapshot of the window, and the walk's starts on the links of `k_range`.
    fn start_round(
        &mut self,
        model: &RobotModel,
        k_range: (usize, usize),
        starts: impl Iterator<Item = (usize, usize)>,
    ) {
        self.in_round = true;
        self.snapshot = self.sums;
        self.snapshot_calls = self.window_calls;
        self.links = (k_range.0, k_range.1.min(model.n_joints()));
        self.round = self.round.wrapping_add(1);
        if self.round == 0 {
            self.queued.iter_mut().for_each(|q| q.fill(0));
            self.round = 1;
        }
        self.walk.clear();
        self.head = 0;
        self.least = f64::INFINITY;
        for i in 0..self.members.len() {
            let member = self.members[i];
            self.queue(member.link, member.face);
        }
        for (k, face) in starts {
            self.queue(k, face);
        }
    }

    /// Puts `face` of link k on the walk unless it is off the round's links or already on it.
    fn queue(&mut self, k: usize, face: usize) {
        if !(self.links.0..=self.links.1).contains(&k) {
            return;
        }
        let Some(mark) = self.queued.get_mut(k).and_then(|q| q.get_mut(face)) else {
            return;
        };
        if *mark != self.round {
            *mark = self.round;
            self.walk.push((k, face));
        }
    }

    /// Fits up to [`SET_FITS`] faces of the walk against the snapshot, queueing the neighbours of those
    /// within reach.
    fn walk_on(&mut self, model: &RobotModel) {
        let reach = SET_REACH * chi2_bound(SET_DOF);
        for _ in 0..SET_FITS {
            let Some(&(k, face)) = self.walk.get(self.head) else {
                return;
            };
            self.head += 1;
            let Some(surface) = model.surface(k) else {
                continue;
            };
            let fit = self.snapshot[k]
                .and_then(|e| fit_face(&e, surface, face))
                .unwrap_or(NO_FIT);
            self.fits[k][face] = fit;
            self.least = self.least.min(fit.penalised);
            if fit.penalised - self.least <= reach {
                for &next in surface.neighbours(face) {
                    self.queue(k, next as usize);
                }
            }
        }
    }

    /// The round's members (see the type's docs), replacing the set published before — unless the model's
    /// check fails, which starts the window over.
    fn publish(&mut self, model: &RobotModel) {
        let consistent = self.least
            <= consistency_bound(
                (model.n_joints() * self.snapshot_calls).saturating_sub(CONTACT_PARAMETERS),
            );
        if !consistent {
            // The window's calls have no one force in the link frame: they start over from the round's,
            // and the set published before stays (it was valid for the point, which has not moved).
            self.sums = self.recent;
            self.window_calls = self.recent_calls;
            self.published_calls = 0;
            return;
        }
        self.published_calls = self.snapshot_calls;
        let bound = chi2_bound(SET_DOF);
        let (least, fits) = (self.least, &self.fits);
        let within = |&&(k, f): &&(usize, usize)| fits[k][f].penalised - least <= bound;
        let top = self
            .walk
            .iter()
            .filter(within)
            .map(|&(k, f)| fits[k][f].log_likelihood)
            .fold(f64::NEG_INFINITY, f64::max);
        self.members.clear();
        self.dropped = 0;
        let mut total = 0.0;
        for &(k, f) in self.walk.iter().filter(within) {
            let Some(surface) = model.surface(k) else {
                continue;
            };
            let fit = &fits[k][f];
            let mass = surface.area(f) * (fit.log_likelihood - top).exp();
            total += mass;
            let member = SetMember {
                link: k,
                face: f,
                point: fit.point,
                force: fit.force,
                statistic: fit.penalised - least,
                probability: mass,
            };
            if self.members.len() < MAX_SET_MEMBERS {
                self.members.push(member);
                continue;
            }
            // Full: the least probable goes, this one or a member.
            self.dropped += 1;
            let lightest = (0..self.members.len()).min_by(|&a, &b| {
                self.members[a]
                    .probability
                    .total_cmp(&self.members[b].probability)
            });
            if let Some(i) = lightest.filter(|&i| self.members[i].probability < mass) {
                self.members[i] = member;
            }
        }
        for member in &mut self.members {
            member.probability /= total;
        }
        self.members
            .sort_unstable_by(|a, b| b.probability.total_cmp(&a.probability));
    }

    /// The published set into `estimate`, in the world frame of the configuration `kin` holds.
    pub fn write(&self, kin: &Kinematics, estimate: &mut Estimate) {
        estimate.n_tracked_set = 0;
        for member in &self.members {
            let pose = kin.link_pose(member.link);
            estimate.tracked_set[estimate.n_tracked_set] = SetMember {
                point: pose * member.point,
                force: pose.rotation * member.force,
                ..*member
            };
            estimate.n_tracked_set += 1;
        }
        estimate.tracked_set_dropped = self.dropped;
    }
}

/// The 0.999 quantile of χ²(ν): the table of `wrench` to ν = 12, the Wilson–Hilferty approximation
/// ν (1 − a + z √a)³, a = 2/(9ν), z the normal 0.999 quantile, beyond (within 0.1 % there).
fn consistency_bound(dof: usize) -> f64 {
    const Z_999: f64 = 3.090_232;
    if dof <= 12 {
        return chi2_bound(dof);
    }
    let v = dof as f64;
    let a = 2.0 / (9.0 * v);
    v * (1.0 - a + Z_999 * a.sqrt()).powi(3)
}

/// The least penalised residual of the summed calls `evidence` over the triangle `face` and the friction
/// cone at it (see [`TrackedSet`]); `None` where the centroid's fit is undefined.
fn fit_face(evidence: &LinkEvidence, surface: &LinkSurface, face: usize) -> Option<FaceFit> {
    let inward = -surface.normal(face);
    let tangents = face_tangents(surface, face);
    let mut point = surface.centroid(face);
    let mut fit = evidence.fit(&point, &inward)?;
    for _ in 0..SET_STEPS {
        let (normal, rhs) = evidence.gauss_newton(&point, &fit.force, &tangents);
        let Some(step) = Spd::factor(&normal).map(|c| c.solve(&rhs)) else {
            break;
        };
        let along = tangents[0] * step[3] + tangents[1] * step[4];
        let better = (0..=SET_HALVINGS).find_map(|halving| {
            let moved = point + along * 0.5f64.powi(halving as i32);
            let next_point = surface.closest_point_on_face(face, &moved);
            let next = evidence.fit(&next_point, &inward)?;
            (next.penalised < fit.penalised).then_some((next_point, next))
        });
        let Some((next_point, next)) = better else {
            break;
        };
        (point, fit) = (next_point, next);
    }
    Some(FaceFit {
        point,
        force: fit.force,
        penalised: fit.penalised,
        log_likelihood: fit.log_likelihood,
    })
}
