//! Enhanced Approach 1 (Algorithm 14, §4.4.2): enumerate the touchable faces of link k, fix the contact at
//! each face centre p_c (Hypothesis 7), fit the force by Σ_τ⁻²-weighted least squares and rank the faces by
//! their weighted torque residual.
//!
//! At a fixed point the equilibrium τ_i = c_iᵀF with c_i = e_i × (p_c − p_i) ((1.11), (1.13)) is linear in F,
//! so a face costs one 3×3 normal-equation solve F = N⁻¹b, N = Σ_{i≤k} c_i c_iᵀ/σ_i², b = Σ_{i≤k} c_i τ_i/σ_i²
//! (line 13 of Algorithm 14). The score is the weighted residual over all n joints with the joints past k
//! predicted zero, so that fits on different links compare on one scale: for a contact exactly at a face
//! centre and Gaussian torque noise it is χ²(n − 3) distributed there, which is what an ε_w threshold
//! (Algorithm 10, line 12) should test; choosing that threshold is left to the caller.
//!
//! For k ≤ 3, N is rank deficient on arms whose first three axes meet in one point (the iiwa shoulder s):
//! every c_i is then orthogonal to p_c − s, so the force component along the line through s produces no
//! torque (§4.3.1, d = 3) and line 13 has no unique answer. There the friction cone is imposed inside the fit,
//! as in Algorithm 10 line 11: F = Σ_j α_j F_j^α over the four edges of a pyramid inscribed in the cone (2.6),
//! α ≥ 0, by non-negative least squares (2.7)–(2.8). The residual then says whether a pushing force at p_c
//! explains τ at all; the force is one of the many that do.
//!
//! Nothing here allocates: all systems are fixed-size on the stack and [`BestFits`] is an inline sorted array.

use nalgebra::{
    Matrix3, Matrix3x4, Matrix4, Point3, SMatrix, SVector, SymmetricEigen, Vector3, Vector4,
};

use crate::friction::in_friction_cone;
use crate::kinematics::Kinematics;
use crate::model::{LinkSurface, MAX_JOINTS};
use crate::numerics::Spd3;

/// Links up to this index are fitted inside the friction pyramid. With three intersecting leading axes the
/// normal matrix N of the first three joints has rank ≤ 2 at every point, so line 13 of Algorithm 14 is
/// undefined on links 1–3 for the whole mesh, not just at a few singular faces (§4.4.2).
const PYRAMID_MAX_K: usize = 3;

/// A Cholesky pivot of N counts as zero below this fraction of its diagonal entry. The ratio is the squared
/// sine of the angle between that column and the span of the previous ones (in the metric of N), so the test
/// is scale free; a smaller ratio means a face centre so close to a kinematic singularity that F would carry
/// rounding amplified by ≥ 1e10 and its residual would not rank it meaningfully.
const SINGULAR_PIVOT: f64 = 1e-10;

/// Eigenvalues of N below this fraction of the largest are treated as null directions in the minimum-norm
/// solve (the same relative rank tolerance as the extended-Jacobian solve in `wrench`).
const RANK_TOLERANCE: f64 = 1e-10;

/// Iteration cap of the 3×3 symmetric eigen-decomposition (implicit QR; a 3×3 converges in a handful).
const EIGEN_MAX_ITERATIONS: usize = 64;

/// NNLS tolerance, relative: a column enters while a_jᵀr > tol·|a_j|·|y|, and a column whose sine to the
/// span of the passive columns is ≤ tol counts as dependent. One number for both keeps the result a KKT point
/// within tolerance: a dependent column has |a_jᵀr| ≤ sin·|a_j|·|r| ≤ tol·|a_j|·|y| since r ⊥ span(passive).
const NNLS_TOLERANCE: f64 = 1e-10;

/// Cap on the sub-problem solves of one NNLS. Lawson–Hanson terminates finitely and on four unknowns takes
/// at most a few; the cap only bounds the time of a cycle caused by rounding.
const NNLS_MAX_SOLVES: usize = 32;

/// One face of link k fitted by Approach 1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct FaceFit {
    /// Link index k, 1-based.
    pub link: usize,
    /// Touchable face of link k.
    pub face: usize,
    /// The face centre p_c in the world frame (Hypothesis 7).
    pub point: Point3<f64>,
    /// Fitted force in the world frame.
    pub force: Vector3<f64>,
    /// Σ_{i≤n} (τ_i − [J_kᵀF]_i)²/σ_i², with the joints past k predicted zero.
    pub residual: f64,
}

/// The `N` lowest-residual fits offered so far, in ascending residual order, stored inline: a real-time
/// caller keeps one and [`clear`](Self::clear)s it per cycle. Insertion into the sorted array costs O(N) per
/// kept fit, which beats a heap for the small N used to seed refinement and is allocation free.
pub(crate) struct BestFits<const N: usize> {
    fits: [FaceFit; N],
    len: usize,
}

impl<const N: usize> BestFits<N> {
    pub fn new() -> Self {
        let unused = FaceFit {
            link: 0,
            face: 0,
            point: Point3::origin(),
            force: Vector3::zeros(),
            residual: f64::INFINITY,
        };
        Self {
            fits: [unused; N],
            len: 0,
        }
    }

    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// Keeps `fit` if it is among the N best so far. A NaN residual cannot be ranked and is ignored; among
    /// equal residuals the earlier offer stays first, so the order is deterministic.
    pub fn offer(&mut self, fit: FaceFit) {
        if fit.residual.is_nan() {
            return;
        }
        let at = self.fits[..self.len].partition_point(|kept| kept.residual <= fit.residual);
        if at >= N {
            return;
        }
        let end = self.len.min(N - 1);
        self.fits.copy_within(at..end, at + 1);
        self.fits[at] = fit;
        self.len = (self.len + 1).min(N);
    }

    /// The kept fits, lowest residual first.
    pub fn as_slice(&self) -> &[FaceFit] {
        &self.fits[..self.len]
    }
}

