//! The solution sets of a rank-deficient link on its surface (§3.3.3): intervals of segments, not points.
//!
//! **Rank 2** (Table 3.3). Every point p off the joints' line carries one force, F(p) = N(p)/w(p) (see
//! `closed_form`), and p is in the set iff F(p) is in the cone of its segment. With the cone's edges
//! b₁ = R(φ)n, b₂ = R(−φ)n (φ = atan μ), F is inside iff b₂ × F ≥ 0 and F × b₁ ≥ 0; multiplied by w², that is
//!
//! ```text
//! w(t) (b₂ × N(t)) ≥ 0   and   w(t) (N(t) × b₁) ≥ 0,     p(t) = s_i + t (s_{i+1} − s_i), t ∈ [0, 1],
//! ```
//!
//! products of functions affine in t. Between their roots the signs are constant, so the feasible part of the
//! segment is found exactly by testing one point of each sub-interval. This is (3.37)–(3.44) — the edges'
//! action lines through the vertex M cut the segment at s_α1, s_α2 (3.38)–(3.41), and the set is
//! [s_i, s_{i+1}] ∩ [s_α1, s_α2] (3.42)–(3.44) — with the half-circle of (3.30) and the 2π-periodicity of α
//! carried by the sign of w instead of by angle intervals.
//!
//! **Rank 1** (Table 3.4). At p some F of the cone has moment τ_1 about O_1 iff one of the cone's edges does
//! (the moment is linear in the direction, the cone is convex): τ_1 ((p − O_1) × b₁) > 0 or
//! τ_1 ((p − O_1) × b₂) > 0, again affine in t. This is the end-point test of (3.45) and the partial intervals
//! (3.46)–(3.50).
//!
//! A segment yields at most two pieces, since at most three roots cut it into four sub-intervals.

use nalgebra::{Point2, Vector2};

use super::application_points::{CONE_SLACK, Candidate, Candidates, Cone};
use super::arm::{LinkFrame, SurfaceSegment};
use super::closed_form::{JointPencils, Pencil, cross};

/// The most pieces one segment contributes (see the module docs).
pub(crate) const PIECES_PER_SEGMENT: usize = 2;

/// The pieces of the rank-2 pencil `pencil` (base frame) on link `link`.
pub(crate) fn pencil_pieces(
    link: usize,
    segments: &[SurfaceSegment],
    frame: &LinkFrame,
    pencil: &Pencil,
    cone: &Cone,
    out: &mut Candidates,
) {
    let local = pencil.in_frame(frame);
    let Some(first) = segments.first() else {
        return;
    };
    // N and w at every node once: a node ends one segment and starts the next.
    let mut start = local.parts(&first.start);
    for (i, segment) in segments.iter().enumerate() {
        let (n_end, w_end) = local.parts(&segment.end);
        let (n_start, w_start) = std::mem::replace(&mut start, (n_end, w_end));
        // N·n is constant along the segment (N moves along it, ⟂ n): unless w changes sign, F·n = N·n/w
        // keeps one sign, and a segment the whole pencil pulls on is out at once (half of them).
        if w_start * w_end > 0.0 && n_start.dot(&segment.inward) * w_start <= 0.0 {
            continue;
        }
        let [b1, b2] = cone.edges(&segment.inward);
        let affine = |t: f64| {
            (
                n_start + t * (n_end - n_start),
                w_start + t * (w_end - w_start),
            )
        };
        let roots = [
            (w_start, w_end),
            (cross(&b2, &n_start), cross(&b2, &n_end)),
            (cross(&n_start, &b1), cross(&n_end, &b1)),
        ];
        let member = |t: f64| {
            let (n, w) = affine(t);
            let slack = CONE_SLACK * n.norm();
            w != 0.0
                && w * cross(&b2, &n) >= -slack * w.abs()
                && w * cross(&n, &b1) >= -slack * w.abs()
        };
        feasible_pieces(&roots, member, |t0, t1| {
            out.push(piece(link, i, segment, frame, t0, t1, 2));
        });
    }
}

