//! The linearised equilibrium D_k = [J_kᵀ H_kᵀ] (4.16), (4.36)–(4.37) around a partial solution, its
//! noise-aware rank deficiency d, and the plane of the d = 2 solution set (4.21)–(4.23) (Algorithm 11 /
//! Algorithm 15, lines 6–18).
//!
//! Row i of Σ_τ⁻¹D_k is [ (e_i × (p − p_i))ᵀ  (F × e_i)ᵀ ]/σ_i. Its null space always holds (δF, δp) = (0, F):
//! sliding along the action line (Statement 7), so d ≥ 1. A second direction u = (u^F, u^p) with a small
//! singular value √λ moves the action line: by t·(u^p + a·u^F/|F|) at arc length a along it, and t has the
//! standard deviation 1/√λ under the torque noise. When that displacement over the link's extent ℓ exceeds
//! `LATERAL_TOLERANCE` the line is not determined by the torques and the direction counts as null — the
//! thesis's remedy for the ill-conditioned link-5 cases of §4.4.2: treat D_k as the next higher d. The set
//! is then the plane spanned by F and the displacement.

use nalgebra::{Matrix3, Matrix6, Point3, SymmetricEigen, Vector3, Vector6};

use crate::approach1::solve_spd3;
use crate::kinematics::Kinematics;
use crate::wrench::chi2_bound;

/// Standard deviation of the action line's lateral position [m] above which its weakest direction is free.
const LATERAL_TOLERANCE: f64 = 0.005;
/// Relative eigenvalue of Dᵀ Σ_τ⁻² D below which a direction is exactly null.
const RANK_TOLERANCE: f64 = 1e-12;
/// Gauss–Newton steps of the partial solution from a start that is not a solution (the thesis reports ~6 on
/// average).
pub(crate) const MAX_ITERATIONS: usize = 8;
/// Step halvings tried before a Gauss–Newton step counts as failed.
const HALVINGS: i32 = 4;

/// The linearised system at a partial solution (F, p) of the first k equations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Linearised {
    pub force: Vector3<f64>,
    pub point: Point3<f64>,
    /// d = 6 − rank, with ill-conditioned directions counted as null.
    pub rank_deficiency: usize,
    /// Unit normal of the plane through `point` spanned by F and the line's displacement along the weakest
    /// direction: the plane of the set's action lines when d = 2, and the plane of the likeliest alternatives
    /// to the line otherwise.
    pub plane_normal: Option<Vector3<f64>>,
    /// Half width [m] of the band about the line within which a point of the d = 2 plane can pass the
    /// χ²(k − 3) test: √bound × the largest lateral displacement per unit along the weakest direction
    /// (|u^p| + 2ℓ|u^F|/|F|, over arc lengths up to 2ℓ) over √λ.
    pub band: f64,
    /// Largest angle [rad] by which the force of a member within the band can turn away from `force`:
    /// atan(√bound × |u^F|/|F| / √λ). Faces whose inward normal is farther from `force` than this plus the
    /// cone's half angle hold no member.
    pub max_turn: f64,
}

/// Weighted rows of D_k and residuals at (F, p): Dᵀ Σ_τ⁻² D, Dᵀ Σ_τ⁻² (τ − J_kᵀF) and the squared residual.
fn normal_equations(
    kin: &Kinematics,
    tau: &[f64],
    weights: &[f64],
    k: usize,
    force: &Vector3<f64>,
    point: &Point3<f64>,
) -> (Matrix6<f64>, Vector6<f64>, f64) {
    let (mut normal, mut rhs, mut squared) = (Matrix6::zeros(), Vector6::zeros(), 0.0);
    for i in 1..=k {
        let e = kin.joint_axis(i);
        let a = e.cross(&(point - kin.joint_origin(i)));
        let b = force.cross(&e);
        let row = Vector6::new(a.x, a.y, a.z, b.x, b.y, b.z);
        let r = tau[i - 1] - a.dot(force);
        normal += row * row.transpose() * weights[i - 1];
        rhs += row * (r * weights[i - 1]);
        squared += r * r * weights[i - 1];
    }
    (normal, rhs, squared)
}

