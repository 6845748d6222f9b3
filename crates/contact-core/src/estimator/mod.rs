//! The estimator: owns every buffer it needs, runs the pipeline of thesis §4.2/§4.4 per call, and never
//! allocates or panics after [`Estimator::new`].
//!
//! Pipeline per call: validate input → forward kinematics → k-range (4.26) → for each k, from k_max down:
//! the wrench solution set of the extended system (4.2)–(4.4) → action line(s) (4.9)–(4.11) → all
//! intersections with Ω_k through the BVH, friction-cone filtered (4.13) (Algorithm 9) → optionally the
//! constrained Gauss–Newton refinement (Algorithm 13) → covariances (4.32), (4.34), (4.42) → the solution
//! sets of §4.3 (`line_hits`, `candidates`, `solution_sets`, `face_fits` for Approach 1) → the kind of
//! answer. The published methods then select by the thesis's rules (Hypotheses 5–8,
//! `published_selection`). The enhanced method decides by evidence instead, in the stages of this folder:
//! `evidence` (the likelihood of a point of a link), `modes` (the surface fit of `surface_fit` from every
//! geometric candidate and from spread seed faces, on every link of the k-range), `thick_set` (the
//! χ²-thick solution set over the face graph), `posterior` (its cells, their probabilities, the most
//! probable selected), sequenced by `evidence_decision`. Over the calls: `contact_tracking` (each contact
//! tracked on its link, `face_filter` its births where samples leave a curve), `tracked_call` (a call with
//! the tracker) and `two_contacts` (Algorithm 16).

use nalgebra::{Isometry3, Matrix6, Point3, Vector3, Vector6};

use crate::approach1::BestFits;
use crate::estimate::{Candidate, Estimate, MAX_CANDIDATES, Origin};
use crate::history::{History, MAX_HISTORY, Prediction};
use crate::kinematics::Kinematics;
use crate::linearised::MAX_ITERATIONS;
use crate::model::{LinkSurface, MAX_JOINTS, RobotModel};
use crate::solution_set::ShoulderSet;
use crate::wrench::{ActionLine, ExtendedSystem, KRange, Solved, chi2_bound, k_range};
use contact_tracking::ContactTracker;
use evidence::{ForceModel, LinkEvidence};
use line_hits::CurveStarts;
use modes::Modes;
use posterior::PosteriorWorkspace;
use surface_fit::FitContext;
use thick_set::ThickSetWorkspace;
use tracked_call::SearchedPoints;
use two_contacts::HeldContact;

mod candidates;
mod config;
mod contact_tracking;
mod evidence;
mod evidence_decision;
mod face_filter;
mod face_fits;
mod hypothesis_update;
mod line_hits;
mod modes;
mod posterior;
mod published_selection;
mod solution_sets;
mod surface_fit;
mod thick_set;
mod tracked_call;
mod tracked_set;
mod two_contacts;

use crate::error::EstimateError;
pub use config::{Config, ConfigError, Method};
#[cfg(feature = "sim")]
pub(crate) use face_filter::leaves_the_point_free;

/// Spread of the history prior (Hypothesis 8) when the previous estimate has no covariance (a solution-set
/// member): loose enough that any point the torques determine overrides it, tight enough to pick one member
/// of a solution set.
const PRIOR_POINT_SIGMA: f64 = 0.1; // m
const PRIOR_FORCE_SIGMA: f64 = 100.0; // N

/// How far a contact may move and its force change between two calls, as standard deviations: the process
/// noise added to the previous estimate's covariance to make the prior (1 mm and 1 N per call cover a hand
/// sliding at 1 m/s and pushing up at 1 kN/s at 1 kHz).
const PROCESS_POINT_SIGMA: f64 = 1e-3; // m
const PROCESS_FORCE_SIGMA: f64 = 1.0; // N

/// Chance per call that the contact the history follows ended and another began elsewhere: the floor of
/// the history's prior relative to the uniform prior.
const NEW_CONTACT: f64 = 1e-3;

/// Largest force a solution set reports: the cap of a d = 3 force range, where the torques leave the
/// magnitude along x − S free, and the bound beyond which a pencil piece is dropped.
const MAX_SET_FORCE: f64 = 1e4; // N

