//! Building a link surface: decoded meshes (`model::io`) placed in the link frame and merged, input validated,
//! vertices welded, degenerate faces dropped and the faces no outside point can reach removed by a
//! visibility test.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Isometry3, Point3, Vector3};

use super::super::face_adjacency::FaceAdjacency;
use super::super::face_clusters::FaceClusters;
use super::super::io::mesh::DecodedMesh;
use super::super::io::mesh_files::decode_file;
use super::super::normal_bins::NormalBins;
use super::super::seed_faces::seed_faces;
use super::super::surface_patches::{FaceGeometry, SurfacePatches};
use super::{LinkSurface, MeshInput, SurfaceError, SurfaceOptions, to_glam, to_point, to_vector};
use parry3d_f64::math::Vector as GVec;
use parry3d_f64::partitioning::TraversalAction;
use parry3d_f64::query::{Ray, RayCast};
use parry3d_f64::shape::TriMesh;
use rayon::prelude::*;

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
        Self::from_decoded_parts(
            parts
                .into_iter()
                .map(|(path, origin, scale)| Ok((decode_file(path)?, origin, scale))),
            opts,
        )
    }

    /// [`LinkSurface::load_parts`] of meshes already read and decoded (from files, or from bytes in memory),
    /// in order; the first part that could not be read stops the build with its error.
    pub(crate) fn from_decoded_parts<'a>(
        parts: impl IntoIterator<
            Item = Result<(DecodedMesh, &'a Isometry3<f64>, Vector3<f64>), SurfaceError>,
        >,
        opts: &SurfaceOptions,
    ) -> Result<Self, SurfaceError> {
        let mut vertices: Vec<Point3<f64>> = Vec::new();
        let mut faces: Vec<[u32; 3]> = Vec::new();
        let mut first: Option<MeshInput> = None;
        for part in parts {
            let (
                DecodedMesh {
                    name,
                    vertices: part_vertices,
                    faces: mut part_faces,
                },
                origin,
                scale,
            ) = part?;
            let mesh = MeshInput::File(name);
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
        let adjacency = FaceAdjacency::build(mesh.indices(), mesh.vertices());
        let centroids: Vec<GVec> = mesh.triangles().map(|t| (t.a + t.b + t.c) / 3.0).collect();
        let seeds = seed_faces(&centroids);
        let patches = SurfacePatches::build(
            &adjacency,
            &FaceGeometry {
                areas: &areas,
                centroids: &centroids.iter().map(|c| c.to_array()).collect::<Vec<_>>(),
                normals: &normals.iter().map(|n| [n.x, n.y, n.z]).collect::<Vec<_>>(),
                radii: &mesh
                    .triangles()
                    .zip(&centroids)
                    .map(|(t, c)| {
                        [t.a, t.b, t.c]
                            .map(|v| v.distance(*c))
                            .into_iter()
                            .fold(0.0, f64::max)
                    })
                    .collect::<Vec<_>>(),
                order: &clusters.faces,
            },
        );
        Self {
            centroids: centroids.into_iter().map(to_point).collect(),
            normal_bins,
            clusters,
            adjacency,
            patches,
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
    // Faces are independent, and their rays are most of a model's load time. Each thread remembers, per
    // direction, the face that last stopped a ray (see `Probe::point_sees_out`).
    faces
        .par_iter()
        .map_init(
            || vec![None; probe.directions.len()],
            |stoppers, f| {
                let [a, b, c] = f.map(|i| positions[i as usize]);
                probe.sees_out(a, b, c, stoppers)
            },
        )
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
    /// faces are also tried halfway between centroid and each vertex. `stoppers[i]`: the face that last
    /// stopped a ray along direction i.
    fn sees_out(&self, a: GVec, b: GVec, c: GVec, stoppers: &mut [Option<u32>]) -> bool {
        let normal = (b - a).cross(c - a).normalize();
        let frame = tangent_frame(normal);
        let centroid = (a + b + c) / 3.0;
        if self.point_sees_out(centroid, frame, stoppers) {
            return true;
        }
        let longest_sq = (b - a)
            .length_squared()
            .max((c - b).length_squared())
            .max((a - c).length_squared());
        longest_sq > self.big_edge * self.big_edge
            && [a, b, c]
                .into_iter()
                .any(|v| self.point_sees_out(0.5 * (centroid + v), frame, stoppers))
    }

    /// Whether a ray from just above `p` along one of the directions leaves the mesh's bounding
    /// box without hitting any face.
    ///
    /// A ray that a face stopped from one probe point is most often stopped by the same face from the
    /// next (the same face's other probe points, the next face of the mesh): that face is tried first,
    /// before the walk through the tree. A hit is a hit, so the answer is the same.
    fn point_sees_out(
        &self,
        p: GVec,
        [t1, t2, n]: [GVec; 3],
        stoppers: &mut [Option<u32>],
    ) -> bool {
        let origin = p + n * self.offset;
        self.directions.iter().zip(stoppers).any(|(d, last)| {
            let ray = Ray::new(origin, t1 * d.x + t2 * d.y + n * d.z);
            if last.is_some_and(|face| self.stops(face, &ray)) {
                return false;
            }
            *last = self.first_stopper(&ray);
            last.is_none()
        })
    }

    fn stops(&self, face: u32, ray: &Ray) -> bool {
        self.occluders
            .triangle(face)
            .cast_local_ray(ray, self.reach, false)
            .is_some()
    }

    /// A face the ray meets within `reach`: the first one the walk finds, where the nearest hit would
    /// search on.
    fn first_stopper(&self, ray: &Ray) -> Option<u32> {
        let slab = SlabRay::new(ray, self.reach);
        let mut stopper = None;
        self.occluders.bvh().traverse(|node| {
            if !slab.meets(node.mins(), node.maxs()) {
                return TraversalAction::Prune;
            }
            if let Some(face) = node.leaf_data().filter(|&face| self.stops(face, ray)) {
                stopper = Some(face);
                return TraversalAction::EarlyExit;
            }
            TraversalAction::Continue
        });
        stopper
    }
}

/// A ray segment `origin + t·dir`, 0 ≤ t ≤ reach, tested against boxes by slabs with its reciprocal
/// direction taken once (Williams et al. 2005), where a box test per node would divide three times.
struct SlabRay {
    origin: GVec,
    inverse: GVec,
    reach: f64,
}

impl SlabRay {
    fn new(ray: &Ray, reach: f64) -> Self {
        // A zero component gets a huge finite reciprocal: its slab is then all or nothing, and no 0·∞ = NaN
        // can arise to let a box be pruned that the ray touches.
        let reciprocal = |d: f64| if d == 0.0 { 1e300 } else { 1.0 / d };
        Self {
            origin: ray.origin,
            inverse: GVec::new(
                reciprocal(ray.dir.x),
                reciprocal(ray.dir.y),
                reciprocal(ray.dir.z),
            ),
            reach,
        }
    }

    /// Whether the segment meets the box `[mins, maxs]` (boundary included).
    fn meets(&self, mins: GVec, maxs: GVec) -> bool {
        let a = (mins - self.origin) * self.inverse;
        let b = (maxs - self.origin) * self.inverse;
        let (near, far) = (a.min(b), a.max(b));
        near.max_element().max(0.0) <= far.min_element().min(self.reach)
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
