//! The outline of a triangle mesh in a plane, as a short closed polyline: slice, convex hull, simplify. Used
//! once, at construction, to cut a planar arm's surfaces from a spatial robot's meshes.
//!
//! **Slice.** A triangle whose vertices lie on both sides of the plane (signed distances d_a, d_b, d_c)
//! crosses it along the segment between the points of its two crossing edges, a + d_a/(d_a − d_b) (b − a).
//! **Hull.** The convex hull of those points (Andrew's monotone chain) is the outline a flat object pushed
//! against the link in the plane can touch, up to concave waists. **Simplify.** Visvalingam–Whyatt: the
//! node whose triangle with its neighbours has the least area is removed until `max_segments` remain; on a
//! convex polygon this keeps it convex and cuts the least area.

use nalgebra::{Point2, Point3, Vector3};

/// The points where `triangles` cross the plane through `origin` with unit normal `normal`, in the
/// plane's coordinates (x, y) = ((v − origin)·x_axis, (v − origin)·y_axis).
pub(crate) fn slice(
    triangles: impl IntoIterator<Item = [Point3<f64>; 3]>,
    origin: &Point3<f64>,
    normal: &Vector3<f64>,
    axes: (&Vector3<f64>, &Vector3<f64>),
) -> Vec<Point2<f64>> {
    let mut points = Vec::new();
    for triangle in triangles {
        let d = triangle.map(|v| (v - origin).dot(normal));
        for (i, j) in [(0, 1), (1, 2), (2, 0)] {
            if (d[i] < 0.0) != (d[j] < 0.0) {
                let v = triangle[i] + (triangle[j] - triangle[i]) * (d[i] / (d[i] - d[j]));
                let r = v - origin;
                points.push(Point2::new(r.dot(axes.0), r.dot(axes.1)));
            }
        }
    }
    points
}

/// The convex hull of `points`, counter-clockwise, without collinear nodes.
pub(crate) fn convex_hull(mut points: Vec<Point2<f64>>) -> Vec<Point2<f64>> {
    points.retain(|p| p.x.is_finite() && p.y.is_finite());
    points.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    points.dedup();
    if points.len() < 3 {
        return points;
    }
    let chain = |ordered: &mut dyn Iterator<Item = &Point2<f64>>| {
        let mut chain: Vec<Point2<f64>> = Vec::new();
        for p in ordered {
            while let [.., o, a] = chain[..] {
                if (a - o).perp(&(p - o)) > 0.0 {
                    break;
                }
                chain.pop();
            }
            chain.push(*p);
        }
        // The last point starts the other chain.
        chain.pop();
        chain
    };
    let mut hull = chain(&mut points.iter());
    hull.extend(chain(&mut points.iter().rev()));
    hull
}

/// `polygon` (closed) reduced to at most `max_segments` nodes by Visvalingam–Whyatt.
pub(crate) fn simplify(mut polygon: Vec<Point2<f64>>, max_segments: usize) -> Vec<Point2<f64>> {
    while polygon.len() > max_segments.max(3) {
        let m = polygon.len();
        let area = |i: usize| {
            let (a, b, c) = (polygon[(i + m - 1) % m], polygon[i], polygon[(i + 1) % m]);
            (b - a).perp(&(c - a)).abs()
        };
        let Some(least) = (0..m).min_by(|&i, &j| area(i).total_cmp(&area(j))) else {
            break;
        };
        polygon.remove(least);
    }
    polygon
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A cube sliced through its middle is its square; the hull drops the interior points and the
    /// simplification keeps the four corners.
    #[test]
    fn a_sliced_cube_is_its_square() {
        let corners = [
            [0, 1, 3, 2],
            [4, 6, 7, 5],
            [0, 4, 5, 1],
            [2, 3, 7, 6],
            [0, 2, 6, 4],
            [1, 5, 7, 3],
        ];
        let vertex =
            |i: usize| Point3::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64);
        let triangles = corners.iter().flat_map(|q| {
            [
                [vertex(q[0]), vertex(q[1]), vertex(q[2])],
                [vertex(q[0]), vertex(q[2]), vertex(q[3])],
            ]
        });
        let (x, y) = (Vector3::x(), Vector3::y());
        let points = slice(
            triangles,
            &Point3::new(0.0, 0.0, 0.5),
            &Vector3::z(),
            (&x, &y),
        );
        let mut hull = simplify(convex_hull(points), 20);
        assert_eq!(hull.len(), 4, "{hull:?}");
        hull.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
        let expected = [(0.0, 0.0), (0.0, 1.0), (1.0, 0.0), (1.0, 1.0)];
        for (p, e) in hull.iter().zip(expected) {
            assert!((p - Point2::new(e.0, e.1)).norm() < 1e-12, "{hull:?}");
        }
        let octagon: Vec<_> = (0..8)
            .map(|i| {
                let a = i as f64 * std::f64::consts::FRAC_PI_4;
                Point2::new(a.cos(), a.sin())
            })
            .collect();
        assert_eq!(simplify(octagon, 5).len(), 5);
    }
}
