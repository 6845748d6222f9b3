//! Queries against a link surface: the lines of action (hits, nearest and feasible points), plane slices and
//! nearest points, all by BVH or face-cluster traversal without heap allocation.

use nalgebra::{Point3, Vector3};

use super::{LineHit, LinkSurface, to_glam, to_point};
use crate::friction::in_friction_cone;
use parry3d_f64::math::Vector as GVec;
use parry3d_f64::partitioning::{BvhLeafCost, BvhNode, TraversalAction};
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::Triangle;

/// Slack of the barycentric inside test of [`LinkSurface::line_hits`]. Barycentric coordinates
/// are dimensionless, so this is relative to the face size. It is far above the rounding error
/// of a line crossing a shared edge, so neither face can reject such a line and no hit is lost
/// in the crack; the price is a possible duplicate hit, which callers dedup.
const BARY_TOL: f64 = 1e-10;

/// Distance from a face within which [`LinkSurface::walk_to_nearest`] takes a point as lying on it \[m\]:
/// rounding of a step within the face's plane, far below any mesh's feature.
const ON_FACE: f64 = 1e-9;

impl LinkSurface {
    /// All intersections of the infinite line `{origin + t · dir : t ∈ ℝ}` with the touchable
    /// faces: the candidate contact points of a force whose line of action this is.
    ///
    /// Calls `visit` once per hit, in no particular order, and returns the number of hits. BVH
    /// nodes whose box the line misses are pruned, so the cost follows the boxes along the line,
    /// not the face count, and nothing is heap-allocated (real-time safe: parry's traversal stack
    /// is inline for BVHs up to 32 levels deep; the shipped meshes reach 27).
    ///
    /// A line through a shared edge or vertex may be reported on each face sharing it (callers
    /// dedup by `t`), but is never lost between them. A line lying in a face's plane has no
    /// isolated intersection with it and is not reported on that face. A zero or non-finite
    /// line has no hits.
    pub fn line_hits(
        &self,
        origin: &Point3<f64>,
        dir: &Vector3<f64>,
        mut visit: impl FnMut(LineHit),
    ) -> usize {
        let Some(line) = Line::new(origin, dir, self.box_pad) else {
            return 0;
        };
        let mut hits = 0;
        self.mesh.bvh().traverse(|node: &BvhNode| {
            if !line.meets_box(node.mins(), node.maxs()) {
                return TraversalAction::Prune;
            }
            if let Some(hit) = node.leaf_data().and_then(|k| self.line_face_hit(&line, k)) {
                hits += 1;
                visit(hit);
            }
            TraversalAction::Continue
        });
        hits
    }

    /// The surface point nearest to the infinite line {origin + t·dir} among the faces `admit` accepts:
    /// `(face, point, distance)`, or `None` if no face is admitted or the line is degenerate. Distance 0
    /// means the line pierces the face there. Best-first BVH search (a node is visited only while the
    /// line–box lower bound beats the best face so far), no heap allocation. This is the no-intersection
    /// fallback of Fig. 4.12c: the feasible point closest to a noisy action line that misses the surface.
    pub fn closest_to_line(
        &self,
        origin: &Point3<f64>,
        dir: &Vector3<f64>,
        admit: impl Fn(usize) -> bool,
    ) -> Option<(usize, Point3<f64>, f64)> {
        let line = Line::new(origin, dir, self.box_pad)?;
        let (face, nearest) = self.mesh.bvh().find_best(
            f64::MAX,
            |node: &BvhNode, _| line.box_distance_bound(node.mins(), node.maxs()),
            |k, _| admit(k as usize).then(|| self.line_face_nearest(&line, k)),
        )?;
        Some((face as usize, to_point(nearest.point), nearest.distance))
    }

