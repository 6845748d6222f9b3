//! Enhanced method (Algorithm 13): Σ_τ⁻²-weighted Gauss–Newton on the linearised equilibrium (4.36)–(4.37),
//! constrained to the plane of the current face through the KKT system (4.40)–(4.41), and the covariance of
//! the result (4.42).
//!
//! Row i of the linearised system is [ (e_i × (p − p_i))ᵀ  (F × e_i)ᵀ ] [δF; δp] = δτ_i: the first block is
//! J_kᵀ (1.13), the second H_kᵀ (4.37), since ∂/∂p [(e_i × (p − p_i))·F] = F × e_i. Moving p along F is
//! always in the null space (Statement 7); the face-plane constraint nᵀδp = d removes it whenever n·F ≠ 0,
//! which the friction cone guarantees, so the 7×7 KKT matrix is regular.

use nalgebra::{Matrix6, Point3, SMatrix, SVector, Vector3, Vector6};

use crate::kinematics::Kinematics;
use crate::model::LinkSurface;

type Kkt = SMatrix<f64, 7, 7>;

/// A contact hypothesis on a face of link k, in the world frame.
#[derive(Clone, Copy, Debug)]
pub(crate) struct FaceContact {
    pub point: Point3<f64>,
    pub force: Vector3<f64>,
    pub face: usize,
}

pub(crate) struct RefineSettings {
    pub max_iterations: usize,
    /// Stop when the point moves less than this [m].
    pub tolerance: f64,
    /// A weak prior on (F, p), used when history predicts the contact (Hypothesis 8).
    pub prior: Option<Prior>,
}

/// A Gaussian prior on (F, p) = (F̂, p̂) with 6×6 information Λ (order F, p): the term
/// [ΔF; Δp]ᵀ Λ [ΔF; Δp] joins the weighted residual. Where the torques determine (F, p) a weak Λ is
/// negligible against them; along the directions they leave free (the solution sets of §4.3, d ≥ 2) it
/// decides, so the estimate is the member of the set nearest to the prediction. Built from the previous
/// estimate's covariance, it carries the information of earlier calls forward (a Kalman update).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Prior {
    pub point: Point3<f64>,
    pub force: Vector3<f64>,
    pub information: Matrix6<f64>,
}

/// Algorithm 13 from `start`. Gauss–Newton runs on the plane of the current face until the step is below
/// the tolerance; only then, if the point has left the face, is it projected back onto the surface (closest
/// point through the BVH) and iteration continues on the new face — one BVH query per face change instead of
/// one per step. On a piecewise-planar mesh the constrained optimum may sit on an edge, where the iterate would
/// alternate between two faces forever: returning to the face of two changes before ends the iteration there.
/// `max_iterations` bounds the Gauss–Newton steps in all. Returns the refined contact and cov(F, p) of (4.42),
/// or `None` if a KKT matrix is singular or the iterate diverges.
pub(crate) fn refine(
    kin: &Kinematics,
    surface: &LinkSurface,
    k: usize,
    tau: &[f64],
    weights: &[f64],
    start: FaceContact,
    settings: &RefineSettings,
) -> Option<(FaceContact, Matrix6<f64>)> {
    let pose = kin.link_pose(k);
    let mut c = start;
    let mut previous_faces = [usize::MAX; 2];
    for _ in 0..settings.max_iterations {
        let system = Linearised::at(kin, surface, k, tau, weights, &c, settings.prior.as_ref());
        let step = system.kkt.lu().solve(&system.rhs)?;
        c.force += Vector3::new(step[0], step[1], step[2]);
        let delta_p = Vector3::new(step[3], step[4], step[5]);
        c.point += delta_p;
        if !(c.point.coords.iter().all(|v| v.is_finite()) && c.force.iter().all(|v| v.is_finite()))
        {
            return None;
        }
        if delta_p.norm() >= settings.tolerance {
            continue;
        }
        let local = pose.inverse_transform_point(&c.point);
        if on_face(surface, c.face, &local) {
            break;
        }
        let (face, projected, _) = surface.closest_point(&local);
        previous_faces = [previous_faces[1], c.face];
        c.face = face;
        c.point = pose * projected;
        if face == previous_faces[0] {
            break;
        }
    }
    // The iteration bound may stop on the extended plane, off the face: the answer must lie on Ω_k (1.14).
    let local = pose.inverse_transform_point(&c.point);
    if !on_face(surface, c.face, &local) {
        let (face, projected, _) = surface.closest_point(&local);
        c.face = face;
        c.point = pose * projected;
    }
    let covariance =
        Linearised::at(kin, surface, k, tau, weights, &c, settings.prior.as_ref()).covariance()?;
    Some((c, covariance))
}

