//! The iiwa's shoulder point and the lines through it, for the tests of the contacts whose torques depend
//! on the moment about it alone (links 3–4: `shoulder_mirrors.rs`, `tracked_set.rs`).

use contact_core::Kinematics;
use nalgebra::{Point3, Vector3};

/// The point where axes 1 and 2 meet (the iiwa's shoulder point), world frame: the least-squares meeting
/// point of the two lines.
pub fn shoulder(kin: &Kinematics) -> Point3<f64> {
    let (o1, e1) = (kin.joint_origin(1), kin.joint_axis(1));
    let (o2, e2) = (kin.joint_origin(2), kin.joint_axis(2));
    let w = o1 - o2;
    let (b, d, e) = (e1.dot(&e2), e1.dot(&w), e2.dot(&w));
    let denominator = 1.0 - b * b;
    let s = (b * e - d) / denominator;
    let t = (e - b * d) / denominator;
    nalgebra::center(&(o1 + e1 * s), &(o2 + e2 * t))
}

/// Where the line a + c·d meets triangle [v0, v1, v2] (Möller–Trumbore): its c.
pub fn line_meets(
    a: &Point3<f64>,
    d: &Vector3<f64>,
    [v0, v1, v2]: [Point3<f64>; 3],
) -> Option<f64> {
    let (e1, e2) = (v1 - v0, v2 - v0);
    let h = d.cross(&e2);
    let det = e1.dot(&h);
    if det.abs() < 1e-14 {
        return None;
    }
    let s = a - v0;
    let u = s.dot(&h) / det;
    let q = s.cross(&e1);
    let v = d.dot(&q) / det;
    (u >= 0.0 && v >= 0.0 && u + v <= 1.0).then(|| e2.dot(&q) / det)
}
