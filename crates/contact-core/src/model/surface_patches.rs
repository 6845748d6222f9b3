//! The surface cut into patches of about equal area: the resolution at which the χ²-thick solution set is
//! grown (`estimator::thick_set`), whatever the resolution of the mesh.
//!
//! A set member costs one fit, and the set a noisy sample leaves covers an area fixed by the physics (a band
//! about a curve of solutions is some centimetres wide), not a number of faces. On a mesh of N faces per
//! link that area holds N/2000 times the faces it holds on the 2k meshes, and a set grown face by face on a
//! fine mesh either costs that much more or is cut short by the work budget before it holds the truth
//! (issue 17: link 4 of the six-joint arms, whose curve of exact solutions the set held within 5 mm in 87–93 %
//! of the cases on the ecosystem's meshes against all of them on the 2k UR10e). So a surface of more than
//! [`SET_RESOLUTION`] faces is grown into patches of area A/[`SET_RESOLUTION`] (A the surface's), and the set
//! tests one point per patch: each patch's representative face, the face whose centroid is nearest the
//! patch's area-weighted centroid. A surface of at most [`SET_RESOLUTION`] faces keeps one patch per face,
//! in face order, so its sets are those grown face by face.
//!
//! **Growth.** Faces are taken in the spatially coherent order of the surface's clusters; an unassigned face
//! starts a patch, which takes its unassigned edge neighbours breadth first (a roughly round patch) while its
//! area is below the target and their normals lie within [`MAX_NORMAL_SPREAD`] of the starting face's, so that
//! one friction cone about the representative's normal stands for the whole patch. The fragments this leaves
//! between full patches (under half the target) then join their smallest neighbour of like normal. Patches
//! are neighbours when two of their faces share an edge.

use super::face_adjacency::FaceAdjacency;

/// Patches per surface: the 2k meshes' face count, at which the sets' work budget was tuned.
pub(crate) const SET_RESOLUTION: usize = 2048;
/// Largest angle between the normals of a patch's starting face and any other of its faces: 30°.
const MAX_NORMAL_SPREAD_COS: f64 = 0.866;

/// What a patch's growth reads of each face.
pub(crate) struct FaceGeometry<'a> {
    pub areas: &'a [f64],
    pub centroids: &'a [[f64; 3]],
    pub normals: &'a [[f64; 3]],
    /// The largest distance from each face's centroid to its vertices.
    pub radii: &'a [f64],
    /// Every face once, in the order patches are started from.
    pub order: &'a [u32],
}

/// Patches of a surface, in compressed rows: patch p's faces are `faces[face_offsets[p]..face_offsets[p + 1]]`,
/// its representative first, and its neighbours `neighbours[neighbour_offsets[p]..neighbour_offsets[p + 1]]`.
#[derive(Clone, Debug, Default)]
pub(crate) struct SurfacePatches {
    patch_of: Vec<u32>,
    face_offsets: Vec<u32>,
    faces: Vec<u32>,
    areas: Vec<f64>,
    /// The largest distance from each patch's representative centroid to its faces' vertices.
    radii: Vec<f64>,
    neighbour_offsets: Vec<u32>,
    neighbours: Vec<u32>,
}

