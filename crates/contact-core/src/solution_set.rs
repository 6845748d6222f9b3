//! Solution sets of the singular cases (§4.3.1) for arms whose first three joint axes meet at one point S
//! (the iiwa's and the Panda's shoulder): the whole set of (F, p) that explains the torques when they do not
//! determine a single action line.
//!
//! About S the first three rows of the extended system (4.2) read e_iᵀM_S = τ_i, so they fix the moment
//! M_S = (p − S) × F whatever the contact; the other rows add linear conditions on F. Every solution's
//! action line then lies in the plane Π = {x : (x − S)·M_S = 0}, and F ⊥ M_S. What the rows leave free
//! decides the set:
//! - one free direction u of F (d = 2, k = 4, or k = 5 with axes 3 and 5 aligned): F = F_a + s·u, and the
//!   lines {x : (x − S) × F = M_S} form the pencil through the vertex V = S + α·u of Fig. 4.2 / 4.6 —
//!   at a point x ∈ Π the force is F ∥ (x − V);
//! - two free directions (d = 3, k = 3): at x ∈ Π any F = M_S × (x − S)/|x − S|² + t·(x − S) (4.24)–(4.25),
//!   Fig. 4.3: the point set is Π ∩ Ω_k and the force at a point ranges over what its friction cone allows.
//!
//! A direction counts as free when the torques determine the force along it no better than
//! `FREE_DIRECTION` × |F|: the thesis treats an ill-conditioned D_k as the next higher d (§4.4.2).

use nalgebra::{Matrix3, Matrix3x2, Point3, SymmetricEigen, Vector3};

use crate::friction::in_friction_cone;
use crate::kinematics::Kinematics;

/// Standard deviation of F along a direction, relative to |F|, above which the direction is free.
const FREE_DIRECTION: f64 = 0.3;

/// The point where axes 1–3 meet, if they do (to 1 µm) and are independent.
pub(crate) fn shoulder_point(kin: &Kinematics) -> Option<Point3<f64>> {
    if kin.n_joints() < 3 {
        return None;
    }
    // Least-squares point of the three lines: Σ (I − e eᵀ) x = Σ (I − e eᵀ) p.
    let (mut a, mut b) = (Matrix3::zeros(), Vector3::zeros());
    for i in 1..=3 {
        let e = kin.joint_axis(i);
        let projector = Matrix3::identity() - e * e.transpose();
        a += projector;
        b += projector * kin.joint_origin(i).coords;
    }
    let s = Point3::from(a.try_inverse()? * b);
    let on_all = (1..=3).all(|i| {
        let r = s - kin.joint_origin(i);
        r.cross(&kin.joint_axis(i)).norm() < 1e-6
    });
    let independent = kin
        .joint_axis(1)
        .dot(&kin.joint_axis(2).cross(&kin.joint_axis(3)))
        .abs()
        > 1e-6;
    (on_all && independent).then_some(s)
}

/// The force part of the solution set on link k.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum ForceSet {
    /// F = `force` exactly (d = 1): the regular path handles it.
    Unique,
    /// d = 2: the pencil of lines through `vertex` in the plane Π.
    Pencil { vertex: Point3<f64> },
    /// d = 3: every F ⊥ M_S; at each point of Π a one-parameter range.
    Plane,
}

/// The solution set of link k about the shoulder point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct ShoulderSet {
    pub shoulder: Point3<f64>,
    /// M_S.
    pub moment: Vector3<f64>,
    pub forces: ForceSet,
    /// Rank deficiency d of the linearised system D_k (4.16): free force directions + 1.
    pub rank_deficiency: usize,
}