    /// [`LinkSurface::closest_to_line`] restricted to the faces whose friction cone of coefficient `mu`
    /// admits `force` (4.13): the feasible point nearest to the line. Searches only the normal-direction
    /// groups that can hold such faces (see `normal_bins`), so the cost scales with the feasible part of the
    /// surface rather than the whole mesh. No heap allocation.
    pub fn closest_feasible_to_line(
        &self,
        origin: &Point3<f64>,
        dir: &Vector3<f64>,
        force: &Vector3<f64>,
        mu: f64,
    ) -> Option<(usize, Point3<f64>, f64)> {
        let line = Line::new(origin, dir, self.box_pad)?;
        let f = force.try_normalize(0.0)?;
        let admit = |face: usize| in_friction_cone(&-self.normal(face), force, mu);
        let mut best: Option<(usize, Nearest)> = None;
        for bin in self.normal_bins.near(-f, mu.atan()) {
            let bound = best.as_ref().map_or(f64::MAX, |(_, b)| b.distance);
            let found = bin.bvh.find_best(
                bound,
                |node: &BvhNode, _| line.box_distance_bound(node.mins(), node.maxs()),
                |leaf, _| {
                    let face = bin.faces[leaf as usize];
                    admit(face as usize).then(|| self.line_face_nearest(&line, face))
                },
            );
            if let Some((leaf, nearest)) = found {
                best = Some((bin.faces[leaf as usize] as usize, nearest));
            }
        }
        best.map(|(face, nearest)| (face, to_point(nearest.point), nearest.distance))
    }

    /// The intersection of the plane {x : n·(x − point) = 0} with the touchable surface: `visit(face, a, b)`
    /// for every face the plane cuts, with the segment [a, b] where it does. Face clusters (a shallow BVH,
    /// see `face_clusters`) whose box the plane misses (|n·(c − point)| > Σ_i |n_i| h_i for box centre c and
    /// half size h) are pruned; nothing is allocated — parry's `intersection_with_plane` builds a new mesh and
    /// tests every face. Faces lying in the plane
    /// are skipped (no segment). Returns the number of segments.
    pub fn plane_slice(
        &self,
        point: &Point3<f64>,
        normal: &Vector3<f64>,
        visit: impl FnMut(usize, Point3<f64>, Point3<f64>),
    ) -> usize {
        self.slice(point, normal, |_, _| true, visit)
    }

    /// [`plane_slice`](Self::plane_slice) restricted to the cuts within `radius` of the line
    /// {`line_point` + t·`line_dir`} (a face may reach a little beyond): boxes farther from the line are
    /// pruned too. (Searching only the normal-direction groups that can face the force visited half the
    /// faces but cost more: 26 small traversals instead of one.)
    pub fn plane_slice_near_line(
        &self,
        point: &Point3<f64>,
        normal: &Vector3<f64>,
        line: (&Point3<f64>, &Vector3<f64>, f64),
        visit: impl FnMut(usize, Point3<f64>, Point3<f64>),
    ) -> usize {
        let (line_point, line_dir, radius) = line;
        let Some(line) = Line::new(line_point, line_dir, self.box_pad) else {
            return 0;
        };
        if radius.is_nan() {
            return 0;
        }
        // The box's bounding sphere against the line: one cross product per node, looser than
        // `box_distance_bound` but cheaper than the nodes it would prune.
        let near = |mins: GVec, maxs: GVec| {
            line.distance_to(0.5 * (mins + maxs))
                <= radius + 0.5 * (maxs - mins).length() + line.pad
        };
        self.slice(point, normal, near, visit)
    }

