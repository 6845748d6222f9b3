//! Extended-Jacobian wrench solve (4.2)–(4.4) with Σ_τ⁻² weights, its covariance (4.32), the force action
//! line (4.9)–(4.11) and the k-index range (1.12), (4.26).
//!
//! The wrench W = [F; M] is taken about a reference point p⁰ (the thesis uses p⁰ = p_k). Column i of J_k^w is
//! c_i = [e_i × (p⁰ − p_i); e_i], so τ_i = c_iᵀ W. With N = Σ_i c_i c_iᵀ / σ_i² the weighted normal matrix,
//! cov(Ŵ) = N⁻¹ is the weighted form of (4.32). When the k ≥ 6 rows are well conditioned a QR factorisation
//! of the fixed-size weighted rows solves the system (no SVD in the hot path). When N is rank deficient
//! (k ≤ 5, or a kinematic singularity) the solutions form the affine family W = W₀ + Σ t_j v_j over the null
//! space of N, found by a 6×6 symmetric eigen-decomposition.

use nalgebra::{Matrix, Matrix6, Point3, SMatrix, SVector, SymmetricEigen, Vector3, Vector6};

use crate::kinematics::Kinematics;
use crate::model::MAX_JOINTS;

/// Relative eigenvalue below which a direction of N counts as null.
const RANK_TOLERANCE: f64 = 1e-10;

/// Upper 0.999 quantiles of χ²(ν), ν = 1..=12: the consistency test of (4.26) on Σ_τ⁻²-weighted residuals.
const CHI2_999: [f64; 12] = [
    10.828, 13.816, 16.266, 18.467, 20.515, 22.458, 24.322, 26.124, 27.877, 29.588, 31.264, 32.909,
];

/// χ² acceptance bound for `dof` degrees of freedom (0 dof: only round-off is allowed).
pub(crate) fn chi2_bound(dof: usize) -> f64 {
    match dof {
        0 => 1e-12,
        d => CHI2_999[(d - 1).min(CHI2_999.len() - 1)],
    }
}

/// Rows of the weighted extended system Σ_τ⁻¹ J_k^wᵀ W = Σ_τ⁻¹ τ, padded with zero rows to the fixed size.
type WeightedRows = SMatrix<f64, MAX_JOINTS, 6>;

/// The weighted extended system of the first k joints about p⁰.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ExtendedSystem {
    pub k: usize,
    rows: WeightedRows,
    rhs: SVector<f64, MAX_JOINTS>,
    /// Variance of each scaled right-hand side entry.
    rhs_variance: SVector<f64, MAX_JOINTS>,
}

impl ExtendedSystem {
    /// Rows of the first k equations scaled by √`row_weights[i]`: 1/σ_i² gives the weighted solve, 1 the plain
    /// pseudoinverse of (4.4) (Algorithm 9). `variances[i]` = σ_i² is the torque noise either way.
    pub fn build(
        kin: &Kinematics,
        tau: &[f64],
        row_weights: &[f64],
        variances: &[f64],
        k: usize,
        p0: Point3<f64>,
    ) -> Self {
        let mut rows = WeightedRows::zeros();
        let mut rhs = SVector::zeros();
        let mut rhs_variance = SVector::zeros();
        for i in 1..=k {
            let scale = row_weights[i - 1].sqrt();
            let c = kin.extended_jacobian_column(i, &p0);
            rows.set_row(i - 1, &(c.transpose() * scale));
            rhs[i - 1] = tau[i - 1] * scale;
            rhs_variance[i - 1] = row_weights[i - 1] * variances[i - 1];
        }
        Self {
            k,
            rows,
            rhs,
            rhs_variance,
        }
    }

    /// Squared residual of the scaled equations: Σ_i (τ_i − c_iᵀW)²/σ_i² when built with weights 1/σ_i².
    pub fn weighted_residual(&self, w: &Vector6<f64>) -> f64 {
        (self.rhs - self.rows * w).norm_squared()
    }