impl ShoulderSet {
    /// Σ_τ⁻²-weighted solve about S of the first k rows: M_S from rows 1–3, then the conditions
    /// g_iᵀF = τ_i − e_iᵀM_S (g_i = e_i × (S − p_i)) of rows 4..k together with F ⊥ M_S.
    pub fn solve(kin: &Kinematics, tau: &[f64], weights: &[f64], k: usize) -> Option<Self> {
        let shoulder = shoulder_point(kin)?;
        if k < 3 {
            return None;
        }
        let e = Matrix3::from_rows(&[
            kin.joint_axis(1).transpose(),
            kin.joint_axis(2).transpose(),
            kin.joint_axis(3).transpose(),
        ]);
        let moment = e.try_inverse()? * Vector3::new(tau[0], tau[1], tau[2]);
        let m2 = moment.norm_squared();
        if !(m2 > 0.0 && m2.is_finite()) {
            return None;
        }
        let m_hat = moment / m2.sqrt();
        // Information about F from rows 4..k, restricted to the plane ⊥ M_S.
        let (mut info, mut rhs) = (Matrix3::zeros(), Vector3::zeros());
        for i in 4..=k {
            let g = kin.joint_axis(i).cross(&(shoulder - kin.joint_origin(i)));
            let w = weights[i - 1];
            info += g * g.transpose() * w;
            rhs += g * (w * (tau[i - 1] - kin.joint_axis(i).dot(&moment)));
        }
        // F ⊥ M_S: work in an orthonormal basis (b₁, b₂) of that plane, where the information is 2×2.
        let b1 = m_hat
            .cross(&if m_hat.x.abs() < 0.9 {
                Vector3::x()
            } else {
                Vector3::y()
            })
            .normalize();
        let b2 = m_hat.cross(&b1);
        let basis = Matrix3x2::from_columns(&[b1, b2]);
        let eigen = SymmetricEigen::new(basis.transpose() * info * basis);
        let rhs = basis.transpose() * rhs;
        // A direction is free when the torques fix the force along it no better than FREE_DIRECTION × the
        // force scale: the larger of the determined force and the torque over a 1 m lever.
        let torque_scale = tau[..k].iter().fold(0.0f64, |m, t| m.max(t.abs()));
        let mut force = Vector3::zeros();
        let mut free_direction = None;
        let mut free = 0;
        let determined: [Option<f64>; 2] = [0, 1].map(|j| {
            let lambda = eigen.eigenvalues[j];
            (lambda > 0.0).then(|| eigen.eigenvectors.column(j).dot(&rhs) / lambda)
        });
        for (j, along) in determined.iter().enumerate() {
            if let Some(along) = along {
                force += basis * eigen.eigenvectors.column(j) * *along;
            }
        }
        let scale = force.norm().max(torque_scale);
        for j in 0..2 {
            let lambda = eigen.eigenvalues[j];
            let direction = basis * eigen.eigenvectors.column(j);
            if !(lambda > 0.0 && 1.0 / lambda.sqrt() < FREE_DIRECTION * scale) {
                force -= direction * direction.dot(&force);
                free_direction = Some(direction);
                free += 1;
            }
        }
        let forces = match free {
            0 => ForceSet::Unique,
            1 => {
                let u = free_direction?;
                let cross = u.cross(&force);
                let c2 = cross.norm_squared();
                if c2.is_nan() || c2 <= 0.0 {
                    return None;
                }
                ForceSet::Pencil {
                    vertex: shoulder + u * (cross.dot(&moment) / c2),
                }
            }
            _ => ForceSet::Plane,
        };
        Some(Self {
            shoulder,
            moment,
            forces,
            rank_deficiency: free + 1,
        })
    }

    /// Normal of the plane Π holding every action line of the set.
    pub fn plane_normal(&self) -> Vector3<f64> {
        self.moment.normalize()
    }

    /// Force of the pencil line through x ∈ Π: λ(x − V) with (x − S) × λ(x − V) = M_S.
    pub fn pencil_force(&self, vertex: &Point3<f64>, x: &Point3<f64>) -> Option<Vector3<f64>> {
        let d = x - vertex;
        let c = (x - self.shoulder).cross(&d);
        let c2 = c.norm_squared();
        (c2 > 0.0).then(|| d * (self.moment.dot(&c) / c2))
    }

    /// The forces at x ∈ Π: F⊥ + t(x − S), F⊥ = M_S × (x − S)/|x − S|² (4.24)–(4.25). Returns (F⊥, x − S).
    pub fn force_line(&self, x: &Point3<f64>) -> Option<(Vector3<f64>, Vector3<f64>)> {
        let r = x - self.shoulder;
        let r2 = r.norm_squared();
        (r2 > 0.0).then(|| (self.moment.cross(&r) / r2, r))
    }
}

/// Real roots of c₂u² + c₁u + c₀ (one for a linear, none for a constant), written to `out`; returns how
/// many.
fn roots(c2: f64, c1: f64, c0: f64, out: &mut [f64]) -> usize {
    let scale = c2.abs().max(c1.abs()).max(c0.abs());
    if !(scale > 0.0 && scale.is_finite()) {
        return 0;
    }
    let (c2, c1, c0) = (c2 / scale, c1 / scale, c0 / scale);
    if c2.abs() < 1e-14 {
        if c1.abs() < 1e-14 {
            return 0;
        }
        out[0] = -c0 / c1;
        return 1;
    }
    let disc = c1 * c1 - 4.0 * c2 * c0;
    if disc < 0.0 {
        return 0;
    }
    let q = -0.5 * (c1 + c1.signum() * disc.sqrt());
    out[0] = q / c2;
    if q == 0.0 {
        return 1;
    }
    out[1] = c0 / q;
    2
}

