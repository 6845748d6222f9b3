//! The tracked set (`Estimate::tracked_set`, issue 15): the faces that explain every call since a contact's
//! onset under one point fixed on the link and one force fixed in the link frame, within the χ² test of the
//! point's two coordinates at 99.9 %.
//!
//! Held still, a push on link 3 of the iiwa is explained exactly by every point S + c(p − S) of the surface
//! with the force F/c (S the shoulder point, where axes 1–3 meet): the moment about S, (p − S) × F, which
//! is all that τ₁..τ₃ measure, is the same, and τ₄..τ₇ feel nothing. So the honest set holds the whole curve
//! the plane through S normal to M_S cuts from the surface, the truth and its mirror on it alike, and
//! nothing off that plane. These tests compute S, the plane and the mirror from the kinematics alone.

mod common;

use common::shoulder::{line_meets, shoulder};

use contact_core::sim::{ForceDirection, Simulator};
use contact_core::{Estimate, Estimator, IIWA_TORQUE_SIGMA, Kinematics, RobotModel};
use nalgebra::{Point3, Vector3};

/// Calls of each push: 0.3 s at 1 kHz, nine rounds of the set's evaluation.
const CALLS: usize = 300;
/// A member holds a point when its face lies this close to it (the single-sample sets' radius) \[m\].
const RADIUS: f64 = 0.005;

/// Distance from `x` to `face` of link k (link frame points).
fn face_distance(model: &RobotModel, k: usize, face: usize, x: &Point3<f64>) -> f64 {
    let surface = model.surface(k).expect("link has a surface");
    (surface.closest_point_on_face(face, x) - x).norm()
}

/// The estimate after `CALLS` calls of a push held still: τ = J_kᵀF (1.11) plus Table 4.8 noise of seed
/// `seed`.
fn still_push(
    model: &RobotModel,
    q: &[f64],
    link: usize,
    point: &Point3<f64>,
    force: &Vector3<f64>,
    seed: u64,
) -> Estimate {
    let mut kin = Kinematics::new(model);
    kin.update(model, q);
    let mut exact = vec![0.0; model.n_joints()];
    kin.joint_torques(link, point, force, &mut exact);
    let mut sim = Simulator::new(model, seed);
    let mut estimator =
        Estimator::new(model, contact_core::presets::iiwa::config()).expect("valid config");
    let mut call = || {
        let mut tau = exact.clone();
        sim.add_noise(&mut tau, &IIWA_TORQUE_SIGMA);
        tau
    };
    for _ in 1..CALLS {
        let tau = call();
        estimator.estimate(q, &tau).expect("a valid call");
    }
    let tau = call();
    estimator.estimate(q, &tau).expect("a valid call").clone()
}

/// A link-3 push held still whose line through the shoulder leaves the surface again at a point where
/// F/c is inside the μ = 0.5 cone: the truth (world point, force), its mirror (world point, force) and q.
type MirroredPush = (
    Vec<f64>,
    Point3<f64>,
    Vector3<f64>,
    Point3<f64>,
    Vector3<f64>,
);

fn mirrored_link_3_push(model: &RobotModel) -> MirroredPush {
    let surface = model.surface(3).expect("link 3 has a surface");
    let cos_cone = 0.5f64.atan().cos();
    let mut sim = Simulator::new(model, 15);
    let mut kin = Kinematics::new(model);
    for _ in 0..200 {
        let q = sim.random_configuration(0.3);
        let contact = sim
            .contact(&q, 3, 60.0, ForceDirection::FrictionCone { mu: 0.5 })
            .expect("link 3 has a surface");
        kin.update(model, &q);
        let s = shoulder(&kin);
        let lever = contact.point - s;
        let pose = *kin.link_pose(3);
        let (a, d) = (
            pose.inverse_transform_point(&s),
            pose.inverse_transform_vector(&lever),
        );
        for face in 0..surface.face_count() {
            let Some(c) = line_meets(&a, &d, surface.vertices(face)) else {
                continue;
            };
            if (c - 1.0).abs() < 0.2 || c.abs() < 0.2 {
                continue;
            }
            let force = contact.force / c;
            let inward = pose.rotation * -surface.normal(face);
            if inward.dot(&force) >= cos_cone * force.norm() {
                return (q, contact.point, contact.force, s + lever * c, force);
            }
        }
    }
    panic!("no link-3 push with a mirror inside the cone in 200 draws");
}