/// Face centres Approach 1 contributes for the shoulder-point sets that came out empty.
const EMPTY_SET_STAND_INS: usize = 4;
/// Angle about the shoulder point within which an emptied set's faces are refitted [rad].
const EMPTY_SET_WEDGE: f64 = 0.1;

/// A face whose centroid's residual exceeds this multiple of the χ² bound is not examined further for a
/// surface-region set.
const NEAR_SET: f64 = 10.0;
/// Subdivisions per edge of the barycentric grid (15 points) on which a face near a surface-region set is tested.
const FACE_GRID: usize = 4;
/// [`PointSystem::isotropy`] above which, with the residual passing, a face's least-squares force counts as
/// well determined.
const GRID_ISOTROPY: f64 = 1e-3;
/// Angle beyond the cone's half-angle [rad] past which a well-determined force cannot turn into the cone
/// within one face.
const GRID_CONE_MARGIN: f64 = 0.3;

/// Wrench standard deviation, relative to the largest torque over a 1 m lever, beyond which the extended
/// system's weakest direction counts as free.
const FREE_WRENCH: f64 = 0.3;

/// Link k's surface and pose, and an action line's point and direction in the link frame.
type LineOnLink<'m> = (&'m LinkSurface, Isometry3<f64>, Point3<f64>, Vector3<f64>);

/// A point of a solution set with the force there.
type PointForce = (Point3<f64>, Vector3<f64>);

/// An action line solved for link k, with what produced it.
#[derive(Clone, Copy, Debug, Default)]
struct SolvedLine {
    k: usize,
    /// Reference point of the wrench.
    p0: Point3<f64>,
    wrench: Vector6<f64>,
    /// cov(Ŵ) (4.32), when the wrench is the unique least-squares solution.
    covariance: Option<Matrix6<f64>>,
    line: ActionLine,
}

/// Real-time contact estimator over one robot model.
pub struct Estimator<'m> {
    model: &'m RobotModel,
    config: Config,
    /// 1/σ_i².
    weights: [f64; MAX_JOINTS],
    /// σ_i².
    variances: [f64; MAX_JOINTS],
    thresholds: [f64; MAX_JOINTS],
    kin: Kinematics,
    /// Action lines of the current call (at most two per link: the k = 5 quadric has two roots).
    lines: [SolvedLine; 2 * MAX_JOINTS],
    history: History,
    /// Bit k set: link k's action line is too weakly determined, its hits belong to a d = 2 set.
    ambiguous_links: u32,
    /// Bit k set: link k's shoulder-point set (§4.3.1) came out empty this call; its plane Π (S, unit
    /// normal) is kept in `empty_set_planes[k]`.
    empty_set_links: u32,
    empty_set_planes: [(Point3<f64>, Vector3<f64>); MAX_JOINTS + 1],
    /// Bit k set: link k's torques leave an exactly singular family with no line or plane of solutions (the
    /// stretched arm): a surface region.
    region_links: u32,
    /// Where the exact action lines of a region link's two-dimensional family meet its surface: starts of
    /// the thick set (`line_hits::CurveStarts`).
    curve_starts: CurveStarts,
    /// Approach 1's running best faces.
    best_faces: BestFits<MAX_CANDIDATES>,
    force_model: ForceModel,
    /// The evidence of each link of the current call's k-range, at index k.
    evidence: [Option<LinkEvidence>; MAX_JOINTS + 1],
    modes: Modes,
    thick_set: ThickSetWorkspace,
    posterior: PosteriorWorkspace,
    tracker: ContactTracker,
    /// With tracking and `multiple_contacts`: the first of two contacts, held while the tracker follows the
    /// second (`two_contacts`).
    held: Option<HeldContact>,
    /// A settled contact that stopped explaining the torques, kept as the first of two for the calls left
    /// (`two_contacts`).
    pending: Option<two_contacts::Pending>,
    /// The first of two as it was held, once the second ended (`two_contacts`).
    restored: Option<HeldContact>,
    /// Calls in a row whose torques left by the held contact stayed under the detection thresholds.
    quiet: usize,
    /// Calls in a row whose torques left by the held contact no one contact explained (`two_contacts`).
    unexplained: usize,
    /// Calls the tracker followed alone since the last single-sample search (`Config::search_every`).
    unsearched: usize,
    /// The last single-sample search's plausible candidates, refitted on the calls the tracker answers alone.
    searched_points: SearchedPoints,
    estimate: Estimate,
}

