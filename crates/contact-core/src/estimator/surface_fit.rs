//! The constrained fit on a link's surface: from a starting point, the point p ∈ Ω_k and the force F that
//! explain the torques best — Algorithm 13 generalised to a walk across faces and to the force prior — with
//! what the likelihood says about it.
//!
//! The unknowns are F and the point's two coordinates u in the plane of its face (δp = T δu), so the
//! Gauss–Newton matrix of the penalised residual (`evidence::gauss_newton`) is 5×5, regular wherever the
//! torques or the prior fix F — on links whose torques leave F free along a direction (k ≤ 4: fewer
//! torques than the five parameters of a contact) as well as where they fix it. The published Algorithm 13
//! instead bounds p to the face plane through a 7×7 KKT system (4.40) without a prior; its refinements of
//! action-line hits stay as they are (`modes`): without noise they are the exact solution. A force outside
//! the friction cone is replaced by the best one inside it at the found point (`evidence`).
//!
//! **The mode's reach.** At the optimum, the point block C_p of cov(F, p) (4.42) describes how far the
//! likelihood extends across the face plane: integrated over the surface it covers the area
//! 2π √(λ₁λ₂), λ the two non-zero eigenvalues of C_p (Laplace's approximation, in which the likelihood is
//! the Gaussian exp(−½ δᵀ C_p⁺ δ) around p). That area and that quadratic decide the mode's probability mass
//! and which neighbouring faces its χ²-thick set reaches when the faces are larger than the mode.

use nalgebra::{Matrix3, Matrix6, Point3, SMatrix, Vector3};

use super::evidence::{LinkEvidence, PointFit};
use crate::estimate::{Candidate, Origin};
use crate::kinematics::Kinematics;
use crate::model::LinkSurface;
use crate::numerics::Spd;
use crate::refine::{FaceContact, on_face};

/// Step halvings tried before a Gauss–Newton step counts as failed.
const HALVINGS: i32 = 4;

/// A local optimum of the likelihood on one link's surface.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Mode {
    pub link: usize,
    pub face: usize,
    /// World frame.
    pub point: Point3<f64>,
    pub force: Vector3<f64>,
    /// Σ_i (τ_i − [J_kᵀF]_i)²/σ_i² over all n joints at (point, force).
    pub residual: f64,
    /// ln p(τ | k, p) at the point (see `evidence`).
    pub log_likelihood: f64,
    /// cov(F, p) (4.42) in the world frame, with the force prior where Algorithm 13 needed it.
    pub covariance: Option<Matrix6<f64>>,
    /// 2π √(λ₁λ₂) of the point covariance \[m²\], if it has one.
    pub laplace_area: Option<f64>,
    /// √λ_min of the point covariance in the face plane \[m\]: how narrow the likelihood is across its
    /// narrowest direction (∞ without a covariance).
    pub narrowest: f64,
    /// (C_p + n nᵀ)⁻¹ in the world frame, n the face normal: the curvature of −2 ln p(τ | k, p) across the
    /// face plane, for the quadratic model r(x) ≈ r(p) + (x − p)ᵀ H (x − p) of nearby points.
    pub curvature: Option<Matrix3<f64>>,
    /// What produced the start of the fit.
    pub origin: Origin,
    /// The start was the fallback's point nearest to an action line that met no feasible point.
    pub approximate: bool,
}

/// A placeholder for fixed-capacity arrays of modes.
pub(crate) const NO_MODE: Mode = Mode {
    link: 0,
    face: 0,
    point: Point3::new(0.0, 0.0, 0.0),
    force: Vector3::new(0.0, 0.0, 0.0),
    residual: 0.0,
    log_likelihood: f64::NEG_INFINITY,
    covariance: None,
    laplace_area: None,
    narrowest: f64::INFINITY,
    curvature: None,
    origin: Origin::SurfaceFit,
    approximate: false,
};

impl Mode {
    /// The mode as a candidate of probability `probability`.
    pub fn candidate(&self, probability: f64) -> Candidate {
        Candidate {
            link: self.link,
            point: self.point,
            force: self.force,
            face: self.face,
            residual: self.residual,
            covariance: self.covariance,
            origin: self.origin,
            approximate: self.approximate,
            probability,
        }
    }

    /// The quadratic model of the residual at `x` (world frame, near the mode), if the mode has one.
    pub fn modelled_residual(&self, x: &Point3<f64>) -> Option<f64> {
        let d = x - self.point;
        self.curvature.map(|h| self.residual + d.dot(&(h * d)))
    }
}

/// What a fit needs besides its start.
pub(crate) struct FitContext<'a> {
    pub kin: &'a Kinematics,
    pub surface: &'a LinkSurface,
    pub evidence: &'a LinkEvidence,
    pub tau: &'a [f64],
    pub weights: &'a [f64],
    pub max_iterations: usize,
    pub tolerance: f64,
}

