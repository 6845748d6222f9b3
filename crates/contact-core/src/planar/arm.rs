//! The planar serial arm (the Model): link lengths, joint offsets and one surface polyline per link.
//!
//! Joint i sits at O_i and link i spans O_i → O_{i+1} along its frame's x axis, with
//!
//! ```text
//! θ_i = Σ_{j≤i} (q_j + q⁰_j),   O_1 = 0,   O_{i+1} = O_i + L_i (cos θ_i, sin θ_i)          (1.8)
//! ```
//!
//! so a point s of link k's frame is at p = O_k + R(θ_k) s. This is (1.1) with R(θ_k) the ordinary
//! counter-clockwise rotation: the printed (1.1) rotates the local coordinates by −θ_k, which contradicts the
//! Jacobian (1.7) the thesis derives from it; (1.7) and (1.8) are what everything here follows.
//!
//! The surface of link k is a polyline Ω_k (1.3) in the link frame. Each segment [s_i, s_{i+1}] (3.15) carries
//! its inward unit normal n_i (3.16), pointing into the link: the friction cone (1.9) is built around it, and
//! a force pushing on the surface has F·n_i > 0. For a closed polyline the interior is found from the sign of
//! its area, so either node order works (the thesis's "clockwise with R_{π/2}" gives the inward normal only
//! with its figures' y axis pointing down). An open polyline has no interior of its own: its nodes are taken
//! counter-clockwise around the link, the interior on the left of travel, n_i = R_{π/2}(s_{i+1} − s_i)/|·|.

use nalgebra::{Point2, Vector2};

/// The most segments one link's polyline may have: the thesis uses "up to 20"; the bound keeps the work of
/// one estimate bounded.
pub const MAX_SEGMENTS_PER_LINK: usize = 64;

/// A link's surface in its frame: nodes s_1 … s_m (1.3), closed (s_m joined back to s_1) or open.
#[derive(Clone, Debug, PartialEq)]
pub struct Polyline {
    nodes: Vec<Point2<f64>>,
    closed: bool,
}

impl Polyline {
    /// A closed polyline, the outline of the link (at least three nodes; the last is joined to the first).
    pub fn closed(nodes: Vec<Point2<f64>>) -> Self {
        Self {
            nodes,
            closed: true,
        }
    }

    /// An open polyline (at least two nodes), counter-clockwise around the link: its interior on the left.
    pub fn open(nodes: Vec<Point2<f64>>) -> Self {
        Self {
            nodes,
            closed: false,
        }
    }

    /// The nodes s_1 … s_m in the link frame \[m\], as given.
    pub fn nodes(&self) -> &[Point2<f64>] {
        &self.nodes
    }

    /// Whether s_m is joined back to s_1 (an outline with an interior).
    pub fn is_closed(&self) -> bool {
        self.closed
    }

    fn segment_count(&self) -> usize {
        match (self.closed, self.nodes.len()) {
            (_, 0) => 0,
            (true, m) => m,
            (false, m) => m - 1,
        }
    }

    fn segment_ends(&self, i: usize) -> (Point2<f64>, Point2<f64>) {
        (self.nodes[i], self.nodes[(i + 1) % self.nodes.len()])
    }

    /// Twice the signed area (positive counter-clockwise), of the closed outline.
    fn doubled_area(&self) -> f64 {
        (0..self.nodes.len())
            .map(|i| {
                let (a, b) = self.segment_ends(i);
                a.x * b.y - a.y * b.x
            })
            .sum()
    }
}

/// One segment [s_i, s_{i+1}] of a link's surface, in the link frame, with what every estimate reads of it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceSegment {
    /// s_i, link frame \[m\].
    pub start: Point2<f64>,
    /// s_{i+1}, link frame \[m\].
    pub end: Point2<f64>,
    /// The inward unit normal n_i (3.16).
    pub inward: Vector2<f64>,
}