    /// The plane slice over the face clusters, pruning also the cluster boxes `keep_box` rejects.
    fn slice(
        &self,
        point: &Point3<f64>,
        normal: &Vector3<f64>,
        keep_box: impl Fn(GVec, GVec) -> bool,
        mut visit: impl FnMut(usize, Point3<f64>, Point3<f64>),
    ) -> usize {
        let (p0, n) = (to_glam(point), GVec::new(normal.x, normal.y, normal.z));
        if !(p0.is_finite() && n.is_finite()) || n.length_squared() == 0.0 {
            return 0;
        }
        let pad = self.box_pad * n.length();
        let cut = |mins: GVec, maxs: GVec| {
            let centre = 0.5 * (mins + maxs);
            let reach = (0.5 * (maxs - mins)).dot(n.abs()) + pad;
            n.dot(centre - p0).abs() <= reach && keep_box(mins, maxs)
        };
        let mut count = 0;
        let clusters = &self.clusters;
        for cluster in clusters.clusters.iter().filter(|c| cut(c.mins, c.maxs)) {
            let slots = cluster.start as usize..cluster.end as usize;
            let faces = clusters.triangles[slots.clone()]
                .iter()
                .zip(&clusters.faces[slots]);
            for (tri, &face) in faces {
                // Most faces of a cut cluster lie wholly on one side: reject them before the edge walk.
                let above = [tri.a, tri.b, tri.c].map(|v| n.dot(v - p0) > 0.0);
                if above[0] == above[1] && above[1] == above[2] {
                    continue;
                }
                if let Some((a, b)) = triangle_plane_segment(tri, p0, n) {
                    count += 1;
                    visit(face as usize, to_point(a), to_point(b));
                }
            }
        }
        count
    }

    /// Closest point on the touchable surface to `p`: `(face, point, distance)`, the projection
    /// `argmin_{r ∈ S} |r − p|` that maps an unconstrained estimate back onto the mesh
    /// constraint. Best-first BVH search, no heap allocation. For a non-finite `p` (or one so far
    /// away that distances overflow) the distance is NaN.
    pub fn closest_point(&self, p: &Point3<f64>) -> (usize, Point3<f64>, f64) {
        let q = to_glam(p);
        let best = self.mesh.bvh().project_point(q, f64::MAX, |k, _| {
            Some(self.mesh.triangle(k).project_local_point(q, false))
        });
        match best {
            Some((k, (distance, proj))) => (k as usize, to_point(proj.point), distance),
            None => (0, self.centroid(0), f64::NAN),
        }
    }

    /// The surface point nearest to `p` found by walking from `face` over faces that share an edge: each
    /// hop moves to the neighbour nearest to `p` while that is nearer than the current face. This is what a
    /// point that an iteration pushed just off its face needs — its new face is a neighbour or two away —
    /// at the cost of a few triangle projections instead of a descent of the BVH. After `WALK_HOPS` hops
    /// (a point far from where it started) it falls back to [`closest_point`](Self::closest_point). A
    /// point that lies on `face` (within [`ON_FACE`]) is its own nearest point, and no neighbour is tried:
    /// the tracker's steps move a point within its face's plane, and most stay inside the face.
    /// Returns `(face, point)`.
    ///
    /// # Panics
    /// If `face >= self.face_count()`.
    pub fn walk_to_nearest(&self, face: usize, p: &Point3<f64>) -> (usize, Point3<f64>) {
        const WALK_HOPS: usize = 8;
        let q = to_glam(p);
        let distance = |f: usize| {
            let projection = self.triangle(f).project_local_point(q, false);
            (projection.point.distance_squared(q), projection.point)
        };
        let (mut current, (mut best, mut nearest)) = (face, distance(face));
        if best <= ON_FACE * ON_FACE {
            return (current, to_point(nearest));
        }
        for _ in 0..WALK_HOPS {
            let step = self
                .neighbours(current)
                .iter()
                .map(|&f| (f as usize, distance(f as usize)))
                .min_by(|a, b| a.1.0.total_cmp(&b.1.0));
            match step {
                Some((next, (d, point))) if d < best => {
                    (current, best, nearest) = (next, d, point);
                }
                _ => return (current, to_point(nearest)),
            }
        }
        let (face, point, _) = self.closest_point(p);
        (face, point)
    }

    /// The point of `face` nearest to `p` (both in the link frame).
    ///
    /// # Panics
    /// If `face >= self.face_count()`.
    pub fn closest_point_on_face(&self, face: usize, p: &Point3<f64>) -> Point3<f64> {
        let projection = self.triangle(face).project_local_point(to_glam(p), false);
        to_point(projection.point)
    }