/// Where along D(u) = A + u·B (times the sign s(u) = sign(m₀ + u·m₁)) the direction lies in the friction
/// cone of half-angle atan μ around `inward`: s(u)·(n·D) > 0 and (1 + μ²)(n·D)² ≥ |D|². Both are
/// polynomial in u, so feasibility is constant between their roots; the feasible pieces of [lo, hi] are
/// found exactly by testing one point between consecutive roots. `emit(u₀, u₁)` gets each maximal piece.
pub(crate) fn cone_pieces(
    inward: &Vector3<f64>,
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    sign: (f64, f64),
    mu: f64,
    (lo, hi): (f64, f64),
    mut emit: impl FnMut(f64, f64),
) {
    let (na, nb) = (inward.dot(a), inward.dot(b));
    let mut breaks = [0.0; 8];
    let mut n = 0;
    breaks[n] = lo;
    n += 1;
    breaks[n] = hi;
    n += 1;
    let mut found = [0.0; 2];
    if mu.is_finite() {
        let k = 1.0 + mu * mu;
        let count = roots(
            k * nb * nb - b.dot(b),
            2.0 * (k * na * nb - a.dot(b)),
            k * na * na - a.dot(a),
            &mut found,
        );
        for &r in &found[..count] {
            breaks[n] = r;
            n += 1;
        }
    }
    for (c1, c0) in [(nb, na), (sign.1, sign.0)] {
        if roots(0.0, c1, c0, &mut found) == 1 {
            breaks[n] = found[0];
            n += 1;
        }
    }
    let breaks = &mut breaks[..n];
    for x in breaks.iter_mut() {
        *x = x.clamp(lo, hi);
    }
    breaks.sort_by(f64::total_cmp);
    let feasible = |u: f64| {
        let d = a + b * u;
        let s = sign.0 + sign.1 * u;
        in_friction_cone(inward, &(d * s), mu)
    };
    let mut open: Option<f64> = None;
    for w in breaks.windows(2) {
        let (u0, u1) = (w[0], w[1]);
        if u1 <= u0 {
            continue;
        }
        if feasible(0.5 * (u0 + u1)) {
            open.get_or_insert(u0);
        } else if let Some(start) = open.take() {
            emit(start, u0);
        }
    }
    if let Some(start) = open {
        emit(start, hi);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cone_pieces_are_exact() {
        // D(u) = (u − 0.5, 0, 1) against the +z cone of μ = 0.5: feasible while |u − 0.5| ≤ 0.5·1.
        let n = Vector3::z();
        let (a, b) = (Vector3::new(-0.5, 0.0, 1.0), Vector3::x());
        let mut pieces = Vec::new();
        cone_pieces(&n, &a, &b, (1.0, 0.0), 0.5, (-2.0, 2.0), |u0, u1| {
            pieces.push((u0, u1))
        });
        assert_eq!(pieces.len(), 1);
        assert!(
            (pieces[0].0 - 0.0).abs() < 1e-12 && (pieces[0].1 - 1.0).abs() < 1e-12,
            "{pieces:?}"
        );
        // The sign flips at u = 0.5: only the half pushing along +z stays.
        pieces.clear();
        cone_pieces(&n, &a, &b, (1.0, -2.0), 0.5, (-2.0, 2.0), |u0, u1| {
            pieces.push((u0, u1))
        });
        assert_eq!(pieces.len(), 1);
        assert!(
            (pieces[0].0 - 0.0).abs() < 1e-12 && (pieces[0].1 - 0.5).abs() < 1e-12,
            "{pieces:?}"
        );
        // μ = ∞: every direction with n·D > 0.
        pieces.clear();
        cone_pieces(
            &n,
            &a,
            &b,
            (1.0, 0.0),
            f64::INFINITY,
            (-2.0, 2.0),
            |u0, u1| pieces.push((u0, u1)),
        );
        assert_eq!(pieces, vec![(-2.0, 2.0)]);
        pieces.clear();
        cone_pieces(&n, &-a, &b, (1.0, 0.0), 0.5, (0.0, 1.0), |u0, u1| {
            pieces.push((u0, u1))
        });
        assert!(pieces.is_empty());
    }
}
