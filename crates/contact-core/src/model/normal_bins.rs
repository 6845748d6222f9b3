//! Faces grouped by the direction of their outward normal, each group with its own BVH.
//!
//! The no-intersection fallback (Fig. 4.12c) looks for the surface point nearest to a line among the faces
//! whose friction cone (4.13) admits the force: typically a few percent of a link. A single BVH cannot prune
//! by that condition, so a best-first search visits most of the mesh near the line. With the faces split
//! into 26 direction groups (the directions to the neighbours of a cell in a 3×3×3 grid), a group whose
//! normals all lie farther than the cone's half-angle from the wanted direction is skipped whole.

use nalgebra::Vector3;
use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::partitioning::{Bvh, BvhBuildStrategy};
use parry3d_f64::shape::TriMesh;

/// One direction group.
#[derive(Clone)]
pub(crate) struct NormalBin {
    pub axis: Vector3<f64>,
    /// Largest angle between `axis` and the normal of a face in the group [rad].
    pub spread: f64,
    /// Face index (in the link surface) of each BVH leaf.
    pub faces: Vec<u32>,
    pub bvh: Bvh,
}

#[derive(Clone, Default)]
pub(crate) struct NormalBins {
    bins: Vec<NormalBin>,
}

impl NormalBins {
    pub fn build(mesh: &TriMesh, normals: &[Vector3<f64>]) -> Self {
        let axes: Vec<Vector3<f64>> = (0..27)
            .filter(|&i| i != 13)
            .map(|i| {
                let c = |d: i32| f64::from((i / d) % 3 - 1);
                Vector3::new(c(1), c(3), c(9)).normalize()
            })
            .collect();
        let mut members: Vec<Vec<u32>> = vec![Vec::new(); axes.len()];
        for (face, n) in normals.iter().enumerate() {
            let best = (0..axes.len())
                .max_by(|&a, &b| axes[a].dot(n).total_cmp(&axes[b].dot(n)))
                .unwrap_or(0);
            members[best].push(face as u32);
        }
        let bins = axes
            .into_iter()
            .zip(members)
            .filter(|(_, faces)| !faces.is_empty())
            .map(|(axis, faces)| {
                let spread = faces
                    .iter()
                    .map(|&f| normals[f as usize].angle(&axis))
                    .fold(0.0, f64::max);
                let leaves: Vec<Aabb> = faces
                    .iter()
                    .map(|&f| mesh.triangle(f).local_aabb())
                    .collect();
                NormalBin {
                    axis,
                    spread,
                    faces,
                    bvh: Bvh::from_leaves(BvhBuildStrategy::Binned, &leaves),
                }
            })
            .collect();
        Self { bins }
    }

    /// The groups that may hold a face whose outward normal is within `half_angle` of `direction` (unit).
    pub fn near(
        &self,
        direction: Vector3<f64>,
        half_angle: f64,
    ) -> impl Iterator<Item = &NormalBin> {
        self.bins
            .iter()
            .filter(move |b| b.axis.angle(&direction) <= half_angle + b.spread + 1e-9)
    }
}