    /// Unique least-squares wrench (4.4) and its covariance (4.31)–(4.32), if the system is well conditioned.
    /// With B the scaled rows and D the variance of the scaled right-hand side, Ŵ = (BᵀB)⁻¹Bᵀb has
    /// cov(Ŵ) = (BᵀB)⁻¹ BᵀDB (BᵀB)⁻¹: the sandwich of (4.31) for unit weights, (J Σ_τ⁻² Jᵀ)⁻¹ for Σ_τ⁻². Householder QR of the weighted rows rather than Cholesky of the normal matrix: the normal
    /// matrix squares the condition number, which costs ~1e-8 relative accuracy in F on ordinary poses.
    pub fn solve_unique(&self) -> Option<(Vector6<f64>, Matrix6<f64>)> {
        if self.k < 6 {
            return None;
        }
        let qr = self.rows.qr();
        let r: Matrix6<f64> = qr.r().fixed_view::<6, 6>(0, 0).into_owned();
        let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
        for i in 0..6 {
            lo = lo.min(r[(i, i)].abs());
            hi = hi.max(r[(i, i)].abs());
        }
        // |r_ii| bound the singular values from inside; a tiny ratio means a near-singular arm pose.
        if lo.is_nan() || lo <= RANK_TOLERANCE.sqrt() * hi {
            return None;
        }
        let qtb = qr.q().transpose() * self.rhs;
        let w = r.solve_upper_triangular(&qtb.fixed_rows::<6>(0).into_owned())?;
        let r_inv = r.try_inverse()?;
        let bread = r_inv * r_inv.transpose();
        let meat = self.rows.transpose() * Matrix::from_diagonal(&self.rhs_variance) * self.rows;
        Some((w, bread * meat * bread))
    }

    /// The weighted normal matrix J Σ_τ⁻² Jᵀ and right-hand side J Σ_τ⁻² τ.
    fn normal_equations(&self) -> (Matrix6<f64>, Vector6<f64>) {
        (
            self.rows.transpose() * self.rows,
            self.rows.transpose() * self.rhs,
        )
    }

    /// Minimum-norm solution W₀ and null-space basis of N (columns `0..null_dim` of the returned matrix).
    /// Directions whose eigenvalue is below `min_information` count as null too: built with Σ_τ⁻² weights,
    /// N is the information of Ŵ, and a direction it fixes worse than 1/√`min_information` is noise.
    pub fn solution_family(&self, min_information: f64) -> WrenchFamily {
        let (normal, rhs) = self.normal_equations();
        let eigen = SymmetricEigen::new(normal);
        let largest = eigen
            .eigenvalues
            .iter()
            .fold(0.0f64, |m, &v| m.max(v.abs()));
        let mut particular = Vector6::zeros();
        let mut null = Matrix6::zeros();
        let mut null_dim = 0;
        for j in 0..6 {
            let lambda = eigen.eigenvalues[j];
            let v = eigen.eigenvectors.column(j);
            if lambda > RANK_TOLERANCE * largest && lambda > min_information && largest > 0.0 {
                particular += v * (v.dot(&rhs) / lambda);
            } else {
                null.set_column(null_dim, &v);
                null_dim += 1;
            }
        }
        WrenchFamily {
            particular,
            null,
            null_dim,
        }
    }
}

/// Wrenches W₀ + Σ_j t_j v_j that satisfy the extended system exactly.
#[derive(Clone, Copy, Debug)]
pub(crate) struct WrenchFamily {
    pub particular: Vector6<f64>,
    pub null: Matrix6<f64>,
    pub null_dim: usize,
}

impl WrenchFamily {
    /// For a one-dimensional family, the wrenches that are pure forces (zero pitch, F·M = 0): a force on a line
    /// has no moment along itself, so F(t)·M(t) = 0 is a quadratic in t with up to two roots. With noise the
    /// quadratic may have no real root; then the wrench of least |F·M| (the parabola's vertex) stands in.
    /// Returns the number of wrenches written to `out`.
    pub fn pure_forces(&self, out: &mut [Vector6<f64>; 2]) -> usize {
        if self.null_dim != 1 {
            return 0;
        }
        let (w0, v) = (self.particular, self.null.column(0).into_owned());
        let (roots, count) = match zero_pitch(&w0, &v) {
            ZeroPitch::Roots(roots, count) => (roots, count),
            ZeroPitch::Vertex(t) => ([t, 0.0], 1),
        };
        for (slot, t) in out.iter_mut().zip(&roots[..count]) {
            *slot = w0 + v * *t;
        }
        count
    }

