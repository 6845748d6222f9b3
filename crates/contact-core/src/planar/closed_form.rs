//! The general solution of the static equilibrium of link k, ignoring the surface and the cone (§3.2.1,
//! §3.3.1), and the range of links the torques can come from (§3.3.2).
//!
//! With the wrench W = [F; M_z] about a reference point p⁰ the k equations τ_i = (p⁰ − O_i) × F + M_z are the
//! extended system (3.1)–(3.2), linear in W. About the centroid p⁰ = Ō of O_1 … O_k (3.10)–(3.11) its normal
//! equations decouple (3.12), and with S_xx = Σ(x⁰ − x_i)², S_yy, S_xy, S_xτ = Σ(x⁰ − x_i)τ_i, S_yτ, S_τ = Στ_i
//!
//! ```text
//! F_x = (S_xτ S_xy − S_yτ S_xx)/D_F,   F_y = (S_xτ S_yy − S_yτ S_xy)/D_F,   M_z = S_τ/k,
//! D_F = S_xx S_yy − S_xy²                                                                 (3.13)–(3.14)
//! ```
//!
//! and the action line is p × F = p⁰ × F + M_z (3.8). The rank of J^w_k is 3 unless D_F = 0, which happens
//! exactly when the joints are collinear (Statement 4: k = 2, or a stretched arm), and it is 1 when they
//! coincide, i.e. k = 1 (Statement 3; the arm's links have positive length).
//!
//! **Rank 2.** With the joints on the line O_i = Ō + s_i u (Σ s_i = 0), τ_i = A − s_i B with A = (p − Ō) × F
//! and B = u × F. A and B are the least-squares line through (s_i, τ_i); every force with u × F = B whose line
//! passes through the vertex M = Ō + (A/B) u (3.28) fits, so F(p) = B (p − M)/(u × (p − M)) at any p off the
//! joints' line: the pencil (3.29)–(3.30). When B = 0 the vertex is at infinity and the pencil is the
//! family of lines parallel to u with F(p) = A u/((p − Ō) × u).
//!
//! **Rank 1.** τ_1 = (p − O_1) × F: at any p, every F with that moment, a half-plane of directions (3.24).
//!
//! Both pencils are stored as F(p) = N(p)/w(p) with N(p) = n₀ + β p and w(p) = w₀ + w·p affine in p, which is
//! what the surface intersection of the singular sets needs (see `singular`).

use nalgebra::{Point2, Vector2};

use super::arm::LinkFrame;

/// D_F below this fraction of (S_xx + S_yy)² is rank 2: collinear joints up to rounding. A configuration
/// that far from collinear would turn torque noise into forces 10⁴·|τ|/reach and worse.
const RANK_TOLERANCE: f64 = 1e-9;
/// A pencil vertex farther than this many reaches is at infinity: the parallel-line form is used.
const VERTEX_AT_INFINITY: f64 = 1e6;

/// The action line p × F = c (3.8): the unique force of a rank-3 link and where it acts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct ActionLine {
    pub force: Vector2<f64>,
    pub constant: f64,
}

impl ActionLine {
    /// The same line in a link's frame: F' = Rᵀ F, c' = c − O × F.
    pub fn in_frame(&self, frame: &LinkFrame) -> Self {
        Self {
            force: frame.unrotate(&self.force),
            constant: self.constant - cross(&frame.origin.coords, &self.force),
        }
    }

    /// p × F − c: |F| times the signed distance of p from the line.
    pub fn side(&self, p: &Point2<f64>) -> f64 {
        cross(&p.coords, &self.force) - self.constant
    }
}

/// The rank-2 pencil F(p) = (n₀ + β p)/(w₀ + w·p).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Pencil {
    pub n0: Vector2<f64>,
    pub beta: f64,
    pub w: Vector2<f64>,
    pub w0: f64,
}

impl Pencil {
    pub fn in_frame(&self, frame: &LinkFrame) -> Self {
        let o = frame.origin.coords;
        Self {
            n0: frame.unrotate(&(self.n0 + self.beta * o)),
            beta: self.beta,
            w: frame.unrotate(&self.w),
            w0: self.w0 + self.w.dot(&o),
        }
    }