    /// Point of `face` nearest to the line: the piercing point if there is one, else the nearest point of
    /// the three edges (a convex polygon the line misses is nearest along its boundary).
    pub(super) fn line_face_nearest(&self, line: &Line, face: u32) -> Nearest {
        if let Some(hit) = self.line_face_hit(line, face) {
            return Nearest {
                distance: 0.0,
                point: to_glam(&hit.point),
            };
        }
        let tri = self.mesh.triangle(face);
        [(tri.a, tri.b), (tri.b, tri.c), (tri.c, tri.a)]
            .into_iter()
            .map(|(a, b)| line.nearest_on_segment(a, b))
            .min_by(|x, y| x.distance.total_cmp(&y.distance))
            .unwrap_or(Nearest {
                distance: f64::INFINITY,
                point: tri.a,
            })
    }

    /// Möller–Trumbore for a two-sided infinite line. The line origin is first moved to the foot
    /// of the perpendicular from `a`, so the barycentric arithmetic works on distances of the
    /// order of the face size and stays accurate for far-away origins.
    pub(super) fn line_face_hit(&self, line: &Line, face: u32) -> Option<LineHit> {
        let tri = self.mesh.triangle(face);
        let (e1, e2) = (tri.b - tri.a, tri.c - tri.a);
        let shift = (tri.a - line.origin).dot(line.dir) / line.dir_sq;
        let w = line.origin + line.dir * shift - tri.a;
        let p = line.dir.cross(e2);
        let det = e1.dot(p);
        if det == 0.0 {
            return None;
        }
        let u = w.dot(p) / det;
        let q = w.cross(e1);
        let v = line.dir.dot(q) / det;
        let inside = u >= -BARY_TOL && v >= -BARY_TOL && u + v <= 1.0 + BARY_TOL;
        inside.then(|| LineHit {
            face: face as usize,
            point: to_point(tri.a + e1 * u + e2 * v),
            t: shift + e2.dot(q) / det,
        })
    }
}

/// A line query with finite, non-zero direction.
pub(super) struct Line {
    origin: GVec,
    dir: GVec,
    dir_sq: f64,
    pad: f64,
}

impl Line {
    pub(super) fn new(origin: &Point3<f64>, dir: &Vector3<f64>, pad: f64) -> Option<Self> {
        let (origin, dir) = (to_glam(origin), GVec::new(dir.x, dir.y, dir.z));
        let dir_sq = dir.length_squared();
        (origin.is_finite() && dir.is_finite() && dir_sq > 0.0).then_some(Self {
            origin,
            dir,
            dir_sq,
            pad,
        })
    }

    /// Slab test of the whole line (`t ∈ ℝ`) against the box padded by `pad`.
    fn meets_box(&self, mins: GVec, maxs: GVec) -> bool {
        let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
        for axis in 0..3 {
            let (o, d) = (self.origin[axis], self.dir[axis]);
            let (min, max) = (mins[axis] - self.pad, maxs[axis] + self.pad);
            if d == 0.0 {
                if !(min <= o && o <= max) {
                    return false;
                }
            } else {
                let (t1, t2) = ((min - o) / d, (max - o) / d);
                lo = lo.max(t1.min(t2));
                hi = hi.min(t1.max(t2));
            }
        }
        lo <= hi
    }
}

/// Where the plane {x : n·(x − p0) = 0} cuts a triangle: the two points on the edges whose ends lie on
/// opposite sides (a vertex on the plane counts for the edges it ends). `None` if the triangle lies on one
/// side or in the plane.
pub(super) fn triangle_plane_segment(tri: &Triangle, p0: GVec, n: GVec) -> Option<(GVec, GVec)> {
    let v = [tri.a, tri.b, tri.c];
    let d = v.map(|x| n.dot(x - p0));
    let mut ends = [GVec::ZERO; 2];
    let mut found = 0;
    for i in 0..3 {
        let j = (i + 1) % 3;
        let crosses = (d[i] <= 0.0 && d[j] > 0.0) || (d[i] > 0.0 && d[j] <= 0.0);
        if crosses && found < 2 {
            let t = d[i] / (d[i] - d[j]);
            ends[found] = v[i] + (v[j] - v[i]) * t;
            found += 1;
        }
    }
    (found == 2).then_some((ends[0], ends[1]))
}

