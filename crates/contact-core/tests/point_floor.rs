//! The floor the torques put under a single sample's point error (issue 14's targets for links 5–7): the
//! Cramér–Rao bound of the contact point at the truth, computed independently of the estimator.
//!
//! For a contact at p with force F on link k, the torques τ = J_k(p)ᵀF + ε (1.11), ε ~ N(0, Σ_τ) (Table 4.8),
//! depend on the five unknowns (F, u), u the point's coordinates in the surface's tangent plane. The Fisher
//! information is I = Σ_i w_i g_i g_iᵀ over the joints i ≤ k, g_i = [c_i; (F × e_i)·t₁; (F × e_i)·t₂],
//! c_i = e_i × (p − p_i) (the rows of (4.36)–(4.37) restricted to the plane), w_i = 1/σ_i². Any unbiased
//! estimate of u has covariance ≥ I⁻¹_uu. Drawing δu ~ N(0, I⁻¹_uu) per case gives the point errors an
//! efficient estimator would have; their median over the protocol's cases is the floor. The cases are those
//! of `contactid eval`'s random family: uniform configurations, |F| = 100 N uniform in the μ = 0.5 cone.

use contact_core::sim::{ForceDirection, Simulator};
use contact_core::{IIWA_TORQUE_SIGMA, Kinematics, RobotModel};
use nalgebra::{SMatrix, SVector, Vector2, Vector3};

/// Median |δp| [m] and median √tr cov(F) [N] of an efficient unbiased estimator on `cases` contacts of
/// `link`.
fn floor_medians(model: &RobotModel, link: usize, cases: usize) -> (f64, f64) {
    let mut sim = Simulator::new(model, 2026);
    let mut kin = Kinematics::new(model);
    let weights = IIWA_TORQUE_SIGMA.map(|s| 1.0 / (s * s));
    let (mut errors, mut forces) = (Vec::new(), Vec::new());
    for _ in 0..cases {
        let q = sim.random_configuration(0.0);
        let c = sim
            .contact(&q, link, 100.0, ForceDirection::FrictionCone { mu: 0.5 })
            .expect("iiwa links have surfaces");
        kin.update(model, &q);
        let n = c.inward_normal;
        let t1 = n
            .cross(&if n.x.abs() < 0.6 {
                Vector3::x()
            } else {
                Vector3::y()
            })
            .normalize();
        let t2 = n.cross(&t1);
        let mut information = SMatrix::<f64, 5, 5>::zeros();
        for i in 1..=link {
            let lever = kin.point_jacobian_column(i, &c.point);
            let turn = c.force.cross(&kin.joint_axis(i));
            let g =
                SVector::<f64, 5>::from([lever.x, lever.y, lever.z, turn.dot(&t1), turn.dot(&t2)]);
            information += g * g.transpose() * weights[i - 1];
        }
        // A 10⁶ N prior only regularises the directions the torques leave free (the shoulder line of
        // links 3–4), where an unbiased estimate does not exist.
        for j in 0..3 {
            information[(j, j)] += 1e-12;
        }
        let Some(covariance) = information.try_inverse() else {
            continue;
        };
        forces.push(covariance.fixed_view::<3, 3>(0, 0).trace().sqrt());
        let point = covariance.fixed_view::<2, 2>(3, 3).into_owned();
        let Some(root) = point.cholesky() else {
            continue;
        };
        for _ in 0..20 {
            let z = Vector2::new(sim.standard_normal(), sim.standard_normal());
            errors.push((root.l() * z).norm());
        }
    }
    errors.sort_by(f64::total_cmp);
    forces.sort_by(f64::total_cmp);
    (errors[errors.len() / 2], forces[forces.len() / 2])
}

#[test]
fn one_sample_cannot_place_a_wrist_contact_within_the_thesis_means() {
    let model = RobotModel::iiwa14().expect("bundled model");
    let floors: Vec<f64> = [5, 6, 7]
        .iter()
        .map(|&k| floor_medians(&model, k, 300).0)
        .collect();
    println!(
        "median point error of an efficient estimator: link 5 {:.2} mm, link 6 {:.2} mm, link 7 {:.2} mm",
        1e3 * floors[0],
        1e3 * floors[1],
        1e3 * floors[2]
    );
    // The targets asked for medians of 5.20, 2.57 and 1.89 mm (Table 4.15's means of EA2) from one sample.
    assert!(floors[0] > 5.20e-3, "link 5 floor {} m", floors[0]);
    assert!(floors[1] > 2.57e-3, "link 6 floor {} m", floors[1]);
    assert!(floors[2] > 1.89e-3, "link 7 floor {} m", floors[2]);
    // And the floor is a millimetre figure, not an artefact: within a few centimetres on link 5, whose five
    // torques only just determine its five unknowns, and under a centimetre on links 6–7.
    assert!(
        floors[0] < 0.05 && floors[1..].iter().all(|&f| f < 0.01),
        "{floors:?}"
    );
}

#[test]
fn one_sample_leaves_a_shoulder_link_contact_s_force_open_by_more_than_the_target() {
    let model = RobotModel::iiwa14().expect("bundled model");
    let spreads: Vec<f64> = (3..=7).map(|k| floor_medians(&model, k, 200).1).collect();
    println!("median √tr cov(F) of an efficient estimator, links 3–7: {spreads:.1?} N");
    // Links 3–4 leave the force free along the line through the shoulder (only the 10⁶ N prior bounds it):
    // a median force error of 5 N over links 3–7 is beyond any unbiased estimate, so a prior decides there.
    assert!(spreads[0] > 1e5 && spreads[1] > 1e5, "{spreads:?}");
    assert!(spreads[2..].iter().all(|&s| s < 20.0), "{spreads:?}");
}
