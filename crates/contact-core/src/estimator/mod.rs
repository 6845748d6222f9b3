//! The estimator: owns every buffer it needs, runs the pipeline of thesis §4.2/§4.4 per call, and never
//! allocates or panics after [`Estimator::new`].
//!
//! Pipeline per call: validate input → forward kinematics → k-range (4.26) → for each k, from k_max down:
//! the wrench solution set of the extended system (4.2)–(4.4) → action line(s) (4.9)–(4.11) → all
//! intersections with Ω_k through the BVH, friction-cone filtered (4.13) (Algorithm 9) → optionally the
//! constrained Gauss–Newton refinement (Algorithm 13) → covariances (4.32), (4.34), (4.42) → the solution
//! sets of §4.3 → the kind of answer. The published methods then select by the thesis's rules
//! (Hypotheses 5–8). The enhanced method decides by evidence instead, in the stages of this folder:
//! `evidence` (the likelihood of a point of a link), `modes` (the surface fit of `surface_fit` from every
//! geometric candidate and from spread seed faces, on every link of the k-range), `thick_set` (the
//! χ²-thick solution set over the face graph), `posterior` (its cells, their probabilities, the most
//! probable selected).

use nalgebra::{Isometry3, Matrix3, Matrix6, Point3, Vector3, Vector6};

use crate::approach1::{BestFits, fit_faces};
use crate::estimate::{Candidate, Estimate, FaceMember, Kind, MAX_CANDIDATES, Origin, Segment};
use crate::friction::{in_friction_cone, turn_into_friction_cone};
use crate::history::{History, MAX_HISTORY, Prediction};
use crate::kinematics::Kinematics;
use crate::linearised::{Linearised, MAX_ITERATIONS, PointSystem, force_at_point};
use crate::model::{LinkSurface, MAX_JOINTS, RobotModel};
use crate::refine::{FaceContact, Prior, RefineSettings, refine};
use crate::solution_set::{ForceSet, ShoulderSet, cone_pieces};
use crate::wrench::{ActionLine, ExtendedSystem, Solved, chi2_bound, k_range};
use evidence::{ForceModel, LinkEvidence};
use modes::Modes;
use posterior::PosteriorWorkspace;
use surface_fit::{FitContext, weighted_residual};
use thick_set::{SetContext, Start, ThickSetWorkspace};

mod config;
mod evidence;
mod modes;
mod posterior;
mod surface_fit;
mod thick_set;

