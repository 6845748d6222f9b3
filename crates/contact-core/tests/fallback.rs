//! No-intersection fallback (Fig. 4.12c): when noise pushes the action line off the surface, the estimate
//! still holds a candidate — the feasible surface point nearest to the line, flagged approximate.

mod common;

use contact_core::friction::in_friction_cone;
use contact_core::sim::{ForceDirection, Simulator};
use contact_core::{Config, Estimator, Kind, Kinematics, Method};

#[test]
fn noisy_lines_that_miss_still_give_feasible_surface_points() {
    let model = common::iiwa_2k();
    let config = Config {
        method: Method::Conventional,
        history_length: 0,
        tracking: false,
        ..contact_core::presets::iiwa::config()
    };
    let (mu, sigma) = (config.friction, config.torque_sigma.clone());
    let mut estimator = Estimator::new(model, config).unwrap();
    let mut sim = Simulator::new(model, 31);
    let mut kin = Kinematics::new(model);
    let (mut approximate, mut empty_with_line) = (0, 0);
    for i in 0..3000 {
        let link = 5 + i % 3;
        let q = sim.random_configuration(0.0);
        let contact = sim
            .contact(&q, link, 100.0, ForceDirection::FrictionCone { mu })
            .unwrap();
        let mut tau = sim.torques(&q, &contact);
        sim.add_noise(&mut tau, &sigma);
        let estimate = estimator.estimate(&q, &tau).unwrap();
        if estimate.candidates().is_empty() && estimate.kind() == Kind::NoIntersection {
            empty_with_line += 1;
        }
        kin.update(model, &q);
        for c in estimate.candidates().iter().filter(|c| c.approximate) {
            approximate += 1;
            let surface = model.surface(c.link).unwrap();
            let pose = kin.link_pose(c.link);
            let local = pose.inverse_transform_point(&c.point);
            let (_, _, distance) = surface.closest_point(&local);
            assert!(
                distance < 1e-9,
                "approximate point {distance} m off the surface"
            );
            let inward = -(pose.rotation * surface.normal(c.face));
            assert!(
                in_friction_cone(&inward, &c.force, mu),
                "fallback force outside the cone"
            );
        }
    }
    assert_eq!(
        empty_with_line, 0,
        "estimates with an action line but no candidate"
    );
    assert!(
        approximate > 100,
        "the noise must exercise the fallback ({approximate} cases)"
    );
}
