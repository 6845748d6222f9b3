//! The planar estimator: configuration, per-call workspace (the Data of the arm's Model) and one estimate,
//! chaining §3.2–§3.4 — the link range (3.35), each link's general solution (3.13) or pencil (3.28)–(3.30),
//! its set on the surface (§3.2.2, §3.3.3), and the resolution (§3.4).

use nalgebra::{Point2, Vector2};

use super::application_points::{Candidate, Candidates, Cone, ConeSectors, line_points};
use super::arm::{LinkFrame, PlanarArm};
use super::closed_form::{ExtendedFit, Solution, link_range};
use super::history::{History, Sample};
use super::resolution::SolutionSet;
use super::singular::{PIECES_PER_SEGMENT, joint_pencil_pieces, pencil_pieces};
use crate::EstimateError;

/// Tolerances for exact (noise-free) torques, in N·m: rounding only.
const EXACT_TOLERANCE: f64 = 1e-9;
/// Tolerances in standard deviations of the torque noise: a joint is loaded when its torque exceeds 3σ, and a
/// link explains the torques when the fit leaves less than 3σ (1.12), (3.35).
const NOISE_TOLERANCE_SIGMAS: f64 = 3.0;

/// Why a configuration was refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PlanarConfigError {
    /// μ is negative or NaN.
    #[error("friction coefficient {value} is not a non-negative number")]
    Friction {
        /// The μ given.
        value: f64,
    },
    /// δ_τ is not finite and positive.
    #[error("torque tolerance {value} is not a finite positive number")]
    TorqueTolerance {
        /// The δ_τ given \[N·m\].
        value: f64,
    },
    /// δ_w is not finite and positive.
    #[error("residual tolerance {value} is not a finite positive number")]
    ResidualTolerance {
        /// The δ_w given \[N·m\].
        value: f64,
    },
    /// The torque noise σ is not finite and positive.
    #[error("torque sigma {value} is not a finite positive number")]
    TorqueSigma {
        /// The σ given \[N·m\].
        value: f64,
    },
}

/// The friction coefficient μ of the cone (1.9) and the tolerances δ_τ, δ_w of the link range (3.35).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarConfig {
    friction: f64,
    torque_tolerance: f64,
    residual_tolerance: f64,
}

impl Default for PlanarConfig {
    /// μ = 0.5 (§3.5.1) and the tolerances of exact torques.
    fn default() -> Self {
        Self {
            friction: 0.5,
            torque_tolerance: EXACT_TOLERANCE,
            residual_tolerance: EXACT_TOLERANCE,
        }
    }
}

impl PlanarConfig {
    /// μ (may be infinite: any pushing direction, the thesis's grasp) with the tolerances of exact torques.
    pub fn new(friction: f64) -> Result<Self, PlanarConfigError> {
        if friction.is_nan() || friction < 0.0 {
            return Err(PlanarConfigError::Friction { value: friction });
        }
        Ok(Self {
            friction,
            ..Self::default()
        })
    }

    /// δ_τ = δ_w = 3σ for torques with noise of standard deviation `sigma` (N·m).
    pub fn with_torque_sigma(self, sigma: f64) -> Result<Self, PlanarConfigError> {
        if !(sigma.is_finite() && sigma > 0.0) {
            return Err(PlanarConfigError::TorqueSigma { value: sigma });
        }
        self.with_tolerances(
            NOISE_TOLERANCE_SIGMAS * sigma,
            NOISE_TOLERANCE_SIGMAS * sigma,
        )
    }

    /// δ_τ (a joint's torque counts from here) and δ_w (the largest residual of a consistent link) (3.35).
    pub fn with_tolerances(self, torque: f64, residual: f64) -> Result<Self, PlanarConfigError> {
        if !(torque.is_finite() && torque > 0.0) {
            return Err(PlanarConfigError::TorqueTolerance { value: torque });
        }
        if !(residual.is_finite() && residual > 0.0) {
            return Err(PlanarConfigError::ResidualTolerance { value: residual });
        }
        Ok(Self {
            torque_tolerance: torque,
            residual_tolerance: residual,
            ..self
        })
    }