impl FitContext<'_> {
    /// The mode reached from `start` (world frame): Gauss–Newton on the penalised residual in (F, p), p
    /// moving in the plane of its face (the tangent coordinates u of `evidence::gauss_newton`, so the
    /// normal matrix is 5×5 and regular wherever the prior or the torques fix F), steps halved until the
    /// penalised residual falls; a point that leaves its face is put back on the surface (nearest point) and
    /// the walk goes on from the face it lands on, ending where it would return to the face of two changes
    /// before (an optimum on an edge). `None` for a non-finite start.
    pub fn fit(&self, start: FaceContact) -> Option<Mode> {
        let evidence = self.evidence;
        let pose = self.kin.link_pose(evidence.k);
        let mut face = start.face;
        let mut point = pose.inverse_transform_point(&start.point);
        let mut force = pose.inverse_transform_vector(&start.force);
        let mut value = evidence.penalised(&point, &force);
        if !value.is_finite() {
            return None;
        }
        let mut previous_faces = [usize::MAX; 2];
        for _ in 0..self.max_iterations {
            let tangents = face_tangents(self.surface, face);
            let (normal, rhs) = evidence.gauss_newton(&point, &force, &tangents);
            let Some(step) = Spd::factor(&normal).map(|c| c.solve(&rhs)) else {
                break;
            };
            let along = tangents[0] * step[3] + tangents[1] * step[4];
            let accepted = (0..=HALVINGS).find_map(|halving| {
                let scale = 0.5f64.powi(halving);
                let next_force = force + step.fixed_rows::<3>(0) * scale;
                let next_point = point + along * scale;
                let next = evidence.penalised(&next_point, &next_force);
                (next <= value).then_some((next_force, next_point, next, along.norm() * scale))
            });
            let Some((next_force, next_point, next, moved)) = accepted else {
                break;
            };
            (force, point, value) = (next_force, next_point, next);
            if on_face(self.surface, face, &point) {
                if moved < self.tolerance {
                    break;
                }
                continue;
            }
            let (landed, projected) = self.surface.walk_to_nearest(face, &point);
            previous_faces = [previous_faces[1], face];
            (face, point) = (landed, projected);
            value = evidence.penalised(&point, &force);
            if face == previous_faces[0] {
                break;
            }
        }
        let contact = FaceContact {
            point: pose * point,
            force: pose.rotation * force,
            face,
        };
        self.mode_at(contact, self.covariance_at(&contact), false)
    }

    /// The fit at the best point of one face: Gauss–Newton steps as in [`fit`](Self::fit) from the
    /// centroid on the unconstrained penalised residual, each point put back into the triangle, then the
    /// evidence's fit (inside the cone) at the last point, returned with it (link frame). What a face's
    /// membership of the thick set reads when its centroid lies off a set narrower than the face.
    pub fn best_on_face(&self, face: usize, steps: usize) -> Option<(Point3<f64>, PointFit)> {
        let evidence = self.evidence;
        let mut point = self.surface.centroid(face);
        let inward = -self.surface.normal(face);
        let start = evidence.unconstrained(&point, &inward)?;
        let (mut value, mut force) = (start.penalised, start.force);
        let tangents = face_tangents(self.surface, face);
        for _ in 0..steps {
            let (normal, rhs) = evidence.gauss_newton(&point, &force, &tangents);
            let Some(step) = Spd::factor(&normal).map(|c| c.solve(&rhs)) else {
                break;
            };
            let next = self.surface.closest_point_on_face(
                face,
                &(point + tangents[0] * step[3] + tangents[1] * step[4]),
            );
            match evidence.unconstrained(&next, &inward) {
                Some(better) if better.penalised < value => {
                    (point, value) = (next, better.penalised);
                    force += step.fixed_rows::<3>(0);
                }
                _ => break,
            }
        }
        Some((point, evidence.fit(&point, &inward)?))
    }

    /// The posterior covariance of (F, p) (world frame) at a contact on this link: the inverse of the
    /// Gauss–Newton matrix in (F, u), lifted to p = T u. `None` where that matrix is singular.
    pub fn covariance_at(&self, contact: &FaceContact) -> Option<Matrix6<f64>> {
        let pose = self.kin.link_pose(self.evidence.k);
        let point = pose.inverse_transform_point(&contact.point);
        let force = pose.inverse_transform_vector(&contact.force);
        let tangents = face_tangents(self.surface, contact.face);
        let (normal, _) = self.evidence.gauss_newton(&point, &force, &tangents);
        let inverse = Spd::factor(&normal)?.inverse();
        let mut lift = SMatrix::<f64, 6, 5>::zeros();
        lift.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&Matrix3::identity());
        for (j, t) in tangents.iter().enumerate() {
            lift.fixed_view_mut::<3, 1>(3, 3 + j).copy_from(t);
        }
        let rotation = pose.rotation.to_rotation_matrix().into_inner();
        let mut to_world = Matrix6::zeros();
        to_world.fixed_view_mut::<3, 3>(0, 0).copy_from(&rotation);
        to_world.fixed_view_mut::<3, 3>(3, 3).copy_from(&rotation);
        let lifted = to_world * lift;
        Some(lifted * inverse * lifted.transpose())
    }

    /// The mode record of a contact on this link's surface; `exact` when `contact.force` is Algorithm 13's
    /// unregularised least-squares force.
    pub fn mode_at(
        &self,
        contact: FaceContact,
        covariance: Option<Matrix6<f64>>,
        exact: bool,
    ) -> Option<Mode> {
        let pose = self.kin.link_pose(self.evidence.k);
        let local = pose.inverse_transform_point(&contact.point);
        let inward_local = -self.surface.normal(contact.face);
        let fit = self.evidence.fit(&local, &inward_local)?;
        let inward = pose.rotation * inward_local;
        // Algorithm 13's force is the exact least-squares one; where it leaves the cone (or the regularised
        // fit was needed) the evidence's best force inside the cone stands.
        // A force on the cone's boundary is admitted to rounding: a contact pushing at the friction limit.
        let on_boundary =
            inward.dot(&contact.force) >= (self.evidence.cone_cos() - 1e-9) * contact.force.norm();
        let force = if exact && on_boundary {
            contact.force
        } else {
            pose.rotation * fit.force
        };
        let residual = weighted_residual(
            self.kin,
            self.evidence.k,
            &contact.point,
            &force,
            self.tau,
            self.weights,
        );
        let normal = pose.rotation * self.surface.normal(contact.face);
        let point_covariance = covariance.map(|c| c.fixed_view::<3, 3>(3, 3).into_owned());
        let laplace_area = point_covariance
            .map(|c| second_invariant(&c))
            .filter(|e2| *e2 > 0.0 && e2.is_finite())
            .map(|e2| std::f64::consts::TAU * e2.sqrt());
        // The in-plane eigenvalues λ₁, λ₂ of C_p (the third is zero) from its trace and second invariant.
        let narrowest = point_covariance.map_or(f64::INFINITY, |c| {
            let (trace, e2) = (c.trace(), second_invariant(&c));
            (0.5 * (trace - (trace * trace - 4.0 * e2).max(0.0).sqrt()))
                .max(0.0)
                .sqrt()
        });
        let curvature = point_covariance
            .and_then(|c| (c + normal * normal.transpose()).try_inverse())
            .filter(|_| laplace_area.is_some());
        residual.is_finite().then_some(Mode {
            link: self.evidence.k,
            face: contact.face,
            point: contact.point,
            force,
            residual,
            log_likelihood: fit.log_likelihood,
            covariance,
            laplace_area,
            narrowest,
            curvature,
            origin: Origin::SurfaceFit,
            approximate: false,
        })
    }
}