/// Why a planar arm could not be built. Links, nodes and segments are numbered from 1.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanarArmError {
    /// No link length was given.
    #[error("a planar arm needs at least one link")]
    NoLinks,
    /// A link length L_i is not finite and positive.
    #[error("link {link}: length {value} is not a finite positive number")]
    LinkLength {
        /// The link, from 1.
        link: usize,
        /// The offending length \[m\].
        value: f64,
    },
    /// The joint offsets q⁰ are not one per joint.
    #[error("{got} joint offsets given for {expected} joints")]
    OffsetCount {
        /// The number of joints n.
        expected: usize,
        /// The number of offsets given.
        got: usize,
    },
    /// A joint offset q⁰_i is NaN or infinite.
    #[error("joint {joint}: offset {value} is not finite")]
    JointOffset {
        /// The joint, from 1.
        joint: usize,
        /// The offending offset \[rad\].
        value: f64,
    },
    /// The surface polylines are not one per link.
    #[error("{got} surface polylines given for {expected} links")]
    SurfaceCount {
        /// The number of links n.
        expected: usize,
        /// The number of polylines given.
        got: usize,
    },
    /// A polyline has fewer nodes than its kind needs (3 closed, 2 open).
    #[error("link {link}: a {kind} polyline needs at least {min} nodes, it has {got}")]
    TooFewNodes {
        /// The link, from 1.
        link: usize,
        /// `"closed"` or `"open"`.
        kind: &'static str,
        /// The least number of nodes of that kind.
        min: usize,
        /// The number of nodes given.
        got: usize,
    },
    /// A polyline has more than [`MAX_SEGMENTS_PER_LINK`] segments.
    #[error("link {link}: {segments} segments, at most {max} are supported")]
    TooManySegments {
        /// The link, from 1.
        link: usize,
        /// The polyline's number of segments.
        segments: usize,
        /// [`MAX_SEGMENTS_PER_LINK`].
        max: usize,
    },
    /// A node has a NaN or infinite coordinate.
    #[error("link {link}: node {node} is not finite: {value:?}")]
    NodeNotFinite {
        /// The link, from 1.
        link: usize,
        /// The node, from 1.
        node: usize,
        /// Its (x, y) in the link frame.
        value: [f64; 2],
    },
    /// Two consecutive nodes coincide.
    #[error("link {link}: segment {segment} has zero length (repeated node)")]
    ZeroLengthSegment {
        /// The link, from 1.
        link: usize,
        /// The segment, from 1.
        segment: usize,
    },
    /// A closed polyline's signed area is zero up to rounding: it has no interior to orient n_i by.
    #[error(
        "link {link}: the closed polyline encloses no area, so it has no inside for the normals"
    )]
    ZeroArea {
        /// The link, from 1.
        link: usize,
    },
}

/// A planar serial arm with revolute joints: immutable once built, shared by every estimator.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanarArm {
    lengths: Vec<f64>,
    offsets: Vec<f64>,
    surfaces: Vec<Polyline>,
    segments: Vec<Vec<SurfaceSegment>>,
}

impl PlanarArm {
    /// An arm of `link_lengths.len()` joints, link i of length L_i with surface `surfaces[i−1]` (its frame),
    /// and joint offsets q⁰ (zero when `None`).
    pub fn new(
        link_lengths: &[f64],
        surfaces: Vec<Polyline>,
        joint_offsets: Option<&[f64]>,
    ) -> Result<Self, PlanarArmError> {
        let n = link_lengths.len();
        if n == 0 {
            return Err(PlanarArmError::NoLinks);
        }
        for (i, &value) in link_lengths.iter().enumerate() {
            if !(value.is_finite() && value > 0.0) {
                return Err(PlanarArmError::LinkLength { link: i + 1, value });
            }
        }
        let offsets = match joint_offsets {
            None => vec![0.0; n],
            Some(offsets) if offsets.len() != n => {
                return Err(PlanarArmError::OffsetCount {
                    expected: n,
                    got: offsets.len(),
                });
            }
            Some(offsets) => offsets.to_vec(),
        };
        if let Some((i, &value)) = offsets.iter().enumerate().find(|(_, o)| !o.is_finite()) {
            return Err(PlanarArmError::JointOffset {
                joint: i + 1,
                value,
            });
        }
        if surfaces.len() != n {
            return Err(PlanarArmError::SurfaceCount {
                expected: n,
                got: surfaces.len(),
            });
        }
        let segments = surfaces
            .iter()
            .enumerate()
            .map(|(i, polyline)| link_segments(i + 1, polyline))
            .collect::<Result<_, _>>()?;
        Ok(Self {
            lengths: link_lengths.to_vec(),
            offsets,
            surfaces,
            segments,
        })
    }

    /// Number of joints n (= links).
    pub fn joint_count(&self) -> usize {
        self.lengths.len()
    }

    /// L_1 … L_n \[m\].
    pub fn link_lengths(&self) -> &[f64] {
        &self.lengths
    }

    /// The joint offsets q⁰_1 … q⁰_n of (1.8) \[rad\] (zeros unless given).
    pub fn joint_offsets(&self) -> &[f64] {
        &self.offsets
    }

    /// The surface of link `link` (1-based), as given.
    pub fn surface(&self, link: usize) -> Option<&Polyline> {
        self.surfaces.get(link.checked_sub(1)?)
    }

    /// The segments of link `link` (1-based) with their inward normals; empty for a link that does not exist.
    pub fn segments(&self, link: usize) -> &[SurfaceSegment] {
        link.checked_sub(1)
            .and_then(|i| self.segments.get(i))
            .map_or(&[], Vec::as_slice)
    }