/// Enhanced Approach 1 (Algorithm 14, lines 10–16) on link k: offers to `best` the fit at every touchable face
/// centre p_c (of the faces `admit` accepts) whose force lies in the friction cone of coefficient `mu` around the inward normal −R·n.
///
/// * k ≥ 4: F = (J Σ⁻² Jᵀ)⁻¹ J Σ⁻² τ over the first k joints (line 13), J = J_k(q, p_c) the 3×k point
///   Jacobian; faces where that 3×3 matrix is numerically singular (a kinematic singularity of the point) are
///   skipped, those whose F leaves the cone (line 15, |n × F| > μ n·F) are rejected.
/// * k ≤ 3, finite μ: F = Σ_j α_j F_j^α, α ≥ 0, the friction-pyramid NNLS (2.6)–(2.8) of Algorithm 10
///   line 11, because F is not unique at a point there (see the module docs). The pyramid is inscribed in the
///   cone: its edges have half-angle atan μ, azimuths 0°, 90°, 180°, 270° from the face's first mesh edge,
///   so it turns with the link and a fit does not depend on the world frame. Every α ≥ 0 other than 0 is
///   feasible by construction; α = 0 explains nothing and is rejected.
/// * k ≤ 3, μ = ∞: the cone is the open half-space n·F > 0 and has no inscribed pyramid with finite edges, so
///   F is the weighted Moore–Penrose solution (the J^# of Algorithm 10 line 6), which leaves out the
///   torque-free component along the unobservable direction, accepted iff n·F > 0.
///
/// `weights[i]` = 1/σ_i² for joint i + 1; `tau` and `weights` need `n` entries, 1 ≤ k ≤ n ≤ the arm's joint
/// count, μ ≥ 0. Inputs outside that contract (or a NaN μ) offer nothing rather than panic.
#[expect(
    clippy::too_many_arguments,
    reason = "the inputs of Algorithm 14 for one link, kept flat for the allocation-free hot path"
)]
pub(crate) fn fit_faces<const N: usize>(
    kin: &Kinematics,
    surface: &LinkSurface,
    k: usize,
    n: usize,
    tau: &[f64],
    weights: &[f64],
    mu: f64,
    admit: impl Fn(usize) -> bool,
    best: &mut BestFits<N>,
) {
    let Some(link) = LinkFit::new(kin, surface, k, n, tau, weights, mu) else {
        return;
    };
    for face in (0..surface.face_count()).filter(|&f| admit(f)) {
        if let Some(fit) = link.face(face) {
            best.offer(fit);
        }
    }
}

/// What the faces of one link share: validated inputs, the residual of the joints past k and the pyramid.
struct LinkFit<'a> {
    kin: &'a Kinematics,
    surface: &'a LinkSurface,
    k: usize,
    /// τ_1..τ_k and their weights.
    tau: &'a [f64],
    weights: &'a [f64],
    /// Σ_{k<i≤n} τ_i²/σ_i²: those joints are predicted zero whatever the face.
    tail: f64,
    mu: f64,
    /// (cos, sin) of the pyramid's half-angle atan μ, when the pyramid is used.
    pyramid: Option<(f64, f64)>,
}

/// The weighted normal equations N F = b of one face centre, with the Jacobian columns c_i they came from.
struct FaceSystem {
    columns: [Vector3<f64>; MAX_JOINTS],
    normal: Matrix3<f64>,
    rhs: Vector3<f64>,
}

impl<'a> LinkFit<'a> {
    fn new(
        kin: &'a Kinematics,
        surface: &'a LinkSurface,
        k: usize,
        n: usize,
        tau: &'a [f64],
        weights: &'a [f64],
        mu: f64,
    ) -> Option<Self> {
        let valid = (1..=n).contains(&k)
            && n <= kin.n_joints()
            && tau.len() >= n
            && weights.len() >= n
            && mu >= 0.0;
        if !valid {
            return None;
        }
        let tail = (k..n).map(|i| weights[i] * tau[i] * tau[i]).sum();
        let pyramid = (k <= PYRAMID_MAX_K && mu.is_finite()).then(|| {
            let half_angle = mu.atan();
            (half_angle.cos(), half_angle.sin())
        });
        Some(Self {
            kin,
            surface,
            k,
            tau: &tau[..k],
            weights: &weights[..k],
            tail,
            mu,
            pyramid,
        })
    }

    /// The fit at the centre of `face` (< face count), or `None` if it is singular or infeasible.
    fn face(&self, face: usize) -> Option<FaceFit> {
        let pose = self.kin.link_pose(self.k);
        let point = pose * self.surface.centroid(face);
        let inward = -(pose.rotation * self.surface.normal(face));
        let system = self.system(&point);
        let force = match self.pyramid {
            Some(_) => {
                let edges = self.pyramid_edges(face)?;
                let force = edges * self.pyramid_weights(&system, &edges);
                // n·F = cos(atan μ) Σα: positive unless α = 0. The round-cone test is not repeated, since
                // a force on a pyramid edge lies on the cone boundary, where rounding decides it.
                (inward.dot(&force) > 0.0).then_some(force)?
            }
            None => {
                let force = if self.k <= PYRAMID_MAX_K {
                    system.minimum_norm()?
                } else {
                    solve_spd3(&system.normal, &system.rhs)?
                };
                if !in_friction_cone(&inward, &force, self.mu) {
                    return None;
                }
                force
            }
        };
        Some(FaceFit {
            link: self.k,
            face,
            point,
            force,
            residual: self.residual(&system, &force),
        })
    }

    fn system(&self, point: &Point3<f64>) -> FaceSystem {
        let mut columns = [Vector3::zeros(); MAX_JOINTS];
        let mut normal = Matrix3::zeros();
        let mut rhs = Vector3::zeros();
        for (i, ((c, &t), &w)) in columns
            .iter_mut()
            .zip(self.tau)
            .zip(self.weights)
            .enumerate()
        {
            *c = self.kin.point_jacobian_column(i + 1, point);
            normal += *c * c.transpose() * w;
            rhs += *c * (w * t);
        }
        FaceSystem {
            columns,
            normal,
            rhs,
        }
    }

    /// Σ_{i≤n} (τ_i − c_iᵀF)²/σ_i², evaluated from the rows rather than as yᵀy − 2bᵀF + FᵀNF, which would
    /// cancel to rounding noise of size ε·yᵀy exactly where the fit is good.
    fn residual(&self, system: &FaceSystem, force: &Vector3<f64>) -> f64 {
        let head: f64 = system
            .columns
            .iter()
            .zip(self.tau)
            .zip(self.weights)
            .map(|((c, &t), &w)| w * (t - c.dot(force)).powi(2))
            .sum();
        head + self.tail
    }

