//! The local optima of the likelihood on every link of the k-range: the constrained surface fit
//! (`surface_fit`) started from each geometric candidate — action-line hits (Algorithm 9), the
//! no-intersection fallback's nearest points (Fig. 4.12c), solution-set members (§4.3), the history's
//! prediction — and from the best of each link's spread seed faces, so that a link whose torques give no
//! line (k ≤ 5, the stretched arm) or whose noisy line misses its surface is searched all the same. On a
//! link of six or more torques whose line met its surface no descent starts from the seeds: the wrench is
//! determined there, and its line's hits are the link's optima. Its seed faces inside the χ² set still start
//! the thick set, though: under noise the set may hold a piece the line does not meet (a blob around the
//! truth a few millimetres off the noisy line), which a walk from the hits alone never reaches.

use nalgebra::Vector3;

use super::Stage;
use super::surface_fit::{Mode, NO_MODE};
use crate::estimate::{Candidate, Origin};
use crate::model::{MAX_JOINTS, SEED_FACES};
use crate::refine::FaceContact;

/// Modes one call keeps at most.
pub(crate) const MAX_MODES: usize = 48;
/// Seed faces per link from which the surface fit starts (the most likely ones).
const COARSE_STARTS: usize = 2;
/// Descents per link from seed faces at most.
const MAX_STARTS: usize = 4;
/// Descents from seed faces on a link whose torques leave a surface region (see `Kind::SurfaceRegion`).
const MAX_REGION_STARTS: usize = 12;
/// A seed whose unconstrained penalised residual is within this multiple of the χ² bound is near the set.
const NEAR_SET: f64 = 4.0;
/// Seeds nearer than this to a chosen start give no descent of their own \[m\].
const START_SPACING: f64 = 0.03;
/// Modes of one link closer than this are one \[m\].
const SAME_MODE: f64 = 1e-3;
/// Seed faces whose centroid passes the χ² test, kept as starts of the thick set.
pub(crate) const MAX_SEED_STARTS: usize = 256;

/// The modes of one call and the seed faces inside the thick set.
pub(crate) struct Modes {
    pub modes: [Mode; MAX_MODES],
    pub len: usize,
    /// (link, face) of seed faces whose centroid passes the χ² test.
    pub seed_starts: [(usize, usize); MAX_SEED_STARTS],
    pub n_seed_starts: usize,
}

impl Modes {
    pub fn new() -> Self {
        Self {
            modes: [NO_MODE; MAX_MODES],
            len: 0,
            seed_starts: [(0, 0); MAX_SEED_STARTS],
            n_seed_starts: 0,
        }
    }

    pub fn as_slice(&self) -> &[Mode] {
        &self.modes[..self.len]
    }

    /// Keeps `mode` unless the link already has one within [`SAME_MODE`]: of two such, an action-line hit
    /// refined by Algorithm 13 (the least-squares point, exact without noise) stays over a fit from a seed
    /// (whose force prior moves it by less than the noise does), else the more likely stays.
    fn offer(&mut self, mode: Mode) {
        let same = self.modes[..self.len]
            .iter()
            .position(|m| m.link == mode.link && (m.point - mode.point).norm() < SAME_MODE);
        let exact = |m: &Mode| matches!(m.origin, Origin::Conventional | Origin::Enhanced);
        match same {
            Some(i)
                if (exact(&self.modes[i]), self.modes[i].log_likelihood)
                    >= (exact(&mode), mode.log_likelihood) => {}
            Some(i) => self.modes[i] = mode,
            None if self.len < MAX_MODES => {
                self.modes[self.len] = mode;
                self.len += 1;
            }
            None => {}
        }
    }
}