    /// Total number of segments over all links.
    pub fn segment_count(&self) -> usize {
        self.segments.iter().map(Vec::len).sum()
    }

    /// Σ L_i: the arm's reach, the length scale of its tolerances.
    pub fn reach(&self) -> f64 {
        self.lengths.iter().sum()
    }

    /// The frames of links 1 … n at `q`, then the tip frame (origin O_{n+1}, link n's orientation), into
    /// `frames` (n + 1 entries; extra entries are left alone, missing ones not written). `q` must have n
    /// finite entries; a shorter `q` fills only the frames it determines.
    pub fn frames(&self, q: &[f64], frames: &mut [LinkFrame]) {
        if let Some(last_angle) = self.joint_frames(q, frames) {
            self.last_frames(last_angle, frames);
        }
    }

    /// [`Self::frames`] but for link n's orientation and the tip: the frames of links 1 … n − 1 and link
    /// n's origin O_n — every joint, all the link range reads — without link n's sin_cos. Returns θ_n for
    /// [`Self::last_frames`]; `None` when `q` or `frames` is too short for link n (the frames they determine
    /// are written whole).
    pub(crate) fn joint_frames(&self, q: &[f64], frames: &mut [LinkFrame]) -> Option<f64> {
        let mut theta = 0.0;
        let mut origin = Point2::origin();
        for (link, (((&qi, &offset), &length), slot)) in q
            .iter()
            .zip(&self.offsets)
            .zip(&self.lengths)
            .zip(frames.iter_mut())
            .enumerate()
        {
            theta += qi + offset;
            slot.origin = origin;
            if link + 1 == self.lengths.len() {
                return Some(theta);
            }
            (slot.sin, slot.cos) = theta.sin_cos();
            // R(θ) (L, 0), without R's products with 0 (which add only ±0 to a non-zero origin step).
            origin += Vector2::new(slot.cos * length, slot.sin * length);
        }
        None
    }

    /// Link n's orientation at θ_n = `last_angle` and the tip frame (origin O_{n+1}, link n's orientation),
    /// after [`Self::joint_frames`].
    pub(crate) fn last_frames(&self, last_angle: f64, frames: &mut [LinkFrame]) {
        let n = self.lengths.len();
        let (Some(&length), Some([last, rest @ ..])) = (
            self.lengths.last(),
            n.checked_sub(1).and_then(|i| frames.get_mut(i..)),
        ) else {
            return;
        };
        (last.sin, last.cos) = last_angle.sin_cos();
        let step = Vector2::new(last.cos * length, last.sin * length);
        if let Some(tip) = rest.first_mut() {
            *tip = LinkFrame {
                origin: last.origin + step,
                ..*last
            };
        }
    }
}

/// Where a link's frame is: its origin O_k (joint k) and orientation θ_k as (cos θ_k, sin θ_k).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkFrame {
    /// O_k, base frame \[m\].
    pub origin: Point2<f64>,
    /// cos θ_k.
    pub cos: f64,
    /// sin θ_k.
    pub sin: f64,
}

impl Default for LinkFrame {
    fn default() -> Self {
        Self {
            origin: Point2::origin(),
            cos: 1.0,
            sin: 0.0,
        }
    }
}

impl LinkFrame {
    /// R(θ) v.
    pub fn rotate(&self, v: &Vector2<f64>) -> Vector2<f64> {
        Vector2::new(
            self.cos * v.x - self.sin * v.y,
            self.sin * v.x + self.cos * v.y,
        )
    }

    /// R(θ)ᵀ v.
    pub fn unrotate(&self, v: &Vector2<f64>) -> Vector2<f64> {
        Vector2::new(
            self.cos * v.x + self.sin * v.y,
            -self.sin * v.x + self.cos * v.y,
        )
    }

    /// A point of the link frame in the base frame.
    pub fn to_world(&self, p: &Point2<f64>) -> Point2<f64> {
        self.origin + self.rotate(&p.coords)
    }

    /// A point of the base frame in the link frame.
    pub fn to_local(&self, p: &Point2<f64>) -> Point2<f64> {
        Point2::from(self.unrotate(&(p - self.origin)))
    }
}