impl SurfacePatches {
    /// The patches of a surface with this face graph and geometry.
    pub fn build(adjacency: &FaceAdjacency, geometry: &FaceGeometry) -> Self {
        let n = geometry.areas.len();
        if n <= SET_RESOLUTION {
            return Self::one_per_face(adjacency, geometry);
        }
        let target = geometry.areas.iter().sum::<f64>() / SET_RESOLUTION as f64;
        let (mut patch_of, seeds) = grow(adjacency, geometry, target);
        absorb_small_patches(adjacency, geometry, target, &seeds, &mut patch_of);
        // Relabel in order of first appearance, and list each patch's faces, its representative first.
        let mut label = vec![u32::MAX; seeds.len()];
        let mut count = 0;
        for p in patch_of.iter_mut() {
            if label[*p as usize] == u32::MAX {
                label[*p as usize] = count;
                count += 1;
            }
            *p = label[*p as usize];
        }
        let mut face_offsets = vec![0u32; count as usize + 1];
        for &p in &patch_of {
            face_offsets[p as usize + 1] += 1;
        }
        for p in 0..count as usize {
            face_offsets[p + 1] += face_offsets[p];
        }
        let mut faces = vec![0; n];
        let mut fill = face_offsets.clone();
        for (f, &p) in patch_of.iter().enumerate() {
            faces[fill[p as usize] as usize] = f as u32;
            fill[p as usize] += 1;
        }
        let (mut areas, mut radii) = (Vec::with_capacity(count as usize), Vec::new());
        for p in 0..count as usize {
            let members = &mut faces[face_offsets[p] as usize..face_offsets[p + 1] as usize];
            let at = representative(members, geometry);
            members.swap(0, at);
            areas.push(members.iter().map(|&f| geometry.areas[f as usize]).sum());
            let centre = geometry.centroids[members[0] as usize];
            let reach = |f: u32| {
                distance(&geometry.centroids[f as usize], &centre) + geometry.radii[f as usize]
            };
            radii.push(members.iter().map(|&f| reach(f)).fold(0.0, f64::max));
        }
        let (neighbour_offsets, neighbours) =
            patch_graph(adjacency, &patch_of, &face_offsets, &faces);
        Self {
            patch_of,
            face_offsets,
            faces,
            areas,
            radii,
            neighbour_offsets,
            neighbours,
        }
    }

    /// Patch f is face f, and the patch graph is the face graph.
    fn one_per_face(adjacency: &FaceAdjacency, geometry: &FaceGeometry) -> Self {
        let n = geometry.areas.len() as u32;
        let mut neighbour_offsets = Vec::with_capacity(geometry.areas.len() + 1);
        let mut neighbours = Vec::new();
        neighbour_offsets.push(0);
        for f in 0..geometry.areas.len() {
            neighbours.extend_from_slice(adjacency.neighbours(f));
            neighbour_offsets.push(neighbours.len() as u32);
        }
        Self {
            patch_of: (0..n).collect(),
            face_offsets: (0..=n).collect(),
            faces: (0..n).collect(),
            areas: geometry.areas.to_vec(),
            radii: geometry.radii.to_vec(),
            neighbour_offsets,
            neighbours,
        }
    }

    pub fn count(&self) -> usize {
        self.areas.len()
    }

    /// The patch holding `face` (`None` out of range).
    pub fn of(&self, face: usize) -> Option<usize> {
        self.patch_of.get(face).map(|&p| p as usize)
    }

    /// The faces of `patch`, its representative first (empty out of range).
    pub fn faces(&self, patch: usize) -> &[u32] {
        rows(&self.face_offsets, &self.faces, patch)
    }

    /// The area of `patch` (0 out of range).
    pub fn area(&self, patch: usize) -> f64 {
        self.areas.get(patch).copied().unwrap_or(0.0)
    }

    /// The largest distance from `patch`'s representative centroid to its faces' vertices (0 out of range).
    pub fn radius(&self, patch: usize) -> f64 {
        self.radii.get(patch).copied().unwrap_or(0.0)
    }

    /// The patches sharing an edge with `patch`, ascending (empty out of range).
    pub fn neighbours(&self, patch: usize) -> &[u32] {
        rows(&self.neighbour_offsets, &self.neighbours, patch)
    }
}

/// Patches grown breadth first from the faces in `geometry.order` (module docs): each face's patch, and each
/// patch's starting face.
fn grow(adjacency: &FaceAdjacency, geometry: &FaceGeometry, target: f64) -> (Vec<u32>, Vec<u32>) {
    let mut patch_of = vec![u32::MAX; geometry.areas.len()];
    let (mut seeds, mut queue) = (Vec::new(), Vec::new());
    for &start in geometry.order {
        if patch_of[start as usize] != u32::MAX {
            continue;
        }
        let patch = seeds.len() as u32;
        seeds.push(start);
        patch_of[start as usize] = patch;
        queue.clear();
        queue.push(start);
        let mut area = geometry.areas[start as usize];
        let seed_normal = &geometry.normals[start as usize];
        let mut next = 0;
        while next < queue.len() && area < target {
            let face = queue[next] as usize;
            next += 1;
            for &h in adjacency.neighbours(face) {
                if area >= target {
                    break;
                }
                let h = h as usize;
                if patch_of[h] == u32::MAX
                    && dot(&geometry.normals[h], seed_normal) >= MAX_NORMAL_SPREAD_COS
                {
                    patch_of[h] = patch;
                    queue.push(h as u32);
                    area += geometry.areas[h];
                }
            }
        }
    }
    (patch_of, seeds)
}