    /// For a two-dimensional family, the pure-force wrenches on the line through W₀ at angle `angle` in the
    /// plane of its null directions v₁, v₂ (W₀ + t (cos θ v₁ + sin θ v₂)): in that plane F·M = 0 is a conic,
    /// every point of which lies on one such line, where the pitch along the line (a quadratic, as in
    /// [`pure_forces`](Self::pure_forces)) vanishes. So θ over a half-turn sweeps the whole conic: the
    /// one-parameter family of action lines that the torques allow exactly (a link of four torques on an arm
    /// without a shoulder point). A line that misses the conic (noise) gives none. Returns the wrenches and
    /// how many of the two are set; none for a family of another dimension.
    pub fn pure_forces_at(&self, angle: f64) -> ([Vector6<f64>; 2], usize) {
        let mut out = [self.particular; 2];
        if self.null_dim != 2 {
            return (out, 0);
        }
        let (sin, cos) = angle.sin_cos();
        let v = self.null.column(0) * cos + self.null.column(1) * sin;
        let ZeroPitch::Roots(roots, count) = zero_pitch(&self.particular, &v) else {
            return (out, 0);
        };
        for (slot, t) in out.iter_mut().zip(&roots[..count]) {
            *slot += v * *t;
        }
        (out, count)
    }
}

/// Where the pitch F(t)·M(t) of W₀ + t v vanishes.
enum ZeroPitch {
    /// Its real roots (the first `count`): W₀ itself for a pitch that vanishes identically.
    Roots([f64; 2], usize),
    /// No real root: the parameter of least |F·M|, the parabola's vertex.
    Vertex(f64),
}

fn zero_pitch(w0: &Vector6<f64>, v: &Vector6<f64>) -> ZeroPitch {
    let (f0, m0) = (w0.fixed_rows::<3>(0), w0.fixed_rows::<3>(3));
    let (fv, mv) = (v.fixed_rows::<3>(0), v.fixed_rows::<3>(3));
    let a = fv.dot(&mv);
    let b = f0.dot(&mv) + fv.dot(&m0);
    let c = f0.dot(&m0);
    let scale = a.abs().max(b.abs()).max(c.abs());
    if scale == 0.0 {
        return ZeroPitch::Roots([0.0; 2], 1);
    }
    let (a, b, c) = (a / scale, b / scale, c / scale);
    if a.abs() < 1e-12 {
        if b.abs() < 1e-12 {
            return ZeroPitch::Roots([0.0; 2], 1);
        }
        return ZeroPitch::Roots([-c / b, 0.0], 1);
    }
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return ZeroPitch::Vertex(-b / (2.0 * a));
    }
    // Numerically stable roots.
    let q = -0.5 * (b + b.signum() * disc.sqrt());
    if q == 0.0 {
        return ZeroPitch::Roots([q / a, 0.0], 1);
    }
    ZeroPitch::Roots([q / a, c / q], 2)
}

/// The force action line {x : (x − p⁰) × F = M} (4.11), stored by its point closest to p⁰ (4.9) and F.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ActionLine {
    pub point: Point3<f64>,
    pub force: Vector3<f64>,
}

impl ActionLine {
    /// Δp = F × M / |F|² is the S(F)-pseudoinverse solution of (4.9) for M = (x − p⁰) × F; the component of M
    /// along F (pitch, non-zero only through noise) has no line and is dropped. `None` for F = 0.
    pub fn from_wrench(p0: &Point3<f64>, w: &Vector6<f64>) -> Option<Self> {
        let force = Vector3::new(w[0], w[1], w[2]);
        let moment = Vector3::new(w[3], w[4], w[5]);
        let f2 = force.norm_squared();
        if !(f2 > 0.0 && f2.is_finite()) {
            return None;
        }
        Some(Self {
            point: p0 + force.cross(&moment) / f2,
            force,
        })
    }
}

/// What the k-range test solved for each i > k_min: the unique wrench and its covariance, or the family.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Solved {
    Unique(Vector6<f64>, Matrix6<f64>),
    Family(WrenchFamily),
}

/// The k-index range and, for reuse, the Σ_τ⁻²-weighted solves of the systems it tested (about the k-th
/// joint origin, as the estimator builds them).
#[derive(Clone, Copy, Debug)]
pub(crate) struct KRange {
    pub k_min: usize,
    pub k_max: usize,
    solved: [Option<Solved>; MAX_JOINTS + 1],
}

impl KRange {
    /// The weighted solve of the first k equations about p_k, if the range test made it.
    pub fn solved(&self, k: usize) -> Option<Solved> {
        self.solved.get(k).copied().flatten()
    }
}