    /// Unit edges F_j^α of the pyramid inscribed in the cone of `face` (2.6), as columns, in the world frame:
    /// cos θ n + sin θ u_j with n the inward normal, θ = atan μ and u_j = ±t₁, ±t₂, where t₁ is along the
    /// face's first mesh edge b − a (in the face plane, so orthogonal to n) and t₂ = n × t₁. `None` when there is
    /// no pyramid or the edge is degenerate.
    fn pyramid_edges(&self, face: usize) -> Option<Matrix3x4<f64>> {
        let (cos, sin) = self.pyramid?;
        let rotation = self.kin.link_pose(self.k).rotation;
        let inward = -(rotation * self.surface.normal(face));
        let [a, b, _] = self.surface.vertices(face);
        let t1 = (rotation * (b - a)).try_normalize(0.0)?;
        let t2 = inward.cross(&t1);
        let axis = inward * cos;
        Some(Matrix3x4::from_columns(&[
            axis + t1 * sin,
            axis + t2 * sin,
            axis - t1 * sin,
            axis - t2 * sin,
        ]))
    }

    /// α = argmin_{α≥0} Σ_{i≤k} (τ_i − c_iᵀGα)²/σ_i² (2.7) with G = `edges`: the k×4 system A_ij = c_iᵀg_j/σ_i,
    /// y_i = τ_i/σ_i, zero-padded to three rows (zero rows change neither the fit nor its residual).
    fn pyramid_weights(&self, system: &FaceSystem, edges: &Matrix3x4<f64>) -> Vector4<f64> {
        let mut a = Matrix3x4::zeros();
        let mut y = Vector3::zeros();
        for (i, ((c, &t), &w)) in system
            .columns
            .iter()
            .zip(self.tau)
            .zip(self.weights)
            .enumerate()
        {
            let scale = w.sqrt();
            a.set_row(i, &(c.transpose() * edges * scale));
            y[i] = t * scale;
        }
        nnls(&a, &y)
    }
}

impl FaceSystem {
    /// F = N⁺b, the least-squares force without a component in the null space of N.
    fn minimum_norm(&self) -> Option<Vector3<f64>> {
        let eigen = SymmetricEigen::try_new(self.normal, f64::EPSILON, EIGEN_MAX_ITERATIONS)?;
        let largest = Some(eigen.eigenvalues.max()).filter(|&l| l > 0.0)?;
        let mut force = Vector3::zeros();
        for (j, &lambda) in eigen.eigenvalues.iter().enumerate() {
            if lambda > RANK_TOLERANCE * largest {
                let v = eigen.eigenvectors.column(j);
                force += v * (v.dot(&self.rhs) / lambda);
            }
        }
        Some(force)
    }
}

/// F = N⁻¹b by the Cholesky factorisation N = LLᵀ of the symmetric 3×3 normal matrix; `None` if a pivot fails
/// the [`SINGULAR_PIVOT`] test or is NaN.
pub(crate) fn solve_spd3(n: &Matrix3<f64>, b: &Vector3<f64>) -> Option<Vector3<f64>> {
    Some(Spd3::factor(n, SINGULAR_PIVOT)?.solve(b))
}

/// Lawson–Hanson active-set NNLS, α = argmin_{α≥0} |Aα − y| (2.7)–(2.8), on A itself rather than on the
/// normal matrix AᵀA of (2.8), whose squared condition number would blur the dependence test. A column
/// enters while w_j = a_jᵀ(y − Aα) > [`NNLS_TOLERANCE`]·|a_j|·|y|; the passive sub-problems are solved by
/// QR. A column that is numerically dependent on the passive set, or whose entering value comes out
/// non-positive (impossible in exact arithmetic; Lawson–Hanson's own guard, which also keeps the step length
/// θ below finite), is passed over until α next changes. The result is always ≥ 0, and a KKT point within
/// tolerance unless the [`NNLS_MAX_SOLVES`] cap cut the iteration short.
fn nnls<const R: usize>(a: &SMatrix<f64, R, 4>, y: &SVector<f64, R>) -> Vector4<f64> {
    let scale = NNLS_TOLERANCE * y.norm();
    let tolerance = Vector4::from_fn(|j, _| scale * a.column(j).norm());
    let mut x = Vector4::zeros();
    let mut passive = [false; 4];
    let mut passed_over = [false; 4];
    let mut solves = 0;
    while solves < NNLS_MAX_SOLVES {
        let w = a.transpose() * (y - a * x);
        let entering = (0..4)
            .filter(|&j| !passive[j] && !passed_over[j] && w[j] > tolerance[j])
            .max_by(|&i, &j| w[i].total_cmp(&w[j]));
        let Some(j) = entering else {
            return x;
        };
        passive[j] = true;
        solves += 1;
        let mut z = match least_squares_on(a, y, passive) {
            Some(z) if z[j] > 0.0 => z,
            _ => {
                passive[j] = false;
                passed_over[j] = true;
                continue;
            }
        };
        // Every passive i ≠ j has x_i > 0 and z_j > 0, so each ratio below is finite and θ ∈ (0, 1].
        while (0..4).any(|i| passive[i] && z[i] <= 0.0) {
            let mut theta = f64::INFINITY;
            let mut leaving = j;
            for i in (0..4).filter(|&i| passive[i] && z[i] <= 0.0) {
                let t = x[i] / (x[i] - z[i]);
                if t < theta {
                    theta = t;
                    leaving = i;
                }
            }
            x += (z - x) * theta;
            x[leaving] = 0.0;
            for i in 0..4 {
                if passive[i] && x[i] <= 0.0 {
                    x[i] = 0.0;
                    passive[i] = false;
                }
            }
            if solves == NNLS_MAX_SOLVES {
                return x;
            }
            solves += 1;
            // A subset of an independent set is independent, so this solve cannot fail in exact arithmetic.
            let Some(next) = least_squares_on(a, y, passive) else {
                return x;
            };
            z = next;
        }
        x = z;
        passed_over = [false; 4];
    }
    x
}