/// Merges each patch of less than half the target area, smallest first, into its smallest neighbour whose
/// starting face's normal lies within [`MAX_NORMAL_SPREAD_COS`] of its own: breadth-first growth in a fixed
/// order leaves fragments between full patches, which would cost a set member each.
fn absorb_small_patches(
    adjacency: &FaceAdjacency,
    geometry: &FaceGeometry,
    target: f64,
    seeds: &[u32],
    patch_of: &mut [u32],
) {
    let mut areas = vec![0.0; seeds.len()];
    let mut members: Vec<Vec<u32>> = vec![Vec::new(); seeds.len()];
    for (f, &p) in patch_of.iter().enumerate() {
        areas[p as usize] += geometry.areas[f];
        members[p as usize].push(f as u32);
    }
    let mut small: Vec<u32> = (0..seeds.len() as u32)
        .filter(|&p| areas[p as usize] < 0.5 * target)
        .collect();
    small.sort_by(|&a, &b| {
        areas[a as usize]
            .total_cmp(&areas[b as usize])
            .then(a.cmp(&b))
    });
    for p in small {
        let p = p as usize;
        if members[p].is_empty() || areas[p] >= 0.5 * target {
            continue;
        }
        let normal = &geometry.normals[seeds[p] as usize];
        let into = members[p]
            .iter()
            .flat_map(|&f| adjacency.neighbours(f as usize))
            .map(|&h| patch_of[h as usize] as usize)
            .filter(|&q| {
                q != p && dot(&geometry.normals[seeds[q] as usize], normal) >= MAX_NORMAL_SPREAD_COS
            })
            .min_by(|&a, &b| areas[a].total_cmp(&areas[b]).then(a.cmp(&b)));
        let Some(into) = into else {
            continue;
        };
        let moved = std::mem::take(&mut members[p]);
        for &f in &moved {
            patch_of[f as usize] = into as u32;
        }
        members[into].extend(moved);
        areas[into] += areas[p];
        areas[p] = 0.0;
    }
}

fn rows<'a>(offsets: &[u32], values: &'a [u32], row: usize) -> &'a [u32] {
    match (offsets.get(row), offsets.get(row + 1)) {
        (Some(&start), Some(&end)) => &values[start as usize..end as usize],
        _ => &[],
    }
}

fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The position in `members` of the face whose centroid is nearest their area-weighted centroid.
fn representative(members: &[u32], geometry: &FaceGeometry) -> usize {
    let (mut mean, mut total) = ([0.0; 3], 0.0);
    for &f in members {
        let (a, c) = (geometry.areas[f as usize], geometry.centroids[f as usize]);
        (0..3).for_each(|i| mean[i] += a * c[i]);
        total += a;
    }
    mean.iter_mut().for_each(|m| *m /= total);
    let distance = |f: u32| {
        let c = geometry.centroids[f as usize];
        (0..3).map(|i| (c[i] - mean[i]).powi(2)).sum::<f64>()
    };
    (0..members.len())
        .min_by(|&a, &b| distance(members[a]).total_cmp(&distance(members[b])))
        .unwrap_or(0)
}

