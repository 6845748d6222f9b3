//! One contact out of the solution set (§3.4): the practice-inspired heuristics, the history, and the
//! fallback for a line that misses every link.
//!
//! **Without history** (Algorithms 6 and 7). On a rank-3 link the force is unique and the point is the
//! member nearest the tip O_{n+1}. On a rank-deficient link, Hypothesis 2 picks the piece whose force is
//! nearest to perpendicular to the link's axis O_{k+1} − O_k, and Hypothesis 3 its midpoint. Between links,
//! the objective (1.10) comes first: the link whose contact leaves the least misfit ‖τ − J_kᵀF‖ over all n
//! joints. Exact torques that several links explain leave them all at rounding, and Hypothesis 1 decides:
//! the link nearest the tool, the largest k of k_min … k_max with a member (a near miss, below, only when
//! no link has one). With noise the misfit
//! separates them, where Hypothesis 1 alone would take the farthest link whose residual stays within δ_w
//! and so put a fifth of the planar iiwa's forearm contacts on its short wrist at 1 N·m.
//!
//! **With history** (Algorithm 8, Hypothesis 4). Every member of every link of the range competes: on a
//! rank-3 link the point nearest the last estimate, on a rank-deficient one the point of the set nearest the
//! two-sample prediction p* (see `history`) — an interpolation that cannot leave the surface, the cone or the
//! equilibrium. This is how §3.5.2 resolves Fig. 3.8, where the history, not Hypothesis 1, picks between the
//! points of links 3 and 4. The force at the chosen point is the link's unique one (rank 3), the pencil's
//! F(p) (rank 2), or the force of the pencil at p nearest the predicted force (rank 1).
//!
//! **No member.** Noise can shift the action line off its link: 0.51 % of the thesis's cases at 0.5 N·m
//! (Table 3.8). A rank-3 link without members then offers the contact on its surface, force inside the
//! cone, that explains the torques best (§3.5.1 suggests an optimisation; `surface_fit` solves it in closed
//! form), unless even that one leaves more misfit than δ_w: then its line's force at the surface point
//! nearest the line. With history, or when no link offers anything, the near miss of least misfit in the
//! range is the estimate. The non-intersection rate becomes 0.

use nalgebra::{Point2, Vector2};

use super::application_points::{Candidate, Cone, line_miss};
use super::arm::{LinkFrame, PlanarArm};
use super::closed_form::{ExtendedFit, Solution};
use super::estimator::PlanarContact;
use super::history::Prediction;
use super::singular::joint_pencil_force;
use super::surface_fit::surface_fit;

/// Misfits closer than this fraction of ‖τ‖ (+1 N·m) are equal: rounding, not evidence.
const RESIDUAL_TIE: f64 = 1e-9;

/// What the resolution reads: the arm at the current configuration and the sets of links k_min … k_max.
pub(crate) struct SolutionSet<'a> {
    pub arm: &'a PlanarArm,
    /// Link frames 1 … n, then the tip; those of links past the range and the tip may be stale (see
    /// `PlanarEstimator::estimate`).
    pub frames: &'a [LinkFrame],
    /// The tip O_{n+1}, which Algorithm 7 reads to choose between members of a rank-3 link; `None` when it
    /// was not placed, as no such link has two members.
    pub tip: Option<Point2<f64>>,
    /// The fit of link k at `fits[k − 1]`, for the links of `range`.
    pub fits: &'a [Option<ExtendedFit>],
    pub range: (usize, usize),
    pub candidates: &'a [Candidate],
    pub cone: &'a Cone,
    /// The measured torques, n entries.
    pub tau: &'a [f64],
    /// δ_w of (3.35) \[N·m\].
    pub residual_tolerance: f64,
}