/// What the stages of one call read: the model, the configuration's kinematics, the torques and the
/// evidence of the k-range's links.
pub(crate) struct Stage<'a> {
    pub model: &'a RobotModel,
    pub kin: &'a Kinematics,
    pub tau: &'a [f64],
    pub weights: &'a [f64],
    pub config: &'a Config,
    pub evidence: &'a [Option<LinkEvidence>; MAX_JOINTS + 1],
    /// Bit k: link k's torques leave a surface region.
    pub region_links: u32,
}

impl Stage<'_> {
    /// The surface fit on link k, if k is in the k-range and has a surface.
    pub fn fit_context(&self, k: usize) -> Option<FitContext<'_>> {
        Some(FitContext {
            kin: self.kin,
            surface: self.model.surface(k)?,
            evidence: self.evidence.get(k)?.as_ref()?,
            tau: self.tau,
            weights: self.weights,
            max_iterations: self.config.max_refine_iterations,
            tolerance: self.config.refine_tolerance,
        })
    }
}

impl<'m> Estimator<'m> {
    /// Validates `config` against `model` and preallocates everything a call needs.
    pub fn new(model: &'m RobotModel, config: Config) -> Result<Self, ConfigError> {
        let n = model.n_joints();
        if config.torque_sigma.len() != n {
            return Err(ConfigError::SigmaLength {
                expected: n,
                got: config.torque_sigma.len(),
            });
        }
        let mut weights = [0.0; MAX_JOINTS];
        let mut variances = [0.0; MAX_JOINTS];
        let mut thresholds = [0.0; MAX_JOINTS];
        for (i, &s) in config.torque_sigma.iter().enumerate() {
            if !(s.is_finite() && s > 0.0) {
                return Err(ConfigError::SigmaValue { index: i, value: s });
            }
            weights[i] = 1.0 / (s * s);
            variances[i] = s * s;
            thresholds[i] = config.detection_sigmas * s;
        }
        if config.friction.is_nan() || config.friction < 0.0 {
            return Err(ConfigError::Friction(config.friction));
        }
        if !(config.detection_sigmas.is_finite() && config.detection_sigmas >= 0.0) {
            return Err(ConfigError::Detection(config.detection_sigmas));
        }
        if !(config.refine_tolerance.is_finite() && config.refine_tolerance > 0.0) {
            return Err(ConfigError::Tolerance(config.refine_tolerance));
        }
        if config.history_length > MAX_HISTORY {
            return Err(ConfigError::History(config.history_length));
        }
        if !(config.force_prior_sigma.is_finite() && config.force_prior_sigma > 0.0) {
            return Err(ConfigError::ForcePrior(config.force_prior_sigma));
        }
        if !(0.0..1.0).contains(&config.normal_push_probability) {
            return Err(ConfigError::NormalPush(config.normal_push_probability));
        }
        let tangential = config.normal_push_tangential_sigma;
        if !(tangential.is_finite() && tangential > 0.0) {
            return Err(ConfigError::NormalPushSigma(tangential));
        }
        let force_model = ForceModel::new(config.force_prior_sigma, config.friction)
            .with_normal_push(config.friction, config.normal_push_probability, tangential);
        Ok(Self {
            model,
            history: History::new(config.history_length),
            ambiguous_links: 0,
            empty_set_links: 0,
            empty_set_planes: [(Point3::origin(), Vector3::zeros()); MAX_JOINTS + 1],
            region_links: 0,
            curve_starts: CurveStarts::default(),
            force_model,
            evidence: [None; MAX_JOINTS + 1],
            modes: Modes::new(),
            thick_set: ThickSetWorkspace::new(model),
            posterior: PosteriorWorkspace::new(),
            tracker: ContactTracker::new(model, force_model),
            held: None,
            pending: None,
            restored: None,
            unexplained: 0,
            quiet: 0,
            unsearched: 0,
            searched_points: SearchedPoints::default(),
            config,
            weights,
            variances,
            thresholds,
            kin: Kinematics::new(model),
            lines: [SolvedLine::default(); 2 * MAX_JOINTS],
            best_faces: BestFits::new(),
            estimate: Estimate::default(),
        })
    }

