//! Estimator settings and the errors of a bad configuration.

use crate::error::UnknownMethod;
use crate::history::MAX_HISTORY;

/// Which point-estimation method runs after the wrench solve.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Method {
    /// Algorithm 9 as published: the plain pseudoinverse of (4.4), then action line ∩ mesh with the
    /// friction-cone filter. Its covariance is the sandwich (4.31)–(4.32).
    Conventional,
    /// The Σ_τ⁻²-weighted solve of (4.4), action line ∩ mesh, then the face-constrained weighted Gauss–Newton
    /// of Algorithm 13.
    #[default]
    Enhanced,
    /// Enhanced Approach 1 (Algorithm 14): every face centre of the links in the k-range, the weighted
    /// least-squares force there (the friction-pyramid NNLS (2.6)–(2.8) for k ≤ 3), the lowest residuals
    /// kept as candidates. Slow (all faces) but needs no action line.
    Approach1,
}

impl Method {
    /// Every method, in the order the thesis introduces them.
    pub const ALL: [Method; 3] = [Method::Conventional, Method::Enhanced, Method::Approach1];

    /// The method's name as [`FromStr`](std::str::FromStr) parses it (`"enhanced"`).
    pub fn as_str(self) -> &'static str {
        match self {
            Method::Conventional => "conventional",
            Method::Enhanced => "enhanced",
            Method::Approach1 => "approach1",
        }
    }
}

/// "approach2" names the enhanced pipeline too: the thesis's enhanced Approach 2 (Algorithm 15) is its
/// line and solution-set part, which Algorithm 13 then refines.
impl std::str::FromStr for Method {
    type Err = UnknownMethod;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s == "approach2" {
            return Ok(Method::Enhanced);
        }
        Method::ALL
            .into_iter()
            .find(|m| m.as_str() == s)
            .ok_or_else(|| UnknownMethod {
                given: s.to_string(),
            })
    }
}

/// Estimator settings. Defaults are the thesis's iiwa values.
#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    /// Per-joint torque noise σ_i [N·m]; default Table 4.8 (iiwa): [0.8, 0.8, 0.5, 0.5, 0.1, 0.1, 0.1].
    pub torque_sigma: Vec<f64>,
    /// Coulomb friction coefficient μ of (1.17); default 0.6 (§5.3.1).
    pub friction: f64,
    /// Detection threshold δ_τ,i = `detection_sigmas` · σ_i of (1.12).
    pub detection_sigmas: f64,
    /// The point-estimation method; default [`Method::Enhanced`].
    pub method: Method,
    /// Iteration bound of Algorithm 13.
    pub max_refine_iterations: usize,
    /// Convergence tolerance ε_p of Algorithm 13 \[m\].
    pub refine_tolerance: f64,
    /// Slack on the joint limits before q is rejected \[rad\].
    pub joint_limit_tolerance: f64,
    /// Selected contacts remembered for Hypothesis 8 (at most [`MAX_HISTORY`]); 0 treats every call as
    /// independent. History is cleared when no contact is detected and by [`Estimator::reset`](super::Estimator::reset).
    pub history_length: usize,
    /// Algorithm 16: identify a second contact when one does not explain the torques and the previous call
    /// held a contact (needs history; with tracking, the tracked contact once settled, the tracker then
    /// following the second: `two_contacts`). Off by default: with one-axis torque sensors it is reliable only in
    /// a few cases (§4.5.2), and a noisy single contact could otherwise be split in two.
    pub multiple_contacts: bool,
    /// σ_F \[N\] of the force prior N(0, σ_F² I) under which candidates are compared (see `evidence`; also
    /// the normal part's σ of the normal-push component): the scale of the forces people exert on a cobot.
    /// Default 100 N — ISO/TS 15066 allows 65–210 N of quasi-static contact on the body regions a cobot
    /// meets; a touch explained only by kilonewtons is improbable, not impossible.
    pub force_prior_sigma: f64,
    /// w, the prior probability that a touch pushes along the inward surface normal (`evidence`: the force
    /// prior is then the mixture w N(0, Σ_ν) + (1 − w) N(0, σ_F² I), each normalised over the friction
    /// cone). People push mostly along the normal; on the iiwa's cylindrical links such a push passes
    /// through the link's own axis, so its joint feels nothing, and the isotropic prior alone would give it
    /// to the link below (§4.3.1). Default 0.5; 0 for the isotropic prior alone. In [0, 1).
    pub normal_push_probability: f64,
    /// σ_t \[N\] of the normal push's tangential part, Σ_ν = σ_F² ννᵀ + σ_t² (I − ννᵀ). Default 10 N: a push
    /// within about 6° of the normal at 100 N (3–10 N select the same links within a point on the accuracy
    /// protocol's mix, 20 N three points fewer).
    pub normal_push_tangential_sigma: f64,
    /// Track each contact over its calls (`contact_tracking`): hypotheses that hold their point on the link
    /// while the evidence of every call adds up, reported as [`Estimate::hypotheses`](crate::Estimate::hypotheses)
    /// beside the single-sample candidates. The enhanced method only (the published ones give no evidence
    /// to weigh births by); a call without contact ends the track. The candidates are then the single
    /// sample's: Hypothesis 8's prior (`history_length`) would count the calls before twice. On by default.
    pub tracking: bool,
    /// With tracking: while the bank's most probable hypothesis, past its first 50 calls, explains each
    /// call's torques within the χ² test, the single-sample search (candidates, sets) runs only every
    /// `search_every`-th call, the tracker alone on the others
    /// ([`Estimate::searched`](crate::Estimate::searched)); a call it does not explain searches at once.
    /// Between searches the candidates are the tracked contact and the last search's plausible candidates
    /// refitted at the call's torques, so that the force limits read the smaller forces a sample's set
    /// offers. 0 or 1: every call, the default. 32 (`contactid estimate`'s default) makes the 60 s `random` log
    /// about 4× faster to estimate (README).
    pub search_every: usize,
}