impl SolutionSet<'_> {
    fn solution(&self, link: usize) -> Option<Solution> {
        Some(self.fits.get(link.checked_sub(1)?)?.as_ref()?.solution)
    }

    /// The inward normal of a candidate's segment, in the base frame.
    fn inward(&self, c: &Candidate) -> Option<Vector2<f64>> {
        let segment = self.arm.segments(c.link).get(c.segment.checked_sub(1)?)?;
        Some(self.frames.get(c.link - 1)?.rotate(&segment.inward))
    }

    /// The force of a candidate's link hypothesis at `p` on it; `target` chooses among rank-1 forces.
    fn force_at(
        &self,
        c: &Candidate,
        p: &Point2<f64>,
        target: &Vector2<f64>,
    ) -> Option<Vector2<f64>> {
        match self.solution(c.link)? {
            Solution::Line(line) => Some(line.force),
            Solution::Pencil(pencil) => pencil.force_at(p),
            Solution::Pencils(pencils) => {
                joint_pencil_force(&pencils, p, &self.inward(c)?, self.cone, target)
            }
        }
    }

    /// The unit direction of link k's axis O_{k+1} − O_k.
    fn axis(&self, link: usize) -> Option<Vector2<f64>> {
        let frame = self.frames.get(link.checked_sub(1)?)?;
        Some(Vector2::new(frame.cos, frame.sin))
    }

    /// Algorithms 6 and 7, with the near miss of a rank-3 link without members (see [`Self::near_miss`]),
    /// among the links whose choice explains the torques best (see [`Self::misfit`]); the flag marks a near
    /// miss.
    pub fn without_history(&self) -> Option<(PlanarContact, bool)> {
        if self.range.0 == self.range.1 {
            // One link, nothing to weigh its choice against: its misfit is not needed.
            let (choice, near_miss, _) = self.link_choice(self.range.0)?;
            return Some((choice, near_miss));
        }
        let tie = RESIDUAL_TIE * (1.0 + self.tau.iter().map(|t| t * t).sum::<f64>().sqrt());
        let mut best: Option<(Misfits, (PlanarContact, bool))> = None;
        // From the tool down, so that a tie keeps the link nearer the tool (Hypothesis 1).
        for link in (self.range.0..=self.range.1).rev() {
            let Some(misfit) = self.misfit(link) else {
                continue;
            };
            // A choice only adds to its link's misfit: a link that loses without one loses with it, and its
            // near miss, the costly choice, is not needed.
            if best.is_some_and(|(least, _)| misfit > least.exact.max(least.line) + tie) {
                continue;
            }
            let Some((choice, near_miss, costs)) = self.link_choice(link) else {
                continue;
            };
            let misfits = Misfits {
                exact: (misfit * misfit + costs.exact).sqrt(),
                line: (misfit * misfit + costs.line).sqrt(),
                rank: choice.rank,
            };
            // Equal misfits: a member before a near miss (whose force may leave the cone), then the link
            // nearer the tool.
            let better = best.is_none_or(|(least, (_, best_missed))| {
                let (misfit, least) = misfits.against(&least);
                misfit < least - tie || (misfit <= least + tie && best_missed && !near_miss)
            });
            if better {
                best = Some((misfits, (choice, near_miss)));
            }
        }
        best.map(|(_, choice)| choice)
    }

    /// ‖τ − J_kᵀF‖ over all n joints for link k's fit: its residual (3.35) and the torques past k, which a
    /// contact on k cannot cause — the objective (1.10).
    fn misfit(&self, link: usize) -> Option<f64> {
        let fit = self.fits.get(link.checked_sub(1)?)?.as_ref()?;
        let past: f64 = self.tau.get(link..)?.iter().map(|t| t * t).sum();
        Some((fit.squared_residual + past).sqrt())
    }

    /// The contact Algorithm 7 picks on link `link`, or its near miss (flagged, with its costs).
    fn link_choice(&self, link: usize) -> Option<(PlanarContact, bool, NearMissCosts)> {
        let members = self.candidates.iter().filter(|c| c.link == link);
        let solution = self.solution(link)?;
        match solution {
            Solution::Line(line) => members
                // The only member of a link needs no tip to be chosen.
                .map(|c| {
                    let distance = self.tip.map_or(0.0, |tip| (c.start - tip).norm_squared());
                    (c.start, distance)
                })
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(point, _)| {
                    let choice = PlanarContact {
                        link,
                        point,
                        force: line.force,
                        rank: 3,
                    };
                    (choice, false, NearMissCosts::default())
                })
                .or_else(|| {
                    let (choice, cost) = self.near_miss(link)?;
                    Some((choice, true, cost))
                }),
            Solution::Pencil(_) | Solution::Pencils(_) => {
                let axis = self.axis(link)?;
                members
                    .filter_map(|c| {
                        let point = c.midpoint();
                        // Hypothesis 2's target: the link's normal, pushing into this segment.
                        let inward = self.inward(c)?;
                        let normal = Vector2::new(-axis.y, axis.x);
                        let target = normal * normal.dot(&inward).signum();
                        let force = self.force_at(c, &point, &target)?;
                        let obliquity = force.dot(&axis).abs() / force.norm();
                        obliquity.is_finite().then_some((obliquity, point, force))
                    })
                    .min_by(|a, b| a.0.total_cmp(&b.0))
                    .map(|(_, point, force)| {
                        let choice = PlanarContact {
                            link,
                            point,
                            force,
                            rank: solution.rank(),
                        };
                        (choice, false, NearMissCosts::default())
                    })
            }
        }
    }

    /// A rank-3 link without members: the contact on its surface that explains the torques best (see
    /// `surface_fit`), and what it costs, see [`NearMissCosts`]. When even that contact leaves more misfit
    /// than δ_w allows (3.35), the torques reject the link's surface as they reject a link: the line is then
    /// likely right and the link wrong (the truth's link outside k_min … k_max), and the line's force is kept
    /// at the point nearest it, as the least change of what the torques do support.
    fn near_miss(&self, link: usize) -> Option<(PlanarContact, NearMissCosts)> {
        let fit = self.fits.get(link.checked_sub(1)?)?.as_ref()?;
        let Solution::Line(line) = fit.solution else {
            return None;
        };
        let frame = self.frames.get(link - 1)?;
        let segments = self.arm.segments(link);
        let (miss, nearest) = line_miss(segments, frame, &line)?;
        let surface = surface_fit(segments, frame, &line, &fit.scatter, self.cone);
        let tolerance = self.residual_tolerance * self.residual_tolerance;
        let (point, force, exact) = match surface {
            Some(s) if fit.squared_residual + s.excess <= tolerance => (s.point, s.force, s.excess),
            // The line's force at `nearest` changes every joint's torque by the miss.
            _ => (nearest, line.force, fit.scatter.count * miss * miss),
        };
        let contact = PlanarContact {
            link,
            point,
            force,
            rank: 3,
        };
        let costs = NearMissCosts {
            exact,
            line: miss * miss,
        };
        Some((contact, costs))
    }

    /// Algorithm 8: the member nearest what the history predicts.
    pub fn with_history(&self, prediction: &Prediction) -> Option<PlanarContact> {
        self.candidates
            .iter()
            .filter_map(|c| {
                let target = if c.rank == 3 {
                    prediction.last
                } else {
                    prediction.point
                };
                let point = c.nearest_to(&target);
                let force = self.force_at(c, &point, &prediction.force)?;
                let distance = (point - target).norm();
                Some((distance, c.link, point, force, c.rank))
            })
            // Equidistant members: the link nearer the tool (Hypothesis 1).
            .min_by(|a, b| a.0.total_cmp(&b.0).then(b.1.cmp(&a.1)))
            .map(|(_, link, point, force, rank)| PlanarContact {
                link,
                point,
                force,
                rank,
            })
    }

    /// The fallback: the near miss of the range's rank-3 links (see [`Self::near_miss`]) of least misfit
    /// (1.10); the larger k wins ties.
    pub fn nearest_to_line(&self) -> Option<PlanarContact> {
        let mut best: Option<(f64, PlanarContact)> = None;
        for link in (self.range.0..=self.range.1).rev() {
            let (Some((contact, costs)), Some(misfit)) = (self.near_miss(link), self.misfit(link))
            else {
                continue;
            };
            let misfit = misfit * misfit + costs.exact;
            if best.is_none_or(|(least, _)| misfit < least) {
                best = Some((misfit, contact));
            }
        }
        best.map(|(_, contact)| contact)
    }
}