/// The KKT system (4.40) linearised at one contact hypothesis.
struct Linearised {
    kkt: Kkt,
    rhs: SVector<f64, 7>,
    /// A_Σ = Aᵀ Σ⁻² A (4.41).
    information: Matrix6<f64>,
}

impl Linearised {
    fn at(
        kin: &Kinematics,
        surface: &LinkSurface,
        k: usize,
        tau: &[f64],
        weights: &[f64],
        c: &FaceContact,
        prior: Option<&Prior>,
    ) -> Self {
        let pose = kin.link_pose(k);
        let normal = pose.rotation * surface.normal(c.face);
        let vertex = pose * surface.vertices(c.face)[0];
        let mut information = Matrix6::zeros();
        let mut gradient = Vector6::zeros(); // B_Σ δτ = Aᵀ Σ⁻² δτ
        for i in 1..=k {
            let e = kin.joint_axis(i);
            let lever = kin.point_jacobian_column(i, &c.point);
            let h = c.force.cross(&e);
            let row = Vector6::new(lever.x, lever.y, lever.z, h.x, h.y, h.z);
            let residual = tau[i - 1] - lever.dot(&c.force);
            let w = weights[i - 1];
            information.ger(w, &row, &row, 1.0);
            gradient.axpy(w * residual, &row, 1.0);
        }
        if let Some(prior) = prior {
            let (df, dp) = (prior.force - c.force, prior.point - c.point);
            let offset = Vector6::new(df.x, df.y, df.z, dp.x, dp.y, dp.z);
            information += prior.information;
            gradient += prior.information * offset;
        }
        let mut kkt = Kkt::zeros();
        kkt.fixed_view_mut::<6, 6>(0, 0).copy_from(&information);
        for j in 0..3 {
            kkt[(3 + j, 6)] = normal[j];
            kkt[(6, 3 + j)] = normal[j];
        }
        let mut rhs = SVector::<f64, 7>::zeros();
        rhs.fixed_rows_mut::<6>(0).copy_from(&gradient);
        rhs[6] = normal.dot(&(vertex - c.point));
        Self {
            kkt,
            rhs,
            information,
        }
    }

    /// x = P Aᵀ Σ⁻² δτ with P the upper-left block of the KKT inverse, so cov(x) = P (AᵀΣ⁻²A) Pᵀ: (4.42)
    /// written with the weights that (4.40) actually uses.
    fn covariance(&self) -> Option<Matrix6<f64>> {
        let inverse = self.kkt.try_inverse()?;
        let p = inverse.fixed_view::<6, 6>(0, 0).into_owned();
        Some(p * self.information * p.transpose())
    }
}

/// Whether `local` (link frame, on or near the face plane) lies inside the triangle, with a small margin.
pub(crate) fn on_face(surface: &LinkSurface, face: usize, local: &Point3<f64>) -> bool {
    let [a, b, c] = surface.vertices(face);
    let n = (b - a).cross(&(c - a));
    let n2 = n.norm_squared();
    // Edge functions scaled by |n|²: a relative margin, so faces of any size accept points on their edges.
    n2 > 0.0
        && [(a, b), (b, c), (c, a)]
            .iter()
            .all(|(u, v)| (v - u).cross(&(local - u)).dot(&n) >= -1e-9 * n2)
}