/// The pieces of the rank-1 pencils `pencils` (base frame) on link `link`.
pub(crate) fn joint_pencil_pieces(
    link: usize,
    segments: &[SurfaceSegment],
    frame: &LinkFrame,
    pencils: &JointPencils,
    cone: &Cone,
    out: &mut Candidates,
) {
    let local = pencils.in_frame(frame);
    let torque = local.torque;
    for (i, segment) in segments.iter().enumerate() {
        let [b1, b2] = cone.edges(&segment.inward);
        let (g_start, g_end) = (segment.start - local.joint, segment.end - local.joint);
        let roots = [
            (cross(&g_start, &b1), cross(&g_end, &b1)),
            (cross(&g_start, &b2), cross(&g_end, &b2)),
        ];
        let member = |t: f64| {
            let g = g_start + t * (g_end - g_start);
            torque * cross(&g, &b1) > 0.0 || torque * cross(&g, &b2) > 0.0
        };
        feasible_pieces(&roots, member, |t0, t1| {
            out.push(piece(link, i, segment, frame, t0, t1, 1));
        });
    }
}

/// Among the rank-1 forces at `p` (base frame) with inward normal `inward`, the one whose direction is
/// nearest `target` (Hypothesis 2, or the history's force under Hypothesis 4). The nearest direction of the
/// feasible arc — the cone cut by the half-plane of the moment's sign — is the target itself, an edge of the
/// cone, or, when both edges fail, the direction of the largest moment arm. `None` if none is feasible.
pub(crate) fn joint_pencil_force(
    pencils: &JointPencils,
    p: &Point2<f64>,
    inward: &Vector2<f64>,
    cone: &Cone,
    target: &Vector2<f64>,
) -> Option<Vector2<f64>> {
    let g = p - pencils.joint;
    let arm = g.norm();
    if arm.is_nan() || arm <= 0.0 {
        return None;
    }
    let sign = pencils.torque.signum();
    let [b1, b2] = cone.edges(inward);
    let widest = sign * Vector2::new(-g.y, g.x) / arm;
    let target = target.try_normalize(0.0)?;
    [target, b1, b2, widest]
        .into_iter()
        .filter(|d| cone.admits(d, 1.0, inward) && sign * cross(&g, d) > CONE_SLACK * arm)
        .map(|d| (d.dot(&target), d))
        .fold(None, |best: Option<(f64, Vector2<f64>)>, c| match best {
            Some(b) if b.0 >= c.0 => Some(b),
            _ => Some(c),
        })
        .map(|(_, d)| d * (pencils.torque / cross(&g, &d)))
}

fn piece(
    link: usize,
    index: usize,
    segment: &SurfaceSegment,
    frame: &LinkFrame,
    t0: f64,
    t1: f64,
    rank: u8,
) -> Candidate {
    let along = segment.end - segment.start;
    Candidate {
        link,
        segment: index + 1,
        start: frame.to_world(&(segment.start + t0 * along)),
        end: frame.to_world(&(segment.start + t1 * along)),
        rank,
    }
}

/// The sub-intervals of [0, 1] on which `member` holds, merged, given the affine functions (values at t = 0
/// and t = 1) whose roots are the only places `member` can change.
fn feasible_pieces(
    functions: &[(f64, f64)],
    member: impl Fn(f64) -> bool,
    mut emit: impl FnMut(f64, f64),
) {
    let mut cuts = [1.0; 5];
    cuts[0] = 0.0;
    let mut count = 1;
    for &(v0, v1) in functions.iter().take(3) {
        let t = v0 / (v0 - v1);
        if t > 0.0 && t < 1.0 {
            cuts[count] = t;
            count += 1;
        }
    }
    cuts[count] = 1.0;
    cuts[1..count].sort_unstable_by(f64::total_cmp);
    let mut open: Option<f64> = None;
    for pair in cuts[..=count].windows(2) {
        let (a, b) = (pair[0], pair[1]);
        if b <= a {
            continue;
        }
        match (member(0.5 * (a + b)), open) {
            (true, None) => open = Some(a),
            (false, Some(start)) => {
                emit(start, a);
                open = None;
            }
            _ => {}
        }
    }
    if let Some(start) = open {
        emit(start, 1.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn feasible_pieces_merge_and_split() {
        let mut pieces = Vec::new();
        // member where (t − 0.25)(t − 0.75) ≥ 0: [0, 0.25] and [0.75, 1].
        let f = [(-0.25, 0.75), (-0.75, 0.25)];
        feasible_pieces(
            &f,
            |t| (t - 0.25) * (t - 0.75) >= 0.0,
            |a, b| pieces.push((a, b)),
        );
        assert_eq!(pieces, vec![(0.0, 0.25), (0.75, 1.0)]);
        pieces.clear();
        feasible_pieces(&f, |_| true, |a, b| pieces.push((a, b)));
        assert_eq!(pieces, vec![(0.0, 1.0)]);
    }
}