    /// The robot model the estimator was built for.
    pub fn model(&self) -> &'m RobotModel {
        self.model
    }
    /// The settings the estimator was built with (validated by [`Estimator::new`]).
    pub fn config(&self) -> &Config {
        &self.config
    }
    /// Forgets the history (Hypothesis 8): the next call is treated as a new contact.
    pub fn reset(&mut self) {
        self.history.clear();
        self.tracker.clear();
        self.held = None;
        self.pending = None;
        self.restored = None;
    }

    /// Whether a call with these inputs would succeed without detecting a contact (every |τ_i| under its
    /// threshold, Table 4.4). Such a call clears the history, so every estimate after it is independent of
    /// the calls before it: a time series can be cut there and its pieces estimated apart, in parallel,
    /// with results identical to one pass. Needs no kinematics; no allocation.
    pub fn ends_contact(&self, q: &[f64], tau_ext: &[f64]) -> bool {
        self.validate(q, tau_ext).is_ok() && self.below_thresholds(tau_ext)
    }

    /// The k-range (4.26) of `tau`, `None` without contact.
    fn k_range_of(&self, tau: &[f64]) -> Option<KRange> {
        let n = self.model.n_joints();
        k_range(
            &self.kin,
            tau,
            &self.weights[..n],
            &self.variances[..n],
            &self.thresholds[..n],
        )
    }

    /// Σ_i r_i²/σ_i²: the weighted squared norm of torques (or residuals) `r`.
    fn weighted_square(&self, r: &[f64]) -> f64 {
        r.iter().zip(&self.weights).map(|(r, w)| w * r * r).sum()
    }

    /// Every |τ_i| under its detection threshold: no contact at all.
    fn below_thresholds(&self, tau: &[f64]) -> bool {
        let n = self.model.n_joints();
        tau.iter()
            .zip(&self.thresholds[..n])
            .all(|(t, threshold)| t.abs() < *threshold)
    }

    /// Kinematics of the last successful call.
    pub fn kinematics(&self) -> &Kinematics {
        &self.kin
    }

    /// The estimate of the last successful call (what [`Estimator::estimate`] returned), to read next to
    /// its [`kinematics`](Self::kinematics); empty (no contact) before the first.
    pub fn last_estimate(&self) -> &Estimate {
        &self.estimate
    }

    /// Estimates the contact(s) explaining `tau_ext` at `q`. No heap allocation, no panic.
    ///
    /// With [`Config::multiple_contacts`], Algorithm 16: when no single contact explains the torques (the
    /// selected candidate fails the χ² test) but the previous call held one, that contact is assumed to stay
    /// where it was on its link with the same force (the thesis's two assumptions: contacts appear one after
    /// another, the first does not move), its torques are subtracted, and the rest is identified as a second
    /// contact. The estimate then describes the second and [`Estimate::held`] the first. If the two together
    /// explain the torques no better, the single-contact estimate stands. With tracking, the held contact
    /// is the tracker's settled one and the tracker follows the second (`two_contacts`).
    pub fn estimate(&mut self, q: &[f64], tau_ext: &[f64]) -> Result<&Estimate, EstimateError> {
        self.validate(q, tau_ext)?;
        self.kin.update(self.model, q);
        if self.config.tracking && self.config.method == Method::Enhanced {
            if self.config.multiple_contacts {
                self.track_two_contacts(tau_ext);
            } else {
                self.track(tau_ext);
            }
            return Ok(&self.estimate);
        }
        if !self.identify(tau_ext, true) {
            self.history.clear();
            return Ok(&self.estimate);
        }
        if self.config.multiple_contacts && !self.explained() && self.split_held_selection(tau_ext)
        {
            // The history keeps following the first contact, which is assumed not to move.
            return Ok(&self.estimate);
        }
        self.remember_selection();
        Ok(&self.estimate)
    }

    /// One single-contact identification of `tau` into `self.estimate`, from the k-range to the selection;
    /// `with_history` lets Hypothesis 8 take part. Returns whether a contact was detected.
    fn identify(&mut self, tau_ext: &[f64], with_history: bool) -> bool {
        let n = self.model.n_joints();
        self.estimate.clear();
        self.ambiguous_links = 0;
        self.empty_set_links = 0;
        self.region_links = 0;
        self.curve_starts.clear();
        let (weights, variances) = (self.weights, self.variances);
        let (weights, variances) = (&weights[..n], &variances[..n]);
        // Algorithm 9 solves (4.4) with the plain pseudoinverse; the enhanced pipeline weights by Σ_τ⁻².
        let row_weights = match self.config.method {
            Method::Conventional => &[1.0; MAX_JOINTS][..n],
            Method::Enhanced | Method::Approach1 => weights,
        };
        let Some(range) = k_range(
            &self.kin,
            tau_ext,
            weights,
            variances,
            &self.thresholds[..n],
        ) else {
            return false;
        };
        let (k_min, k_max) = (range.k_min, range.k_max);
        self.estimate.k_range = Some((k_min, k_max));
        if self.config.method == Method::Approach1 {
            self.approach1(k_min, k_max, tau_ext);
            let prediction = with_history
                .then(|| self.predict(k_min, k_max, tau_ext))
                .flatten();
            self.classify(false, k_max);
            self.select(k_min, k_max, tau_ext, prediction.as_ref());
            return true;
        }
        let mut n_lines = 0;
        let mut best_d = usize::MAX;
        for k in (k_min..=k_max).rev() {
            // Arms whose first three axes meet (iiwa, Panda): the torques' solution set about the shoulder
            // tells whether link k has one action line (d = 1, below) or a pencil or plane of them.
            if let Some(set) = ShoulderSet::solve(&self.kin, tau_ext, weights, k)
                .filter(|set| set.rank_deficiency >= 2)
            {
                best_d = best_d.min(set.rank_deficiency);
                self.solution_set(k, &set, tau_ext);
                continue;
            }
            let p0 = self.kin.joint_origin(k);
            let mut wrenches = [Vector6::zeros(); 2];
            // The k-range test solved the same weighted system already (not the unweighted one of the
            // conventional method).
            let solved = range
                .solved(k)
                .filter(|_| self.config.method != Method::Conventional)
                .unwrap_or_else(|| {
                    let system =
                        ExtendedSystem::build(&self.kin, tau_ext, row_weights, variances, k, p0);
                    match system.solve_unique() {
                        Some((w, cov)) => Solved::Unique(w, cov),
                        None => Solved::Family(system.solution_family(0.0)),
                    }
                });
            // Near a kinematic singularity the unique wrench fits noise along a direction the torques hardly
            // fix (§4.4.2): if its standard deviation there exceeds FREE_WRENCH × the torque scale over a 1 m
            // lever, its line is kept (it is exact without noise) and the Σ_τ⁻²-weighted family with that
            // direction left free is searched for a set as well.
            let floor = FREE_WRENCH * tau_ext[..k].iter().fold(0.0f64, |m, t| m.max(t.abs()));
            let (count, covariance, family) = match solved {
                Solved::Unique(w, cov) => {
                    wrenches[0] = w;
                    let family = (largest_eigenvalue(&cov) > floor * floor).then(|| {
                        ExtendedSystem::build(&self.kin, tau_ext, weights, variances, k, p0)
                            .solution_family(1.0 / (floor * floor))
                    });
                    (1, Some(cov), family)
                }
                Solved::Family(family) => (family.pure_forces(&mut wrenches), None, Some(family)),
            };
            let mut link_d = family.map_or(1, |f| f.null_dim.max(1));
            if self.model.surface(k).is_none() {
                best_d = best_d.min(link_d);
                continue;
            }
            // An exactly singular family of two or more free directions and no pure-force line (the stretched
            // arm, or k = 4 on an arm without a shoulder point): no plane holds the set, so the faces are
            // tested one by one.
            if count == 0 && k >= 4 && family.is_some_and(|f| f.null_dim >= 2) {
                self.region_links |= 1 << k;
                // The enhanced method's thick set covers the region, grown from the seed faces and from
                // where the family's exact action lines meet the link; the published methods scan every
                // face of the link.
                if self.config.method != Method::Enhanced {
                    self.surface_set(k, tau_ext);
                } else if let Some(family) = family {
                    self.curve_starts(k, &p0, &family);
                }
                best_d = best_d.min(link_d);
                continue;
            }
            let ill_conditioned = covariance.is_some() && family.is_some();
            for wrench in wrenches[..count].iter().copied() {
                let Some(line) = ActionLine::from_wrench(&p0, &wrench)
                    .filter(|line| line.force.norm() <= MAX_SET_FORCE)
                else {
                    continue;
                };
                let solved = SolvedLine {
                    k,
                    p0,
                    wrench,
                    covariance,
                    line,
                };
                let before = self.estimate.len;
                self.exact_hits(&solved, tau_ext);
                let hit = self.estimate.len > before;
                // The torques may fix this line too weakly to trust it (§4.4.2): then the plane of lines they
                // allow is the set, and the line's hits are members of it. Only the exactly determined k = 5
                // line (the thesis's link-5 case) is reported as a set whatever its hits; with k ≥ 6 the
                // redundant torques make a wide line noisy rather than a pencil, so its set is only searched
                // when the line meets no feasible point. A line that meets none is treated as singular too
                // (Fig. 4.12: no-intersection cases "required additional processing"): the χ²-consistent band
                // of its plane, if it touches the surface, stands in for the fallback. An ill-conditioned
                // unique line is no place to linearise at: the family's W₀ below is.
                if let Some(lin) = self
                    .linearise(&solved, tau_ext, 0)
                    .filter(|_| !ill_conditioned && (k <= 5 || !hit))
                {
                    link_d = lin.rank_deficiency;
                    let promoted = lin.rank_deficiency == 2;
                    let wanted = (promoted || !hit) && lin.rank_deficiency <= 2;
                    if let Some(normal) = lin.plane_normal.filter(|_| wanted) {
                        if promoted && k <= 5 {
                            self.ambiguous_links |= 1 << k;
                        }
                        self.linearised_set(k, &lin, &normal, promoted, tau_ext);
                    }
                }
                self.lines[n_lines] = solved;
                n_lines += 1;
            }
            // An ill-conditioned unique wrench (near a kinematic singularity): the least wrench W₀ of the
            // family that leaves its weak direction free starts the partial solution of the set. Exactly
            // singular families (the stretched arm) are not linearised: their sets are not planes.
            if let Some(family) = family.filter(|_| ill_conditioned) {
                let least = ActionLine::from_wrench(&p0, &family.particular)
                    .filter(|line| line.force.norm() <= MAX_SET_FORCE);
                if let Some(line) = least {
                    let solved = SolvedLine {
                        k,
                        p0,
                        wrench: family.particular,
                        covariance: None,
                        line,
                    };
                    if let Some(lin) = self.linearise(&solved, tau_ext, MAX_ITERATIONS)
                        && lin.rank_deficiency == 2
                        && let Some(normal) = lin.plane_normal
                    {
                        link_d = 2;
                        self.linearised_set(k, &lin, &normal, true, tau_ext);
                    }
                }
            }
            best_d = best_d.min(link_d);
        }
        // Only when no line meets a feasible point anywhere in the k-range does the fallback run: it is the
        // costly query, and an exact intersection on one link beats an approximate point on another.
        if self.estimate.len == 0 {
            for i in 0..n_lines {
                let solved = self.lines[i];
                self.fallback(&solved, tau_ext);
            }
        }
        // A shoulder-point set that noise emptied — its plane Π ⊥ M_S tilted off the truth, or the set's
        // forces pushed out of every cone they meet (d = 3 on a link around the axis through S) — is stood in
        // for by Approach 1 (Algorithm 14) on the faces of that link near Π, flagged approximate: only when no
        // candidate explains the torques, which keeps the extra fits off the common path.
        let explained = self.estimate.candidates().iter().any(|c| passes_chi2(c, n));
        if self.empty_set_links != 0 && !explained {
            self.stand_in_for_empty_sets(k_min, k_max, tau_ext);
        }
        let prediction = with_history
            .then(|| self.predict(k_min, k_max, tau_ext))
            .flatten();
        self.estimate.rank_deficiency = Some(best_d.min(if k_max <= 2 { 4 } else { usize::MAX }));
        self.classify(n_lines > 0, k_max);
        if self.config.method == Method::Enhanced {
            self.decide_by_evidence(k_min, k_max, tau_ext, prediction.as_ref());
        } else {
            self.select(k_min, k_max, tau_ext, prediction.as_ref());
        }
        true
    }

    /// History's prediction on a link of the k-range, and the candidate refined from it (Hypothesis 8).
    fn predict(&mut self, k_min: usize, k_max: usize, tau: &[f64]) -> Option<Prediction> {
        let prediction = self
            .history
            .predict(self.model, &self.kin)
            .filter(|p| (k_min..=k_max).contains(&p.link))?;
        self.candidate_from_prediction(&prediction, tau);
        Some(prediction)
    }

    fn remember_selection(&mut self) {
        if let Some(c) = self.estimate.selected() {
            let c = *c;
            self.history.push(
                &self.kin,
                c.link,
                c.face,
                &c.point,
                &c.force,
                c.covariance.as_ref(),
            );
        }
    }

    /// The call's input checked: q within the joint limits, n finite torques.
    pub(crate) fn validate(&self, q: &[f64], tau: &[f64]) -> Result<(), EstimateError> {
        self.model
            .check_configuration(q, self.config.joint_limit_tolerance)?;
        let n = self.model.n_joints();
        if tau.len() != n {
            return Err(EstimateError::TauLength {
                expected: n,
                got: tau.len(),
            });
        }
        if let Some((index, &value)) = tau.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(EstimateError::TauNotFinite { index, value });
        }
        Ok(())
    }
}