impl Linearised {
    /// Weighted Gauss–Newton on J_k(q, p)ᵀF = τ from `start` = (F, p) with the (damped) minimum-norm step
    /// of Algorithm 15 line 13, at most `iterations` steps, stopping when the residual stops improving, then the
    /// rank of D_k there. `extent` is the link's half size ℓ [m]. `None` for a vanishing or non-finite force.
    pub fn solve(
        kin: &Kinematics,
        tau: &[f64],
        weights: &[f64],
        k: usize,
        start: (Vector3<f64>, Point3<f64>),
        extent: f64,
        iterations: usize,
    ) -> Option<Self> {
        let (mut force, mut point) = start;
        let (mut normal, mut rhs, mut squared) =
            normal_equations(kin, tau, weights, k, &force, &point);
        for _ in 0..iterations {
            // Algorithm 15 line 13 with the rank-deficient Dᵀ Σ⁻² D (sliding along the line is always null):
            // the right-hand side has no null component, so a Marquardt damping of 10⁻⁹ of the diagonal gives
            // the minimum-norm step to that precision through a 6×6 Cholesky instead of an eigen-decomposition.
            let mut damped = normal;
            for j in 0..6 {
                damped[(j, j)] += 1e-9 * normal[(j, j)] + f64::MIN_POSITIVE;
            }
            let Some(cholesky) = damped.cholesky() else {
                break;
            };
            let step = cholesky.solve(&rhs);
            // The predicted decrease of the squared residual: below 1e-9 of it the point is a
            // solution already — Algorithm 15 line 19 stops on a small variation.
            if step.dot(&rhs) <= 1e-9 * squared {
                break;
            }
            // The full step may overshoot on the bilinear system: halve it up to HALVINGS times.
            let mut accepted = None;
            for halving in 0..=HALVINGS {
                let scaled = step * 0.5f64.powi(halving);
                let next_force = force + scaled.fixed_rows::<3>(0);
                let next_point = point + scaled.fixed_rows::<3>(3);
                let next = normal_equations(kin, tau, weights, k, &next_force, &next_point);
                if next.2 < squared {
                    accepted = Some((next_force, next_point, next));
                    break;
                }
            }
            let Some((next_force, next_point, next)) = accepted else {
                break;
            };
            (force, point) = (next_force, next_point);
            (normal, rhs, squared) = next;
        }
        let f_norm = force.norm();
        if !(f_norm > 0.0 && f_norm.is_finite()) {
            return None;
        }
        let f_hat = force / f_norm;
        let slide = Vector6::new(0.0, 0.0, 0.0, f_hat.x, f_hat.y, f_hat.z);
        let eigen = SymmetricEigen::new(normal);
        let largest = eigen.eigenvalues.amax();
        let exact_null = eigen
            .eigenvalues
            .iter()
            .filter(|&&l| l <= RANK_TOLERANCE * largest)
            .count();
        // The weakest direction other than sliding: the smallest eigenvalue after projecting `slide` out.
        let mut weakest: Option<(f64, Vector6<f64>)> = None;
        for j in 0..6 {
            let v = eigen.eigenvectors.column(j).into_owned();
            let u = v - slide * slide.dot(&v);
            if u.norm_squared() < 0.5 {
                continue;
            }
            let lambda = eigen.eigenvalues[j].max(0.0);
            if weakest.is_none_or(|(l, _)| lambda < l) {
                weakest = Some((lambda, u.normalize()));
            }
        }
        let (lambda, u) = weakest?;
        let across = |v: Vector3<f64>| v - f_hat * f_hat.dot(&v);
        let (up, uf) = (
            across(Vector3::new(u[3], u[4], u[5])),
            across(Vector3::new(u[0], u[1], u[2])) / f_norm,
        );
        // Mean square displacement over arc lengths s ∈ [−ℓ, ℓ]: A = up upᵀ + (ℓ²/3) uf ufᵀ = U W² Uᵀ with
        // U = [up uf], W = diag(1, ℓ/√3). Its top eigenpair comes from the 2×2 matrix W UᵀU W: (λ, y) there
        // gives (λ, U W y) for A.
        let w = extent / 3f64.sqrt();
        let (a, b, c) = (
            up.norm_squared(),
            up.dot(&uf) * w,
            uf.norm_squared() * w * w,
        );
        let top_value = 0.5 * (a + c) + (0.25 * (a - c) * (a - c) + b * b).sqrt();
        let y = if b.abs() > 1e-300 {
            (b, top_value - a)
        } else if a >= c {
            (1.0, 0.0)
        } else {
            (0.0, 1.0)
        };
        let top_direction = (up * y.0 + uf * (w * y.1))
            .try_normalize(0.0)
            .unwrap_or_default();
        let displacement = top_value.max(0.0).sqrt();
        let reach = chi2_bound(k.saturating_sub(3)).sqrt() / lambda.sqrt();
        let (lateral_sigma, band, max_turn) = if lambda > 0.0 {
            let widest = up.norm() + 2.0 * extent * uf.norm();
            (
                displacement / lambda.sqrt(),
                reach * widest,
                (reach * uf.norm()).atan(),
            )
        } else {
            (f64::INFINITY, f64::INFINITY, std::f64::consts::FRAC_PI_2)
        };
        let mut rank_deficiency = exact_null.max(1).max(6usize.saturating_sub(k));
        if rank_deficiency == 1 && lateral_sigma > LATERAL_TOLERANCE {
            rank_deficiency = 2;
        }
        let plane_normal = Some(f_hat.cross(&top_direction))
            .filter(|n| n.norm_squared() > 1e-12)
            .map(|n| n.normalize());
        Some(Self {
            force,
            point,
            rank_deficiency,
            plane_normal,
            band,
            max_turn,
        })
    }
}