/// An orthonormal basis of the plane of `face` (link frame).
pub(crate) fn face_tangents(surface: &LinkSurface, face: usize) -> [Vector3<f64>; 2] {
    let [a, b, _] = surface.vertices(face);
    let normal = surface.normal(face);
    let first = (b - a).normalize();
    [first, normal.cross(&first)]
}

/// Σ_i (τ_i − [J_kᵀF]_i)²/σ_i² over all joints (those past k must feel nothing).
pub(crate) fn weighted_residual(
    kin: &Kinematics,
    k: usize,
    p: &Point3<f64>,
    f: &Vector3<f64>,
    tau: &[f64],
    weights: &[f64],
) -> f64 {
    tau.iter()
        .zip(weights)
        .enumerate()
        .map(|(i, (t, w))| {
            let predicted = if i < k {
                kin.point_jacobian_column(i + 1, p).dot(f)
            } else {
                0.0
            };
            w * (t - predicted).powi(2)
        })
        .sum()
}

/// λ₁λ₂ + λ₁λ₃ + λ₂λ₃ of a symmetric 3×3 matrix (the sum of its principal 2×2 minors): the product of the two
/// non-zero eigenvalues when the third is zero.
fn second_invariant(c: &Matrix3<f64>) -> f64 {
    c[(0, 0)] * c[(1, 1)] - c[(0, 1)] * c[(1, 0)] + c[(0, 0)] * c[(2, 2)] - c[(0, 2)] * c[(2, 0)]
        + c[(1, 1)] * c[(2, 2)]
        - c[(1, 2)] * c[(2, 1)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_second_invariant_of_a_planar_covariance_is_its_determinant_in_the_plane() {
        // diag(4, 9) in the plane spanned by (1, 1, 0)/√2 and z, zero along (1, −1, 0)/√2.
        let u = Vector3::new(1.0, 1.0, 0.0).normalize();
        let v = Vector3::z();
        let c = u * u.transpose() * 4.0 + v * v.transpose() * 9.0;
        assert!((second_invariant(&c) - 36.0).abs() < 1e-12);
    }
}