    /// The numerator N(p) and denominator w(p) of F(p).
    pub fn parts(&self, p: &Point2<f64>) -> (Vector2<f64>, f64) {
        (
            self.n0 + self.beta * p.coords,
            self.w0 + self.w.dot(&p.coords),
        )
    }

    /// F(p), `None` on the joints' line where no finite force has that action line.
    pub fn force_at(&self, p: &Point2<f64>) -> Option<Vector2<f64>> {
        let (n, w) = self.parts(p);
        let force = n / w;
        (w != 0.0 && force.iter().all(|c| c.is_finite())).then_some(force)
    }
}

/// The rank-1 set: the moment `torque` of F about `joint` (3.23)–(3.24).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct JointPencils {
    pub joint: Point2<f64>,
    pub torque: f64,
}

impl JointPencils {
    pub fn in_frame(&self, frame: &LinkFrame) -> Self {
        Self {
            joint: frame.to_local(&self.joint),
            torque: self.torque,
        }
    }
}

/// The general solution of link k's equilibrium, by the rank of J^w_k (Table 3.1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Solution {
    Line(ActionLine),
    Pencil(Pencil),
    Pencils(JointPencils),
}

impl Solution {
    pub fn rank(&self) -> u8 {
        match self {
            Self::Line(_) => 3,
            Self::Pencil(_) => 2,
            Self::Pencils(_) => 1,
        }
    }
}

/// The scatter of joints 1 … k about their centroid Ō (3.10)–(3.11): k and S_xx, S_yy, S_xy of (3.12), the
/// normal equations' matrix AᵀA = [[S_yy, −S_xy, 0], [−S_xy, S_xx, 0], [0, 0, k]] for [F; M_z] about Ō.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct JointScatter {
    pub centroid: Point2<f64>,
    pub sxx: f64,
    pub syy: f64,
    pub sxy: f64,
    pub count: f64,
}

/// The least-squares solution of the extended system of joints 1 … k and its squared residual
/// ‖A A^# τ − τ‖² (3.35), squared as every reader compares or adds it so.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct ExtendedFit {
    pub solution: Solution,
    pub squared_residual: f64,
    pub scatter: JointScatter,
}