    /// μ of the friction cone (1.9).
    pub fn friction(&self) -> f64 {
        self.friction
    }

    /// δ_τ of (3.35) \[N·m\]: a joint's torque counts as loaded above it.
    pub fn torque_tolerance(&self) -> f64 {
        self.torque_tolerance
    }

    /// δ_w of (3.35) \[N·m\]: the largest fit residual of a link that explains the torques.
    pub fn residual_tolerance(&self) -> f64 {
        self.residual_tolerance
    }
}

/// How unique the estimate is, that is, what the solution set it was chosen from looks like.
///
/// When several apply, the first in this order is reported: the rank of the chosen link, then several links,
/// then several points.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanarKind {
    /// One point on one link with its unique force (§3.2).
    Unique,
    /// One link, a unique force, several points on its action line (Case 5 of §1.3.3).
    SeveralPoints,
    /// Several links of k_min … k_max explain the torques (§3.3.2, Table 3.2): the joints past k_min feel no
    /// torque because the action line passes through their axes (Fig. 3.4), or because the force is on link
    /// 1 or 2, whose equilibrium the torques of the next links satisfy as well.
    LinkAmbiguous,
    /// The chosen link's J^w_k has rank 2, k = 2 or collinear joints (Statement 4): the set is a pencil of
    /// forces through a vertex M and intervals of the surface (Tables 3.1, 3.3).
    Pencil,
    /// The chosen link's J^w_k has rank 1, k = 1 (Statement 3): pencils of forces at every point of intervals
    /// of the surface (Table 3.4).
    Pencils,
    /// No link has a member — with noise the action line can miss its link or leave its cone: the contact
    /// on a rank-3 link's surface, its force in the cone, that explains the torques best (`surface_fit`;
    /// where even that one fails δ_w, the line's force at the point nearest the line; see `resolution`).
    Nearest,
    /// Every torque is below δ_τ: no contact, or a force whose line passes through every loaded joint (Table
    /// 3.2 1.b), which torques cannot tell apart.
    Undetected,
    /// The torques are detected but no link of the range has a member and none has a unique action line
    /// to fall back on.
    NoSolution,
}

impl PlanarKind {
    /// The kind's name in snake case (`unique`, `several_points`, …), as Python and logs write it.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Unique => "unique",
            Self::SeveralPoints => "several_points",
            Self::LinkAmbiguous => "link_ambiguous",
            Self::Pencil => "pencil",
            Self::Pencils => "pencils",
            Self::Nearest => "nearest",
            Self::Undetected => "undetected",
            Self::NoSolution => "no_solution",
        }
    }
}

/// The chosen contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarContact {
    /// The link, from 1.
    pub link: usize,
    /// The application point, base frame.
    pub point: Point2<f64>,
    /// The force the link feels, base frame.
    pub force: Vector2<f64>,
    /// rank(J^w_k) of that link (3 unless singular).
    pub rank: u8,
}

/// One estimate: the contact chosen and what the set around it is. The set itself is
/// [`PlanarEstimator::candidates`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarEstimate {
    /// What the solution set looks like.
    pub kind: PlanarKind,
    /// The contact chosen by the resolution (§3.4); `None` when undetected or without solution.
    pub contact: Option<PlanarContact>,
    /// k_min … k_max (3.35); `None` when undetected.
    pub links: Option<(usize, usize)>,
}

/// The per-call workspace of one arm, sized once so an estimate allocates nothing.
#[derive(Debug, Clone)]
struct PlanarData {
    /// Link frames 1 … n, then the tip; link n's orientation and the tip only where they are read (see
    /// [`PlanarEstimator::estimate`]), stale otherwise.
    frames: Vec<LinkFrame>,
    /// The fit of link k at `fits[k − 1]`, for the links of `range`; the others are left from earlier
    /// estimates, so that none is cleared per call.
    fits: Vec<Option<ExtendedFit>>,
    /// k_min … k_max of the last estimate; `None` when undetected.
    range: Option<(usize, usize)>,
    candidates: Candidates,
    history: History,
}