/// The patches sharing an edge with each patch, in compressed rows, ascending.
fn patch_graph(
    adjacency: &FaceAdjacency,
    patch_of: &[u32],
    face_offsets: &[u32],
    faces: &[u32],
) -> (Vec<u32>, Vec<u32>) {
    let mut offsets = Vec::with_capacity(face_offsets.len());
    let mut neighbours = Vec::new();
    let mut across = Vec::new();
    offsets.push(0);
    for patch in 0..face_offsets.len() - 1 {
        across.clear();
        for &f in rows(face_offsets, faces, patch) {
            let patches = adjacency
                .neighbours(f as usize)
                .iter()
                .map(|&h| patch_of[h as usize]);
            across.extend(patches.filter(|&q| q != patch as u32));
        }
        across.sort_unstable();
        across.dedup();
        neighbours.extend_from_slice(&across);
        offsets.push(neighbours.len() as u32);
    }
    (offsets, neighbours)
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d_f64::math::Vector as GVec;

    /// A w × h grid of unit squares in the plane z = 0, two triangles each (area ½, normal +z).
    struct Grid {
        width: u32,
        faces: Vec<[u32; 3]>,
        areas: Vec<f64>,
        centroids: Vec<[f64; 3]>,
        normals: Vec<[f64; 3]>,
        /// From (⅔, ⅓) to the far vertex (0, 1) of a unit right triangle: √5/3.
        radii: Vec<f64>,
    }

    impl Grid {
        fn new(w: u32, h: u32) -> Self {
            let (mut faces, mut centroids) = (Vec::new(), Vec::new());
            for y in 0..h {
                for x in 0..w {
                    let v = y * (w + 1) + x;
                    let up = v + w + 1;
                    faces.push([v, v + 1, up + 1]);
                    centroids.push([x as f64 + 2.0 / 3.0, y as f64 + 1.0 / 3.0, 0.0]);
                    faces.push([v, up + 1, up]);
                    centroids.push([x as f64 + 1.0 / 3.0, y as f64 + 2.0 / 3.0, 0.0]);
                }
            }
            let n = faces.len();
            Self {
                width: w,
                faces,
                areas: vec![0.5; n],
                centroids,
                normals: vec![[0.0, 0.0, 1.0]; n],
                radii: vec![5f64.sqrt() / 3.0; n],
            }
        }

        /// Where vertex v lies.
        fn vertex(&self, v: u32) -> (f64, f64) {
            ((v % (self.width + 1)) as f64, (v / (self.width + 1)) as f64)
        }

        fn adjacency(&self) -> FaceAdjacency {
            let count = self.faces.iter().flatten().max().map_or(0, |&v| v + 1);
            let positions: Vec<GVec> = (0..count)
                .map(|v| {
                    let (x, y) = self.vertex(v);
                    GVec::new(x, y, 0.0)
                })
                .collect();
            FaceAdjacency::build(&self.faces, &positions)
        }

        /// The patches grown from the faces in `order`.
        fn patches(&self, adjacency: &FaceAdjacency, order: &[u32]) -> SurfacePatches {
            let geometry = FaceGeometry {
                areas: &self.areas,
                centroids: &self.centroids,
                normals: &self.normals,
                radii: &self.radii,
                order,
            };
            SurfacePatches::build(adjacency, &geometry)
        }

        /// The patches grown from the faces in index order.
        fn patches_in_order(&self) -> (FaceAdjacency, SurfacePatches) {
            let adjacency = self.adjacency();
            let order: Vec<u32> = (0..self.faces.len() as u32).collect();
            let patches = self.patches(&adjacency, &order);
            (adjacency, patches)
        }
    }

    #[test]
    fn a_coarse_surface_keeps_one_patch_per_face_and_its_face_graph() {
        let grid = Grid::new(10, 10);
        let adjacency = grid.adjacency();
        let order: Vec<u32> = (0..grid.faces.len() as u32).rev().collect();
        let patches = grid.patches(&adjacency, &order);
        assert_eq!(patches.count(), grid.faces.len());
        for f in 0..grid.faces.len() {
            assert_eq!(patches.of(f), Some(f));
            assert_eq!(patches.faces(f), &[f as u32]);
            assert_eq!(patches.neighbours(f), adjacency.neighbours(f));
        }
    }

    #[test]
    fn a_fine_surface_is_cut_into_connected_patches_of_the_target_area() {
        // 80 × 80 squares: 12 800 faces of area ½, so patches of 6400 / 2048 = 3.1, about 7 faces.
        let grid = Grid::new(80, 80);
        let (adjacency, patches) = grid.patches_in_order();
        let target = 6400.0 / SET_RESOLUTION as f64;
        let mut seen = vec![0; grid.faces.len()];
        let mut total = 0.0;
        for p in 0..patches.count() {
            let members = patches.faces(p);
            assert!(!members.is_empty());
            for &f in members {
                seen[f as usize] += 1;
                assert_eq!(patches.of(f as usize), Some(p));
            }
            let area: f64 = members.iter().map(|&f| grid.areas[f as usize]).sum();
            assert!((area - patches.area(p)).abs() < 1e-12);
            // Growth stops at the first face that reaches the target, and a fragment of less than half of it
            // joins a neighbour; on a flat grid every neighbour has the fragment's normal.
            assert!(area < 1.5 * target + 0.5 + 1e-12, "patch {p}: area {area}");
            assert!(area >= 0.5 * target, "patch {p}: area {area}");
            total += area;
            // Every vertex of the patch lies within its radius of the representative's centroid.
            let centre = grid.centroids[members[0] as usize];
            for &f in members {
                for v in grid.faces[f as usize] {
                    let (x, y) = grid.vertex(v);
                    let d = ((x - centre[0]).powi(2) + (y - centre[1]).powi(2)).sqrt();
                    assert!(d <= patches.radius(p) + 1e-12, "patch {p}: vertex at {d}");
                }
            }
            // Connected: every face reachable from the representative inside the patch.
            let mut reached = vec![members[0]];
            let mut i = 0;
            while i < reached.len() {
                for &h in adjacency.neighbours(reached[i] as usize) {
                    if members.contains(&h) && !reached.contains(&h) {
                        reached.push(h);
                    }
                }
                i += 1;
            }
            assert_eq!(reached.len(), members.len(), "patch {p} is not connected");
            // Neighbours: symmetric, and exactly the patches across the faces' edges.
            let mut across: Vec<u32> = members
                .iter()
                .flat_map(|&f| adjacency.neighbours(f as usize))
                .filter_map(|&h| patches.of(h as usize))
                .filter(|&q| q != p)
                .map(|q| q as u32)
                .collect();
            across.sort_unstable();
            across.dedup();
            assert_eq!(patches.neighbours(p), &across[..]);
            for &q in patches.neighbours(p) {
                assert!(patches.neighbours(q as usize).contains(&(p as u32)));
            }
        }
        assert!(
            seen.iter().all(|&s| s == 1),
            "every face in exactly one patch"
        );
        assert!((total - 6400.0).abs() < 1e-9);
        assert!(
            patches.count() <= SET_RESOLUTION * 5 / 4,
            "{} patches",
            patches.count()
        );
    }

    #[test]
    fn a_patch_does_not_fold_over_a_sharp_edge() {
        // The grid with its right half's normals turned by 90°: no patch holds faces of both halves.
        let mut grid = Grid::new(80, 80);
        for (n, c) in grid.normals.iter_mut().zip(&grid.centroids) {
            if c[0] >= 40.0 {
                *n = [1.0, 0.0, 0.0];
            }
        }
        let (_, patches) = grid.patches_in_order();
        for p in 0..patches.count() {
            let right = |f: &u32| grid.centroids[*f as usize][0] >= 40.0;
            let members = patches.faces(p);
            assert!(
                members.iter().all(right) || !members.iter().any(right),
                "patch {p} straddles the edge"
            );
        }
    }

    #[test]
    fn the_representative_is_the_face_nearest_the_patch_centroid() {
        let grid = Grid::new(80, 80);
        let (_, patches) = grid.patches_in_order();
        for p in (0..patches.count()).step_by(97) {
            let members = patches.faces(p);
            let mean = members.iter().fold([0.0; 3], |m, &f| {
                let c = grid.centroids[f as usize];
                [m[0] + c[0], m[1] + c[1], m[2] + c[2]]
            });
            let mean = mean.map(|m| m / members.len() as f64);
            let d = |f: u32| {
                let c = grid.centroids[f as usize];
                (c[0] - mean[0]).powi(2) + (c[1] - mean[1]).powi(2)
            };
            assert!(members.iter().all(|&f| d(members[0]) <= d(f)));
        }
    }
}