pub use config::{Config, ConfigError, EstimateError, IIWA_TORQUE_SIGMA, Method};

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
    /// Approach 1's running best faces.
    best_faces: BestFits<MAX_CANDIDATES>,
    force_model: ForceModel,
    /// The evidence of each link of the current call's k-range, at index k.
    evidence: [Option<LinkEvidence>; MAX_JOINTS + 1],
    modes: Modes,
    thick_set: ThickSetWorkspace,
    posterior: PosteriorWorkspace,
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
        Ok(Self {
            model,
            history: History::new(config.history_length),
            ambiguous_links: 0,
            empty_set_links: 0,
            empty_set_planes: [(Point3::origin(), Vector3::zeros()); MAX_JOINTS + 1],
            region_links: 0,
            force_model: ForceModel::new(config.force_prior_sigma, config.friction),
            evidence: [None; MAX_JOINTS + 1],
            modes: Modes::new(),
            thick_set: ThickSetWorkspace::new(model),
            posterior: PosteriorWorkspace::new(),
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

    pub fn model(&self) -> &'m RobotModel {
        self.model
    }
    pub fn config(&self) -> &Config {
        &self.config
    }
    /// Forgets the history (Hypothesis 8): the next call is treated as a new contact.
    pub fn reset(&mut self) {
        self.history.clear();
    }

    /// Whether a call with these inputs would succeed without detecting a contact (every |τ_i| under its
    /// threshold, Table 4.4). Such a call clears the history, so every estimate after it is independent of
    /// the calls before it: a time series can be cut there and its pieces estimated apart, in parallel,
    /// with results identical to one pass. Needs no kinematics; no allocation.
    pub fn ends_contact(&self, q: &[f64], tau_ext: &[f64]) -> bool {
        let n = self.model.n_joints();
        self.validate(q, tau_ext).is_ok()
            && tau_ext
                .iter()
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
    /// explain the torques no better, the single-contact estimate stands.
    pub fn estimate(&mut self, q: &[f64], tau_ext: &[f64]) -> Result<&Estimate, EstimateError> {
        self.validate(q, tau_ext)?;
        self.kin.update(self.model, q);
        if !self.identify(tau_ext, true) {
            self.history.clear();
            return Ok(&self.estimate);
        }
        let n = self.model.n_joints();
        let explained = |e: &Estimate| e.selected().is_some_and(|c| passes_chi2(c, n));
        if self.config.multiple_contacts
            && !explained(&self.estimate)
            && let Some(held) = self.history.latest(&self.kin)
        {
            let mut rest = [0.0; MAX_JOINTS];
            self.kin
                .joint_torques(held.link, &held.point, &held.force, &mut rest[..n]);
            for (r, t) in rest[..n].iter_mut().zip(tau_ext) {
                *r = t - *r;
            }
            if self.identify(&rest[..n], false) && explained(&self.estimate) {
                let residual = self.estimate.selected().map_or(0.0, |c| c.residual);
                self.estimate.held = Some(Candidate {
                    link: held.link,
                    point: held.point,
                    force: held.force,
                    face: held.face,
                    residual,
                    covariance: None,
                    origin: Origin::History,
                    approximate: false,
                    probability: 1.0,
                });
                // The history keeps following the first contact, which is assumed not to move.
                return Ok(&self.estimate);
            }
            self.identify(tau_ext, true);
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
                // The enhanced method's thick set covers the region (grown from the seed faces); the
                // published methods scan every face of the link.
                if self.config.method != Method::Enhanced {
                    self.surface_set(k, tau_ext);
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

    /// The enhanced method's decision (`modes`, `thick_set`, `posterior`): the surface fit on every link of
    /// the k-range from the geometric candidates and the seed faces, the χ²-thick set grown from those modes,
    /// its posterior cut into cells — the candidates, most probable first — and the selection of the most
    /// probable. The history's prediction, when there is one, is a prior on the contact point.
    fn decide_by_evidence(
        &mut self,
        k_min: usize,
        k_max: usize,
        tau: &[f64],
        prediction: Option<&Prediction>,
    ) {
        let n = self.model.n_joints();
        self.load_evidence(k_min, k_max, tau);
        let bound = chi2_bound(n.saturating_sub(3));
        let stage = Stage {
            model: self.model,
            kin: &self.kin,
            tau,
            weights: &self.weights[..n],
            config: &self.config,
            evidence: &self.evidence,
            region_links: self.region_links,
        };
        modes::collect(&stage, self.estimate.candidates(), bound, &mut self.modes);
        let set = SetContext {
            stage: &stage,
            modes: self.modes.as_slice(),
            bound,
        };
        let mode_starts = self.modes.as_slice().iter().map(|m| Start {
            link: m.link,
            face: m.face,
            forced: true,
        });
        let seed_starts = self.modes.seed_starts[..self.modes.n_seed_starts]
            .iter()
            .map(|&(link, face)| Start {
                link,
                face,
                forced: false,
            });
        let truncated = thick_set::grow(
            &set,
            mode_starts.chain(seed_starts),
            &mut self.thick_set,
            &mut self.estimate,
        );
        // The history's prior on the point, against the uniform prior over the k-range's area: a Gaussian
        // about the prediction, mixed with the chance that the touch ended and another began within one
        // call — so that evidence of a new contact elsewhere outweighs it instead of being held off by it.
        let area: f64 = (k_min..=k_max)
            .filter_map(|k| self.model.surface(k))
            .map(|s| s.total_area())
            .sum();
        let history_information = prediction.map(|p| {
            let information = prior_information(p.covariance.as_ref());
            let point = information.fixed_view::<3, 3>(3, 3).into_owned();
            // The Gaussian's density on the surface over the uniform one: A λ̄ / 2π, λ̄ the mean information.
            let peak = area * point.trace() / (3.0 * std::f64::consts::TAU);
            (p.point, point, peak)
        });
        let log_prior = |_: usize, x: &Point3<f64>| {
            history_information.map_or(0.0, |(p, information, peak)| {
                let d = x - p;
                let gaussian = peak * (-0.5 * d.dot(&(information * d))).exp();
                (NEW_CONTACT + (1.0 - NEW_CONTACT) * gaussian).ln()
            })
        };
        let len = self.modes.len;
        posterior::rank(
            self.model,
            &self.kin,
            &mut self.modes.modes[..len],
            bound,
            &self.thick_set.log_mass,
            &self.thick_set.parent,
            log_prior,
            &mut self.posterior,
            &mut self.estimate,
        );
        self.estimate.truncated = truncated;
        posterior::candidates(
            &stage,
            self.modes.as_slice(),
            &self.posterior,
            &mut self.estimate,
        );
    }

    /// The evidence of each link of the k-range that has a surface.
    fn load_evidence(&mut self, k_min: usize, k_max: usize, tau: &[f64]) {
        let n = self.model.n_joints();
        self.evidence = [None; MAX_JOINTS + 1];
        for k in k_min.max(1)..=k_max.min(n) {
            if self.model.surface(k).is_some() {
                self.evidence[k] = Some(LinkEvidence::new(
                    &self.kin,
                    tau,
                    &self.weights[..n],
                    k,
                    self.force_model,
                ));
            }
        }
    }

    /// Approach 1 on the faces within `EMPTY_SET_WEDGE` of the plane Π of each emptied shoulder-point set, seen
    /// from S (the noise tilts Π about S): its best face centres become approximate candidates.
    fn stand_in_for_empty_sets(&mut self, k_min: usize, k_max: usize, tau: &[f64]) {
        self.best_faces.clear();
        for k in k_min..=k_max {
            if self.empty_set_links & (1 << k) == 0 {
                continue;
            }
            let Some(surface) = self.model.surface(k) else {
                continue;
            };
            let (shoulder, normal) = self.empty_set_planes[k];
            let pose = self.kin.link_pose(k);
            let (s_local, n_local) = (
                pose.inverse_transform_point(&shoulder),
                pose.inverse_transform_vector(&normal),
            );
            let near_plane = |face: usize| {
                let r = surface.centroid(face) - s_local;
                r.dot(&n_local).abs() <= EMPTY_SET_WEDGE.sin() * r.norm()
            };
            self.fit_link_faces(k, surface, tau, near_plane);
        }
        self.push_best_faces(EMPTY_SET_STAND_INS, true);
    }

    /// Approach 1's fits (Algorithm 14) of the faces of link k that `admit` accepts, offered to `best_faces`.
    fn fit_link_faces(
        &mut self,
        k: usize,
        surface: &LinkSurface,
        tau: &[f64],
        admit: impl Fn(usize) -> bool,
    ) {
        let n = self.model.n_joints();
        fit_faces(
            &self.kin,
            surface,
            k,
            n,
            tau,
            &self.weights[..n],
            self.config.friction,
            admit,
            &mut self.best_faces,
        );
    }

    /// The first `limit` of Approach 1's best face fits as candidates.
    fn push_best_faces(&mut self, limit: usize, approximate: bool) {
        for fit in self.best_faces.as_slice().iter().take(limit) {
            self.estimate.push(Candidate {
                link: fit.link,
                point: fit.point,
                force: fit.force,
                face: fit.face,
                residual: fit.residual,
                covariance: None,
                origin: Origin::Approach1,
                approximate,
                probability: 0.0,
            });
        }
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

    /// Enhanced Approach 1 (Algorithm 14) over the k-range: the lowest-residual face centres of all its links.
    fn approach1(&mut self, k_min: usize, k_max: usize, tau: &[f64]) {
        self.best_faces.clear();
        for k in k_min..=k_max {
            if let Some(surface) = self.model.surface(k) {
                self.fit_link_faces(k, surface, tau, |_| true);
            }
        }
        self.push_best_faces(MAX_CANDIDATES, false);
    }

    fn validate(&self, q: &[f64], tau: &[f64]) -> Result<(), EstimateError> {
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

    /// Link k's surface and pose, and the action line (point, force direction) in the link frame, where the
    /// mesh queries run.
    fn line_on_link(&self, solved: &SolvedLine) -> Option<LineOnLink<'m>> {
        let surface = self.model.surface(solved.k)?;
        let pose = *self.kin.link_pose(solved.k);
        let origin = pose.inverse_transform_point(&solved.line.point);
        let dir = pose.inverse_transform_vector(&solved.line.force);
        Some((surface, pose, origin, dir))
    }

    /// Algorithm 9 on one action line: every intersection with Ω_k whose face admits the force in its cone.
    fn exact_hits(&mut self, solved: &SolvedLine, tau: &[f64]) {
        let Some((surface, pose, origin, dir)) = self.line_on_link(solved) else {
            return;
        };
        let mu = self.config.friction;
        let mut hits = [(0usize, Point3::origin()); MAX_CANDIDATES];
        let mut n_hits = 0;
        let mut dropped = 0;
        surface.line_hits(&origin, &dir, |hit| {
            if in_friction_cone(&-surface.normal(hit.face), &dir, mu) {
                if n_hits < hits.len() {
                    hits[n_hits] = (hit.face, hit.point);
                    n_hits += 1;
                } else {
                    dropped += 1;
                }
            }
        });
        self.estimate.dropped += dropped;
        for &(face, local) in &hits[..n_hits] {
            let point = pose * local;
            let normal = pose.rotation * surface.normal(face);
            // Only the conventional candidate keeps this covariance; the enhanced one gets (4.42).
            let covariance = solved
                .covariance
                .filter(|_| self.config.method == Method::Conventional)
                .map(|c| conventional_covariance(&solved.p0, &solved.wrench, &c, &point, &normal));
            let start = FaceContact {
                point,
                force: solved.line.force,
                face,
            };
            self.add_candidate(solved.k, surface, start, covariance, false, tau);
        }
    }

    /// No feasible intersection anywhere (noise pushed the line off the surface, or out of every cone it
    /// meets): the feasible point of Ω_k nearest to the line stands in (Fig. 4.12c). If the force direction
    /// fits no face of the link at all, the nearest surface point (Fig. 4.12b) with the force turned into its
    /// cone. Either is flagged approximate and carries no conventional covariance: (4.34) describes a point
    /// on the line, which this point is not.
    fn fallback(&mut self, solved: &SolvedLine, tau: &[f64]) {
        let Some((surface, pose, origin, dir)) = self.line_on_link(solved) else {
            return;
        };
        let mu = self.config.friction;
        let nearest = surface
            .closest_feasible_to_line(&origin, &dir, &dir, mu)
            .or_else(|| surface.closest_to_line(&origin, &dir, |_| true));
        if let Some((face, local, _)) = nearest {
            let inward = -(pose.rotation * surface.normal(face));
            let start = FaceContact {
                point: pose * local,
                force: turn_into_friction_cone(&inward, &solved.line.force, mu),
                face,
            };
            self.add_candidate(solved.k, surface, start, None, true, tau);
        }
    }

    /// D_k (4.16) at the solved line's point nearest the link (Algorithm 15, lines 6–18): the noise-aware rank
    /// says whether the torques fix the line (d = 1) or only a plane of lines (d = 2). The closed-form line
    /// stands for the thesis's Gauss–Newton partial solution from the joint origin: it is the weighted
    /// least-squares solution already (for k = 5 both roots of the quadric), so `iterations` is 0 for it;
    /// the least wrench W₀ of a family is not a pure force and gets the Gauss–Newton steps.
    fn linearise(&self, solved: &SolvedLine, tau: &[f64], iterations: usize) -> Option<Linearised> {
        let (surface, pose, origin, dir) = self.line_on_link(solved)?;
        let (lo, hi) = surface.aabb();
        let centre = nalgebra::center(&lo, &hi);
        let along = (centre - origin).dot(&dir) / dir.norm_squared();
        let point = pose * (origin + dir * along);
        let n = self.model.n_joints();
        Linearised::solve(
            &self.kin,
            tau,
            &self.weights[..n],
            solved.k,
            (solved.line.force, point),
            0.5 * (hi - lo).norm(),
            iterations,
        )
    }

    /// The d = 2 set of an ill-conditioned link (§4.4.2, Algorithm 12 case d = 2 on the linearised plane
    /// (4.21)–(4.23)): the plane through the partial solution spanned by F and the line's free displacement,
    /// cut with Ω_k through the BVH. Each cut carries the weighted least-squares force at its centre;
    /// the cut belongs to the set when that force lies in its face's friction cone and explains the first k
    /// torques within the χ² bound (k − 3 degrees of freedom) — the noise, not the linearisation, limits how
    /// far the set reaches, and the slice only visits the band of the plane where the bound can hold. Its
    /// member with the least residual becomes a candidate: unlike an exact pencil, the residual varies over
    /// this set, and the least is the likeliest.
    ///
    /// With `promoted` false the line itself is fixed (d = 1) but meets no feasible point: the band is then
    /// the noise's alternatives to it, its segments carry d = 1 and its member is flagged approximate.
    fn linearised_set(
        &mut self,
        k: usize,
        lin: &Linearised,
        normal: &Vector3<f64>,
        promoted: bool,
        tau: &[f64],
    ) {
        let Some(surface) = self.model.surface(k) else {
            return;
        };
        let n = self.model.n_joints();
        let pose = *self.kin.link_pose(k);
        let (plane_point, plane_normal) = (
            pose.inverse_transform_point(&lin.point),
            pose.inverse_transform_vector(normal),
        );
        let (kin, weights, mu) = (&self.kin, &self.weights[..n], self.config.friction);
        let bound = chi2_bound(k.saturating_sub(3));
        let mut best: Option<(f64, FaceContact)> = None;
        let estimate = &mut self.estimate;
        let line_dir = pose.inverse_transform_vector(&lin.force);
        let f_hat = lin.force.normalize();
        let beyond_band = |x: &Point3<f64>| {
            let r = x - lin.point;
            (r - f_hat * f_hat.dot(&r)).norm() > lin.band
        };
        // Faces turned too far from the force for any member's force to enter their cone (the far side
        // of the link, mostly) are rejected before the force solve; 0.05 rad covers the linearisation.
        let widest_angle = mu.atan() + lin.max_turn + 0.05;
        let facing = |inward: &Vector3<f64>| {
            widest_angle >= std::f64::consts::PI || inward.dot(&f_hat) >= widest_angle.cos()
        };
        let visit = |face, a, b| {
            let (a, b) = (pose * a, pose * b);
            let inward = -(pose.rotation * surface.normal(face));
            let centre = nalgebra::center(&a, &b);
            if beyond_band(&centre) || !facing(&inward) {
                return;
            }
            let Some((force, residual)) = force_at_point(kin, tau, weights, k, &centre) else {
                return;
            };
            if residual > bound
                || force.norm() > MAX_SET_FORCE
                || !in_friction_cone(&inward, &force, mu)
            {
                return;
            }
            // One force per cut, at its centre, as Algorithm 12 does: the cuts are a face wide.
            estimate.push_segment(Segment {
                link: k,
                face,
                a,
                b,
                force_a: force,
                force_b: force,
                rank_deficiency: if promoted { 2 } else { 1 },
            });
            if best.as_ref().is_none_or(|(r, _)| residual < *r) {
                let member = FaceContact {
                    point: centre,
                    force,
                    face,
                };
                best = Some((residual, member));
            }
        };
        surface.plane_slice_near_line(
            &plane_point,
            &plane_normal,
            (&plane_point, &line_dir, lin.band),
            visit,
        );
        if let Some((_, member)) = best {
            self.push_candidate(k, member, None, Origin::SolutionSet, !promoted, tau);
        }
    }

    /// The surface-region set of link k ([`Kind::SurfaceRegion`]): the faces holding a point where the
    /// Σ_τ⁻²-weighted least-squares force explains the first k torques within χ²(k − 3) and lies in the
    /// face's friction cone. The exact solutions form curves on the surface (four independent torques for the
    /// five parameters of a contact) or regions (k = 4: three independent torques fix F at almost every
    /// point); the noise widens them. Each face is tested at its centroid and, when the centroid is within
    /// `NEAR_SET` × the bound, on a barycentric grid of `FACE_GRID` steps per edge: near the common axis the
    /// force changes fast across one face.
    /// Its member whose force is closest to the surface normal (Hypothesis 6) becomes a candidate. Every
    /// face of the link is visited — one least-squares solve each and up to 15 more near the set, far more
    /// work than any other call, but only in these exactly singular poses.
    fn surface_set(&mut self, k: usize, tau: &[f64]) {
        let Some(surface) = self.model.surface(k) else {
            return;
        };
        let n = self.model.n_joints();
        let pose = *self.kin.link_pose(k);
        let (kin, weights, mu) = (&self.kin, &self.weights[..n], self.config.friction);
        let bound = chi2_bound(k.saturating_sub(3));
        let mut best: Option<(f64, FaceContact)> = None;
        for face in 0..surface.face_count() {
            let inward = -(pose.rotation * surface.normal(face));
            let [a, b, c] = surface.vertices(face).map(|v| pose * v).map(|v| v.coords);
            let centroid = (a + b + c) / 3.0;
            let admits = |x: &Point3<f64>, force: &Vector3<f64>, residual: f64| {
                residual <= bound
                    && force.norm() <= MAX_SET_FORCE
                    && in_friction_cone(&inward, force, mu)
                    && force.iter().chain(x.coords.iter()).all(|v| v.is_finite())
            };
            let sample = |x: Vector3<f64>| {
                let x = Point3::from(x);
                force_at_point(kin, tau, weights, k, &x)
                    .map(|(f, r)| (x, f, r))
                    .filter(|(x, f, r)| admits(x, f, *r))
            };
            // The centroid decides whether the face is near the set at all: far from it every point's residual
            // is large. A near face whose centroid fails is tested on a barycentric grid (vertices, edge
            // points, interior) unless the force there is well determined, explains the torques and lies
            // far outside the cone (most faces of a k = 4 region): across one face it then turns too little
            // to enter the cone.
            let system = PointSystem::at(kin, tau, weights, k, &Point3::from(centroid));
            let at_centroid = system.solve();
            let near = at_centroid.is_some_and(|(_, r)| r <= NEAR_SET * bound);
            let settled = |force: &Vector3<f64>, residual: f64| {
                residual <= bound
                    && system.isotropy() >= GRID_ISOTROPY
                    && force.angle(&inward) >= mu.atan() + GRID_CONE_MARGIN
            };
            let admitted = at_centroid
                .map(|(f, r)| (Point3::from(centroid), f, r))
                .filter(|(x, f, r)| admits(x, f, *r))
                .or_else(|| {
                    let (force, residual) = at_centroid.filter(|_| near)?;
                    if settled(&force, residual) {
                        return None;
                    }
                    (0..=FACE_GRID).find_map(|i| {
                        (0..=FACE_GRID - i).find_map(|j| {
                            let (u, v) = (i as f64 / FACE_GRID as f64, j as f64 / FACE_GRID as f64);
                            sample(a + (b - a) * u + (c - a) * v)
                        })
                    })
                });
            let Some((point, force, residual)) = admitted else {
                continue;
            };
            self.estimate.push_face(FaceMember {
                link: k,
                face,
                force,
                residual,
                probability: 0.0,
            });
            let angle = force.angle(&inward);
            if best.as_ref().is_none_or(|(b, _)| angle < *b) {
                best = Some((angle, FaceContact { point, force, face }));
            }
        }
        if let Some((_, member)) = best {
            self.push_candidate(k, member, None, Origin::SolutionSet, false, tau);
        }
    }

    /// The solution set of link k (§4.3.1): the plane Π of its action lines cut with Ω_k through the BVH,
    /// each cut clipped to where the friction cone admits the set's force — for the pencil (d = 2) the force
    /// of the line through the point, for d = 3 some force of the range (4.24)–(4.25). Its representative
    /// member becomes a candidate (Hypotheses 6–7): the segment centre whose force is closest to the surface
    /// normal, searched over the force range for d = 3.
    fn solution_set(&mut self, k: usize, set: &ShoulderSet, tau: &[f64]) {
        let Some(surface) = self.model.surface(k) else {
            return;
        };
        let pose = *self.kin.link_pose(k);
        let normal = set.plane_normal();
        let (plane_point, plane_normal) = (
            pose.inverse_transform_point(&set.shoulder),
            pose.inverse_transform_vector(&normal),
        );
        let mu = self.config.friction;
        let first = self.estimate.n_segments;
        let estimate = &mut self.estimate;
        // A pencil's forces lie in its plane, and no force in a plane is nearer to a face's normal than the
        // plane itself: faces tilted out of it by more than the cone's half-angle hold no member.
        let pencil = matches!(set.forces, ForceSet::Pencil { .. });
        let tilt_limit = mu.atan().sin() * plane_normal.norm();
        surface.plane_slice(&plane_point, &plane_normal, |face, a, b| {
            if pencil && surface.normal(face).dot(&plane_normal).abs() > tilt_limit {
                return;
            }
            let (a, b) = (pose * a, pose * b);
            let inward = -(pose.rotation * surface.normal(face));
            match set.forces {
                ForceSet::Pencil { vertex } => {
                    // Force direction ∥ s(u)·(x(u) − V), s the sign of M_S·((x − S) × (S − V)), linear in u.
                    let along = (a - vertex, b - a);
                    let c0 = (a - set.shoulder).cross(&(set.shoulder - vertex));
                    let c1 = (b - a).cross(&(set.shoulder - vertex));
                    let sign = (set.moment.dot(&c0), set.moment.dot(&c1));
                    cone_pieces(
                        &inward,
                        &along.0,
                        &along.1,
                        sign,
                        mu,
                        (0.0, 1.0),
                        |u0, u1| {
                            let (pa, pb) = (a + (b - a) * u0, a + (b - a) * u1);
                            // Near the line S–V the pencil's force grows without bound (its line passes
                            // close to S with the moment M_S). A piece whose ends exceed MAX_SET_FORCE is
                            // sampled at PARTS + 1 points and only its runs of bounded samples are kept:
                            // beyond the bound it is no physical contact.
                            const PARTS: usize = 8;
                            let force_at = |w: f64| {
                                let x = pa + (pb - pa) * w;
                                set.pencil_force(&vertex, &x)
                                    .filter(|f| f.norm() <= MAX_SET_FORCE)
                                    .map(|f| (x, f))
                            };
                            let mut push = |(xa, fa): PointForce, (xb, fb): PointForce| {
                                estimate.push_segment(Segment {
                                    link: k,
                                    face,
                                    a: xa,
                                    b: xb,
                                    force_a: fa,
                                    force_b: fb,
                                    rank_deficiency: 2,
                                });
                            };
                            if let (Some(ea), Some(eb)) = (force_at(0.0), force_at(1.0)) {
                                push(ea, eb);
                                return;
                            }
                            let mut run: Option<(PointForce, PointForce)> = None;
                            for part in 0..=PARTS {
                                match (force_at(part as f64 / PARTS as f64), run) {
                                    (Some(end), Some((start, _))) => run = Some((start, end)),
                                    (Some(end), None) => run = Some((end, end)),
                                    (None, Some((start, last))) => {
                                        push(start, last);
                                        run = None;
                                    }
                                    (None, None) => {}
                                }
                            }
                            if let Some((start, last)) = run {
                                push(start, last);
                            }
                        },
                    );
                }
                ForceSet::Plane => {
                    let centre = nalgebra::center(&a, &b);
                    let Some((least, r)) = set.force_line(&centre) else {
                        return;
                    };
                    // Along r = x − S the torques bound no magnitude: the range is capped at MAX_SET_FORCE.
                    let reach = MAX_SET_FORCE / r.norm();
                    let mut range = None;
                    cone_pieces(
                        &inward,
                        &least,
                        &r,
                        (1.0, 0.0),
                        mu,
                        (-reach, reach),
                        |t0, t1| {
                            range.get_or_insert((t0, t1));
                        },
                    );
                    if let Some((t0, t1)) = range {
                        estimate.push_segment(Segment {
                            link: k,
                            face,
                            a,
                            b,
                            force_a: least + r * t0,
                            force_b: least + r * t1,
                            rank_deficiency: 3,
                        });
                    }
                }
                ForceSet::Unique => {}
            }
        });
        if self.estimate.n_segments == first {
            self.empty_set_links |= 1 << k;
            self.empty_set_planes[k] = (set.shoulder, normal);
        }
        let mut best: Option<(f64, Point3<f64>, Vector3<f64>, usize)> = None;
        for seg in &self.estimate.segments()[first..] {
            let inward = -(pose.rotation * surface.normal(seg.face));
            let centre = nalgebra::center(&seg.a, &seg.b);
            let mut consider = |force: Vector3<f64>| {
                let angle = force.angle(&inward);
                if best.as_ref().is_none_or(|b| angle < b.0) {
                    best = Some((angle, centre, force, seg.face));
                }
            };
            match set.forces {
                ForceSet::Pencil { vertex } => {
                    if let Some(f) = set.pencil_force(&vertex, &centre) {
                        consider(f);
                    }
                }
                _ => {
                    for w in [0.0, 0.25, 0.5, 0.75, 1.0] {
                        consider(seg.force_a * (1.0 - w) + seg.force_b * w);
                    }
                }
            }
        }
        if let Some((_, point, force, face)) = best {
            let member = FaceContact { point, force, face };
            self.push_candidate(k, member, None, Origin::SolutionSet, false, tau);
        }
    }

    /// Hypothesis 8: Algorithm 13 from the predicted contact with a prior on it, so that where the torques
    /// leave a set of solutions (d ≥ 2, or several intersections) the one nearest to the prediction wins, and
    /// a held contact's estimate gathers the information of the calls before.
    fn candidate_from_prediction(&mut self, prediction: &Prediction, tau: &[f64]) {
        let Some(surface) = self.model.surface(prediction.link) else {
            return;
        };
        let n = self.model.n_joints();
        let settings = RefineSettings {
            max_iterations: self.config.max_refine_iterations,
            tolerance: self.config.refine_tolerance,
            prior: Some(Prior {
                point: prediction.point,
                force: prediction.force,
                information: prior_information(prediction.covariance.as_ref()),
            }),
        };
        let start = FaceContact {
            point: prediction.point,
            force: prediction.force,
            face: prediction.face,
        };
        let k = prediction.link;
        if let Some((c, covariance)) = refine(
            &self.kin,
            surface,
            k,
            tau,
            &self.weights[..n],
            start,
            &settings,
        ) {
            self.push_candidate(k, c, Some(covariance), Origin::History, false, tau);
        }
    }

    /// Records a candidate on link k, refined by Algorithm 13 first when the method is enhanced.
    fn add_candidate(
        &mut self,
        k: usize,
        surface: &LinkSurface,
        start: FaceContact,
        conventional_covariance: Option<Matrix6<f64>>,
        approximate: bool,
        tau: &[f64],
    ) {
        let n = self.model.n_joints();
        let refined = match self.config.method {
            Method::Conventional | Method::Approach1 => {
                Some((start, conventional_covariance, Origin::Conventional))
            }
            Method::Enhanced => refine(
                &self.kin,
                surface,
                k,
                tau,
                &self.weights[..n],
                start,
                &RefineSettings {
                    max_iterations: self.config.max_refine_iterations,
                    tolerance: self.config.refine_tolerance,
                    prior: None,
                },
            )
            .filter(|(c, _)| c.force.norm() <= MAX_SET_FORCE)
            .map(|(c, cov)| (c, Some(cov), Origin::Enhanced))
            // Near a kinematic singularity the face-constrained iteration can run off to a force no contact
            // exerts; the unrefined member then stands.
            .or(Some((start, None, Origin::Conventional))),
        };
        if let Some((c, covariance, origin)) = refined {
            self.push_candidate(k, c, covariance, origin, approximate, tau);
        }
    }

    /// Adds a candidate on link k with its residual over all n joints.
    fn push_candidate(
        &mut self,
        k: usize,
        c: FaceContact,
        covariance: Option<Matrix6<f64>>,
        origin: Origin,
        approximate: bool,
        tau: &[f64],
    ) {
        let n = self.model.n_joints();
        let residual = weighted_residual(&self.kin, k, &c.point, &c.force, tau, &self.weights[..n]);
        self.estimate.push(Candidate {
            link: k,
            point: c.point,
            force: c.force,
            face: c.face,
            residual,
            covariance,
            origin,
            approximate,
            probability: 0.0,
        });
    }

    /// The kind of answer (§4.3.1 "Resume of singular cases"), from the geometric candidates and sets:
    /// exact intersections count as unique or multiple, else the smallest rank deficiency of a set decides.
    fn classify(&mut self, any_line: bool, k_max: usize) {
        let ambiguous = self.ambiguous_links;
        let region = self.region_links != 0;
        let e = &mut self.estimate;
        let exact = e
            .candidates()
            .iter()
            .filter(|c| {
                matches!(
                    c.origin,
                    Origin::Conventional | Origin::Enhanced | Origin::Approach1
                ) && !c.approximate
                    && ambiguous & (1 << c.link) == 0
            })
            .count();
        // Segments of d = 1 are the noise band of a line that missed the surface: no singular set.
        let set_d = e
            .segments()
            .iter()
            .map(|s| s.rank_deficiency)
            .filter(|&d| d >= 2)
            .min();
        e.kind = match (exact, set_d) {
            (1, _) => Kind::Unique,
            (2.., _) => Kind::Multiple,
            (0, Some(2)) => Kind::PlanePencil,
            (0, Some(_)) => Kind::AmbiguousForce,
            (0, None) if e.n_faces > 0 || region => Kind::SurfaceRegion,
            (0, None) if any_line => Kind::NoIntersection,
            (0, None) if k_max <= 2 || e.len == 0 => Kind::Unidentifiable,
            (0, None) => Kind::NoIntersection,
        };
    }

    /// The published methods' selection (Approach 1 without history: the smallest residual). Candidates
    /// whose residual passes the χ² test ([`passes_chi2`]) come before the others. With a prediction from
    /// history (Hypothesis 8) the nearest to it is selected. Without (Hypotheses 5–7): exact intersections
    /// before approximate (fallback) points, then the largest link index k (the farthest link that explains
    /// the torques), then the smallest residual. Each candidate's probability is its point's likelihood
    /// times its face's area, normalised over the candidates.
    fn select(&mut self, k_min: usize, k_max: usize, tau: &[f64], prediction: Option<&Prediction>) {
        let n = self.model.n_joints();
        let fails = |c: &Candidate| !passes_chi2(c, n);
        // Approach 1 ranks face centres by residual alone (Algorithm 14, line 21): their discretisation
        // error is what the residual measures.
        let by_residual = self.config.method == Method::Approach1;
        let e = &mut self.estimate;
        e.selected = (0..e.len).min_by(|&a, &b| {
            let (ca, cb) = (&e.candidates[a], &e.candidates[b]);
            let (fa, fb) = (fails(ca), fails(cb));
            let first = fa.cmp(&fb);
            match prediction {
                None if by_residual => ca.residual.total_cmp(&cb.residual),
                Some(p) => first.then(
                    (ca.point - p.point)
                        .norm()
                        .total_cmp(&(cb.point - p.point).norm()),
                ),
                None => first
                    .then(ca.approximate.cmp(&cb.approximate))
                    .then(cb.link.cmp(&ca.link))
                    .then(ca.residual.total_cmp(&cb.residual)),
            }
        });
        self.load_evidence(k_min, k_max, tau);
        let mut total = f64::NEG_INFINITY;
        for c in &mut self.estimate.candidates[..self.estimate.len] {
            let mass = self.evidence[c.link]
                .zip(self.model.surface(c.link))
                .and_then(|(evidence, surface)| {
                    let pose = self.kin.link_pose(c.link);
                    let fit = evidence.fit(
                        &pose.inverse_transform_point(&c.point),
                        &-surface.normal(c.face),
                    )?;
                    Some(fit.log_likelihood + surface.area(c.face).ln())
                });
            c.probability = mass.unwrap_or(f64::NEG_INFINITY);
            total = total.max(c.probability);
        }
        let sum: f64 = self
            .estimate
            .candidates()
            .iter()
            .map(|c| (c.probability - total).exp())
            .sum();
        for c in &mut self.estimate.candidates[..self.estimate.len] {
            c.probability = if sum > 0.0 && total.is_finite() {
                (c.probability - total).exp() / sum
            } else {
                0.0
            };
        }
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

/// cov(F, p) of a conventional candidate: cov(F) is the force block of cov(Ŵ) (4.32); cov(p) propagates
/// cov(Ŵ) through the line–plane intersection of (4.12). The thesis's (4.34) keeps only the moment block;
/// here the full first-order propagation is used (the force direction moves the point too), by central
/// differences of the closed-form intersection.
fn conventional_covariance(
    p0: &Point3<f64>,
    w: &Vector6<f64>,
    cov_w: &Matrix6<f64>,
    point: &Point3<f64>,
    normal: &Vector3<f64>,
) -> Matrix6<f64> {
    let plane_offset = normal.dot(&point.coords);
    let intersect = |w: &Vector6<f64>| -> Vector3<f64> {
        let f = Vector3::new(w[0], w[1], w[2]);
        let m = Vector3::new(w[3], w[4], w[5]);
        let base = p0.coords + f.cross(&m) / f.norm_squared();
        let beta = (plane_offset - normal.dot(&base)) / normal.dot(&f);
        base + f * beta
    };
    let mut jac = nalgebra::Matrix3x6::zeros();
    for j in 0..6 {
        let h = 1e-6 * (1.0 + w[j].abs());
        let mut plus = *w;
        let mut minus = *w;
        plus[j] += h;
        minus[j] -= h;
        jac.set_column(j, &((intersect(&plus) - intersect(&minus)) / (2.0 * h)));
    }
    let cov_p: Matrix3<f64> = jac * cov_w * jac.transpose();
    let mut full = Matrix6::zeros();
    full.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&cov_w.fixed_view::<3, 3>(0, 0));
    full.fixed_view_mut::<3, 3>(3, 3).copy_from(&cov_p);
    let cross = cov_w.fixed_view::<3, 6>(0, 0) * jac.transpose();
    full.fixed_view_mut::<3, 3>(0, 3).copy_from(&cross);
    full.fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&cross.transpose());
    full
}
