//! Where the unique action line of a rank-3 link meets its surface inside the friction cone (§3.2.2).
//!
//! For each segment [s_i, s_{i+1}] of Ω_k (3.15), in the link frame, with inward normal n_i (3.16):
//!
//! 1. the cone (3.22): |F_x n_y − F_y n_x| ≤ μ (F_x n_x + F_y n_y), with F·n > 0 so that F pushes into the
//!    link (1.9);
//! 2. the line p × F = c (3.8) separates the segment's ends (3.21): f(s_i) f(s_{i+1}) ≤ 0, f(p) = p × F − c;
//! 3. the point. The thesis intersects the two lines (3.17)–(3.20); here the same point is taken on the
//!    segment, p = s_i + t (s_{i+1} − s_i) with t = f(s_i)/(f(s_i) − f(s_{i+1})), which cannot leave it by
//!    rounding and needs no second determinant D_p.
//!
//! The side function is evaluated once per node, and the cone is tested only on the segments the line
//! crosses, the cheap check first as §3.2.2 advises. A line through a node is reported by both segments that
//! share it: both are the same point, and the set stays a superset of the truth.

use nalgebra::{Point2, Vector2};

use super::arm::{LinkFrame, SurfaceSegment};
use super::closed_form::{ActionLine, cross};

/// How far outside the friction cone (in units of |F|, ≈ radians) a force still counts as inside, so that a
/// contact exactly on the cone's edge is not lost to rounding.
pub(crate) const CONE_SLACK: f64 = 1e-9;

/// One piece of the solution set: a point (`start == end`, rank 3) or an interval of one segment (rank 2
/// or 1), in the base frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    /// The link, from 1.
    pub link: usize,
    /// The segment of that link's polyline, from 1.
    pub segment: usize,
    /// Start of the piece, base frame \[m\].
    pub start: Point2<f64>,
    /// End of the piece, base frame \[m\] (`start` for a point).
    pub end: Point2<f64>,
    /// rank(J^w_k) of the link hypothesis it belongs to: 3 for a point with the link's unique force, 2 for a
    /// piece of the pencil (3.28)–(3.30), 1 for pencils at every point (3.24).
    pub rank: u8,
}

impl Candidate {
    /// The point of the piece nearest to `p`.
    pub fn nearest_to(&self, p: &Point2<f64>) -> Point2<f64> {
        let d = self.end - self.start;
        let length2 = d.norm_squared();
        if length2 == 0.0 {
            return self.start;
        }
        let t = ((p - self.start).dot(&d) / length2).clamp(0.0, 1.0);
        self.start + t * d
    }

    /// The centre of the piece, (start + end)/2 (the point itself for rank 3).
    pub fn midpoint(&self) -> Point2<f64> {
        self.start + (self.end - self.start) / 2.0
    }
}

/// The friction cone's half-angle φ = atan μ, as μ and the rotations by ±φ its edges need.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Cone {
    pub mu: f64,
    pub cos: f64,
    pub sin: f64,
}

impl Cone {
    pub fn new(mu: f64) -> Self {
        let half_angle = mu.atan();
        Self {
            mu,
            cos: half_angle.cos(),
            sin: half_angle.sin(),
        }
    }

    /// The cone's edges around `inward`: b₁ = R(φ) n (counter-clockwise) and b₂ = R(−φ) n.
    pub fn edges(&self, n: &nalgebra::Vector2<f64>) -> [nalgebra::Vector2<f64>; 2] {
        let (c, s) = (self.cos, self.sin);
        [
            nalgebra::Vector2::new(c * n.x - s * n.y, s * n.x + c * n.y),
            nalgebra::Vector2::new(c * n.x + s * n.y, -s * n.x + c * n.y),
        ]
    }