/// The extended fit (3.9)–(3.14) of joints at the origins of `joints` (link frames) with torques `tau` (the
/// same length k ≥ 1); `reach` is the arm's length scale. `None` when the torques are so large that the sums overflow.
// Out of line: inlined into the link range's loop, its sums spill to the stack (callgrind: 16 instructions
// more per estimate).
#[inline(never)]
pub(crate) fn extended_fit(joints: &[LinkFrame], tau: &[f64], reach: f64) -> Option<ExtendedFit> {
    let k = joints.len().min(tau.len());
    let (joints, tau) = (joints.get(..k)?, tau.get(..k)?);
    let first = joints.first()?.origin;
    let kf = k as f64;
    let (mut x, mut y) = (0.0, 0.0);
    for o in joints.iter().map(|frame| &frame.origin) {
        x += o.x;
        y += o.y;
    }
    let centroid = Point2::new(x / kf, y / kf);
    let (mut sxx, mut syy, mut sxy, mut sxt, mut syt, mut st) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for (o, &t) in joints.iter().map(|frame| &frame.origin).zip(tau) {
        let (dx, dy) = (centroid.x - o.x, centroid.y - o.y);
        sxx += dx * dx;
        syy += dy * dy;
        sxy += dx * dy;
        sxt += dx * t;
        syt += dy * t;
        st += t;
    }
    let moment = st / kf;
    let spread = sxx + syy;
    let determinant = sxx * syy - sxy * sxy;
    let (solution, squared_residual) = if k == 1 {
        let pencils = JointPencils {
            joint: first,
            torque: tau[0],
        };
        (Solution::Pencils(pencils), 0.0)
    } else if determinant > RANK_TOLERANCE * spread * spread {
        let force = Vector2::new(sxt * sxy - syt * sxx, sxt * syy - syt * sxy) / determinant;
        let line = ActionLine {
            force,
            constant: cross(&centroid.coords, &force) + moment,
        };
        // τ_i = (p − O_i) × F for p on the line: c − O_i × F.
        let r = squared_residual(joints, tau, |o| line.constant - cross(&o.coords, &force));
        (Solution::Line(line), r)
    } else {
        // The joints' line: the principal axis of their scatter.
        let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
        let u = Vector2::new(angle.cos(), angle.sin());
        let along = |o: &Point2<f64>| (o - centroid).dot(&u);
        let (mut ss, mut sst) = (0.0, 0.0);
        for (o, &t) in joints.iter().map(|frame| &frame.origin).zip(tau) {
            ss += along(o) * along(o);
            sst += along(o) * t;
        }
        let slope = -sst / ss;
        let left = Vector2::new(-u.y, u.x);
        let pencil = if moment.abs() < VERTEX_AT_INFINITY * reach * slope.abs() {
            // F(p) = B (p − M)/(u × (p − M)), and u × v = left·v.
            let vertex = centroid + (moment / slope) * u;
            Pencil {
                n0: -slope * vertex.coords,
                beta: slope,
                w: left,
                w0: -left.dot(&vertex.coords),
            }
        } else {
            // F(p) = A u/((p − Ō) × u), and (p − Ō) × u = −left·(p − Ō).
            Pencil {
                n0: moment * u,
                beta: 0.0,
                w: -left,
                w0: left.dot(&centroid.coords),
            }
        };
        let r = squared_residual(joints, tau, |o| moment - along(o) * slope);
        (Solution::Pencil(pencil), r)
    };
    let finite = match &solution {
        Solution::Line(line) => {
            line.force.iter().all(|c| c.is_finite()) && line.constant.is_finite()
        }
        Solution::Pencil(p) => {
            p.n0.iter().chain(p.w.iter()).all(|c| c.is_finite()) && p.w0.is_finite()
        }
        Solution::Pencils(p) => p.torque.is_finite(),
    };
    let scatter = JointScatter {
        centroid,
        sxx,
        syy,
        sxy,
        count: kf,
    };
    (finite && squared_residual.is_finite()).then_some(ExtendedFit {
        solution,
        squared_residual,
        scatter,
    })
}

/// Σ_i (τ_i − fitted(O_i))².
fn squared_residual(
    joints: &[LinkFrame],
    tau: &[f64],
    fitted: impl Fn(&Point2<f64>) -> f64,
) -> f64 {
    joints
        .iter()
        .map(|frame| &frame.origin)
        .zip(tau)
        .map(|(o, &t)| (t - fitted(o)).powi(2))
        .sum()
}

/// The range k_min … k_max of links whose equilibrium the torques satisfy (3.35)–(3.36): k_min is the last
/// joint with |τ_i| ≥ δ_τ, and k_max the last i from there on whose extended fit of joints 1 … i leaves a
/// residual ≤ δ_w (the residual only grows with i), with joint i at the origin of `joints[i − 1]` (link
/// frames; only their origins are read). The fits of links k_min … k_max are written to `fits[k − 1]`.
/// `None` when no torque reaches δ_τ (no contact detected, Table 3.2 1.b).
pub(crate) fn link_range(
    joints: &[LinkFrame],
    tau: &[f64],
    reach: f64,
    torque_tolerance: f64,
    residual_tolerance: f64,
    fits: &mut [Option<ExtendedFit>],
) -> Option<(usize, usize)> {
    let k_min = tau.iter().rposition(|t| t.abs() >= torque_tolerance)? + 1;
    let mut k_max = k_min;
    for k in k_min..=tau.len().min(fits.len()) {
        let joints = joints.get(..k)?;
        if k > k_min && surely_inconsistent(joints, &tau[..k], residual_tolerance) {
            break;
        }
        let fit = extended_fit(joints, &tau[..k], reach);
        let consistent =
            fit.is_some_and(|f| f.squared_residual <= residual_tolerance * residual_tolerance);
        if k > k_min && !consistent {
            break;
        }
        fits[k - 1] = fit;
        k_max = k;
    }
    Some((k_min, k_max))
}