impl PlanarData {
    fn new(arm: &PlanarArm) -> Self {
        let n = arm.joint_count();
        Self {
            frames: vec![LinkFrame::default(); n + 1],
            fits: vec![None; n],
            range: None,
            candidates: Candidates::with_capacity(PIECES_PER_SEGMENT * arm.segment_count()),
            history: History::default(),
        }
    }
}

/// The planar estimator of chapter 3 for one arm: allocation-free and bounded per call (O(n² + segments)).
#[derive(Debug, Clone)]
pub struct PlanarEstimator<'a> {
    arm: &'a PlanarArm,
    config: PlanarConfig,
    /// Σ L_i, the length scale of the link range's fits.
    reach: f64,
    cone: Cone,
    /// The segments the cone can admit, by the force's direction.
    sectors: ConeSectors,
    data: PlanarData,
}

impl<'a> PlanarEstimator<'a> {
    /// An estimator for `arm`, its workspace sized once for the arm's segments, with an empty history.
    pub fn new(arm: &'a PlanarArm, config: PlanarConfig) -> Self {
        let cone = Cone::new(config.friction);
        Self {
            arm,
            config,
            reach: arm.reach(),
            cone,
            sectors: ConeSectors::new(arm, &cone),
            data: PlanarData::new(arm),
        }
    }

    /// The arm the estimator was built for.
    pub fn arm(&self) -> &PlanarArm {
        self.arm
    }

    /// The friction coefficient and tolerances in use.
    pub fn config(&self) -> &PlanarConfig {
        &self.config
    }

    /// The solution set of the last estimate: its points and intervals on every link of k_min … k_max.
    pub fn candidates(&self) -> &[Candidate] {
        self.data.candidates.as_slice()
    }

    /// The force link `link`'s hypothesis of the last estimate puts at `point` (base frame): its unique force
    /// (rank 3) or the pencil's F(p) (rank 2). `None` for a link outside the range, a rank-1 link (a pencil
    /// of forces at every point) and a point on the joints' line.
    pub fn force_at(&self, link: usize, point: &Point2<f64>) -> Option<Vector2<f64>> {
        let (first, last) = self.data.range?;
        if !(first..=last).contains(&link) {
            return None;
        }
        match self.data.fits.get(link - 1)?.as_ref()?.solution {
            Solution::Line(line) => Some(line.force),
            Solution::Pencil(pencil) => pencil.force_at(point),
            Solution::Pencils(_) => None,
        }
    }

    /// Forgets the history: the next estimate starts afresh (Algorithm 7).
    pub fn clear_history(&mut self) {
        self.data.history.clear();
    }

