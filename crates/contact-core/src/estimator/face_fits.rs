//! Approach 1 (Algorithm 14) inside the estimator: as the method itself over the k-range, and as the stand-in
//! for a shoulder-point set that noise emptied.

use super::{EMPTY_SET_STAND_INS, EMPTY_SET_WEDGE, Estimator};
use crate::approach1::fit_faces;
use crate::estimate::{Candidate, MAX_CANDIDATES, Origin};
use crate::model::LinkSurface;

impl Estimator<'_> {
    /// Approach 1 on the faces within `EMPTY_SET_WEDGE` of the plane Π of each emptied shoulder-point set, seen
    /// from S (the noise tilts Π about S): its best face centres become approximate candidates.
    pub(super) fn stand_in_for_empty_sets(&mut self, k_min: usize, k_max: usize, tau: &[f64]) {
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
    pub(super) fn fit_link_faces(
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
    pub(super) fn push_best_faces(&mut self, limit: usize, approximate: bool) {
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

    /// Enhanced Approach 1 (Algorithm 14) over the k-range: the lowest-residual face centres of all its links.
    pub(super) fn approach1(&mut self, k_min: usize, k_max: usize, tau: &[f64]) {
        self.best_faces.clear();
        for k in k_min..=k_max {
            if let Some(surface) = self.model.surface(k) {
                self.fit_link_faces(k, surface, tau, |_| true);
            }
        }
        self.push_best_faces(MAX_CANDIDATES, false);
    }
}
