//! The touchable surface of one robot link.
//!
//! A contact point `r` on link `i` is constrained to the link surface `S_i`, a triangle mesh in
//! the link frame (mesh surface constraint, thesis eq. (1.14)–(1.16)):
//!
//! ```text
//! r ∈ S_i = ⋃_k T_k,   T_k = { a_k + u (b_k − a_k) + v (c_k − a_k) : u ≥ 0, v ≥ 0, u + v ≤ 1 }.
//! ```
//!
//! The joint torques of a single point contact fix the force `F` only up to its line of action
//! `{ r₀ + t F }`, so the estimator needs all points where that line meets `S_i`
//! ([`LinkSurface::line_hits`]), the projection of an estimate back onto `S_i`
//! ([`LinkSurface::closest_point`]) and area-uniform draws from `S_i` ([`LinkSurface::sample`]).
//! The normals are outward because a pushing contact satisfies `F · n < 0`: the sign is what
//! separates the physical entry point from the exit point on the same line.
//!
//! Visual meshes are not clean boundaries. CAD exports carry internal walls and stacked shells
//! whose faces no external object can reach; keeping them would put contact candidates inside
//! the body. They are removed once, at build time, by a visibility test
//! (see [`SurfaceOptions::visibility_rays`]), so every query below sees touchable faces only.

use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Point3, Vector3};

use super::face_adjacency::FaceAdjacency;
use super::face_clusters::FaceClusters;
use super::normal_bins::NormalBins;
use super::seed_faces::seed_faces;
use crate::friction::in_friction_cone;
use parry3d_f64::math::Vector as GVec;
use parry3d_f64::partitioning::{BvhLeafCost, BvhNode, TraversalAction};
use parry3d_f64::query::{PointQuery, Ray, RayCast};
use parry3d_f64::shape::{TriMesh, Triangle};

/// Slack of the barycentric inside test of [`LinkSurface::line_hits`]. Barycentric coordinates
/// are dimensionless, so this is relative to the face size. It is far above the rounding error
/// of a line crossing a shared edge, so neither face can reject such a line and no hit is lost
/// in the crack; the price is a possible duplicate hit, which callers dedup.
const BARY_TOL: f64 = 1e-10;

/// Padding of BVH boxes in line queries, relative to the mesh bounding-box diagonal. It must
/// exceed `BARY_TOL` times the largest face so that pruning never drops a hit the face test
/// would accept.
const BOX_PAD_REL: f64 = 1e-9;

/// Height above the face of a visibility-ray origin, relative to the bounding-box diagonal:
/// large enough to clear the face itself under rounding, small against any real gap.
const RAY_OFFSET_REL: f64 = 1e-6;

/// A face is degenerate when `|(b − a) × (c − a)| ≤ DEGENERATE_SIN · ℓ²` with `ℓ` its longest
/// edge: its largest angle has a sine at rounding level, so it has no usable normal.
const DEGENERATE_SIN: f64 = 1e-12;

/// Faces whose longest edge exceeds this fraction of the bounding-box diagonal are also probed
/// from points near their vertices: a large face may be covered at its centre and open at a
/// corner.
const BIG_FACE_REL: f64 = 0.02;

/// Face count limit: every vertex and face index must fit the `u32` indices of [`TriMesh`],
/// and an unwelded soup has three vertices per face.
const MAX_FACES: usize = (u32::MAX / 3) as usize;

/// Options for building a link surface.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SurfaceOptions {
    /// Number of directions per probe point in the internal-face test.
    ///
    /// A face is touchable iff from some probe point just outside it (the centroid, and for big
    /// faces also points toward the vertices) at least one of these directions escapes the mesh
    /// without hitting a face: the outward normal, then `visibility_rays − 1` Fibonacci
    /// directions spread evenly in projected solid angle `cos θ dω`, i.e. evenly over the
    /// straight lines through the face. A face is therefore dropped when the lines through it
    /// that reach the outside make up less than about `1/visibility_rays` of all of them (a
    /// closed cavity, a sub-millimetre slit); raising the count converges to "any line of sight
    /// at all". `0` disables the test and keeps every non-degenerate face.
    pub visibility_rays: usize,
}

impl Default for SurfaceOptions {
    fn default() -> Self {
        Self {
            visibility_rays: 32,
        }
    }
}

/// Where a mesh came from, for error messages.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum MeshInput {
    /// Triangles given to [`LinkSurface::from_triangles`].
    Triangles,
    /// A mesh file given to [`LinkSurface::load`].
    File(PathBuf),
}

impl fmt::Display for MeshInput {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Triangles => f.write_str("triangle input"),
            Self::File(path) => write!(f, "mesh file `{}`", path.display()),
        }
    }
}

/// Why a mesh could not become a surface.
#[derive(Debug, thiserror::Error)]
pub enum SurfaceError {
    /// The file could not be read.
    #[error("cannot read mesh file `{}`: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The file was read but is not a valid STL, OBJ or DAE mesh.
    #[error("cannot parse mesh file `{}`: {message}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// The mesh has no triangles.
    #[error("{mesh} has no triangles")]
    Empty {
        /// The mesh.
        mesh: MeshInput,
    },
    /// A vertex coordinate is NaN or infinite (after the origin and scale were applied).
    #[error("{mesh}: vertex {vertex} is not finite: {value:?}")]
    NonFinite {
        /// The mesh.
        mesh: MeshInput,
        /// Index of the vertex.
        vertex: usize,
        /// Its coordinates.
        value: [f64; 3],
    },
    /// A face refers to a vertex that does not exist.
    #[error(
        "{mesh}: face {face} refers to vertex {index}, but there are only {vertex_count} vertices"
    )]
    IndexOutOfRange {
        /// The mesh.
        mesh: MeshInput,
        /// Index of the face.
        face: usize,
        /// The bad vertex index.
        index: u32,
        /// Number of vertices the index had to stay below.
        vertex_count: usize,
    },
    /// Every face has zero area.
    #[error("{mesh}: all {faces} faces have zero area")]
    AllDegenerate {
        /// The mesh.
        mesh: MeshInput,
        /// Number of faces.
        faces: usize,
    },
    /// No face can be reached from outside the mesh.
    #[error("{mesh}: none of its {faces} faces can be reached from outside")]
    NoTouchableFaces {
        /// The mesh.
        mesh: MeshInput,
        /// Number of non-degenerate faces tested.
        faces: usize,
    },
    /// The mesh is too large for 32-bit indices.
    #[error("{mesh}: {count} {what} exceed the 32-bit index range")]
    TooLarge {
        /// The mesh.
        mesh: MeshInput,
        /// What overflowed: "faces" or "vertices".
        what: &'static str,
        /// How many there are.
        count: usize,
    },
}

/// One intersection of a line with the touchable surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineHit {
    /// Touchable face hit.
    pub face: usize,
    /// Intersection point, on the face plane.
    pub point: Point3<f64>,
    /// Line parameter: `point ≈ origin + t · dir`, in units of the given `dir` (not normalised).
    pub t: f64,
}

/// Touchable triangle surface of one link, in the link frame, with a BVH for queries.
///
/// Immutable after build. Face indices `0..face_count()` refer to touchable faces only.
#[derive(Clone)]
pub struct LinkSurface {
    mesh: TriMesh,
    normals: Vec<Vector3<f64>>,
    /// Face centroids, kept because every membership test of the thick set reads one.
    centroids: Vec<Point3<f64>>,
    areas: Vec<f64>,
    /// `cumulative_area[k] = Σ_{j ≤ k} area(j)`: inverse-CDF table for [`LinkSurface::sample`].
    cumulative_area: Vec<f64>,
    source_faces: Vec<usize>,
    excluded: usize,
    degenerate: usize,
    bounds: (Point3<f64>, Point3<f64>),
    box_pad: f64,
    normal_bins: NormalBins,
    clusters: FaceClusters,
    adjacency: FaceAdjacency,
    /// Faces spread evenly over the surface (see `seed_faces`).
    seeds: Vec<u32>,
}