    /// The contact from joint positions `q` and external torques `tau` (n entries each, N·m), and the set it
    /// was chosen from. The estimate joins the history, which an undetected one clears. A refused call
    /// changes nothing.
    pub fn estimate(&mut self, q: &[f64], tau: &[f64]) -> Result<PlanarEstimate, EstimateError> {
        let n = self.arm.joint_count();
        check(q, n, true)?;
        check(tau, n, false)?;
        let data = &mut self.data;
        let last_angle = self.arm.joint_frames(q, &mut data.frames);
        data.candidates.clear();
        data.range = link_range(
            &data.frames,
            tau,
            self.reach,
            self.config.torque_tolerance,
            self.config.residual_tolerance,
            &mut data.fits,
        );
        let Some(range) = data.range else {
            data.history.clear();
            return Ok(PlanarEstimate {
                kind: PlanarKind::Undetected,
                contact: None,
                links: None,
            });
        };
        // Link n's frame and the tip are read only by link n's set, the history's prediction and the choice
        // between members of a rank-3 link (nearest the tip): link n's sin_cos only then.
        let mut last_placed = (range.1 == n || !data.history.is_empty())
            && place_last(self.arm, last_angle, &mut data.frames);
        for link in range.0..=range.1 {
            let (Some(Some(fit)), Some(frame)) =
                (data.fits.get(link - 1), data.frames.get(link - 1))
            else {
                continue;
            };
            let segments = self.arm.segments(link);
            let out = &mut data.candidates;
            match &fit.solution {
                Solution::Line(line) => {
                    line_points(link, segments, frame, line, &self.cone, &self.sectors, out)
                }
                Solution::Pencil(pencil) => {
                    pencil_pieces(link, segments, frame, pencil, &self.cone, out)
                }
                Solution::Pencils(pencils) => {
                    joint_pencil_pieces(link, segments, frame, pencils, &self.cone, out)
                }
            }
        }
        // A link's members are consecutive.
        let members = data.candidates.as_slice();
        if !last_placed
            && members
                .windows(2)
                .any(|c| c[0].rank == 3 && c[0].link == c[1].link)
        {
            last_placed = place_last(self.arm, last_angle, &mut data.frames);
        }
        let set = SolutionSet {
            arm: self.arm,
            tip: data
                .frames
                .last()
                .filter(|_| last_placed)
                .map(|tip| tip.origin),
            frames: &data.frames,
            fits: &data.fits,
            range,
            candidates: data.candidates.as_slice(),
            cone: &self.cone,
            tau,
            residual_tolerance: self.config.residual_tolerance,
        };
        let chosen = match data.history.predict(&data.frames) {
            Some(prediction) => set.with_history(&prediction).map(|c| (c, false)),
            None => set.without_history(),
        };
        let (kind, contact) = match chosen {
            Some((contact, true)) => (PlanarKind::Nearest, Some(contact)),
            Some((contact, false)) => (kind_of(&contact, set.candidates), Some(contact)),
            None => match set.nearest_to_line() {
                Some(contact) => (PlanarKind::Nearest, Some(contact)),
                None => (PlanarKind::NoSolution, None),
            },
        };
        match contact.and_then(|c| Some((c, data.frames.get(c.link - 1)?))) {
            Some((c, frame)) => data.history.push(Sample {
                link: c.link,
                local: frame.to_local(&c.point),
                force: c.force,
            }),
            None => data.history.clear(),
        }
        Ok(PlanarEstimate {
            kind,
            contact,
            links: Some(range),
        })
    }
}

/// Link n's orientation and the tip, after [`PlanarArm::joint_frames`] gave θ_n = `last_angle`; whether
/// they are placed.
fn place_last(arm: &PlanarArm, last_angle: Option<f64>, frames: &mut [LinkFrame]) -> bool {
    last_angle
        .map(|angle| arm.last_frames(angle, frames))
        .is_some()
}

fn kind_of(contact: &PlanarContact, candidates: &[Candidate]) -> PlanarKind {
    match contact.rank {
        1 => PlanarKind::Pencils,
        2 => PlanarKind::Pencil,
        _ if candidates.iter().any(|c| c.link != contact.link) => PlanarKind::LinkAmbiguous,
        _ if candidates.len() > 1 => PlanarKind::SeveralPoints,
        _ => PlanarKind::Unique,
    }
}

fn check(values: &[f64], n: usize, is_q: bool) -> Result<(), EstimateError> {
    if values.len() != n {
        let (expected, got) = (n, values.len());
        return Err(if is_q {
            EstimateError::QLength { expected, got }
        } else {
            EstimateError::TauLength { expected, got }
        });
    }
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) if is_q => Err(EstimateError::QNotFinite {
            index,
            value: values[index],
        }),
        Some(index) => Err(EstimateError::TauNotFinite {
            index,
            value: values[index],
        }),
        None => Ok(()),
    }
}