/// argmin_z |A_P z − y| over the columns P = {j : `passive[j]`}, zero elsewhere, by Gram–Schmidt QR with one
/// reorthogonalisation ("twice is enough": Q stays orthonormal to rounding however close the columns are,
/// so the sine in the dependence test is measured against the true span, not against a drifted Q).
/// `None` if a column's sine to the span of the earlier ones is ≤ [`NNLS_TOLERANCE`], or is NaN.
fn least_squares_on<const R: usize>(
    a: &SMatrix<f64, R, 4>,
    y: &SVector<f64, R>,
    passive: [bool; 4],
) -> Option<Vector4<f64>> {
    let mut q = [SVector::<f64, R>::zeros(); 4];
    let mut r = Matrix4::zeros();
    let mut index = [0; 4];
    let mut m = 0;
    for j in (0..4).filter(|&j| passive[j]) {
        let column = a.column(j).into_owned();
        let mut v = column;
        for _ in 0..2 {
            for (t, qt) in q[..m].iter().enumerate() {
                let projection = qt.dot(&v);
                r[(t, m)] += projection;
                v -= qt * projection;
            }
        }
        let norm = Some(v.norm()).filter(|&l| l > NNLS_TOLERANCE * column.norm())?;
        r[(m, m)] = norm;
        q[m] = v / norm;
        index[m] = j;
        m += 1;
    }
    let mut z = Vector4::zeros();
    for t in (0..m).rev() {
        let known: f64 = (t + 1..m).map(|u| r[(t, u)] * z[u]).sum();
        z[t] = (q[t].dot(y) - known) / r[(t, t)];
    }
    let mut x = Vector4::zeros();
    for (t, &j) in index[..m].iter().enumerate() {
        x[j] = z[t];
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    use std::sync::OnceLock;

    use nalgebra::{DMatrix, DVector};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use crate::sim::{ForceDirection, Simulator};
    use crate::{IIWA_TORQUE_SIGMA, RobotModel};

    const MU: f64 = 0.6;
    const N_JOINTS: usize = 7;

    fn model() -> &'static RobotModel {
        static MODEL: OnceLock<RobotModel> = OnceLock::new();
        MODEL.get_or_init(|| RobotModel::iiwa14_2k().expect("bundled iiwa 2k model loads"))
    }

    fn weights() -> [f64; N_JOINTS] {
        IIWA_TORQUE_SIGMA.map(|s| 1.0 / (s * s))
    }

    fn surface(link: usize) -> &'static LinkSurface {
        model().surface(link).expect("every iiwa link has a mesh")
    }

    /// Σ_i (τ_i − [J_kᵀF]_i)²/σ_i² over all joints, computed independently of the module.
    fn weighted_residual(
        kin: &Kinematics,
        k: usize,
        p: &Point3<f64>,
        f: &Vector3<f64>,
        tau: &[f64],
    ) -> f64 {
        let mut predicted = [0.0; N_JOINTS];
        kin.joint_torques(k, p, f, &mut predicted);
        let w = weights();
        (0..N_JOINTS)
            .map(|i| w[i] * (tau[i] - predicted[i]).powi(2))
            .sum()
    }

    /// A random face of `link`, its world centre and inward normal at the configuration in `kin`.
    fn random_face(
        sim: &mut Simulator,
        kin: &Kinematics,
        link: usize,
    ) -> (usize, Point3<f64>, Vector3<f64>) {
        let surface = surface(link);
        let face =
            ((sim.uniform() * surface.face_count() as f64) as usize).min(surface.face_count() - 1);
        let pose = kin.link_pose(link);
        (
            face,
            pose * surface.centroid(face),
            -(pose.rotation * surface.normal(face)),
        )
    }

    /// A unit vector orthogonal to `n`: the projection of a world axis that is not nearly parallel to it.
    fn tangent(n: &Vector3<f64>) -> Vector3<f64> {
        let axis = if n.x.abs() < 0.5 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        (axis - n * n.dot(&axis)).normalize()
    }

    /// The unit null direction of N on link 3 of the iiwa: c₁ × c₂, after checking that c₃ lies in their
    /// plane (the first three axes meet in the shoulder, so N has rank 2).
    fn shoulder_null_direction(kin: &Kinematics, p: &Point3<f64>) -> Vector3<f64> {
        let c: [Vector3<f64>; 3] = std::array::from_fn(|i| kin.point_jacobian_column(i + 1, p));
        let d = c[0].cross(&c[1]).normalize();
        assert!(
            c[2].dot(&d).abs() <= 1e-9 * c[2].norm(),
            "iiwa axes 1–3 should meet in one point"
        );
        d
    }

    fn fits_on(kin: &Kinematics, link: usize, tau: &[f64], mu: f64) -> BestFits<16> {
        let mut best = BestFits::new();
        fit_faces(
            kin,
            surface(link),
            link,
            N_JOINTS,
            tau,
            &weights(),
            mu,
            |_| true,
            &mut best,
        );
        best
    }

    #[test]
    fn a_contact_at_a_face_centre_of_links_6_and_7_is_recovered_exactly() {
        let model = model();
        let mut sim = Simulator::new(model, 11);
        let mut kin = Kinematics::new(model);
        for trial in 0..12 {
            let link = 6 + trial % 2;
            let q = sim.random_configuration(0.1);
            kin.update(model, &q);
            let (face, p, inward) = random_face(&mut sim, &kin, link);
            let tilt = 0.5 * MU.atan();
            let force = (inward * tilt.cos() + tangent(&inward) * tilt.sin()) * 100.0;
            let mut tau = [0.0; N_JOINTS];
            kin.joint_torques(link, &p, &force, &mut tau);
            for mu in [MU, f64::INFINITY] {
                let best = fits_on(&kin, link, &tau, mu);
                let top = best.as_slice()[0];
                assert_eq!(
                    (top.link, top.face),
                    (link, face),
                    "trial {trial}, μ = {mu}"
                );
                assert!(top.residual < 1e-12, "residual {}", top.residual);
                assert!(
                    (top.force - force).norm() < 1e-8,
                    "ΔF = {}",
                    (top.force - force).norm()
                );
                assert!((top.point - p).norm() < 1e-12);
            }
        }
    }

    #[test]
    fn residuals_count_the_joints_past_k() {
        // τ from a contact on link 7 fitted on links 3–6: joints k+1..7 are predicted zero, so every residual
        // is at least Σ_{i>k} τ_i²/σ_i², and equals the residual recomputed from the reported point and force.
        let model = model();
        let w = weights();
        let mut sim = Simulator::new(model, 41);
        let mut kin = Kinematics::new(model);
        for trial in 0..4 {
            let q = sim.random_configuration(0.1);
            kin.update(model, &q);
            let contact = sim
                .contact(&q, 7, 100.0, ForceDirection::Normal)
                .expect("surface");
            let tau = sim.torques(&q, &contact);
            for k in 3..=6 {
                let tail: f64 = (k..N_JOINTS).map(|i| w[i] * tau[i] * tau[i]).sum();
                assert!(tail > 0.0);
                let best = fits_on(&kin, k, &tau, MU);
                assert!(!best.as_slice().is_empty(), "trial {trial}, k = {k}");
                for fit in best.as_slice() {
                    let recomputed = weighted_residual(&kin, k, &fit.point, &fit.force, &tau);
                    assert!((fit.residual - recomputed).abs() <= 1e-9 * recomputed);
                    assert!(fit.residual >= tail * (1.0 - 1e-12));
                }
            }
        }
    }

    #[test]
    fn random_contacts_on_links_5_to_7_are_fitted_near_the_truth() {
        // Points anywhere on a face: the fit at the true face's centre c is the least-squares force there,
        // so its residual is at most that of the true force moved to c, and the best fit's residual is at most
        // that (provable, checked per trial). Where the best lands is a property of the mesh: a nearby face
        // (≤ 20 mm, the scale of the 2k mesh whose faces reach 33 mm from their centre) or the true one is
        // among the 16 best in nearly every trial; other entry points of the same action line (§4.3.1, d = 1)
        // and force tilts absorbing the offset explain the rest. A broken solver fails all of these.
        let model = model();
        let w = weights();
        let mut sim = Simulator::new(model, 5);
        let mut kin = Kinematics::new(model);
        let mut near = 0;
        let mut best_errors = Vec::new();
        for trial in 0..45 {
            let link = 5 + trial % 3;
            let q = sim.random_configuration(0.1);
            kin.update(model, &q);
            let contact = sim
                .contact(&q, link, 100.0, ForceDirection::FrictionCone { mu: 0.3 })
                .expect("link has a surface");
            let tau = sim.torques(&q, &contact);
            let best = fits_on(&kin, link, &tau, MU);
            let fits = best.as_slice();
            assert_eq!(best.as_slice().len(), 16);
            for fit in fits {
                let reported = weighted_residual(&kin, link, &fit.point, &fit.force, &tau);
                assert!((fit.residual - reported).abs() <= 1e-9 * (1.0 + reported));
                let inward = -(kin.link_pose(link).rotation * surface(link).normal(fit.face));
                assert!(in_friction_cone(&inward, &fit.force, MU));
            }
            let centre = kin.link_pose(link) * surface(link).centroid(contact.face);
            let bound = weighted_residual(&kin, link, &centre, &contact.force, &tau);
            let link_fit = LinkFit::new(&kin, surface(link), link, N_JOINTS, &tau, &w, MU)
                .expect("valid input");
            if let Some(own) = link_fit.face(contact.face) {
                assert!(
                    own.residual <= bound * (1.0 + 1e-9) + 1e-12,
                    "not a least-squares force"
                );
                // An independent weighted least-squares solve at the same point (SVD of Σ⁻¹J_kᵀ).
                let a = DMatrix::from_fn(link, 3, |i, j| {
                    w[i].sqrt() * kin.point_jacobian_column(i + 1, &centre)[j]
                });
                let y = DVector::from_fn(link, |i, _| w[i].sqrt() * tau[i]);
                let f = a.svd(true, true).solve(&y, 1e-14).expect("SVD solve");
                assert!((own.force - Vector3::new(f[0], f[1], f[2])).norm() <= 1e-9 * f.norm());
                assert!(fits[0].residual <= own.residual);
            }
            if fits
                .iter()
                .any(|f| f.face == contact.face || (f.point - contact.point).norm() <= 0.02)
            {
                near += 1;
            }
            best_errors.push((fits[0].point - contact.point).norm());
        }
        best_errors.sort_by(f64::total_cmp);
        let median = best_errors[best_errors.len() / 2];
        assert!(
            near >= 42,
            "a near fit among the 16 best in only {near} of 45 trials"
        );
        assert!(median <= 0.01, "median |Δp| of the best fit {median} m");
    }

    #[test]
    fn pyramid_edges_are_unit_inscribed_and_a_quarter_turn_apart() {
        let model = model();
        let mut sim = Simulator::new(model, 3);
        let mut kin = Kinematics::new(model);
        kin.update(model, &sim.random_configuration(0.1));
        let tau = [1.0; N_JOINTS];
        let w = weights();
        for mu in [0.0, 0.3, MU, 5.0] {
            let link =
                LinkFit::new(&kin, surface(3), 3, N_JOINTS, &tau, &w, mu).expect("valid input");
            let (face, _, inward) = random_face(&mut sim, &kin, 3);
            let g = link
                .pyramid_edges(face)
                .expect("finite μ on link 3 uses the pyramid");
            for j in 0..4 {
                let e = g.column(j).into_owned();
                assert!((e.norm() - 1.0).abs() < 1e-12);
                assert!((e.angle(&inward) - mu.atan()).abs() < 1e-7);
                let next = g.column((j + 1) % 4) - inward * inward.dot(&g.column((j + 1) % 4));
                let here = e - inward * inward.dot(&e);
                assert!(here.dot(&next).abs() < 1e-12, "azimuths not 90° apart");
            }
        }
        let link =
            LinkFit::new(&kin, surface(3), 3, N_JOINTS, &tau, &w, f64::INFINITY).expect("valid");
        assert!(link.pyramid_edges(0).is_none(), "μ = ∞ has no pyramid");
    }

    #[test]
    fn pyramid_recovers_a_pushing_force_on_link_3_with_zero_residual() {
        let model = model();
        let w = weights();
        let mut sim = Simulator::new(model, 13);
        let mut kin = Kinematics::new(model);
        for trial in 0..20 {
            kin.update(model, &sim.random_configuration(0.1));
            let (face, p, inward) = random_face(&mut sim, &kin, 3);
            let zero = [0.0; N_JOINTS];
            let edges = LinkFit::new(&kin, surface(3), 3, N_JOINTS, &zero, &w, MU)
                .and_then(|l| l.pyramid_edges(face))
                .expect("pyramid");
            let alpha = Vector4::new(30.0, 0.0, 50.0 * sim.uniform(), 20.0);
            let force = edges * alpha;
            let mut tau = [0.0; N_JOINTS];
            kin.joint_torques(3, &p, &force, &mut tau);
            let fit = LinkFit::new(&kin, surface(3), 3, N_JOINTS, &tau, &w, MU)
                .and_then(|l| l.face(face))
                .expect("a force inside the pyramid is feasible");
            let y2: f64 = (0..3).map(|i| w[i] * tau[i] * tau[i]).sum();
            assert!(
                fit.residual <= 1e-12 * y2,
                "trial {trial}: residual {} of {y2}",
                fit.residual
            );
            // Not necessarily the same force (F + t·d explains τ too) but one of the pyramid's.
            let along = inward.dot(&fit.force);
            assert!(along > 0.0 && inward.cross(&fit.force).norm() <= MU * along * (1.0 + 1e-9));
            let d = shoulder_null_direction(&kin, &p);
            let off_line = (fit.force - force) - d * d.dot(&(fit.force - force));
            assert!(
                off_line.norm() <= 1e-8 * force.norm(),
                "differs from F by more than the null direction"
            );
        }
    }

    /// min_{α≥0} |Aα − y|² by enumerating every set of linearly independent columns (an optimum is a
    /// positive combination of such a set, Carathéodory), with an SVD least-squares solve per set.
    fn nnls_by_enumeration(a: &DMatrix<f64>, y: &DVector<f64>) -> f64 {
        let mut best = y.norm_squared();
        for mask in 1u32..16 {
            let cols: Vec<usize> = (0..4).filter(|j| mask & (1 << j) != 0).collect();
            let sub = a.select_columns(&cols);
            let svd = sub.clone().svd(true, true);
            if svd.rank(1e-9 * svd.singular_values.max()) < cols.len() {
                continue;
            }
            let z = svd.solve(y, 0.0).expect("SVD solve");
            if z.iter().all(|&v| v >= 0.0) {
                best = best.min((&sub * z - y).norm_squared());
            }
        }
        best
    }

    #[test]
    fn pyramid_residual_of_a_pull_on_link_3_is_the_positive_nnls_optimum() {
        // τ from F = −100 n. Any force giving the same three torques is F + t·d (d the unobservable direction
        // through the shoulder); it reaches the cone only if the line {F + t·d} does, which needs the angle
        // between ±d and n below atan μ. Faces with |n·d| < cos(atan μ) therefore have a strictly positive optimum.
        let model = model();
        let w = weights();
        let mut sim = Simulator::new(model, 17);
        let mut kin = Kinematics::new(model);
        let mut tested = 0;
        let mut rejected = 0;
        while tested < 20 {
            kin.update(model, &sim.random_configuration(0.1));
            let (face, p, inward) = random_face(&mut sim, &kin, 3);
            let d = shoulder_null_direction(&kin, &p);
            if inward.dot(&d).abs() >= MU.atan().cos() - 0.05 {
                continue;
            }
            tested += 1;
            let mut tau = [0.0; N_JOINTS];
            kin.joint_torques(3, &p, &(inward * -100.0), &mut tau);
            let link = LinkFit::new(&kin, surface(3), 3, N_JOINTS, &tau, &w, MU).expect("valid");
            let edges = link.pyramid_edges(face).expect("pyramid");
            let a = DMatrix::from_fn(3, 4, |i, j| {
                w[i].sqrt() * kin.point_jacobian_column(i + 1, &p).dot(&edges.column(j))
            });
            let y = DVector::from_fn(3, |i, _| w[i].sqrt() * tau[i]);
            let optimum = nnls_by_enumeration(&a, &y);
            assert!(
                optimum >= 1e-3 * y.norm_squared(),
                "the pull should not be explained: {optimum}"
            );
            match link.face(face) {
                Some(fit) => assert!(
                    (fit.residual - optimum).abs() <= 1e-9 * y.norm_squared(),
                    "NNLS residual {} vs optimum {optimum}",
                    fit.residual
                ),
                // α = 0 is the optimum exactly when the zero force is best: no push explains anything.
                None => {
                    rejected += 1;
                    assert!((optimum - y.norm_squared()).abs() <= 1e-9 * y.norm_squared());
                }
            }
        }
        assert!(
            rejected < tested,
            "every pull was rejected: the residual branch went untested"
        );
    }

    #[test]
    fn nnls_is_a_kkt_point_with_the_optimal_residual_on_random_problems() {
        let mut rng = ChaCha8Rng::seed_from_u64(23);
        for case in 0..3000 {
            let rows = 1 + case % 6;
            let mut a = DMatrix::from_fn(rows, 4, |_, _| rng.random_range(-1.0..1.0));
            if case % 3 == 0 {
                // Dependent and nearly dependent columns, as the pyramid produces for μ = 0 or a rank-2 N.
                let nudge = [0.0, 1e-12, 1e-9, 1e-6, 1e-5, 1e-3][case / 3 % 6];
                let c = a.column(0) * 2.0 + a.column(1) * nudge;
                a.set_column(3, &c);
            }
            let y = DVector::from_fn(rows, |_, _| rng.random_range(-1.0..1.0));
            let a6 = SMatrix::<f64, 6, 4>::from_fn(|i, j| if i < rows { a[(i, j)] } else { 0.0 });
            let y6 = SVector::<f64, 6>::from_fn(|i, _| if i < rows { y[i] } else { 0.0 });
            let alpha = nnls(&a6, &y6);
            let gradient = a6.transpose() * (a6 * alpha - y6);
            for j in 0..4 {
                assert!(alpha[j] >= 0.0, "case {case}: α = {alpha}");
                let slack = 2.0 * NNLS_TOLERANCE * a.column(j).norm() * y.norm() + 1e-14;
                assert!(
                    gradient[j] >= -slack,
                    "case {case}: ∇_{j} = {} < 0",
                    gradient[j]
                );
                if alpha[j] > 0.0 {
                    assert!(
                        gradient[j].abs() <= slack,
                        "case {case}: active ∇_{j} = {}",
                        gradient[j]
                    );
                }
            }
            let alpha_d = DVector::from_fn(4, |i, _| alpha[i]);
            let residual = (&a * alpha_d - &y).norm_squared();
            let optimum = nnls_by_enumeration(&a, &y);
            assert!(
                residual <= optimum + 1e-9 * y.norm_squared(),
                "case {case}: {residual} > optimum {optimum}"
            );
        }
    }

    #[test]
    fn passive_least_squares_matches_svd_and_refuses_dependent_columns() {
        let mut rng = ChaCha8Rng::seed_from_u64(43);
        for case in 0..300 {
            let mut a = SMatrix::<f64, 6, 4>::from_fn(|_, _| rng.random_range(-1.0..1.0));
            // Column 2 at a sine ≈ 1e-6 from column 0 (accepted), column 3 = 2a₀ − a₁ (refused).
            let near = a.column(0) + a.column(3) * 1e-6;
            a.set_column(2, &near);
            let y = SVector::<f64, 6>::from_fn(|_, _| rng.random_range(-1.0..1.0));
            let z = least_squares_on(&a, &y, [true, true, true, false]).expect("independent");
            let sub = DMatrix::from_fn(6, 3, |i, j| a[(i, j)]);
            let reference = sub
                .clone()
                .svd(true, true)
                .solve(&DVector::from_column_slice(y.as_slice()), 0.0);
            let reference = reference.expect("SVD solve");
            // Both are least-squares solutions of a problem with condition ~1e6: their residuals agree to the
            // rounding of y − Az itself (ε·|A|·|z|, with |z| up to ~1/sine), the coefficients only to ~cond²·ε
            // (the residual term of LS perturbation theory).
            let mine = (y - a * z).norm();
            let svd = (DVector::from_column_slice(y.as_slice()) - &sub * &reference).norm();
            let rounding = 1e-14 * a.norm() * z.norm();
            assert!(mine <= svd + rounding, "case {case}: |r| = {mine} vs {svd}");
            let error = (0..3)
                .map(|j| (z[j] - reference[j]).powi(2))
                .sum::<f64>()
                .sqrt();
            assert!(
                error <= 1e-3 * reference.norm(),
                "case {case}: |Δz| = {error}"
            );
            assert_eq!(z[3], 0.0);
            let dependent = a.column(0) * 2.0 - a.column(1);
            a.set_column(3, &dependent);
            assert!(least_squares_on(&a, &y, [true, true, false, true]).is_none());
            assert!(least_squares_on(&a, &y, [false, false, false, true]).is_some());
        }
    }

    #[test]
    fn zero_friction_fits_the_normal_force_alone() {
        // μ = 0: the four edges coincide with n, so the NNLS is the one-dimensional F = max(0, nᵀb/nᵀNn) n.
        let model = model();
        let w = weights();
        let mut sim = Simulator::new(model, 47);
        let mut kin = Kinematics::new(model);
        for _ in 0..20 {
            kin.update(model, &sim.random_configuration(0.1));
            let (face, p, inward) = random_face(&mut sim, &kin, 3);
            let force = (inward + tangent(&inward) * (sim.uniform() - 0.5)) * 100.0;
            let mut tau = [0.0; N_JOINTS];
            kin.joint_torques(3, &p, &force, &mut tau);
            let link = LinkFit::new(&kin, surface(3), 3, N_JOINTS, &tau, &w, 0.0).expect("valid");
            let system = link.system(&p);
            let along = inward.dot(&system.rhs) / inward.dot(&(system.normal * inward));
            match link.face(face) {
                Some(fit) => {
                    assert!(along > 0.0);
                    assert!(
                        (fit.force - inward * along).norm() <= 1e-9 * along,
                        "{} vs {along}",
                        fit.force
                    );
                }
                None => assert!(along <= 1e-9 * force.norm()),
            }
        }
    }

    #[test]
    fn singular_normal_matrices_are_refused_and_regular_ones_solved() {
        let mut rng = ChaCha8Rng::seed_from_u64(53);
        for _ in 0..200 {
            let c: [Vector3<f64>; 4] =
                std::array::from_fn(|_| Vector3::from_fn(|_, _| rng.random_range(-1.0..1.0)));
            let regular: Matrix3<f64> = c.iter().map(|c| c * c.transpose()).sum();
            let x = Vector3::from_fn(|_, _| rng.random_range(-1.0..1.0));
            let solved = solve_spd3(&regular, &(regular * x)).expect("regular");
            assert!(
                (solved - x).norm()
                    <= 1e-8
                        * x.norm()
                        * regular.norm()
                        * regular.try_inverse().expect("regular").norm()
            );
            // Columns in one plane (the iiwa shoulder for k ≤ 3, a singular point for k ≥ 4): rank 2.
            let normal = c[0].cross(&c[1]).normalize();
            let planar: Matrix3<f64> = c
                .iter()
                .map(|c| c - normal * normal.dot(c))
                .map(|c| c * c.transpose())
                .sum();
            assert!(solve_spd3(&planar, &Vector3::x()).is_none());
        }
        assert!(solve_spd3(&(Matrix3::identity() * f64::NAN), &Vector3::x()).is_none());
    }

    #[test]
    fn infinite_friction_on_link_3_gives_the_minimum_norm_force() {
        let model = model();
        let w = weights();
        let mut sim = Simulator::new(model, 19);
        let mut kin = Kinematics::new(model);
        let mut tested = 0;
        while tested < 15 {
            kin.update(model, &sim.random_configuration(0.1));
            let (face, p, inward) = random_face(&mut sim, &kin, 3);
            let d = shoulder_null_direction(&kin, &p);
            if inward.dot(&d).powi(2) > 0.9 {
                continue;
            }
            tested += 1;
            let force = inward * 100.0;
            let mut tau = [0.0; N_JOINTS];
            kin.joint_torques(3, &p, &force, &mut tau);
            let fit = LinkFit::new(&kin, surface(3), 3, N_JOINTS, &tau, &w, f64::INFINITY)
                .and_then(|l| l.face(face))
                .expect("n·F⁺ = 100(1 − (n·d)²) > 0 is accepted");
            let minimum_norm = force - d * d.dot(&force);
            assert!(
                (fit.force - minimum_norm).norm() <= 1e-8 * force.norm(),
                "{} vs {minimum_norm}",
                fit.force
            );
            assert!(fit.residual <= 1e-20 * force.norm_squared() + 1e-12);
            // Pulling: F⁺ = −(F − (F·d)d) has n·F⁺ < 0 and is rejected.
            kin.joint_torques(3, &p, &-force, &mut tau);
            let pull = LinkFit::new(&kin, surface(3), 3, N_JOINTS, &tau, &w, f64::INFINITY)
                .and_then(|l| l.face(face));
            assert!(pull.is_none());
        }
    }

    #[test]
    fn forces_outside_the_cone_are_rejected_on_links_4_to_7() {
        let model = model();
        let w = weights();
        let mut sim = Simulator::new(model, 29);
        let mut kin = Kinematics::new(model);
        for trial in 0..16 {
            let k = 4 + trial % 4;
            kin.update(model, &sim.random_configuration(0.1));
            let (face, p, inward) = random_face(&mut sim, &kin, k);
            let fit_at = |force: Vector3<f64>, mu: f64| {
                let mut tau = [0.0; N_JOINTS];
                kin.joint_torques(k, &p, &force, &mut tau);
                LinkFit::new(&kin, surface(k), k, N_JOINTS, &tau, &w, mu).and_then(|l| l.face(face))
            };
            // 45° from the normal: outside the μ = 0.6 cone (31°), inside the half-space.
            let steep = (inward + tangent(&inward)) * 70.0;
            if k >= 5 {
                // k = 4 can be singular at a face centre; from 5 joints on N is regular at random points.
                assert!(fit_at(steep, MU).is_none(), "trial {trial}");
                assert!(fit_at(steep, f64::INFINITY).is_some(), "trial {trial}");
            }
            assert!(fit_at(-inward * 100.0, MU).is_none());
            assert!(fit_at(-inward * 100.0, f64::INFINITY).is_none());
            assert!(
                fit_at(Vector3::zeros(), MU).is_none(),
                "a zero force is no contact"
            );
        }
    }

    #[test]
    fn inputs_outside_the_contract_offer_nothing() {
        let model = model();
        let mut kin = Kinematics::new(model);
        kin.update(model, &[0.2; N_JOINTS]);
        let tau = [1.0; N_JOINTS];
        let w = weights();
        let s = surface(7);
        let mut best = BestFits::<4>::new();
        for (k, n, tau, w, mu) in [
            (0, 7, &tau[..], &w[..], MU),
            (8, 7, &tau[..], &w[..], MU),
            (7, 8, &tau[..], &w[..], MU),
            (7, 7, &tau[..6], &w[..], MU),
            (7, 7, &tau[..], &w[..6], MU),
            (7, 7, &tau[..], &w[..], -0.1),
            (7, 7, &tau[..], &w[..], f64::NAN),
        ] {
            fit_faces(&kin, s, k, n, tau, w, mu, |_| true, &mut best);
            assert_eq!(best.as_slice().len(), 0, "k = {k}, n = {n}, μ = {mu}");
        }
        // Non-finite torques reach every branch (Cholesky, eigen, NNLS) and yield no fit, without panicking.
        for bad in [f64::NAN, f64::INFINITY] {
            let mut tau = tau;
            tau[1] = bad;
            for (k, mu) in [(7, MU), (3, MU), (3, f64::INFINITY)] {
                fit_faces(&kin, surface(k), k, 7, &tau, &w, mu, |_| true, &mut best);
                assert_eq!(best.as_slice().len(), 0, "τ₂ = {bad}, k = {k}, μ = {mu}");
            }
        }
        // A shorter chain (n = 5) is valid and ignores the later entries.
        fit_faces(
            &kin,
            surface(5),
            5,
            5,
            &tau[..5],
            &w[..5],
            MU,
            |_| true,
            &mut best,
        );
        assert!(!best.as_slice().is_empty());
    }

    #[test]
    fn best_fits_keeps_the_lowest_residuals_sorted() {
        fn fit(face: usize, residual: f64) -> FaceFit {
            FaceFit {
                link: 7,
                face,
                point: Point3::origin(),
                force: Vector3::zeros(),
                residual,
            }
        }
        let mut rng = ChaCha8Rng::seed_from_u64(31);
        let mut best = BestFits::<8>::new();
        for round in 0..500 {
            best.clear();
            let count = rng.random_range(0..40usize);
            let offers: Vec<FaceFit> = (0..count)
                .map(|face| {
                    let residual = match rng.random_range(0..10u32) {
                        0 => f64::NAN,
                        1 => f64::INFINITY,
                        2..=4 => f64::from(rng.random_range(0..5u32)), // ties
                        _ => rng.random_range(0.0..10.0),
                    };
                    fit(face, residual)
                })
                .collect();
            offers.iter().for_each(|&f| best.offer(f));
            let mut expected: Vec<FaceFit> = offers
                .iter()
                .copied()
                .filter(|f| !f.residual.is_nan())
                .collect();
            expected.sort_by(|a, b| a.residual.total_cmp(&b.residual)); // stable: earlier offers first
            expected.truncate(8);
            assert_eq!(best.as_slice(), &expected[..], "round {round}");
            assert_eq!(best.as_slice().len(), expected.len());
        }
        let mut none = BestFits::<0>::new();
        none.offer(fit(0, 1.0));
        assert_eq!(none.as_slice().len(), 0);
    }

    /// `cargo test --release -p contact-core --lib approach1::tests::timing -- --ignored --nocapture`
    #[test]
    #[ignore = "timing, run in release"]
    fn timing() {
        let model = model();
        let mut sim = Simulator::new(model, 37);
        let mut kin = Kinematics::new(model);
        for link in [7, 4, 3] {
            let mut elapsed = std::time::Duration::ZERO;
            let calls = 400;
            for _ in 0..calls {
                let q = sim.random_configuration(0.1);
                kin.update(model, &q);
                let contact = sim
                    .contact(&q, link, 100.0, ForceDirection::Normal)
                    .expect("surface");
                let tau = sim.torques(&q, &contact);
                let mut best = BestFits::<16>::new();
                let start = std::time::Instant::now();
                fit_faces(
                    &kin,
                    surface(link),
                    link,
                    N_JOINTS,
                    &tau,
                    &weights(),
                    MU,
                    |_| true,
                    &mut best,
                );
                elapsed += start.elapsed();
                std::hint::black_box(best.as_slice());
            }
            let per_call = elapsed.as_secs_f64() * 1e6 / calls as f64;
            let faces = surface(link).face_count();
            println!(
                "link {link}: {faces} faces, {per_call:.1} µs per fit_faces, {:.3} µs per face",
                per_call / faces as f64
            );
        }
    }
}