/// Fills `out` with the modes reached from `candidates` and from each link's best seed faces.
pub(crate) fn collect(stage: &Stage, candidates: &[Candidate], bound: f64, out: &mut Modes) {
    out.len = 0;
    out.n_seed_starts = 0;
    for c in candidates {
        let Some(ctx) = stage.fit_context(c.link) else {
            continue;
        };
        let start = FaceContact {
            point: c.point,
            force: c.force,
            face: c.face,
        };
        // Algorithm 13 has refined the enhanced candidates already, an unrefined action-line hit (where
        // Algorithm 13 failed) is the least-squares line's point, and the history's candidate is the fit under
        // the prediction's prior, which a fit without it would undo: only their record is needed.
        let mode = match c.origin {
            Origin::Enhanced | Origin::Conventional | Origin::History => {
                ctx.mode_at(start, c.covariance, true)
            }
            Origin::Approach1 | Origin::SolutionSet | Origin::SurfaceFit | Origin::LastSearch => {
                ctx.fit(start)
            }
        };
        if let Some(mode) = mode {
            out.offer(Mode {
                origin: c.origin,
                approximate: c.approximate,
                ..mode
            });
        }
    }
    for k in 1..=MAX_JOINTS.min(stage.model.n_joints()) {
        let (Some(ctx), Some(surface)) = (stage.fit_context(k), stage.model.surface(k)) else {
            continue;
        };
        // Six or more torques fix the wrench: where its action line met the surface, the hits are the
        // link's modes, and its seeds are only asked whether they lie in the set (below).
        let determined = k >= 6
            && out.modes[..out.len].iter().any(|m| {
                m.link == k
                    && matches!(m.origin, Origin::Conventional | Origin::Enhanced)
                    && !m.approximate
                    && m.residual <= bound
            });
        let Some(evidence) = stage.evidence[k].as_ref() else {
            continue;
        };
        // First the likelihood of the unconstrained force at every seed (an upper bound of the fit's), then
        // the cone's boundary search only on the seeds that can still enter the best COARSE_STARTS. A seed
        // far from the set (beyond NEAR_SET × bound) is only ever asked whether it can enter them: a looser
        // bound there, without the normal push's factor, serves as well.
        let mut bounds = [(f64::NEG_INFINITY, 0usize, f64::INFINITY); SEED_FACES];
        let seeds = surface.seed_faces();
        for (slot, &face) in bounds.iter_mut().zip(seeds) {
            let face = face as usize;
            let Some(at) = evidence.unconstrained_bound(
                &surface.centroid(face),
                &-surface.normal(face),
                NEAR_SET * bound,
            ) else {
                continue;
            };
            let (upper, penalised) = (at.log_likelihood, at.penalised);
            *slot = (upper, face, penalised);
            // The thick set tests its starts itself; a seed whose bound fails cannot pass.
            if penalised <= bound && out.n_seed_starts < MAX_SEED_STARTS {
                out.seed_starts[out.n_seed_starts] = (k, face);
                out.n_seed_starts += 1;
            }
        }
        if determined {
            continue;
        }
        let bounds = &mut bounds[..seeds.len()];
        bounds.sort_unstable_by(|a, b| b.0.total_cmp(&a.0));
        let mut best = [(f64::NEG_INFINITY, 0usize, Vector3::zeros()); COARSE_STARTS];
        for &(upper, face, _) in bounds.iter() {
            if upper <= best[COARSE_STARTS - 1].0 {
                break;
            }
            let Some(fit) = evidence.fit(&surface.centroid(face), &-surface.normal(face)) else {
                continue;
            };
            if let Some(slot) = best.iter().position(|b| fit.log_likelihood > b.0) {
                best.copy_within(slot..COARSE_STARTS - 1, slot + 1);
                best[slot] = (fit.log_likelihood, face, fit.force);
            }
        }
        // Then the seeds near the set (a set narrower than the seed spacing may pass between them), spread
        // apart, so that each piece of a set broken by the friction cone gets a descent of its own.
        // An exactly singular link (the stretched arm) has curves of solutions, thin where the torques are
        // clean: it gets more descents, spread over its pieces.
        let limit = if stage.region_links & (1 << k) != 0 {
            MAX_REGION_STARTS
        } else {
            MAX_STARTS
        };
        // Each start with the best force at its centroid (link frame), where its descent begins.
        let mut starts = [(0usize, Vector3::zeros()); MAX_REGION_STARTS];
        let mut n_starts = 0;
        for &(log_likelihood, face, force) in &best {
            if log_likelihood > f64::NEG_INFINITY {
                starts[n_starts] = (face, force);
                n_starts += 1;
            }
        }
        for &(_, face, penalised) in bounds.iter() {
            if n_starts == limit {
                break;
            }
            let centroid = surface.centroid(face);
            let apart = starts[..n_starts]
                .iter()
                .all(|&(s, _)| (surface.centroid(s) - centroid).norm() > START_SPACING);
            if penalised <= NEAR_SET * bound
                && apart
                && let Some(fit) = evidence.fit(&centroid, &-surface.normal(face))
            {
                starts[n_starts] = (face, fit.force);
                n_starts += 1;
            }
        }
        let pose = stage.kin.link_pose(k);
        for &(face, force) in &starts[..n_starts] {
            let start = FaceContact {
                point: pose * surface.centroid(face),
                force: pose.rotation * force,
                face,
            };
            if let Some(mode) = ctx.fit(start) {
                out.offer(mode);
            }
        }
    }
}