impl fmt::Debug for LinkSurface {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("LinkSurface")
            .field("faces", &self.face_count())
            .field("excluded", &self.excluded)
            .field("degenerate", &self.degenerate)
            .field("area", &self.total_area())
            .field("aabb", &self.bounds)
            .finish_non_exhaustive()
    }
}

impl LinkSurface {
    /// Load a mesh file (STL/OBJ/DAE by extension, via mesh-loader, all sub-meshes merged), apply
    /// `origin` (the URDF `<visual><origin>`, mesh frame → link frame) and `scale` (URDF
    /// `<mesh scale>`), then build.
    ///
    /// A vertex `p` of the file becomes `origin · (scale ⊙ p)`. A scale with an odd number of
    /// negative factors mirrors the mesh and would turn the winding inside out, so the winding
    /// is reversed to keep the normals outward.
    pub fn load(
        path: &Path,
        origin: &Isometry3<f64>,
        scale: Vector3<f64>,
        opts: &SurfaceOptions,
    ) -> Result<Self, SurfaceError> {
        Self::load_parts([(path, origin, scale)], opts)
    }

    /// Load several mesh files, each with its own `origin` and `scale` as in [`LinkSurface::load`], into one
    /// surface: the meshes of every URDF link rigidly attached to one moving body (fixed joints folded).
    /// Visibility is decided on the union, so a part hidden inside another is excluded too.
    pub fn load_parts<'a>(
        parts: impl IntoIterator<Item = (&'a Path, &'a Isometry3<f64>, Vector3<f64>)>,
        opts: &SurfaceOptions,
    ) -> Result<Self, SurfaceError> {
        let mut vertices: Vec<Point3<f64>> = Vec::new();
        let mut faces: Vec<[u32; 3]> = Vec::new();
        let mut first: Option<MeshInput> = None;
        for (path, origin, scale) in parts {
            let bytes = std::fs::read(path).map_err(|source| SurfaceError::Io {
                path: path.to_path_buf(),
                source,
            })?;
            let scene = parse_mesh_file(&bytes, path)?;
            let mesh = MeshInput::File(path.to_path_buf());
            let RawMesh {
                vertices: part_vertices,
                faces: mut part_faces,
            } = merge_sub_meshes(&scene.meshes, &mesh)?;
            if scale.x * scale.y * scale.z < 0.0 {
                part_faces.iter_mut().for_each(|f| f.swap(1, 2));
            }
            let offset = u32::try_from(vertices.len()).map_err(|_| SurfaceError::TooLarge {
                mesh: mesh.clone(),
                what: "vertices",
                count: vertices.len(),
            })?;
            vertices.extend(
                part_vertices
                    .iter()
                    .map(|v| origin.transform_point(&Point3::from(v.coords.component_mul(&scale)))),
            );
            faces.extend(part_faces.iter().map(|f| f.map(|i| i + offset)));
            first.get_or_insert(mesh);
        }
        let mesh = first.ok_or(SurfaceError::Empty {
            mesh: MeshInput::Triangles,
        })?;
        Self::build(&vertices, &faces, opts, mesh)
    }

    /// Build from raw triangles in the link frame (used by [`LinkSurface::load`] and by tests).
    ///
    /// Faces must be wound counter-clockwise seen from outside. Zero-area faces are dropped and
    /// counted; faces that the visibility test finds unreachable are excluded and counted.
    pub fn from_triangles(
        vertices: &[Point3<f64>],
        faces: &[[u32; 3]],
        opts: &SurfaceOptions,
    ) -> Result<Self, SurfaceError> {
        Self::build(vertices, faces, opts, MeshInput::Triangles)
    }

    fn build(
        vertices: &[Point3<f64>],
        faces: &[[u32; 3]],
        opts: &SurfaceOptions,
        mesh: MeshInput,
    ) -> Result<Self, SurfaceError> {
        validate(vertices, faces, &mesh)?;
        let positions: Vec<GVec> = vertices.iter().map(to_glam).collect();
        let solid: Vec<usize> = (0..faces.len())
            .filter(|&k| !is_degenerate(&positions, faces[k]))
            .collect();
        if solid.is_empty() {
            return Err(SurfaceError::AllDegenerate {
                mesh,
                faces: faces.len(),
            });
        }
        let (positions, solid_faces) = weld(&positions, faces, solid.iter().copied());
        let touchable: Vec<usize> = touchable_faces(&positions, &solid_faces, opts.visibility_rays)
            .into_iter()
            .enumerate()
            .filter_map(|(k, keep)| keep.then_some(k))
            .collect();
        let (positions, kept_faces) = weld(&positions, &solid_faces, touchable.iter().copied());
        let trimesh =
            TriMesh::new(positions, kept_faces).map_err(|_| SurfaceError::NoTouchableFaces {
                mesh,
                faces: solid.len(),
            })?;
        Ok(Self::from_trimesh(
            trimesh,
            touchable.iter().map(|&k| solid[k]).collect(),
            solid.len() - touchable.len(),
            faces.len() - solid.len(),
        ))
    }

    fn from_trimesh(
        mesh: TriMesh,
        source_faces: Vec<usize>,
        excluded: usize,
        degenerate: usize,
    ) -> Self {
        let (normals, areas): (Vec<_>, Vec<_>) = mesh
            .triangles()
            .map(|tri| {
                let n = (tri.b - tri.a).cross(tri.c - tri.a);
                let len = n.length();
                (to_vector(n / len), 0.5 * len)
            })
            .unzip();
        let cumulative_area = areas
            .iter()
            .scan(0.0, |sum, a| {
                *sum += a;
                Some(*sum)
            })
            .collect();
        let aabb = mesh.local_aabb();
        let box_pad = BOX_PAD_REL * (aabb.maxs - aabb.mins).length();
        let normal_bins = NormalBins::build(&mesh, &normals);
        let clusters = FaceClusters::build(&mesh);
        let adjacency = FaceAdjacency::build(mesh.indices());
        let centroids: Vec<GVec> = mesh.triangles().map(|t| (t.a + t.b + t.c) / 3.0).collect();
        let seeds = seed_faces(&centroids);
        Self {
            centroids: centroids.into_iter().map(to_point).collect(),
            normal_bins,
            clusters,
            adjacency,
            seeds,
            bounds: (to_point(aabb.mins), to_point(aabb.maxs)),
            mesh,
            normals,
            areas,
            cumulative_area,
            source_faces,
            excluded,
            degenerate,
            box_pad,
        }
    }

    /// Number of touchable faces kept.
    pub fn face_count(&self) -> usize {
        self.areas.len()
    }

    /// Number of faces excluded at build time as internal (unreachable from outside).
    pub fn excluded_face_count(&self) -> usize {
        self.excluded
    }

    /// Number of zero-area faces dropped at build time.
    pub fn degenerate_face_count(&self) -> usize {
        self.degenerate
    }

    /// Index of `face` in the input triangle list (for `load`: in the merged sub-meshes of the
    /// file), to relate a touchable face back to the source mesh.
    ///
    /// # Panics
    /// If `face >= self.face_count()`.
    pub fn source_face(&self, face: usize) -> usize {
        self.source_faces[face]
    }

    /// Total area of the touchable faces.
    pub fn total_area(&self) -> f64 {
        self.cumulative_area.last().copied().unwrap_or(0.0)
    }

    /// Vertices `[a, b, c]` of `face`, counter-clockwise seen from outside.
    ///
    /// # Panics
    /// If `face >= self.face_count()` (also for [`normal`](Self::normal), [`area`](Self::area)
    /// and [`centroid`](Self::centroid)).
    pub fn vertices(&self, face: usize) -> [Point3<f64>; 3] {
        let tri = self.triangle(face);
        [to_point(tri.a), to_point(tri.b), to_point(tri.c)]
    }

    /// Outward unit normal `(b − a) × (c − a) / |(b − a) × (c − a)|` of `face`.
    pub fn normal(&self, face: usize) -> Vector3<f64> {
        self.normals[face]
    }

    /// Area of `face`.
    pub fn area(&self, face: usize) -> f64 {
        self.areas[face]
    }

    /// Centroid `(a + b + c) / 3` of `face`.
    pub fn centroid(&self, face: usize) -> Point3<f64> {
        self.centroids[face]
    }

    /// The faces sharing an edge with `face` (none for an index out of range).
    pub fn neighbours(&self, face: usize) -> &[u32] {
        self.adjacency.neighbours(face)
    }

    /// A fixed number of faces spread evenly over the surface, whatever its face count: starting points of
    /// a global search for the best contact point.
    pub fn seed_faces(&self) -> &[u32] {
        &self.seeds
    }

    /// Axis-aligned bounds `(min, max)` of the touchable faces.
    pub fn aabb(&self) -> (Point3<f64>, Point3<f64>) {
        self.bounds
    }

    /// Area-weighted uniform sample on the touchable surface from three uniforms in `[0, 1)`:
    /// returns `(face, point)`.
    ///
    /// `u[0]` picks the face by inverting the cumulative area (so `P(face k) = A_k / A`);
    /// `u[1], u[2]` place the point with `√u₁`-warped barycentrics, `p = (1 − √u₁) a +
    /// √u₁ (1 − u₂) b + √u₁ u₂ c`, which has constant density over the triangle. Together the
    /// density is `1 / A` on `S`, the uninformed prior over contact locations. Inputs outside
    /// `[0, 1)` are clamped; NaN inputs give a NaN point.
    pub fn sample(&self, u: [f64; 3]) -> (usize, Point3<f64>) {
        let target = u[0].clamp(0.0, 1.0) * self.total_area();
        let face = self
            .cumulative_area
            .partition_point(|&c| c <= target)
            .min(self.face_count() - 1);
        let tri = self.triangle(face);
        let r = u[1].clamp(0.0, 1.0).sqrt();
        let s = u[2].clamp(0.0, 1.0);
        let p = tri.a * (1.0 - r) + tri.b * (r * (1.0 - s)) + tri.c * (r * s);
        (face, to_point(p))
    }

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
    /// (a point far from where it started) it falls back to [`closest_point`](Self::closest_point).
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

    /// The parry mesh of the touchable faces (triangle `k` is face `k`), for other queries.
    pub fn trimesh(&self) -> &TriMesh {
        &self.mesh
    }

    fn triangle(&self, face: usize) -> Triangle {
        assert!(face < self.face_count(), "face {face} out of range");
        self.mesh.triangle(face as u32)
    }

    /// Point of `face` nearest to the line: the piercing point if there is one, else the nearest point of
    /// the three edges (a convex polygon the line misses is nearest along its boundary).
    fn line_face_nearest(&self, line: &Line, face: u32) -> Nearest {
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
    fn line_face_hit(&self, line: &Line, face: u32) -> Option<LineHit> {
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
struct Line {
    origin: GVec,
    dir: GVec,
    dir_sq: f64,
    pad: f64,
}

impl Line {
    fn new(origin: &Point3<f64>, dir: &Vector3<f64>, pad: f64) -> Option<Self> {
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
fn triangle_plane_segment(tri: &Triangle, p0: GVec, n: GVec) -> Option<(GVec, GVec)> {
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
struct Nearest {
    distance: f64,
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

/// Reject what cannot be a mesh before any geometry runs on it.
fn validate(
    vertices: &[Point3<f64>],
    faces: &[[u32; 3]],
    mesh: &MeshInput,
) -> Result<(), SurfaceError> {
    if faces.is_empty() {
        return Err(SurfaceError::Empty { mesh: mesh.clone() });
    }
    if faces.len() > MAX_FACES {
        return Err(SurfaceError::TooLarge {
            mesh: mesh.clone(),
            what: "faces",
            count: faces.len(),
        });
    }
    let bad_index = faces.iter().enumerate().find_map(|(face, f)| {
        let index = *f.iter().find(|&&i| i as usize >= vertices.len())?;
        Some((face, index))
    });
    if let Some((face, index)) = bad_index {
        return Err(SurfaceError::IndexOutOfRange {
            mesh: mesh.clone(),
            face,
            index,
            vertex_count: vertices.len(),
        });
    }
    match vertices
        .iter()
        .position(|v| !v.coords.iter().all(|c| c.is_finite()))
    {
        Some(vertex) => Err(SurfaceError::NonFinite {
            mesh: mesh.clone(),
            vertex,
            value: vertices[vertex].coords.into(),
        }),
        None => Ok(()),
    }
}

/// Parse a mesh file with mesh-loader, turning its panics into parse errors.
///
/// Its COLLADA reader indexes without bounds checks (`<p>0 1 7</p>` over three positions panics
/// inside it), and a malformed file must not take the caller down, so the parser runs under
/// `catch_unwind`. This cannot help in a binary built with `panic = "abort"`.
fn parse_mesh_file(bytes: &[u8], path: &Path) -> Result<mesh_loader::Scene, SurfaceError> {
    let parsed =
        std::panic::catch_unwind(|| mesh_loader::Loader::default().load_from_slice(bytes, path));
    let message = match parsed {
        Ok(Ok(scene)) => return Ok(scene),
        Ok(Err(err)) => err.to_string(),
        Err(payload) => {
            let detail = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_default();
            format!("the mesh parser failed on malformed data ({detail})")
        }
    };
    Err(SurfaceError::Parse {
        path: path.to_path_buf(),
        message,
    })
}

/// Triangles of a mesh file, merged and still in the mesh frame.
struct RawMesh {
    vertices: Vec<Point3<f64>>,
    faces: Vec<[u32; 3]>,
}

/// Concatenate the sub-meshes of a scene into one vertex and face list.
///
/// Done here rather than with `mesh_loader::Mesh::merge`, which offsets each sub-mesh by its last
/// face's last index instead of its vertex count. Indices are checked per sub-mesh, before
/// offsetting, so a bad index cannot silently land in a neighbouring sub-mesh.
fn merge_sub_meshes(
    meshes: &[mesh_loader::Mesh],
    source: &MeshInput,
) -> Result<RawMesh, SurfaceError> {
    let mut raw = RawMesh {
        vertices: Vec::with_capacity(meshes.iter().map(|m| m.vertices.len()).sum()),
        faces: Vec::with_capacity(meshes.iter().map(|m| m.faces.len()).sum()),
    };
    for m in meshes {
        let count = raw.vertices.len() + m.vertices.len();
        if count > u32::MAX as usize {
            return Err(SurfaceError::TooLarge {
                mesh: source.clone(),
                what: "vertices",
                count,
            });
        }
        let offset = raw.vertices.len() as u32;
        for f in &m.faces {
            if let Some(&index) = f.iter().find(|&&i| i as usize >= m.vertices.len()) {
                return Err(SurfaceError::IndexOutOfRange {
                    mesh: source.clone(),
                    face: raw.faces.len(),
                    index,
                    vertex_count: m.vertices.len(),
                });
            }
            raw.faces.push(f.map(|i| i + offset));
        }
        let as_f64 = |v: &[f32; 3]| Point3::from(v.map(f64::from));
        raw.vertices.extend(m.vertices.iter().map(as_f64));
    }
    Ok(raw)
}

/// True when the face has no usable normal (see [`DEGENERATE_SIN`]); a repeated vertex is the
/// exact case, NaN from overflowing coordinates the pathological one.
fn is_degenerate(positions: &[GVec], face: [u32; 3]) -> bool {
    let [a, b, c] = face.map(|i| positions[i as usize]);
    let longest_sq = (b - a)
        .length_squared()
        .max((c - b).length_squared())
        .max((a - c).length_squared());
    let twice_area = (b - a).cross(c - a).length();
    twice_area.is_nan() || twice_area <= DEGENERATE_SIN * longest_sq
}

/// The `selected` faces re-indexed onto a vertex buffer that holds each referenced position
/// exactly once. Merging bit-identical positions (unwelded STL soups repeat every vertex per
/// face) changes no geometry but makes shared edges share indices, which later mesh queries
/// (slicing, adjacency) rely on. `-0.0` is folded into `0.0` so they merge too.
fn weld(
    positions: &[GVec],
    faces: &[[u32; 3]],
    selected: impl Iterator<Item = usize>,
) -> (Vec<GVec>, Vec<[u32; 3]>) {
    let mut index_of: HashMap<[u64; 3], u32> = HashMap::new();
    let mut welded = Vec::new();
    let mut out_faces = Vec::new();
    for k in selected {
        out_faces.push(faces[k].map(|i| {
            let p = positions[i as usize] + GVec::ZERO;
            let key = [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()];
            *index_of.entry(key).or_insert_with(|| {
                welded.push(p);
                (welded.len() - 1) as u32
            })
        }));
    }
    (welded, out_faces)
}

/// Visibility test of every face against all faces (see [`SurfaceOptions::visibility_rays`]).
fn touchable_faces(positions: &[GVec], faces: &[[u32; 3]], rays: usize) -> Vec<bool> {
    if rays == 0 {
        return vec![true; faces.len()];
    }
    // `TriMesh::new` only fails without faces, and then there is nothing to test.
    let Ok(occluders) = TriMesh::new(positions.to_vec(), faces.to_vec()) else {
        return Vec::new();
    };
    let aabb = occluders.local_aabb();
    let diag = (aabb.maxs - aabb.mins).length();
    let probe = Probe {
        directions: hemisphere_directions(rays),
        offset: RAY_OFFSET_REL * diag,
        reach: 2.0 * diag,
        big_edge: BIG_FACE_REL * diag,
        occluders,
    };
    faces
        .iter()
        .map(|f| {
            let [a, b, c] = f.map(|i| positions[i as usize]);
            probe.sees_out(a, b, c)
        })
        .collect()
}

/// Ray-casting visibility probe over the full (unfiltered) mesh.
struct Probe {
    occluders: TriMesh,
    /// Unit directions in a frame whose `z` is the outward normal.
    directions: Vec<GVec>,
    offset: f64,
    reach: f64,
    big_edge: f64,
}

impl Probe {
    /// Whether some probe point of the face sees the outside. The centroid is tried first; big
    /// faces are also tried halfway between centroid and each vertex.
    fn sees_out(&self, a: GVec, b: GVec, c: GVec) -> bool {
        let normal = (b - a).cross(c - a).normalize();
        let frame = tangent_frame(normal);
        let centroid = (a + b + c) / 3.0;
        if self.point_sees_out(centroid, frame) {
            return true;
        }
        let longest_sq = (b - a)
            .length_squared()
            .max((c - b).length_squared())
            .max((a - c).length_squared());
        longest_sq > self.big_edge * self.big_edge
            && [a, b, c]
                .into_iter()
                .any(|v| self.point_sees_out(0.5 * (centroid + v), frame))
    }

    /// Whether a ray from just above `p` along one of the directions leaves the mesh's bounding
    /// box without hitting any face.
    fn point_sees_out(&self, p: GVec, [t1, t2, n]: [GVec; 3]) -> bool {
        let origin = p + n * self.offset;
        self.directions.iter().any(|d| {
            let ray = Ray::new(origin, t1 * d.x + t2 * d.y + n * d.z);
            self.occluders
                .cast_local_ray(&ray, self.reach, false)
                .is_none()
        })
    }
}

/// The normal `(0, 0, 1)` followed by `count − 1` Fibonacci-lattice directions with
/// `z = cos θ = √(1 − (i + ½)/(count − 1))`, i.e. uniform in projected solid angle `cos θ dω`.
///
/// Why cosine weighting: under the motion-invariant measure of straight lines, the lines that
/// cross a surface element in direction `ω` have density `∝ cos θ dω`, so these directions are
/// an even sample of all lines through the face, and the fraction that escapes estimates how
/// open the face is to outside probes. Directions uniform in solid angle would instead crowd
/// the grazing band, where rays slip through sub-millimetre slits (the gap between iiwa link_7's
/// stacked shells) and along internal walls at rounding level, and the excluded area would keep
/// falling as rays are added. The golden-angle step keeps any prefix evenly spread in azimuth,
/// with no alignment to mesh axes.
fn hemisphere_directions(count: usize) -> Vec<GVec> {
    let golden_angle = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let lattice = count.saturating_sub(1);
    std::iter::once(GVec::Z)
        .chain((0..lattice).map(|i| {
            let z = (1.0 - (i as f64 + 0.5) / lattice as f64).sqrt();
            let r = (1.0 - z * z).sqrt();
            let phi = golden_angle * i as f64;
            GVec::new(r * phi.cos(), r * phi.sin(), z)
        }))
        .take(count)
        .collect()
}

/// Orthonormal frame `[t1, t2, n]` around the unit vector `n`, continuous except at `n_z = −1`
/// where it switches branch (Duff et al. 2017, "Building an orthonormal basis, revisited").
fn tangent_frame(n: GVec) -> [GVec; 3] {
    let sign = 1f64.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    [
        GVec::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
        GVec::new(b, sign + n.y * n.y * a, -n.y),
        n,
    ]
}

fn to_glam(p: &Point3<f64>) -> GVec {
    GVec::new(p.x, p.y, p.z)
}

fn to_point(v: GVec) -> Point3<f64> {
    Point3::new(v.x, v.y, v.z)
}

fn to_vector(v: GVec) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

#[cfg(test)]
mod tests {
    use super::*;

    const ASSETS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets");

    fn asset(rel: &str) -> PathBuf {
        Path::new(ASSETS).join(rel)
    }

    fn load(rel: &str, opts: &SurfaceOptions) -> LinkSurface {
        LinkSurface::load(
            &asset(rel),
            &Isometry3::identity(),
            Vector3::repeat(1.0),
            opts,
        )
        .unwrap_or_else(|e| panic!("{e}"))
    }

    fn all_faces() -> SurfaceOptions {
        SurfaceOptions { visibility_rays: 0 }
    }

    /// SplitMix64: deterministic uniforms without depending on a rand API.
    struct Rng(u64);

    impl Rng {
        fn uniform(&mut self) -> f64 {
            self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        }

        fn unit_vector(&mut self) -> Vector3<f64> {
            let z = 2.0 * self.uniform() - 1.0;
            let phi = std::f64::consts::TAU * self.uniform();
            let r = (1.0 - z * z).sqrt();
            Vector3::new(r * phi.cos(), r * phi.sin(), z)
        }

        fn in_box(&mut self, (lo, hi): (Point3<f64>, Point3<f64>)) -> Point3<f64> {
            lo + (hi - lo).map(|w| w * self.uniform())
        }
    }

    /// Unit cube centred at the origin, counter-clockwise from outside, quads split on a–c.
    fn cube() -> (Vec<Point3<f64>>, Vec<[u32; 3]>) {
        let vertices = (0..8)
            .map(|i| {
                let bit = |k: u32| f64::from((i >> k) & 1) - 0.5;
                Point3::new(bit(0), bit(1), bit(2))
            })
            .collect();
        let quads = [
            [0, 4, 6, 2],
            [1, 3, 7, 5],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 2, 3, 1],
            [4, 5, 7, 6],
        ];
        let faces = quads
            .iter()
            .flat_map(|&[a, b, c, d]| [[a, b, c], [a, c, d]])
            .collect();
        (vertices, faces)
    }

    fn cube_surface() -> LinkSurface {
        let (v, f) = cube();
        LinkSurface::from_triangles(&v, &f, &SurfaceOptions::default()).expect("cube builds")
    }

    fn hits_of(s: &LinkSurface, origin: Point3<f64>, dir: Vector3<f64>) -> Vec<LineHit> {
        let mut hits = Vec::new();
        let n = s.line_hits(&origin, &dir, |h| hits.push(h));
        assert_eq!(n, hits.len());
        hits
    }

    /// Distinct line parameters, merging duplicates reported on faces sharing an edge.
    fn distinct_t(hits: &[LineHit]) -> Vec<f64> {
        let mut t: Vec<f64> = hits.iter().map(|h| h.t).collect();
        t.sort_by(f64::total_cmp);
        t.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
        t
    }

    #[test]
    fn cube_has_outward_normals_and_area_six() {
        let s = cube_surface();
        assert_eq!(
            (
                s.face_count(),
                s.excluded_face_count(),
                s.degenerate_face_count()
            ),
            (12, 0, 0)
        );
        assert!((s.total_area() - 6.0).abs() < 1e-12);
        for f in 0..12 {
            let n = s.normal(f);
            let c = s.centroid(f).coords;
            assert!((n.norm() - 1.0).abs() < 1e-12);
            assert!(
                (n.dot(&c) - 0.5).abs() < 1e-12,
                "face {f}: normal {n:?} at {c:?}"
            );
            assert!((s.area(f) - 0.5).abs() < 1e-12);
        }
        let (lo, hi) = s.aabb();
        assert_eq!(
            (lo, hi),
            (Point3::new(-0.5, -0.5, -0.5), Point3::new(0.5, 0.5, 0.5))
        );
    }

    #[test]
    fn cube_line_hits_entry_and_exit() {
        let s = cube_surface();
        // Through the centre: each ±x hit lies on a quad diagonal, so up to two faces report it.
        let centre = hits_of(&s, Point3::origin(), Vector3::x());
        assert!((2..=4).contains(&centre.len()));
        assert_eq!(distinct_t(&centre), vec![-0.5, 0.5]);
        assert!(centre.iter().all(|h| s.normal(h.face).x.abs() > 0.999));
        // Off the diagonals: exactly one face per side.
        let off = hits_of(&s, Point3::new(0.0, 0.1, 0.3), Vector3::x());
        assert_eq!(off.len(), 2);
        let mut by_t = off.clone();
        by_t.sort_by(|a, b| a.t.total_cmp(&b.t));
        assert!((by_t[0].t + 0.5).abs() < 1e-12 && (by_t[1].t - 0.5).abs() < 1e-12);
        assert!((by_t[0].point - Point3::new(-0.5, 0.1, 0.3)).norm() < 1e-12);
        assert!(s.normal(by_t[0].face).x < -0.999 && s.normal(by_t[1].face).x > 0.999);
        // `t` is in units of `dir`.
        let scaled = hits_of(&s, Point3::new(0.0, 0.1, 0.3), Vector3::new(2.0, 0.0, 0.0));
        assert_eq!(distinct_t(&scaled), vec![-0.25, 0.25]);
        // Lines that miss, and lines that are not lines.
        assert!(hits_of(&s, Point3::new(0.0, 2.0, 0.0), Vector3::x()).is_empty());
        assert!(hits_of(&s, Point3::new(3.0, 3.0, 3.0), Vector3::new(1.0, -1.0, 0.0)).is_empty());
        assert!(hits_of(&s, Point3::origin(), Vector3::zeros()).is_empty());
        assert!(hits_of(&s, Point3::new(f64::NAN, 0.0, 0.0), Vector3::x()).is_empty());
    }

    #[test]
    fn cube_closest_point() {
        let s = cube_surface();
        let (face, point, distance) = s.closest_point(&Point3::new(2.0, 0.1, 0.2));
        assert!((point - Point3::new(0.5, 0.1, 0.2)).norm() < 1e-12);
        assert!((distance - 1.5).abs() < 1e-12);
        assert!(s.normal(face).x > 0.999);
        let (face, point, distance) = s.closest_point(&Point3::new(0.1, -0.45, 0.2));
        assert!((point - Point3::new(0.1, -0.5, 0.2)).norm() < 1e-12);
        assert!((distance - 0.05).abs() < 1e-12);
        assert!(s.normal(face).y < -0.999);
        let (_, corner, distance) = s.closest_point(&Point3::new(1.0, 1.0, 1.0));
        assert!((corner - Point3::new(0.5, 0.5, 0.5)).norm() < 1e-12);
        assert!((distance - 0.75f64.sqrt()).abs() < 1e-12);
        assert!(s.closest_point(&Point3::new(f64::NAN, 0.0, 0.0)).2.is_nan());
    }

    #[test]
    fn internal_wall_is_excluded() {
        let (mut v, mut f) = cube();
        v.extend([
            Point3::new(0.1, -0.3, -0.2),
            Point3::new(0.1, 0.35, -0.2),
            Point3::new(0.1, 0.35, 0.3),
            Point3::new(0.1, -0.3, 0.3),
        ]);
        // Both sides of the wall: one quad facing +x, one facing -x.
        f.extend([[8, 9, 10], [8, 10, 11], [8, 10, 9], [8, 11, 10]]);
        let s = LinkSurface::from_triangles(&v, &f, &SurfaceOptions::default()).expect("builds");
        assert_eq!((s.face_count(), s.excluded_face_count()), (12, 4));
        assert!((s.total_area() - 6.0).abs() < 1e-12);
        let mut kept: Vec<usize> = (0..12).map(|k| s.source_face(k)).collect();
        kept.sort_unstable();
        assert_eq!(kept, (0..12).collect::<Vec<_>>());
        for k in 0..12 {
            assert!(s.centroid(k).coords.abs().max() > 0.499);
        }
        // The wall is real geometry: without the test it is kept.
        let unfiltered = LinkSurface::from_triangles(&v, &f, &all_faces()).expect("builds");
        assert_eq!(
            (unfiltered.face_count(), unfiltered.excluded_face_count()),
            (16, 0)
        );
    }

    #[test]
    fn open_face_stays_touchable() {
        // A cube with one side missing: the inner faces are seen through the opening.
        let (v, mut f) = cube();
        f.drain(2..4);
        let s = LinkSurface::from_triangles(&v, &f, &SurfaceOptions::default()).expect("builds");
        assert_eq!((s.face_count(), s.excluded_face_count()), (10, 0));
    }

    #[test]
    fn degenerate_faces_are_dropped_and_counted() {
        let (mut v, mut f) = cube();
        v.push(Point3::new(0.0, -0.5, -0.5)); // midpoint of edge 0–1
        f.extend([[0, 8, 1], [3, 3, 5], [2, 2, 2]]);
        let s = LinkSurface::from_triangles(&v, &f, &SurfaceOptions::default()).expect("builds");
        assert_eq!(
            (
                s.face_count(),
                s.degenerate_face_count(),
                s.excluded_face_count()
            ),
            (12, 3, 0)
        );
        assert!((s.total_area() - 6.0).abs() < 1e-12);
    }

    /// `area_frac_enclosed` of one mesh entry in a robot's mesh_report.json.
    fn report_enclosed(robot: &str, link: &str, entry: &str) -> f64 {
        let text = std::fs::read_to_string(asset(&format!("{robot}/mesh_report.json")))
            .expect("mesh_report.json");
        let after = |from: usize, key: &str| {
            from + text[from..]
                .find(key)
                .unwrap_or_else(|| panic!("{key} missing"))
                + key.len()
        };
        let at = after(
            after(
                after(0, &format!("\"{link}\"")),
                &format!("\"{entry}\": {{"),
            ),
            "\"area_frac_enclosed\":",
        );
        let number = text[at..].split([',', '\n', '}']).next().expect("value");
        number.trim().parse().expect("number")
    }

    fn excluded_area_fraction(rel: &str) -> f64 {
        let kept = load(rel, &SurfaceOptions::default());
        let all = load(rel, &all_faces());
        1.0 - kept.total_area() / all.total_area()
    }

    #[test]
    fn iiwa_excluded_area_matches_mesh_report() {
        for link in [5, 7] {
            for (dir, entry) in [("meshes_2k", "visual_2k"), ("meshes", "visual")] {
                let measured = excluded_area_fraction(&format!("iiwa/{dir}/link_{link}.stl"));
                let expected = report_enclosed("iiwa", &format!("iiwa_link_{link}"), entry);
                assert!(
                    (measured - expected).abs() < 0.03,
                    "link_{link} {dir}: excluded {measured:.4}, report {expected:.4}"
                );
            }
        }
    }

    #[test]
    fn exclusion_is_stable_as_rays_are_added() {
        // More rays must not open slits: the excluded share may only drift slowly toward the
        // "any line of sight" limit (uniform-in-solid-angle rays fall to 4 % on link_5 here).
        let many = SurfaceOptions {
            visibility_rays: 128,
        };
        for link in [5, 7] {
            let rel = format!("iiwa/meshes_2k/link_{link}.stl");
            let all = load(&rel, &all_faces());
            let measured = 1.0 - load(&rel, &many).total_area() / all.total_area();
            let expected = report_enclosed("iiwa", &format!("iiwa_link_{link}"), "visual_2k");
            assert!(
                (measured - expected).abs() < 0.03,
                "link_{link}, 128 rays: excluded {measured:.4}, report {expected:.4}"
            );
        }
    }

    #[test]
    fn iiwa_link5_internal_wall_is_not_kept() {
        let on_wall = |s: &LinkSurface, f: usize| {
            let c = s.centroid(f);
            s.normal(f).z.abs() > 0.99
                && s.vertices(f).iter().all(|v| (v.z - 0.033).abs() < 1e-3)
                && c.x > 0.0
                && c.x.hypot(c.y) < 0.054
        };
        let all = load("iiwa/meshes_2k/link_5.stl", &all_faces());
        let wall_area: f64 = (0..all.face_count())
            .filter(|&f| on_wall(&all, f))
            .map(|f| all.area(f))
            .sum();
        assert!(
            wall_area > 0.05 * all.total_area(),
            "wall not found: {wall_area}"
        );
        let kept = load("iiwa/meshes_2k/link_5.stl", &SurfaceOptions::default());
        let bad: Vec<usize> = (0..kept.face_count())
            .filter(|&f| on_wall(&kept, f))
            .collect();
        assert!(bad.is_empty(), "wall faces kept: {bad:?}");
    }

    fn brute_force_faces(s: &LinkSurface, origin: &Point3<f64>, dir: &Vector3<f64>) -> Vec<usize> {
        let line = Line::new(origin, dir, s.box_pad).expect("valid line");
        (0..s.face_count() as u32)
            .filter_map(|k| s.line_face_hit(&line, k))
            .map(|h| h.face)
            .collect()
    }

    #[test]
    fn line_hits_agree_with_brute_force_on_iiwa() {
        let mut rng = Rng(7);
        for link in 0..8 {
            let s = load(
                &format!("iiwa/meshes_2k/link_{link}.stl"),
                &SurfaceOptions::default(),
            );
            let (lo, hi) = s.aabb();
            let margin = (hi - lo) * 0.1;
            let mut total = 0;
            for _ in 0..1000 {
                let origin = rng.in_box((lo - margin, hi + margin));
                let dir = rng.unit_vector() * (0.1 + 10.0 * rng.uniform());
                let mut hits = hits_of(&s, origin, dir);
                for h in &hits {
                    let on_line = origin + dir * h.t;
                    assert!((on_line - h.point).norm() < 1e-12, "{h:?} off the line");
                }
                let mut got: Vec<usize> = hits.drain(..).map(|h| h.face).collect();
                got.sort_unstable();
                let mut want = brute_force_faces(&s, &origin, &dir);
                want.sort_unstable();
                assert_eq!(got, want, "link_{link}: line {origin:?} + t {dir:?}");
                total += got.len();
            }
            assert!(
                total > 500,
                "link_{link}: only {total} hits, lines too sparse"
            );
        }
    }

    #[test]
    fn plane_slices_match_brute_force() {
        let s = cube_surface();
        // z = 0.1 cuts the four side faces (two triangles each) in a square of perimeter 4.
        let mut length = 0.0;
        let n = s.plane_slice(&Point3::new(0.0, 0.0, 0.1), &Vector3::z(), |_, a, b| {
            assert!((a.z - 0.1).abs() < 1e-12 && (b.z - 0.1).abs() < 1e-12);
            length += (b - a).norm();
        });
        assert_eq!(n, 8);
        assert!((length - 4.0).abs() < 1e-12);
        assert_eq!(
            s.plane_slice(&Point3::new(0.0, 0.0, 2.0), &Vector3::z(), |_, _, _| {}),
            0
        );
        let mut rng = Rng(13);
        for link in [4, 5, 7] {
            let s = load(
                &format!("iiwa/meshes_2k/link_{link}.stl"),
                &SurfaceOptions::default(),
            );
            let (lo, hi) = s.aabb();
            for _ in 0..100 {
                let p = rng.in_box((lo, hi));
                let normal = rng.unit_vector();
                let mut got = Vec::new();
                s.plane_slice(&p, &normal, |f, _, _| got.push(f));
                got.sort_unstable();
                let mut want: Vec<usize> = (0..s.face_count())
                    .filter(|&f| {
                        triangle_plane_segment(
                            &s.triangle(f),
                            to_glam(&p),
                            GVec::new(normal.x, normal.y, normal.z),
                        )
                        .is_some()
                    })
                    .collect();
                want.sort_unstable();
                assert_eq!(got, want, "link_{link}");
            }
        }
    }

    #[test]
    fn cube_closest_to_line() {
        let s = cube_surface();
        let along_x = Vector3::x();
        // A line 0.2 above the +y face, parallel to it.
        let (_, p, d) = s
            .closest_to_line(&Point3::new(0.0, 0.7, 0.0), &along_x, |_| true)
            .unwrap();
        assert!(
            (d - 0.2).abs() < 1e-12 && (p.y - 0.5).abs() < 1e-12,
            "{p:?} {d}"
        );
        // Only the faces looking along −y are admitted: the far side, 1.2 away.
        let (face, p, d) = s
            .closest_to_line(&Point3::new(0.0, 0.7, 0.0), &along_x, |f| {
                s.normal(f).y < -0.5
            })
            .unwrap();
        assert!((d - 1.2).abs() < 1e-12 && (p.y + 0.5).abs() < 1e-12);
        assert!(s.normal(face).y < -0.5);
        // A piercing line is at distance 0, at its hit.
        let (_, p, d) = s
            .closest_to_line(&Point3::new(0.1, 0.2, 3.0), &Vector3::z(), |f| {
                s.normal(f).z > 0.5
            })
            .unwrap();
        assert!(d == 0.0 && (p - Point3::new(0.1, 0.2, 0.5)).norm() < 1e-12);
        assert!(
            s.closest_to_line(&Point3::origin(), &along_x, |_| false)
                .is_none()
        );
        assert!(
            s.closest_to_line(&Point3::origin(), &Vector3::zeros(), |_| true)
                .is_none()
        );
    }

    #[test]
    fn closest_feasible_to_line_agrees_with_the_filtered_search() {
        let mut rng = Rng(12);
        for link in [5, 6, 7] {
            let s = load(
                &format!("iiwa/meshes_2k/link_{link}.stl"),
                &SurfaceOptions::default(),
            );
            let (lo, hi) = s.aabb();
            let margin = (hi - lo) * 0.5;
            for mu in [0.3, 0.6, f64::INFINITY] {
                for _ in 0..200 {
                    let origin = rng.in_box((lo - margin, hi + margin));
                    let dir = rng.unit_vector();
                    let force = rng.unit_vector() * 80.0;
                    let want = s.closest_to_line(&origin, &dir, |f| {
                        in_friction_cone(&-s.normal(f), &force, mu)
                    });
                    let got = s.closest_feasible_to_line(&origin, &dir, &force, mu);
                    match (want, got) {
                        (None, None) => {}
                        (Some((_, _, a)), Some((face, _, b))) => {
                            assert!((a - b).abs() < 1e-12, "link_{link} μ {mu}: {a} vs {b}");
                            assert!(in_friction_cone(&-s.normal(face), &force, mu));
                        }
                        other => panic!("link_{link} μ {mu}: {other:?}"),
                    }
                }
            }
        }
    }

    #[test]
    fn closest_to_line_agrees_with_brute_force_on_iiwa() {
        let mut rng = Rng(11);
        for link in [5, 7] {
            let s = load(
                &format!("iiwa/meshes_2k/link_{link}.stl"),
                &SurfaceOptions::default(),
            );
            let (lo, hi) = s.aabb();
            let margin = (hi - lo) * 0.5;
            for _ in 0..200 {
                let origin = rng.in_box((lo - margin, hi + margin));
                let dir = rng.unit_vector();
                let admit = |f: usize| s.normal(f).dot(&dir) < -0.3;
                let line = Line::new(&origin, &dir, s.box_pad).unwrap();
                let want = (0..s.face_count())
                    .filter(|&f| admit(f))
                    .map(|f| s.line_face_nearest(&line, f as u32).distance)
                    .fold(f64::INFINITY, f64::min);
                let (face, point, got) = s.closest_to_line(&origin, &dir, admit).unwrap();
                assert!((got - want).abs() < 1e-12, "link_{link}: {got} vs {want}");
                assert!(admit(face));
                let [a, b, c] = s.vertices(face);
                let n = (b - a).cross(&(c - a)).normalize();
                assert!(
                    n.dot(&(point - a)).abs() < 1e-12,
                    "point off its face plane"
                );
            }
        }
    }

    #[test]
    fn line_through_edge_or_vertex_is_never_missed() {
        let mut rng = Rng(11);
        let s = load("iiwa/meshes_2k/link_7.stl", &SurfaceOptions::default());
        for _ in 0..2000 {
            let face = ((rng.uniform() * s.face_count() as f64) as usize).min(s.face_count() - 1);
            let [a, b, c] = s.vertices(face);
            let targets = [a, nalgebra::center(&a, &b), nalgebra::center(&b, &c), c];
            let target = targets[(rng.uniform() * 4.0) as usize % 4];
            let mut dir = rng.unit_vector();
            if dir.dot(&s.normal(face)).abs() < 0.05 {
                dir = s.normal(face);
            }
            let origin = target - dir * (0.3 * rng.uniform());
            let hits = hits_of(&s, origin, dir);
            assert!(
                hits.iter().any(|h| (h.point - target).norm() < 1e-9),
                "missed {target:?} from {origin:?} along {dir:?}"
            );
        }
    }

    #[test]
    fn samples_lie_on_their_face_with_area_density() {
        let s = load("iiwa/meshes_2k/link_1.stl", &SurfaceOptions::default());
        let mut rng = Rng(3);
        const BINS: usize = 10;
        let n = 20_000;
        let bin_of = |face: usize| {
            let before = s.cumulative_area[face] - 0.5 * s.area(face);
            ((before / s.total_area() * BINS as f64) as usize).min(BINS - 1)
        };
        let mut expected = [0.0; BINS];
        for f in 0..s.face_count() {
            expected[bin_of(f)] += s.area(f) / s.total_area() * n as f64;
        }
        let mut observed = [0.0; BINS];
        for _ in 0..n {
            let (face, p) = s.sample([rng.uniform(), rng.uniform(), rng.uniform()]);
            let [a, b, c] = s.vertices(face);
            let normal = s.normal(face);
            assert!(
                (p - a).dot(&normal).abs() < 1e-12,
                "sample off the plane of {face}"
            );
            for (u, v) in [(a, b), (b, c), (c, a)] {
                assert!(
                    (v - u).cross(&(p - u)).dot(&normal) >= -1e-15,
                    "sample outside {face}"
                );
            }
            observed[bin_of(face)] += 1.0;
        }
        for (o, e) in observed.iter().zip(expected) {
            assert!(
                (o - e).abs() < 5.0 * e.sqrt(),
                "observed {observed:?}, expected {expected:?}"
            );
        }
    }

    #[test]
    fn samples_are_uniform_within_a_triangle() {
        let v = [
            Point3::origin(),
            Point3::new(2.0, 0.0, 0.0),
            Point3::new(0.0, 1.0, 0.0),
        ];
        let s = LinkSurface::from_triangles(&v, &[[0, 1, 2]], &all_faces()).expect("builds");
        let mut rng = Rng(5);
        let n = 20_000;
        let mut near_a = 0;
        let mut mean = Vector3::zeros();
        for _ in 0..n {
            let (_, p) = s.sample([rng.uniform(), rng.uniform(), rng.uniform()]);
            // The corner triangle at `a` cut by the midline has a quarter of the area.
            near_a += usize::from(p.x / 2.0 + p.y < 0.5);
            mean += p.coords / n as f64;
        }
        let quarter = n as f64 / 4.0;
        assert!((near_a as f64 - quarter).abs() < 5.0 * (quarter * 0.75).sqrt());
        assert!((mean - s.centroid(0).coords).norm() < 0.02);
        for u in [[0.0; 3], [1.0; 3], [-1.0, 2.0, 0.5]] {
            let (face, p) = s.sample(u);
            assert_eq!(face, 0);
            assert!(p.x >= 0.0 && p.y >= 0.0 && p.x / 2.0 + p.y <= 1.0 + 1e-12);
        }
    }

    #[test]
    fn malformed_triangles_are_errors() {
        let (mut v, f) = cube();
        let opts = SurfaceOptions::default();
        assert!(matches!(
            LinkSurface::from_triangles(&v, &[], &opts),
            Err(SurfaceError::Empty {
                mesh: MeshInput::Triangles
            })
        ));
        assert!(matches!(
            LinkSurface::from_triangles(&[], &f, &opts),
            Err(SurfaceError::IndexOutOfRange {
                face: 0,
                index: 0,
                vertex_count: 0,
                ..
            })
        ));
        let mut bad = f.clone();
        bad[5] = [1, 2, 8];
        assert!(matches!(
            LinkSurface::from_triangles(&v, &bad, &opts),
            Err(SurfaceError::IndexOutOfRange {
                face: 5,
                index: 8,
                vertex_count: 8,
                ..
            })
        ));
        assert!(matches!(
            LinkSurface::from_triangles(&v, &[[0, 0, 1], [2, 3, 3]], &opts),
            Err(SurfaceError::AllDegenerate { faces: 2, .. })
        ));
        v[3].y = f64::NAN;
        let err = LinkSurface::from_triangles(&v, &f, &opts).expect_err("NaN vertex");
        assert!(
            matches!(err, SurfaceError::NonFinite { vertex: 3, .. }),
            "{err}"
        );
        v[3].y = f64::INFINITY;
        assert!(LinkSurface::from_triangles(&v, &f, &opts).is_err());
    }

    fn temp_file(name: &str, bytes: &[u8]) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("contact-core-surface-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join(name);
        std::fs::write(&path, bytes).expect("temp file");
        path
    }

    fn load_path(path: &Path) -> Result<LinkSurface, SurfaceError> {
        LinkSurface::load(
            path,
            &Isometry3::identity(),
            Vector3::repeat(1.0),
            &SurfaceOptions::default(),
        )
    }

    #[test]
    fn malformed_files_are_errors_naming_the_file() {
        let stl = std::fs::read(asset("iiwa/meshes_2k/link_0.stl")).expect("stl");
        let bad_dae = collada_triangle("0 1 7");
        let cases: [(&str, &[u8]); 8] = [
            ("truncated.stl", &stl[..1000]),
            ("header_only.stl", &stl[..84]),
            ("empty.stl", b""),
            (
                "ascii_cut.stl",
                b"solid x\n facet normal 0 0 1\n  outer loop\n   vertex 0 0",
            ),
            ("bad_index.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n"),
            ("nan.obj", b"v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n"),
            ("unknown.xyz", b"1 2 3\n"),
            ("bad_index.dae", bad_dae.as_bytes()),
        ];
        for (name, bytes) in cases {
            let path = temp_file(name, bytes);
            let err = load_path(&path).expect_err(name);
            assert!(err.to_string().contains(name), "{name}: {err}");
        }
        let missing = load_path(Path::new("/nonexistent/link.stl")).expect_err("missing");
        assert!(matches!(missing, SurfaceError::Io { .. }), "{missing}");
        let nan_origin = Isometry3::translation(f64::NAN, 0.0, 0.0);
        let err = LinkSurface::load(
            &asset("iiwa/meshes_2k/link_0.stl"),
            &nan_origin,
            Vector3::repeat(1.0),
            &SurfaceOptions::default(),
        );
        assert!(matches!(err, Err(SurfaceError::NonFinite { .. })));
    }

    #[test]
    fn obj_file_loads() {
        let tetra = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
        let s = load_path(&temp_file("tetra.obj", tetra)).expect("tetrahedron");
        assert_eq!((s.face_count(), s.excluded_face_count()), (4, 0));
        assert!((s.total_area() - (1.5 + 0.75f64.sqrt())).abs() < 1e-6);
    }

    /// A COLLADA document with one triangle over three positions, indexed by `indices`.
    fn collada_triangle(indices: &str) -> String {
        format!(
            r##"<?xml version="1.0"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
 <asset><unit meter="1"/></asset>
 <library_geometries><geometry id="g"><mesh>
  <source id="p"><float_array id="pa" count="9">0 0 0 1 0 0 0 1 0</float_array>
   <technique_common><accessor source="#pa" count="3" stride="3">
    <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
   </accessor></technique_common></source>
  <vertices id="v"><input semantic="POSITION" source="#p"/></vertices>
  <triangles count="1"><input semantic="VERTEX" source="#v" offset="0"/><p>{indices}</p></triangles>
 </mesh></geometry></library_geometries>
 <library_visual_scenes><visual_scene id="s"><node><instance_geometry url="#g"/></node>
 </visual_scene></library_visual_scenes>
 <scene><instance_visual_scene url="#s"/></scene>
</COLLADA>"##
        )
    }

    #[test]
    fn collada_file_loads() {
        let s = load_path(&temp_file(
            "triangle.dae",
            collada_triangle("0 1 2").as_bytes(),
        ))
        .expect("triangle");
        assert_eq!((s.face_count(), s.excluded_face_count()), (1, 0));
        assert!((s.total_area() - 0.5).abs() < 1e-6);
        assert!((s.normal(0) - Vector3::z()).norm() < 1e-12);
    }

    /// Signed volume `Σ_k (c_k · n_k) A_k / 3` (divergence theorem): positive iff normals point out.
    fn signed_volume(s: &LinkSurface) -> f64 {
        (0..s.face_count())
            .map(|f| s.centroid(f).coords.dot(&s.normal(f)) * s.area(f) / 3.0)
            .sum()
    }

    #[test]
    fn load_applies_origin_and_mirroring_scale() {
        let rel = "iiwa/meshes_2k/link_0.stl";
        let plain = load(rel, &SurfaceOptions::default());
        let origin = Isometry3::new(Vector3::new(0.1, -0.2, 0.3), Vector3::new(0.3, -0.5, 0.7));
        let scale = Vector3::new(-2.0, 1.0, 0.5);
        let moved = LinkSurface::load(&asset(rel), &origin, scale, &SurfaceOptions::default())
            .expect("loads");
        assert_eq!(moved.face_count(), plain.face_count());
        assert_eq!(moved.excluded_face_count(), plain.excluded_face_count());
        let volume = signed_volume(&plain);
        assert!(volume > 0.005, "{volume}");
        assert!((signed_volume(&moved) - volume).abs() < 1e-9 * volume.abs().max(1.0) + 1e-9);
        let [a, ..] = plain.vertices(7);
        let [moved_a, ..] = moved.vertices(7);
        let expected = origin * Point3::from(a.coords.component_mul(&scale));
        assert!((moved_a - expected).norm() < 1e-12);
    }

    #[test]
    fn bvh_depth_fits_the_allocation_free_traversal_stack() {
        // parry's traversals keep pending nodes in a 32-slot inline stack, one per level at most.
        for link in 0..8 {
            for dir in ["meshes", "meshes_2k"] {
                let s = load(&format!("iiwa/{dir}/link_{link}.stl"), &all_faces());
                let depth = s.trimesh().bvh().subtree_depth(0);
                assert!(depth <= 32, "iiwa {dir}/link_{link}: BVH depth {depth}");
            }
        }
    }

    #[test]
    fn surface_is_shareable_and_debug_is_short() {
        fn shareable<T: Clone + Send + Sync + 'static>() {}
        shareable::<LinkSurface>();
        let text = format!("{:?}", cube_surface());
        assert!(
            text.starts_with("LinkSurface") && text.contains("faces: 12") && text.len() < 200,
            "{text}"
        );
    }
}