/// Σ_τ⁻²-weighted least-squares force at a fixed point x of link k, and its squared residual over the first
/// k joints: the member of a d = 2 set at x. `None` if the k rows do not determine F (k < 3, or x on a
/// joint axis).
pub(crate) fn force_at_point(
    kin: &Kinematics,
    tau: &[f64],
    weights: &[f64],
    k: usize,
    x: &Point3<f64>,
) -> Option<(Vector3<f64>, f64)> {
    PointSystem::at(kin, tau, weights, k, x).solve()
}

/// The weighted normal equations N F = b of the first k torques at a fixed point x (N = Σ c_i c_iᵀ/σ_i²,
/// c_i = e_i × (x − p_i)), with τᵀΣ⁻²τ for the residual.
pub(crate) struct PointSystem {
    normal: Matrix3<f64>,
    rhs: Vector3<f64>,
    tau_norm: f64,
}

impl PointSystem {
    pub fn at(kin: &Kinematics, tau: &[f64], weights: &[f64], k: usize, x: &Point3<f64>) -> Self {
        let (mut normal, mut rhs, mut tau_norm) = (Matrix3::zeros(), Vector3::zeros(), 0.0);
        for i in 1..=k {
            let j = kin.point_jacobian_column(i, x);
            let w = weights[i - 1];
            normal += j * j.transpose() * w;
            rhs += j * (tau[i - 1] * w);
            tau_norm += tau[i - 1] * tau[i - 1] * w;
        }
        Self {
            normal,
            rhs,
            tau_norm,
        }
    }

    /// The least-squares force and its squared residual, if N is positive definite (the 3×3 Cholesky
    /// written out: nalgebra's generic one cost half of a surface-region set).
    pub fn solve(&self) -> Option<(Vector3<f64>, f64)> {
        let force = solve_spd3(&self.normal, &self.rhs)?;
        force
            .iter()
            .all(|v| v.is_finite())
            .then(|| (force, (self.tau_norm - self.rhs.dot(&force)).max(0.0)))
    }

