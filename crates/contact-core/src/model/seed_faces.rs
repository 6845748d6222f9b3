//! A fixed number of faces spread evenly over a surface: where a global search for the best contact point
//! starts when no action line points to it (the solution sets of §4.3.1, the stretched arm). Their count
//! does not grow with the mesh, so that search costs the same on a 2k-face and a full-resolution mesh.
//!
//! Farthest-point sampling over the face centroids: the first seed is the face nearest the centroid of all
//! faces, each next one the face farthest from every seed chosen so far. Seeds then lie about
//! √(area / count) apart, and every point of the surface is within that spacing of one.

use parry3d_f64::math::Vector as GVec;

/// Seeds per surface: on the iiwa's links (0.03–0.16 m²) about 15–35 mm apart, finer than the width of the
/// valley a noisy solution set leaves in the residual, so a descent from the nearest seed finds it.
pub(crate) const SEED_FACES: usize = 128;

/// The seed faces of a surface with these face centroids, at most [`SEED_FACES`], in selection order.
pub(crate) fn seed_faces(centroids: &[GVec]) -> Vec<u32> {
    if centroids.is_empty() {
        return Vec::new();
    }
    let mean = centroids.iter().copied().sum::<GVec>() / centroids.len() as f64;
    let nearest_to = |p: GVec| {
        (0..centroids.len())
            .min_by(|&a, &b| {
                centroids[a]
                    .distance_squared(p)
                    .total_cmp(&centroids[b].distance_squared(p))
            })
            .unwrap_or(0)
    };
    let first = nearest_to(mean);
    let mut seeds = vec![first as u32];
    let mut distance: Vec<f64> = centroids
        .iter()
        .map(|c| c.distance_squared(centroids[first]))
        .collect();
    while seeds.len() < SEED_FACES.min(centroids.len()) {
        let (next, &farthest) = distance
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .unwrap_or((0, &0.0));
        if farthest <= 0.0 {
            break;
        }
        seeds.push(next as u32);
        for (d, c) in distance.iter_mut().zip(centroids) {
            *d = d.min(c.distance_squared(centroids[next]));
        }
    }
    seeds
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_cover_a_grid_evenly_and_never_repeat() {
        // 60 × 60 points on a unit square: 128 seeds leave no point farther than about 1.5/√128 from one.
        let n = 60;
        let points: Vec<GVec> = (0..n * n)
            .map(|i| {
                GVec::new(
                    (i % n) as f64 / (n - 1) as f64,
                    (i / n) as f64 / (n - 1) as f64,
                    0.0,
                )
            })
            .collect();
        let seeds = seed_faces(&points);
        assert_eq!(seeds.len(), SEED_FACES);
        let mut sorted = seeds.clone();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(sorted.len(), seeds.len());
        let cover = points
            .iter()
            .map(|p| {
                seeds
                    .iter()
                    .map(|&s| p.distance(points[s as usize]))
                    .fold(f64::INFINITY, f64::min)
            })
            .fold(0.0, f64::max);
        assert!(cover < 1.5 / (SEED_FACES as f64).sqrt(), "{cover}");
    }

    #[test]
    fn fewer_distinct_faces_than_seeds_give_each_once() {
        let points = [GVec::ZERO, GVec::X, GVec::X];
        assert_eq!(seed_faces(&points), vec![1, 0]);
        assert!(seed_faces(&[]).is_empty());
    }
}