/// What a near miss adds to its link's squared misfit \[N²·m²\]: `exact`, that of its contact (the
/// surface fit's r(p)² − r₀², or k·miss² for the line's force moved to the nearest point), and `line`, the
/// square of [`line_miss`]'s miss, the torque change of moving the line onto the surface with its force
/// kept, the cost this choice has always used. Between rank-3 links, which have the same unknowns, the exact
/// misfit decides. Against a rank-deficient link the line's cost does: a pencil of link 2 fits τ_1, τ_2
/// exactly whatever the contact, so by the exact misfit it would win wherever τ_3, τ_4 are at the noise,
/// with forces hundreds of newtons off. A line that misses by what the noise allows then beats the lower
/// links' pencils, which Algorithm 6 would reach next and which hold points with arbitrarily large forces;
/// one that misses by more leaves them their turn, exactly as Algorithm 6 does with exact torques. Both
/// are 0 for a member.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct NearMissCosts {
    exact: f64,
    line: f64,
}

/// A link's choice's misfit (1.10) with either cost of [`NearMissCosts`], and its rank.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Misfits {
    exact: f64,
    line: f64,
    rank: u8,
}

impl Misfits {
    /// (this, other) as the two choices are compared: exactly between rank-3 links, by the line's cost
    /// otherwise (see [`NearMissCosts`]).
    fn against(&self, other: &Self) -> (f64, f64) {
        if self.rank == 3 && other.rank == 3 {
            (self.exact, other.exact)
        } else {
            (self.line, other.line)
        }
    }
}