    /// (3.22) for a segment of inward normal `n`, with `magnitude` = |F| (given, as one force is tested
    /// against every segment of a link).
    pub fn admits(
        &self,
        force: &nalgebra::Vector2<f64>,
        magnitude: f64,
        n: &nalgebra::Vector2<f64>,
    ) -> bool {
        let normal = force.dot(n);
        normal > 0.0 && cross(force, n).abs() <= self.mu * normal + CONE_SLACK * magnitude
    }
}

/// A candidate list that never grows past the capacity it was built with: the estimate allocates nothing.
#[derive(Clone, Debug)]
pub(crate) struct Candidates(Vec<Candidate>);

impl Candidates {
    pub fn with_capacity(capacity: usize) -> Self {
        Self(Vec::with_capacity(capacity))
    }

    /// Keeps `candidate` while there is room; the capacity is sized so there always is.
    pub fn push(&mut self, candidate: Candidate) {
        if self.0.len() < self.0.capacity() {
            self.0.push(candidate);
        }
    }

    pub fn clear(&mut self) {
        self.0.clear();
    }

    pub fn as_slice(&self) -> &[Candidate] {
        &self.0
    }
}

/// The application points (3.15)–(3.22) of `line` (base frame) on link `link` with surface `segments`.
pub(crate) fn line_points(
    link: usize,
    segments: &[SurfaceSegment],
    frame: &LinkFrame,
    line: &ActionLine,
    cone: &Cone,
    out: &mut Candidates,
) {
    let local = line.in_frame(frame);
    let magnitude = local.force.norm();
    // f at every node once: a node ends one segment and starts the next.
    let Some(first) = segments.first() else {
        return;
    };
    let mut start_side = local.side(&first.start);
    for (i, segment) in segments.iter().enumerate() {
        let b = local.side(&segment.end);
        let a = std::mem::replace(&mut start_side, b);
        // (3.21) before (3.22): a convex outline is crossed at two segments, so the cone is tested twice.
        if a * b > 0.0 || a == b || !cone.admits(&local.force, magnitude, &segment.inward) {
            continue;
        }
        let t = a / (a - b);
        let p = frame.to_world(&(segment.start + t * (segment.end - segment.start)));
        out.push(Candidate {
            link,
            segment: i + 1,
            start: p,
            end: p,
            rank: 3,
        });
    }
}

/// Where `line` misses a link's surface and by how much, as |F| times the distance (the torque change of
/// moving the line there with its force kept): the surface point nearest the line, on a segment the force
/// pushes into when there is one (F·n > 0, the cone relaxed to its half-plane, so that a line whose noisy
/// direction just leaves the cone keeps its crossing), else on any; 0 and the crossing for a line that
/// crosses one. Returns (the miss \[N·m\], the point in the base frame); `None` for a line without a finite
/// force. See `resolution` for what the near miss is used for.
pub(crate) fn line_miss(
    segments: &[SurfaceSegment],
    frame: &LinkFrame,
    line: &ActionLine,
) -> Option<(f64, Point2<f64>)> {
    let local = line.in_frame(frame);
    if !local.force.iter().all(|c| c.is_finite()) || local.force == Vector2::zeros() {
        return None;
    }
    let mut best: Option<(bool, f64, Point2<f64>)> = None;
    for segment in segments {
        let pushes = local.force.dot(&segment.inward) > 0.0;
        let (a, b) = (local.side(&segment.start), local.side(&segment.end));
        let (miss, point) = if a * b <= 0.0 && a != b {
            let t = a / (a - b);
            (0.0, segment.start + t * (segment.end - segment.start))
        } else if a.abs() <= b.abs() {
            // A segment the line does not cross is nearest to it at one of its ends.
            (a.abs(), segment.start)
        } else {
            (b.abs(), segment.end)
        };
        if best.is_none_or(|(ok, least, _)| (pushes, -miss) > (ok, -least)) {
            best = Some((pushes, miss, point));
        }
    }
    best.map(|(_, miss, point)| (miss, frame.to_world(&point)))
}
