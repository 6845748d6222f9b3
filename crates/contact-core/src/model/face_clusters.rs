//! A shallow bounding-volume hierarchy for plane slicing: the faces split into spatially coherent clusters
//! of at most [`CLUSTER_SIZE`] by recursive median splits of their centroids along the longest axis, each
//! cluster with its box and its triangles stored contiguously.
//!
//! A plane through a link cuts O(√N) of its N faces, but a one-face-per-leaf BVH visits every internal node
//! whose box the plane meets on the way there: on the 2k-face iiwa meshes that traversal costs about twice a
//! plain scan of all faces. Here the plane is tested against the cluster boxes (a few dozen), and the
//! surviving clusters are scanned face by face from contiguous memory, which makes a slice several times
//! cheaper than either.

use parry3d_f64::math::Vector as GVec;
use parry3d_f64::shape::{TriMesh, Triangle};

/// Faces per cluster at most: small enough that a cut cluster is mostly faces near the plane, large enough
/// that the cluster boxes stay few.
const CLUSTER_SIZE: usize = 16;

#[derive(Clone, Copy, Debug)]
pub(crate) struct Cluster {
    pub mins: GVec,
    pub maxs: GVec,
    /// Range of this cluster's faces in [`FaceClusters::faces`] and [`FaceClusters::triangles`].
    pub start: u32,
    pub end: u32,
}

#[derive(Clone, Default)]
pub(crate) struct FaceClusters {
    pub clusters: Vec<Cluster>,
    /// Surface face index of each slot, cluster by cluster.
    pub faces: Vec<u32>,
    /// The triangle of each slot.
    pub triangles: Vec<Triangle>,
}

impl FaceClusters {
    pub fn build(mesh: &TriMesh) -> Self {
        let triangles: Vec<Triangle> = mesh.triangles().collect();
        let centroids: Vec<GVec> = triangles.iter().map(|t| (t.a + t.b + t.c) / 3.0).collect();
        let mut order: Vec<u32> = (0..triangles.len() as u32).collect();
        let mut ranges = Vec::new();
        split(&mut order, 0, &centroids, &mut ranges);
        let clusters: Vec<Cluster> = ranges
            .into_iter()
            .map(|(start, end)| {
                let (mut mins, mut maxs) =
                    (GVec::splat(f64::INFINITY), GVec::splat(f64::NEG_INFINITY));
                for &f in &order[start..end] {
                    let t = &triangles[f as usize];
                    for v in [t.a, t.b, t.c] {
                        mins = mins.min(v);
                        maxs = maxs.max(v);
                    }
                }
                Cluster {
                    mins,
                    maxs,
                    start: start as u32,
                    end: end as u32,
                }
            })
            .collect();
        Self {
            clusters,
            triangles: order.iter().map(|&f| triangles[f as usize]).collect(),
            faces: order,
        }
    }
}

/// Splits `order` (the slots from `offset` on) at the median centroid along the longest axis of the centroids'
/// box until a part holds at most [`CLUSTER_SIZE`] faces; appends each leaf's slot range.
fn split(order: &mut [u32], offset: usize, centroids: &[GVec], ranges: &mut Vec<(usize, usize)>) {
    if order.len() <= CLUSTER_SIZE {
        if !order.is_empty() {
            ranges.push((offset, offset + order.len()));
        }
        return;
    }
    let (mut mins, mut maxs) = (GVec::splat(f64::INFINITY), GVec::splat(f64::NEG_INFINITY));
    for &f in order.iter() {
        mins = mins.min(centroids[f as usize]);
        maxs = maxs.max(centroids[f as usize]);
    }
    let extent = maxs - mins;
    let axis = if extent.x >= extent.y && extent.x >= extent.z {
        0
    } else if extent.y >= extent.z {
        1
    } else {
        2
    };
    let middle = order.len() / 2;
    order.select_nth_unstable_by(middle, |&a, &b| {
        centroids[a as usize][axis].total_cmp(&centroids[b as usize][axis])
    });
    let (left, right) = order.split_at_mut(middle);
    split(left, offset, centroids, ranges);
    split(right, offset + middle, centroids, ranges);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clusters_partition_the_faces_and_bound_them() {
        // A 20 × 20 grid of unit squares, two triangles each: 800 faces.
        let n = 21;
        let vertices: Vec<GVec> = (0..n * n)
            .map(|i| GVec::new((i % n) as f64, (i / n) as f64, ((i % 7) as f64) * 0.1))
            .collect();
        let mut indices = Vec::new();
        for y in 0..n - 1 {
            for x in 0..n - 1 {
                let v = (y * n + x) as u32;
                indices.push([v, v + 1, v + n as u32 + 1]);
                indices.push([v, v + n as u32 + 1, v + n as u32]);
            }
        }
        let mesh = TriMesh::new(vertices, indices).expect("valid mesh");
        let clusters = FaceClusters::build(&mesh);
        let mut seen = vec![false; mesh.indices().len()];
        for c in &clusters.clusters {
            assert!((c.end - c.start) as usize <= CLUSTER_SIZE && c.end > c.start);
            for slot in c.start..c.end {
                let face = clusters.faces[slot as usize] as usize;
                assert!(!seen[face], "face {face} in two clusters");
                seen[face] = true;
                let t = clusters.triangles[slot as usize];
                assert_eq!(t, mesh.triangle(face as u32));
                for v in [t.a, t.b, t.c] {
                    assert!(v.cmpge(c.mins).all() && v.cmple(c.maxs).all());
                }
            }
        }
        assert!(seen.iter().all(|&s| s));
        assert!(clusters.clusters.len() <= 2 * mesh.indices().len() / CLUSTER_SIZE + 1);
    }
}