/// The truth and its exact mirror are both members, every member lies on the plane through S normal to
/// M_S (within the noise's band), and the set spans the curve between them: the set stays a set. The
/// tracker's bank of Gaussian hypotheses cannot hold it (issue 15: 22.8 % "truth held" on link 3, still).
#[test]
fn a_still_link_3_push_is_tracked_as_its_whole_curve() {
    let model = common::iiwa_2k();
    let (q, point, force, mirror, mirror_force) = mirrored_link_3_push(model);
    let mut kin = Kinematics::new(model);
    kin.update(model, &q);
    // The mirror explains the torques exactly: the premise, checked independently of the estimator.
    let (mut truth_tau, mut mirror_tau) = (vec![0.0; 7], vec![0.0; 7]);
    kin.joint_torques(3, &point, &force, &mut truth_tau);
    kin.joint_torques(3, &mirror, &mirror_force, &mut mirror_tau);
    for (a, b) in truth_tau.iter().zip(&mirror_tau) {
        assert!(
            (a - b).abs() < 1e-9 * (1.0 + a.abs()),
            "{truth_tau:?} vs {mirror_tau:?}"
        );
    }

    let estimate = still_push(model, &q, 3, &point, &force, 7);
    let set = estimate.tracked_set();
    let pose = *kin.link_pose(3);
    let holds = |x: &Point3<f64>| {
        let local = pose.inverse_transform_point(x);
        set.iter()
            .any(|m| m.link == 3 && face_distance(model, 3, m.face, &local) <= RADIUS)
    };
    assert!(
        holds(&point),
        "the truth is outside the tracked set of {} members",
        set.len()
    );
    assert!(
        holds(&mirror),
        "the mirror {:.1} mm from the truth is outside the set",
        1e3 * (mirror - point).norm()
    );

    let s = shoulder(&kin);
    let plane = (point - s).cross(&force).normalize();
    let off_plane = set
        .iter()
        .map(|m| (m.point - s).dot(&plane).abs())
        .fold(0.0, f64::max);
    assert!(
        off_plane <= RADIUS,
        "a member lies {:.1} mm off the shoulder plane",
        1e3 * off_plane
    );
    let total: f64 = set.iter().map(|m| m.probability).sum();
    assert!(
        (total - 1.0).abs() < 1e-9,
        "the members' mass sums to {total}"
    );
}

/// A link-6 push, which one sample already places (six torques, five unknowns), held still: over 20 noise
/// draws the set holds the truth every time — the χ² bound of two degrees of freedom at 99.9 % misses it
/// in one draw of 1000 — and stays within a couple of centimetres. A statistic that counted the force prior
/// or the Occam factor once per call would move its least away from the truth as the calls add up.
#[test]
fn a_still_link_6_push_is_covered_by_a_small_set_in_every_noise_draw() {
    let model = common::iiwa_2k();
    let mut sim = Simulator::new(model, 6);
    let q = sim.random_configuration(0.3);
    let contact = sim
        .contact(&q, 6, 60.0, ForceDirection::FrictionCone { mu: 0.5 })
        .expect("link 6 has a surface");
    for seed in 0..20 {
        let estimate = still_push(model, &q, 6, &contact.point, &contact.force, 100 + seed);
        let set = estimate.tracked_set();
        let held = set.iter().any(|m| {
            m.link == 6 && face_distance(model, 6, m.face, &contact.point_local) <= RADIUS
        });
        assert!(
            held,
            "seed {seed}: the truth is outside the set of {} members",
            set.len()
        );
        let farthest = set
            .iter()
            .map(|m| (m.point - contact.point).norm())
            .fold(0.0, f64::max);
        assert!(
            farthest < 0.02,
            "seed {seed}: a member {:.1} mm from the truth",
            1e3 * farthest
        );
    }
}