    /// det N / (tr N / 3)³ ∈ [0, 1]: 1 when the torques fix every force direction alike, → 0 as one
    /// direction becomes free (N singular), where the least-squares force turns fast with x.
    pub fn isotropy(&self) -> f64 {
        let mean = self.normal.trace() / 3.0;
        if mean > 0.0 {
            (self.normal.determinant() / (mean * mean * mean)).clamp(0.0, 1.0)
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::RobotModel;
    use crate::sim::{ForceDirection, Simulator};

    fn iiwa() -> RobotModel {
        RobotModel::iiwa14_2k().expect("bundled model")
    }

    #[test]
    fn partial_solution_explains_the_torques_and_its_set_holds_the_truth() {
        let model = iiwa();
        let mut sim = Simulator::new(&model, 7);
        let mut kin = Kinematics::new(&model);
        let weights = crate::IIWA_TORQUE_SIGMA.map(|s| 1.0 / (s * s));
        let (mut seen, mut converged, mut started) = ([0usize; 7], 0, 0);
        for case in 0..400 {
            let link = 4 + case % 4;
            let q = sim.random_configuration(0.0);
            let c = sim
                .contact(&q, link, 100.0, ForceDirection::FrictionCone { mu: 0.6 })
                .expect("surface");
            let tau = sim.torques(&q, &c);
            kin.update(&model, &q);
            let torque_error = |lin: &Linearised| {
                let mut predicted = [0.0; 7];
                kin.joint_torques(link, &lin.point, &lin.force, &mut predicted);
                (0..link)
                    .map(|i| (predicted[i] - tau[i]).abs())
                    .fold(0.0, f64::max)
            };
            // Gauss–Newton from 2 cm and 5 N off the contact reaches a solution.
            let offset = Vector3::new(0.02, -0.01, 0.01);
            if let Some(lin) = Linearised::solve(
                &kin,
                &tau,
                &weights,
                link,
                (c.force + Vector3::new(5.0, 0.0, -3.0), c.point + offset),
                0.2,
                MAX_ITERATIONS,
            ) {
                started += 1;
                converged += usize::from(torque_error(&lin) < 1e-6);
            }
            // At a solution on the true line, the set holds the truth: the line for d = 1, the plane of
            // the exact pencil for k = 4.
            let f_hat = c.force.normalize();
            let lin = Linearised::solve(
                &kin,
                &tau,
                &weights,
                link,
                (c.force, c.point + f_hat * 0.05),
                0.2,
                0,
            )
            .expect("non-zero force");
            assert!(torque_error(&lin) < 1e-6, "case {case}");
            seen[lin.rank_deficiency] += 1;
            if lin.rank_deficiency == 1 {
                let r = c.point - lin.point;
                let f = lin.force.normalize();
                assert!((r - f * f.dot(&r)).norm() < 1e-6, "case {case}");
                assert!((lin.force - c.force).norm() < 1e-6, "case {case}");
            }
            if link == 4 {
                assert_eq!(lin.rank_deficiency, 2, "case {case}: k = 4 leaves a pencil");
                let n = lin.plane_normal.expect("plane of the pencil");
                assert!((c.point - lin.point).dot(&n).abs() < 1e-6, "case {case}");
            }
        }
        assert!(converged * 10 >= started * 9, "{converged}/{started}");
        // Links 5–7 mostly fix their line; link 4 and some ill-conditioned link-5 poses do not.
        assert!(seen[1] > 120 && seen[2] > 100, "{seen:?}");
    }

    #[test]
    fn force_at_point_recovers_the_force_at_the_contact() {
        let model = iiwa();
        let mut sim = Simulator::new(&model, 3);
        let mut kin = Kinematics::new(&model);
        for case in 0..50 {
            let link = 4 + case % 4;
            let q = sim.random_configuration(0.0);
            let c = sim
                .contact(&q, link, 100.0, ForceDirection::Normal)
                .expect("surface");
            let tau = sim.torques(&q, &c);
            kin.update(&model, &q);
            let (f, residual) =
                force_at_point(&kin, &tau, &[1.0; 7], link, &c.point).expect("determined");
            assert!(
                (f - c.force).norm() < 1e-6 && residual < 1e-9,
                "case {case}"
            );
        }
    }
}