/// Whether a candidate's residual over n joints passes the χ² test at 99.9 %: n − 5 degrees of freedom for
/// F and a surface point fitted to the torques; n for a candidate fitted with the history prior, whose
/// pseudo-observations pin those parameters.
fn passes_chi2(c: &Candidate, n: usize) -> bool {
    let dof = if c.origin == Origin::History {
        n
    } else {
        n.saturating_sub(5)
    };
    c.residual <= chi2_bound(dof)
}

/// The prior's information: (cov + Q)⁻¹ of the previous estimate with the process noise Q, or the weak fixed
/// prior when there is no covariance (or it is not positive definite).
fn prior_information(covariance: Option<&Matrix6<f64>>) -> Matrix6<f64> {
    let weak = Matrix6::from_diagonal(&Vector6::new(
        PRIOR_FORCE_SIGMA.powi(-2),
        PRIOR_FORCE_SIGMA.powi(-2),
        PRIOR_FORCE_SIGMA.powi(-2),
        PRIOR_POINT_SIGMA.powi(-2),
        PRIOR_POINT_SIGMA.powi(-2),
        PRIOR_POINT_SIGMA.powi(-2),
    ));
    let process = Matrix6::from_diagonal(&Vector6::new(
        PROCESS_FORCE_SIGMA.powi(2),
        PROCESS_FORCE_SIGMA.powi(2),
        PROCESS_FORCE_SIGMA.powi(2),
        PROCESS_POINT_SIGMA.powi(2),
        PROCESS_POINT_SIGMA.powi(2),
        PROCESS_POINT_SIGMA.powi(2),
    ));
    covariance
        .and_then(|c| (c + process).cholesky())
        .map(|c| c.inverse() + weak)
        .unwrap_or(weak)
}

/// Largest eigenvalue of a symmetric positive semi-definite 6×6 matrix by power iteration (its Rayleigh
/// quotient after a fixed number of steps, a lower bound that converges fast for the well-separated top
/// eigenvalue of an ill-conditioned covariance): a full eigen-decomposition per wrench would cost more than
/// the solve.
fn largest_eigenvalue(m: &Matrix6<f64>) -> f64 {
    let mut v = Vector6::repeat(1.0);
    for _ in 0..16 {
        let w = m * v;
        let norm = w.norm();
        if !(norm > 0.0 && norm.is_finite()) {
            return norm;
        }
        v = w / norm;
    }
    v.dot(&(m * v))
}