/// Rounding allowance of [`surely_inconsistent`], relative to the sizes of its terms: far above the few ulps
/// of either residual, so that it decides only where the extended fit would decide the same.
const INCONSISTENCY_MARGIN: f64 = 1e-12;

/// Whether the extended fit of joints 1 … k (k ≥ 4, `tau` their torques) surely leaves a squared residual
/// above δ_w², from its last four joints alone, in a tenth of the fit's work: fewer equations fit at least
/// as well, so their residual bounds the fit's from below. Four equations τ_j = (p − O_j) × F + … in three
/// unknowns leave a one-dimensional left null space ν ⟂ (1, x_j, y_j), ν_j the doubled signed area of the
/// other three joints' triangle with alternating signs, and that residual is (νᵀτ)²/|ν|². `false` for
/// fewer joints, and where rounding could make the bound pass the fit's own residual.
fn surely_inconsistent(joints: &[LinkFrame], tau: &[f64], residual_tolerance: f64) -> bool {
    let (Some([o1, o2, o3, o4]), Some(last)) = (joints.last_chunk::<4>(), tau.last_chunk::<4>())
    else {
        return false;
    };
    let (a, b, c) = (
        o2.origin - o1.origin,
        o3.origin - o1.origin,
        o4.origin - o1.origin,
    );
    let nu = [
        cross(&(b - a), &(c - a)),
        -cross(&b, &c),
        cross(&a, &c),
        -cross(&a, &b),
    ];
    let projection: f64 = nu.iter().zip(last).map(|(n, t)| n * t).sum();
    let null_norm: f64 = nu.iter().map(|n| n * n).sum();
    // ν's rounding is relative to the joints' spread squared, the projection's to Σ|τ_j| times that.
    let spread = a.norm_squared().max(b.norm_squared()).max(c.norm_squared());
    let torque: f64 = last.iter().map(|t| t.abs()).sum();
    let excess = (projection.abs() - INCONSISTENCY_MARGIN * spread * torque).max(0.0);
    let squared_torques: f64 = tau.iter().map(|t| t * t).sum();
    let allowed = residual_tolerance * residual_tolerance + INCONSISTENCY_MARGIN * squared_torques;
    excess * excess > null_norm * allowed
}

pub(crate) fn cross(a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The last four joints' residual never exceeds the extended fit's, so an inconsistency it reports is
    /// the fit's, over random arms and torques, exact and noisy; with four joints, where it is the fit's
    /// residual, it reports every inconsistent fit but those within its rounding allowance.
    #[test]
    fn the_last_four_joints_bound_the_residual_from_below() {
        let mut state = 0x9e37_79b9_7f4a_7c15_u64;
        let mut uniform = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let (mut reported, mut inconsistent) = (0, 0);
        for trial in 0..20_000 {
            let k = 4 + trial % 3;
            let joints: Vec<_> = (0..k)
                .map(|_| LinkFrame {
                    origin: Point2::new(uniform(), uniform()),
                    ..LinkFrame::default()
                })
                .collect();
            let (p, f) = (
                Point2::new(uniform(), uniform()),
                Vector2::new(uniform(), uniform()),
            );
            let noise = if trial % 4 == 0 {
                0.0
            } else {
                0.1 * uniform().abs()
            };
            let tau: Vec<_> = joints
                .iter()
                .map(|o| cross(&(p - o.origin), &f) + noise * uniform())
                .collect();
            let fit = extended_fit(&joints, &tau, 2.0).unwrap();
            for tolerance in [1e-9, 0.01, 0.05, 0.1] {
                let surely = surely_inconsistent(&joints, &tau, tolerance);
                let above = fit.squared_residual > tolerance * tolerance;
                assert!(above || !surely, "{trial} {tolerance}");
                if k == 4 && above {
                    inconsistent += 1;
                    reported += usize::from(surely);
                }
            }
        }
        assert!(
            inconsistent > 5_000 && reported * 1000 >= inconsistent * 999,
            "{reported} {inconsistent}"
        );
    }
}