fn link_segments(link: usize, polyline: &Polyline) -> Result<Vec<SurfaceSegment>, PlanarArmError> {
    let (kind, min) = if polyline.closed {
        ("closed", 3)
    } else {
        ("open", 2)
    };
    let got = polyline.nodes.len();
    if got < min {
        return Err(PlanarArmError::TooFewNodes {
            link,
            kind,
            min,
            got,
        });
    }
    let count = polyline.segment_count();
    if count > MAX_SEGMENTS_PER_LINK {
        return Err(PlanarArmError::TooManySegments {
            link,
            segments: count,
            max: MAX_SEGMENTS_PER_LINK,
        });
    }
    if let Some((i, p)) = polyline
        .nodes
        .iter()
        .enumerate()
        .find(|(_, p)| !(p.x.is_finite() && p.y.is_finite()))
    {
        return Err(PlanarArmError::NodeNotFinite {
            link,
            node: i + 1,
            value: [p.x, p.y],
        });
    }
    // Counter-clockwise (or open, by convention): the interior is on the left, R_{π/2} of the direction.
    let left_is_inside = !polyline.closed || {
        let area = polyline.doubled_area();
        // The area is compared with the squared size so a sliver that rounding could flip counts as none.
        let size = polyline
            .nodes
            .iter()
            .map(|p| p.coords.norm_squared())
            .fold(0.0, f64::max);
        if area.abs() <= 1e-12 * size {
            return Err(PlanarArmError::ZeroArea { link });
        }
        area > 0.0
    };
    (0..count)
        .map(|i| {
            let (start, end) = polyline.segment_ends(i);
            let direction = end - start;
            let length = direction.norm();
            if length == 0.0 {
                return Err(PlanarArmError::ZeroLengthSegment {
                    link,
                    segment: i + 1,
                });
            }
            let left = Vector2::new(-direction.y, direction.x) / length;
            Ok(SurfaceSegment {
                start,
                end,
                inward: if left_is_inside { left } else { -left },
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> Polyline {
        Polyline::closed(vec![
            Point2::new(0.0, -0.1),
            Point2::new(1.0, -0.1),
            Point2::new(1.0, 0.1),
            Point2::new(0.0, 0.1),
        ])
    }

    /// The normals point into the link whichever way a closed outline is listed.
    #[test]
    fn inward_normals_do_not_depend_on_node_order() {
        let mut reversed = square().nodes().to_vec();
        reversed.reverse();
        for polyline in [square(), Polyline::closed(reversed)] {
            let arm = PlanarArm::new(&[1.0], vec![polyline], None).unwrap();
            for s in arm.segments(1) {
                let midpoint = s.start + (s.end - s.start) / 2.0;
                let centre = Point2::new(0.5, 0.0);
                assert!(s.inward.dot(&(centre - midpoint)) > 0.0, "{s:?}");
            }
        }
    }

    #[test]
    fn frames_follow_1_8() {
        let arm = PlanarArm::new(&[1.0, 2.0], vec![square(), square()], Some(&[0.0, 0.5])).unwrap();
        let mut frames = [LinkFrame::default(); 3];
        arm.frames(&[0.3, -0.1], &mut frames);
        let (t1, t2): (f64, f64) = (0.3, 0.3 - 0.1 + 0.5);
        assert!((frames[1].origin - Point2::new(t1.cos(), t1.sin())).norm() < 1e-15);
        let tip = Point2::new(t1.cos() + 2.0 * t2.cos(), t1.sin() + 2.0 * t2.sin());
        assert!((frames[2].origin - tip).norm() < 1e-15);
        assert!((frames[2].cos - t2.cos()).abs() < 1e-15);
    }

    #[test]
    fn construction_errors_name_the_link() {
        let bad = Polyline::closed(vec![
            Point2::new(0.0, 0.0),
            Point2::new(f64::NAN, 0.0),
            Point2::new(0.0, 1.0),
        ]);
        assert!(matches!(
            PlanarArm::new(&[1.0, 1.0], vec![square(), bad], None),
            Err(PlanarArmError::NodeNotFinite {
                link: 2,
                node: 2,
                ..
            })
        ));
        let error = PlanarArm::new(
            &[1.0, 1.0],
            vec![
                square(),
                Polyline::closed(vec![
                    Point2::new(0.0, 0.0),
                    Point2::new(1.0, 0.0),
                    Point2::new(1.0, 0.0),
                    Point2::new(0.0, 1.0),
                ]),
            ],
            None,
        )
        .unwrap_err();
        assert_eq!(
            error,
            PlanarArmError::ZeroLengthSegment {
                link: 2,
                segment: 2
            }
        );
        assert_eq!(
            PlanarArm::new(&[1.0, -1.0], vec![square(), square()], None).unwrap_err(),
            PlanarArmError::LinkLength {
                link: 2,
                value: -1.0
            }
        );
        let line = Polyline::closed(vec![
            Point2::new(0.0, 0.0),
            Point2::new(1.0, 0.0),
            Point2::new(2.0, 0.0),
        ]);
        assert_eq!(
            PlanarArm::new(&[1.0], vec![line], None).unwrap_err(),
            PlanarArmError::ZeroArea { link: 1 }
        );
        assert_eq!(
            PlanarArm::new(&[1.0], vec![], None).unwrap_err(),
            PlanarArmError::SurfaceCount {
                expected: 1,
                got: 0
            }
        );
    }
}