/// A surface point and its distance to a query line: the leaf cost of [`LinkSurface::closest_to_line`].
pub(super) struct Nearest {
    pub(super) distance: f64,
    point: GVec,
}

impl BvhLeafCost for Nearest {
    fn cost(&self) -> f64 {
        self.distance
    }
}

impl Line {
    fn distance_to(&self, p: GVec) -> f64 {
        (p - self.origin).cross(self.dir).length() / self.dir_sq.sqrt()
    }

    /// A lower bound of the Euclidean distance from the line to the box: the larger of the distance to the
    /// centre less half the diagonal (tight far away) and the Chebyshev (L∞) distance r* (tight close by),
    /// the least r for which the line meets the box grown by r along every axis. Along axis i the line is
    /// inside the grown slab for t ∈ [m_i − (h_i + r)/|d_i|, m_i + (h_i + r)/|d_i|] (m_i = (c_i − o_i)/d_i,
    /// c the centre, h the half size); the intervals of axes j and k overlap once
    /// r ≥ (m_j − m_k − h_j/|d_j| − h_k/|d_k|) / (1/|d_j| + 1/|d_k|). An axis the line is parallel to needs
    /// r ≥ |o_i − c_i| − h_i instead.
    fn box_distance_bound(&self, mins: GVec, maxs: GVec) -> f64 {
        let (centre, half) = (0.5 * (mins + maxs), 0.5 * (maxs - mins));
        let mut r = self.distance_to(centre) - half.length();
        let mut slabs = [(0.0, 0.0, 0.0); 3]; // (m, h/|d|, 1/|d|) of the axes the line crosses
        let mut crossing = 0;
        for i in 0..3 {
            let d = self.dir[i];
            if d == 0.0 {
                r = r.max((self.origin[i] - centre[i]).abs() - half[i]);
            } else {
                let inv = 1.0 / d.abs();
                slabs[crossing] = ((centre[i] - self.origin[i]) / d, half[i] * inv, inv);
                crossing += 1;
            }
        }
        for (j, &(mj, hj, ij)) in slabs[..crossing].iter().enumerate() {
            for &(mk, hk, ik) in slabs[..crossing].iter().skip(j + 1) {
                r = r.max(((mj - mk).abs() - hj - hk) / (ij + ik));
            }
        }
        r.max(0.0)
    }

    /// Nearest point of the segment [a, b] to the line. Minimising |w₀ + t·d − s·e|² over t and s ∈ [0, 1]
    /// gives s = (d·d e·w₀ − d·e d·w₀) / (d·d e·e − (d·e)²), clamped; both ends are tried as well, which
    /// also covers a segment parallel to the line.
    fn nearest_on_segment(&self, a: GVec, b: GVec) -> Nearest {
        let e = b - a;
        let w0 = self.origin - a;
        let (dd, de, ee) = (self.dir_sq, self.dir.dot(e), e.dot(e));
        let (dw, ew) = (self.dir.dot(w0), e.dot(w0));
        let denom = dd * ee - de * de;
        let interior = if denom > 0.0 {
            ((dd * ew - de * dw) / denom).clamp(0.0, 1.0)
        } else {
            0.0
        };
        [interior, 0.0, 1.0]
            .into_iter()
            .map(|s| {
                let point = a + e * s;
                Nearest {
                    distance: self.distance_to(point),
                    point,
                }
            })
            .min_by(|x, y| x.distance.total_cmp(&y.distance))
            .unwrap_or(Nearest {
                distance: f64::INFINITY,
                point: a,
            })
    }
}