impl Config {
    /// The settings for a robot whose joint torque sensors have the noise `torque_sigma` \[N·m\], one σ per
    /// joint; the rest as the thesis sets them (friction μ = 0.6 of §5.3.1, detection at 4σ (1.12), the
    /// enhanced method, tracking on). The iiwa's are [`presets::iiwa::config`](crate::presets::iiwa::config).
    pub fn new(torque_sigma: Vec<f64>) -> Self {
        Self {
            torque_sigma,
            friction: 0.6,
            detection_sigmas: 4.0,
            method: Method::Enhanced,
            max_refine_iterations: 10,
            refine_tolerance: 1e-9,
            joint_limit_tolerance: 1e-6,
            history_length: 8,
            multiple_contacts: false,
            force_prior_sigma: 100.0,
            normal_push_probability: 0.5,
            normal_push_tangential_sigma: 10.0,
            tracking: true,
            search_every: 1,
        }
    }

    /// δ_τ,i = `detection_sigmas` · σ_i of (1.12), one per joint.
    pub fn detection_thresholds(&self) -> Vec<f64> {
        self.torque_sigma
            .iter()
            .map(|s| self.detection_sigmas * s)
            .collect()
    }
}

/// Why a configuration cannot drive an estimator.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// `torque_sigma` does not have one σ per joint.
    #[error("torque_sigma has {got} entries, the robot has {expected} joints")]
    SigmaLength {
        /// The model's number of joints n.
        expected: usize,
        /// The length of `torque_sigma`.
        got: usize,
    },
    /// A torque σ is not finite or not positive.
    #[error("torque_sigma[{index}] (joint {}) = {value}: each σ must be finite and > 0", .index + 1)]
    SigmaValue {
        /// The index into `torque_sigma` (joint `index + 1`).
        index: usize,
        /// The offending σ \[N·m\].
        value: f64,
    },
    /// The friction coefficient μ is negative or NaN.
    #[error("friction = {0}: μ must be ≥ 0 (use f64::INFINITY for a 180° cone)")]
    Friction(f64),
    /// `detection_sigmas` is negative or not finite.
    #[error("detection_sigmas = {0}: must be finite and ≥ 0")]
    Detection(f64),
    /// `refine_tolerance` \[m\] is not finite or not positive.
    #[error("refine_tolerance = {0}: must be finite and > 0")]
    Tolerance(f64),
    /// `history_length` exceeds [`MAX_HISTORY`].
    #[error("history_length = {0}: at most {MAX_HISTORY}")]
    History(usize),
    /// `force_prior_sigma` \[N\] is not finite or not positive.
    #[error("force_prior_sigma = {0}: must be finite and > 0 (in N)")]
    ForcePrior(f64),
    /// `normal_push_probability` is outside [0, 1).
    #[error("normal_push_probability = {0}: must be in [0, 1)")]
    NormalPush(f64),
    /// `normal_push_tangential_sigma` \[N\] is not finite or not positive.
    #[error("normal_push_tangential_sigma = {0}: must be finite and > 0 (in N)")]
    NormalPushSigma(f64),
}
