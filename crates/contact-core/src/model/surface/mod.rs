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
//!
//! Building a surface from a mesh (loading, cleaning, the visibility test) is `build`'s concern, the queries
//! against it (lines, planes, points) `query`'s; this module holds the surface and its per-face data.

mod build;
mod query;
#[cfg(test)]
mod tests;

use std::fmt;
use std::path::PathBuf;

use nalgebra::{Point3, Vector3};

use super::face_adjacency::FaceAdjacency;
use super::face_clusters::FaceClusters;
use super::normal_bins::NormalBins;
use super::surface_patches::SurfacePatches;
use parry3d_f64::math::Vector as GVec;
use parry3d_f64::shape::{TriMesh, Triangle};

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
    /// A mesh file: its path on disk ([`LinkSurface::load`], a URDF's mesh), or the `<mesh filename>` of
    /// a mesh given in memory (`RobotModel::from_urdf_in_memory`).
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
    /// The patches the χ²-thick set is grown over (see `surface_patches`).
    patches: SurfacePatches,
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

    /// Patches of about equal area the surface is cut into, at most about 2048 whatever the face count: the
    /// resolution of the χ²-thick solution set (one patch per face on a surface of at most 2048 faces).
    pub fn patch_count(&self) -> usize {
        self.patches.count()
    }

    /// The patch holding `face`.
    ///
    /// # Panics
    /// If `face >= self.face_count()`.
    pub fn patch_of(&self, face: usize) -> usize {
        self.patches.of(face).expect("face out of range")
    }

    /// The faces of `patch`, its representative (the face nearest its centroid) first; empty for a patch
    /// out of range.
    pub fn patch_faces(&self, patch: usize) -> &[u32] {
        self.patches.faces(patch)
    }

    /// The area of `patch` (0 for a patch out of range).
    pub fn patch_area(&self, patch: usize) -> f64 {
        self.patches.area(patch)
    }

    /// The largest distance from `patch`'s representative centroid to its faces' vertices (0 for a patch out
    /// of range).
    pub fn patch_radius(&self, patch: usize) -> f64 {
        self.patches.radius(patch)
    }

    /// The patches sharing an edge with `patch` (none for a patch out of range).
    pub fn patch_neighbours(&self, patch: usize) -> &[u32] {
        self.patches.neighbours(patch)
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

    /// The parry mesh of the touchable faces (triangle `k` is face `k`), for other queries.
    pub fn trimesh(&self) -> &TriMesh {
        &self.mesh
    }

    fn triangle(&self, face: usize) -> Triangle {
        assert!(face < self.face_count(), "face {face} out of range");
        self.mesh.triangle(face as u32)
    }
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