/// The k-index range (4.26): k_min is the last joint whose torque exceeds its threshold (1.12); k_max grows
/// from k_min while the extended system of the first i equations stays consistent with the noise (χ² test).
/// Returns `None` when no torque exceeds its threshold ("no contact").
pub(crate) fn k_range(
    kin: &Kinematics,
    tau: &[f64],
    weights: &[f64],
    variances: &[f64],
    thresholds: &[f64],
) -> Option<KRange> {
    let n = kin.n_joints();
    let k_min = (1..=n)
        .rev()
        .find(|&i| tau[i - 1].abs() >= thresholds[i - 1])?;
    let mut range = KRange {
        k_min,
        k_max: k_min,
        solved: [None; MAX_JOINTS + 1],
    };
    for i in (k_min + 1)..=n {
        let p0 = kin.joint_origin(i);
        let system = ExtendedSystem::build(kin, tau, weights, variances, i, p0);
        let (residual, rank, solved) = match system.solve_unique() {
            Some((w, cov)) => (system.weighted_residual(&w), 6, Solved::Unique(w, cov)),
            None => {
                let family = system.solution_family(0.0);
                (
                    system.weighted_residual(&family.particular),
                    6 - family.null_dim,
                    Solved::Family(family),
                )
            }
        };
        range.solved[i] = Some(solved);
        if residual <= chi2_bound(i.saturating_sub(rank)) {
            range.k_max = i;
        } else {
            break;
        }
    }
    Some(range)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The family W₀ + t₁v₁ + t₂v₂ through the pure force F at p (W* = [F; p × F]), with W₀ its least-norm
    /// member, as `ExtendedSystem::solution_family` returns it.
    fn family_through(force: Vector3<f64>, point: Vector3<f64>) -> (WrenchFamily, Vector6<f64>) {
        let moment = point.cross(&force);
        let truth = Vector6::new(force.x, force.y, force.z, moment.x, moment.y, moment.z);
        let v1 = Vector6::new(0.3, -0.1, 0.5, 0.2, 0.7, -0.3).normalize();
        let raw = Vector6::new(-0.4, 0.6, 0.1, 0.5, -0.2, 0.4);
        let v2 = (raw - v1 * v1.dot(&raw)).normalize();
        let mut null = Matrix6::zeros();
        null.set_column(0, &v1);
        null.set_column(1, &v2);
        let particular = truth - v1 * v1.dot(&truth) - v2 * v2.dot(&truth);
        let family = WrenchFamily {
            particular,
            null,
            null_dim: 2,
        };
        (family, truth)
    }

    #[test]
    fn the_conic_s_wrenches_are_pure_forces_of_the_family_and_hold_the_true_one() {
        let (family, truth) =
            family_through(Vector3::new(30.0, -20.0, 90.0), Vector3::new(0.1, 0.2, 0.3));
        let (v1, v2) = (family.null.column(0), family.null.column(1));
        let mut found = 0;
        for i in 0..720 {
            let (wrenches, count) = family.pure_forces_at(std::f64::consts::PI * i as f64 / 720.0);
            for w in &wrenches[..count] {
                let (f, m) = (w.fixed_rows::<3>(0), w.fixed_rows::<3>(3));
                assert!(
                    f.dot(&m).abs() <= 1e-9 * f.norm() * m.norm().max(1.0),
                    "pitch {}",
                    f.dot(&m)
                );
                let offset = w - family.particular;
                let off_plane = offset - v1 * v1.dot(&offset) - v2 * v2.dot(&offset);
                assert!(
                    off_plane.norm() <= 1e-9 * w.norm(),
                    "off the family by {}",
                    off_plane.norm()
                );
                found += 1;
            }
        }
        assert!(found > 0);
        // The true wrench lies on the line through W₀ at the angle of its offset.
        let offset = truth - family.particular;
        let angle = v2
            .dot(&offset)
            .atan2(v1.dot(&offset))
            .rem_euclid(std::f64::consts::PI);
        let (wrenches, count) = family.pure_forces_at(angle);
        let nearest = wrenches[..count]
            .iter()
            .map(|w| (w - truth).norm())
            .fold(f64::INFINITY, f64::min);
        assert!(
            nearest <= 1e-9 * truth.norm(),
            "the true wrench missed by {nearest}"
        );
    }

    #[test]
    fn a_family_of_another_dimension_has_no_conic() {
        let (mut family, _) =
            family_through(Vector3::new(0.0, 0.0, 50.0), Vector3::new(0.2, 0.0, 0.1));
        for dim in [0, 1, 3] {
            family.null_dim = dim;
            assert_eq!(family.pure_forces_at(0.3).1, 0);
        }
    }
}
