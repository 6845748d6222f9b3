//! The planar physics the planar tests check the crate against, computed here from the thesis's equations:
//! joint positions (1.8), torques τ_i = (p − O_i) × F (1.5)–(1.7), inward normals from each outline's
//! orientation and the friction cone (1.9).

use contact_core::planar::{PlanarArm, Polyline};
use nalgebra::{Point2, Vector2};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

pub const MU: f64 = 0.5;
pub const FORCE: f64 = 100.0;

/// A convex stadium around the segment [0, L] of radius r, counter-clockwise, 2·(half + 1) nodes.
pub fn stadium(length: f64, radius: f64, half: usize) -> Polyline {
    let mut nodes = Vec::new();
    for (centre, start) in [(length, -0.5), (0.0, 0.5)] {
        for i in 0..=half {
            let a = std::f64::consts::PI * (start + i as f64 / half as f64);
            nodes.push(Point2::new(centre + radius * a.cos(), radius * a.sin()));
        }
    }
    Polyline::closed(nodes)
}

/// Four links of the iiwa's planar proportions, stadium outlines of 16 segments.
pub fn bar_arm() -> PlanarArm {
    let lengths = [0.36, 0.42, 0.40, 0.126];
    let surfaces = lengths.iter().map(|&l| stadium(l, 0.07, 7)).collect();
    PlanarArm::new(&lengths, surfaces, None).unwrap()
}

pub fn cross(a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

pub fn rotate(theta: f64, v: &Vector2<f64>) -> Vector2<f64> {
    let (s, c) = theta.sin_cos();
    Vector2::new(c * v.x - s * v.y, s * v.x + c * v.y)
}

/// O_1 … O_{n+1} and θ_1 … θ_n (1.8).
pub fn kinematics(arm: &PlanarArm, q: &[f64]) -> (Vec<Point2<f64>>, Vec<f64>) {
    let (mut joints, mut thetas) = (vec![Point2::origin()], Vec::new());
    let mut theta = 0.0;
    for ((qi, offset), length) in q.iter().zip(arm.joint_offsets()).zip(arm.link_lengths()) {
        theta += qi + offset;
        let last = *joints.last().unwrap();
        joints.push(last + rotate(theta, &Vector2::new(*length, 0.0)));
        thetas.push(theta);
    }
    (joints, thetas)
}

/// τ = J_kᵀ(p) F (1.5)–(1.7), zero past k.
pub fn torques(joints: &[Point2<f64>], n: usize, truth: &Truth) -> Vec<f64> {
    (0..n)
        .map(|i| {
            if i < truth.link {
                cross(&(truth.point - joints[i]), &truth.force)
            } else {
                0.0
            }
        })
        .collect()
}

#[derive(Clone, Copy, Debug)]
pub struct Truth {
    pub link: usize,
    pub point: Point2<f64>,
    pub force: Vector2<f64>,
}

/// A contact on `link` (from 1), uniform along its outline, with a force of |F| = 100 N whose angle to the
/// inward normal is uniform within `cone_fraction` of atan μ.
pub fn random_contact(
    rng: &mut ChaCha8Rng,
    arm: &PlanarArm,
    q: &[f64],
    link: usize,
    cone_fraction: f64,
) -> Truth {
    let nodes = arm.surface(link).unwrap().nodes();
    let m = nodes.len();
    let area: f64 = (0..m)
        .map(|i| cross(&nodes[i].coords, &nodes[(i + 1) % m].coords))
        .sum();
    let lengths: Vec<f64> = (0..m)
        .map(|i| (nodes[(i + 1) % m] - nodes[i]).norm())
        .collect();
    let mut u = rng.random_range(0.0..lengths.iter().sum::<f64>());
    let mut i = 0;
    while u > lengths[i] {
        u -= lengths[i];
        i += 1;
    }
    let (a, b) = (nodes[i], nodes[(i + 1) % m]);
    let local = a + (b - a) * (u / lengths[i]).clamp(0.02, 0.98);
    let d = (b - a).normalize();
    let inward = Vector2::new(-d.y, d.x) * area.signum();
    let (joints, thetas) = kinematics(arm, q);
    let angle = cone_fraction * MU.atan() * rng.random_range(-1.0..1.0);
    Truth {
        link,
        point: joints[link - 1] + rotate(thetas[link - 1], &local.coords),
        force: FORCE * rotate(thetas[link - 1] + angle, &inward),
    }
}

/// Where the line through `a` along `d` enters link `link`'s outline at `q` (the crossing whose inward
/// normal has d·n > 0).
pub fn entry_point(
    arm: &PlanarArm,
    q: &[f64],
    link: usize,
    a: &Point2<f64>,
    d: &Vector2<f64>,
) -> Point2<f64> {
    let (joints, thetas) = kinematics(arm, q);
    let nodes: Vec<Point2<f64>> = arm
        .surface(link)
        .unwrap()
        .nodes()
        .iter()
        .map(|s| joints[link - 1] + rotate(thetas[link - 1], &s.coords))
        .collect();
    let m = nodes.len();
    let area: f64 = (0..m)
        .map(|i| cross(&nodes[i].coords, &nodes[(i + 1) % m].coords))
        .sum();
    (0..m)
        .find_map(|i| {
            let (s, e) = (nodes[i], nodes[(i + 1) % m]);
            let inward = Vector2::new(-(e - s).y, (e - s).x) * area.signum();
            // s + u (e − s) = a + t d.
            let denominator = cross(&(e - s), d);
            let u = cross(&(a - s), d) / denominator;
            ((0.0..=1.0).contains(&u) && d.dot(&inward) > 0.0).then(|| s + u * (e - s))
        })
        .unwrap()
}

/// A configuration whose first three joints are never within 0.1 rad of collinear, so links 3 and 4 have
/// rank(J^w_k) = 3.
pub fn random_configuration(rng: &mut ChaCha8Rng) -> Vec<f64> {
    (0..4)
        .map(|i| {
            loop {
                let q: f64 = rng.random_range(-2.0..2.0);
                if i != 1 || q.sin().abs() > 0.1 {
                    break q;
                }
            }
        })
        .collect()
}

pub fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    // Box–Muller.
    let (u, v): (f64, f64) = (rng.random_range(f64::EPSILON..1.0), rng.random());
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}
