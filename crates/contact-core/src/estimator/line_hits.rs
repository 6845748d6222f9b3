//! Algorithm 9 on the solved action lines: every intersection with the link mesh whose face admits the force
//! in its friction cone, refined by Algorithm 13 for the enhanced method, and the no-intersection fallback
//! of Fig. 4.12 where no line meets a feasible point.

use nalgebra::{Matrix3, Matrix6, Point3, Vector3, Vector6};

use super::{Estimator, LineOnLink, Method, SolvedLine};
use crate::estimate::MAX_CANDIDATES;
use crate::friction::{in_friction_cone, turn_into_friction_cone};
use crate::refine::FaceContact;

impl<'m> Estimator<'m> {
    /// Link k's surface and pose, and the action line (point, force direction) in the link frame, where the
    /// mesh queries run.
    pub(super) fn line_on_link(&self, solved: &SolvedLine) -> Option<LineOnLink<'m>> {
        let surface = self.model.surface(solved.k)?;
        let pose = *self.kin.link_pose(solved.k);
        let origin = pose.inverse_transform_point(&solved.line.point);
        let dir = pose.inverse_transform_vector(&solved.line.force);
        Some((surface, pose, origin, dir))
    }

    /// Algorithm 9 on one action line: every intersection with Ω_k whose face admits the force in its cone.
    pub(super) fn exact_hits(&mut self, solved: &SolvedLine, tau: &[f64]) {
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
    pub(super) fn fallback(&mut self, solved: &SolvedLine, tau: &[f64]) {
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
