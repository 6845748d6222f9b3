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
//! The cone depends on the force's direction alone, so the segments it can admit are known before the line
//! is: [`ConeSectors`] splits the directions into sectors and keeps, per link and sector, the segments whose
//! cone reaches into the sector. Only those are tested, the cheap check (3.21) first as §3.2.2 advises, then
//! the cone exactly. A line through a node is reported by both segments that share it: both are the same
//! point, and the set stays a superset of the truth.

use nalgebra::{Point2, Vector2};

use super::arm::{LinkFrame, PlanarArm, SurfaceSegment};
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

/// The number of [`ConeSectors`]' direction sectors.
const DIRECTION_SECTORS: usize = 64;
/// How far past the cone's half-angle \[rad\] a sector still takes a segment: the slack of [`Cone::admits`]
/// and the rounding of the pseudo-angle, a thousand times over, so that no segment the cone admits is lost.
const SECTOR_MARGIN: f64 = 1e-6;

/// The segments whose cone (3.22) a force can be inside, by the force's direction: for each link and each
/// of [`DIRECTION_SECTORS`] sectors of directions, a bit per segment (at most [`MAX_SEGMENTS_PER_LINK`] = 64)
/// set when the segment's inward normal n is within atan μ of some direction of the sector. A force of
/// the sector is then admitted by no other segment, and the line's crossings (3.21) need only these.
///
/// The sectors are equal steps of the pseudo-angle of d = (x, y) ≠ 0, the quadrant q of d plus
/// y/(x + y) of d turned back by q·π/2 into the first quadrant: monotone in the angle, in [0, 4), one
/// division.
///
/// [`MAX_SEGMENTS_PER_LINK`]: super::arm::MAX_SEGMENTS_PER_LINK
#[derive(Clone, Debug)]
pub(crate) struct ConeSectors {
    masks: Vec<[u64; DIRECTION_SECTORS]>,
}

impl ConeSectors {
    pub fn new(arm: &PlanarArm, cone: &Cone) -> Self {
        let half_angle = cone.mu.atan() + SECTOR_MARGIN;
        let masks = (1..=arm.joint_count())
            .map(|link| {
                std::array::from_fn(|sector| {
                    let step = 4.0 / DIRECTION_SECTORS as f64;
                    let from = angle_of_pseudo(sector as f64 * step);
                    let width = angle_of_pseudo((sector + 1) as f64 * step) - from;
                    arm.segments(link)
                        .iter()
                        .enumerate()
                        .filter(|(_, segment)| {
                            let normal = segment.inward.y.atan2(segment.inward.x);
                            angle_to_arc(normal, from, width) <= half_angle
                        })
                        .fold(0, |mask, (i, _)| mask | 1 << i)
                })
            })
            .collect();
        Self { masks }
    }

    /// The segments of link `link` (from 1) a force `direction` (its frame) can push into inside the cone,
    /// as bits; none for a zero or non-finite direction, which no cone admits.
    pub fn admitting(&self, link: usize, direction: &Vector2<f64>) -> u64 {
        let Some(masks) = link.checked_sub(1).and_then(|i| self.masks.get(i)) else {
            return 0;
        };
        let (x, y) = (direction.x, direction.y);
        let (quadrant, u, v) = match (x >= 0.0, y >= 0.0) {
            (true, true) => (0.0, x, y),
            (false, true) => (1.0, y, -x),
            (false, false) => (2.0, -x, -y),
            (true, false) => (3.0, -y, x),
        };
        let pseudo = quadrant + v / (u + v);
        if !pseudo.is_finite() {
            return 0;
        }
        // 4 − ε can round to 4: the last sector holds it. The sector's index is in [0, 64], which a byte
        // holds, and a float converts to a byte in fewer instructions than to a usize.
        let sector = (pseudo * (DIRECTION_SECTORS as f64 / 4.0)) as u8;
        masks[usize::from(sector).min(DIRECTION_SECTORS - 1)]
    }
}

/// The angle \[rad\] of the direction of pseudo-angle `pseudo` (see [`ConeSectors`]).
fn angle_of_pseudo(pseudo: f64) -> f64 {
    let quadrant = pseudo.floor();
    let r = pseudo - quadrant;
    quadrant * std::f64::consts::FRAC_PI_2 + r.atan2(1.0 - r)
}

/// The angular distance \[rad\] from `angle` to the arc from `from` counter-clockwise over `width`.
fn angle_to_arc(angle: f64, from: f64, width: f64) -> f64 {
    use std::f64::consts::TAU;
    let past = (angle - from).rem_euclid(TAU);
    if past <= width {
        0.0
    } else {
        (past - width).min(TAU - past)
    }
}

/// The application points (3.15)–(3.22) of `line` (base frame) on link `link` with surface `segments`,
/// `sectors` the estimator's [`ConeSectors`].
pub(crate) fn line_points(
    link: usize,
    segments: &[SurfaceSegment],
    frame: &LinkFrame,
    line: &ActionLine,
    cone: &Cone,
    sectors: &ConeSectors,
    out: &mut Candidates,
) {
    let local = line.in_frame(frame);
    let magnitude = local.force.norm();
    let mut admitting = sectors.admitting(link, &local.force);
    while admitting != 0 {
        let i = admitting.trailing_zeros() as usize;
        admitting &= admitting - 1;
        let Some(segment) = segments.get(i) else {
            break;
        };
        let (a, b) = (local.side(&segment.start), local.side(&segment.end));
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
    // The line's side at every node once: a node ends one segment and starts the next.
    let mut start = local.side(&segments.first()?.start);
    for segment in segments {
        let pushes = local.force.dot(&segment.inward) > 0.0;
        let b = local.side(&segment.end);
        let a = std::mem::replace(&mut start, b);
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Every segment whose cone admits a direction is among the sector's, over a fine sweep of directions
    /// (the sectors' edges included) and cones from none to nearly the half-plane.
    #[test]
    fn cone_sectors_hold_every_admitting_segment() {
        let arm = PlanarArm::iiwa().unwrap();
        for mu in [0.0, 0.5, 1.0, 1e3] {
            let cone = Cone::new(mu);
            let sectors = ConeSectors::new(&arm, &cone);
            let (mut admitted, mut tested) = (0, 0);
            for link in 1..=arm.joint_count() {
                for step in 0..20_000 {
                    let angle = step as f64 * std::f64::consts::TAU / 20_000.0;
                    let direction = Vector2::new(angle.cos(), angle.sin());
                    let mask = sectors.admitting(link, &direction);
                    for (i, segment) in arm.segments(link).iter().enumerate() {
                        if cone.admits(&direction, 1.0, &segment.inward) {
                            assert!(
                                mask & 1 << i != 0,
                                "μ {mu} link {link} angle {angle} segment {i}"
                            );
                            admitted += 1;
                        }
                        tested += (mask >> i) & 1;
                    }
                }
            }
            // At the thesis's μ the sectors are tight: fewer than twice the segments the cone admits.
            assert!(mu != 0.5 || tested < 2 * admitted, "{tested} {admitted}");
        }
        let sectors = ConeSectors::new(&arm, &Cone::new(0.5));
        assert_eq!(sectors.admitting(1, &Vector2::zeros()), 0);
        assert_eq!(sectors.admitting(1, &Vector2::new(f64::NAN, 1.0)), 0);
        assert_eq!(sectors.admitting(0, &Vector2::x()), 0);
    }
}
