//! What exact torques leave to choose (issue 14's noise-free target: the selected candidate within 1 mm of
//! the truth on links 5–7 in ≥ 99.5 % of the random, normal and through-axis cases).
//!
//! Without noise the torques still do not always name one contact: the line of action of F may meet another
//! link of the k-range too (a force through joint k + 1's axis leaves τ_{k+1} = 0, and a point on link k + 1
//! on the same line gives the same wrench), or a second point of the same link, with the force inside the
//! friction cone there. Such a contact explains the torques exactly — its residual is that of the truth,
//! zero — and no estimate from the torques alone can tell the two apart: only the prior chooses. This test
//! draws the protocol's cases without noise on the mesh the estimator uses (so that the truth lies exactly
//! on its surface), and for every selection more than 1 mm from the truth checks independently of the
//! estimator — from the joint axes and origins alone, τ_i = e_i · ((p − o_i) × F) — whether the selected
//! contact reproduces the torques within the χ² test at the σ the estimator is told, with its force inside its
//! face's cone. It asserts that every such selection does: the decision never prefers a contact the torques
//! reject to the truth, so a case to which the torques leave one answer is answered within 1 mm; and it prints how
//! many cases have another, the floor of the target. With noise, the same independent misfit checks
//! that every candidate and set member reports the residual of its own point and force.

mod common;

use contact_core::evaluation::{Family, Protocol, draw_cases};
use contact_core::{Estimator, IIWA_TORQUE_SIGMA, Kinematics, RobotModel};
use nalgebra::{Point3, Vector3};

/// Σ_i (τ_i − e_i · ((p − o_i) × F))²/σ_i² over every joint, the prediction zero beyond the contact's link.
fn weighted_misfit(
    model: &RobotModel,
    kin: &Kinematics,
    tau: &[f64],
    sigmas: &[f64],
    (link, point, force): (usize, &Point3<f64>, &Vector3<f64>),
) -> f64 {
    (1..=model.n_joints())
        .map(|i| {
            let predicted = if i <= link {
                kin.joint_axis(i)
                    .dot(&(point - kin.joint_origin(i)).cross(force))
            } else {
                0.0
            };
            ((tau[i - 1] - predicted) / sigmas[i - 1]).powi(2)
        })
        .sum()
}

/// χ²₂ at 99.9 %: the test a contact passes with F and its point's two surface coordinates fitted to the
/// n = 7 torques (n − 5 = 2 degrees of freedom).
const CHI2_2_999: f64 = 13.816;

/// How the protocol's noise-free cases of links 5–7 fare when the estimator is told the torques carry
/// noise of σ_i on joint i: the cases, those selected within 1 mm, those selected off the truth at a
/// contact the torques cannot reject at those σ (Σ Δτ_i²/σ_i² within χ²₂(0.999), the force in its face's cone),
/// and a description of every other.
fn classify(sigmas: &[f64]) -> (usize, usize, usize, Vec<String>) {
    let model = common::iiwa_2k();
    let config = contact_core::Config {
        torque_sigma: sigmas.to_vec(),
        ..common::independent()
    };
    let cone_cos = 1.0 / (1.0 + config.friction * config.friction).sqrt();
    let protocol = Protocol {
        cases: 600,
        links: vec![5, 6, 7],
        families: vec![Family::Random, Family::Normal, Family::ThroughAxis],
        noise: None,
        force: 100.0,
        mu: 0.5,
        seed: 1,
    };
    let cases = draw_cases(model, &protocol).expect("the bundled iiwa draws every family");
    let mut estimator = Estimator::new(model, config).expect("valid config");
    let mut kin = Kinematics::new(model);
    let (mut within, mut alternatives, mut others) = (0, 0, Vec::new());
    for (i, case) in cases.iter().enumerate() {
        kin.update(model, &case.q);
        let estimate = estimator.estimate(&case.q, &case.tau).expect("valid input");
        let Some(selected) = estimate.selected() else {
            others.push(format!("case {i}: nothing selected"));
            continue;
        };
        let off = (selected.point - case.contact.point).norm();
        if off <= 1e-3 {
            within += 1;
            continue;
        }
        let misfit = weighted_misfit(
            model,
            &kin,
            &case.tau,
            sigmas,
            (selected.link, &selected.point, &selected.force),
        );
        let normal = model
            .surface(selected.link)
            .map(|s| kin.link_pose(selected.link).rotation * s.normal(selected.face))
            .expect("a selected link has a surface");
        let in_cone = -normal.dot(&selected.force) >= cone_cos * selected.force.norm() - 1e-9;
        if misfit <= CHI2_2_999 && in_cone {
            alternatives += 1;
        } else {
            others.push(format!(
                "case {i}: link {} selected {:.1} mm off on link {}, Σ Δτ_i²/σ_i² {misfit:.2e}, in the cone \
                 {in_cone}",
                case.contact.link,
                1e3 * off,
                selected.link,
            ));
        }
    }
    (cases.len(), within, alternatives, others)
}

/// Prints the counts and asserts that every selection off the truth is a contact the torques cannot reject.
fn assert_only_alternatives(sigmas: &[f64]) {
    let (n, within, alternatives, others) = classify(sigmas);
    println!(
        "noise-free, links 5–7, random / normal / through-axis, the estimator told σ = {sigmas:?} N·m: {n} \
         cases, the selection within 1 mm in {within} ({:.1} %), off the truth at a contact the torques \
         cannot reject in {alternatives} ({:.1} %), other {}",
        100.0 * within as f64 / n as f64,
        100.0 * alternatives as f64 / n as f64,
        others.len()
    );
    assert!(others.is_empty(), "{}", others.join("\n"));
}

/// Told that the torques are exact (σ = 10⁻⁴ N·m), the estimator selects the truth, or a contact that
/// reproduces the torques to that σ: the torques leave the latter in about one case in ten.
#[test]
fn told_exact_torques_the_selection_is_the_truth_or_an_exact_alternative() {
    assert_only_alternatives(&[1e-4; 7]);
}

/// Told Table 4.8's noise (as `contactid eval --noise-free` runs it), the selection off the truth is still a
/// contact those torques cannot reject: the prior chooses among what the noise allows.
#[test]
fn told_table_4_8_noise_the_selection_is_one_the_torques_allow() {
    assert_only_alternatives(&IIWA_TORQUE_SIGMA);
}

/// With Table 4.8's noise, on the protocol's whole mix (links 3–7, the four families), every candidate and
/// every member of the thick set reports the residual of its own point and force: the weighted misfit
/// computed here from the joint axes alone. (A member admitted at its face's best point once reported that
/// point's residual beside the face's centroid.)
#[test]
fn every_reported_residual_is_that_of_its_own_point_and_force() {
    let (model, truth) = (common::iiwa_2k(), common::iiwa_full());
    let protocol = Protocol {
        cases: 250,
        links: vec![3, 4, 5, 6, 7],
        families: vec![
            Family::Random,
            Family::Normal,
            Family::ThroughAxis,
            Family::Stretched,
        ],
        noise: Some(IIWA_TORQUE_SIGMA.to_vec()),
        force: 100.0,
        mu: 0.5,
        seed: 3,
    };
    let cases = draw_cases(truth, &protocol).expect("the bundled iiwa draws every family");
    let mut estimator = Estimator::new(model, common::independent()).expect("valid config");
    let mut kin = Kinematics::new(model);
    let (mut checked, mut wrong) = (0, Vec::new());
    for (i, case) in cases.iter().enumerate() {
        kin.update(model, &case.q);
        let estimate = estimator.estimate(&case.q, &case.tau).expect("valid input");
        let reported = estimate
            .candidates()
            .iter()
            .map(|c| (c.link, c.point, c.force, c.residual))
            .chain(
                estimate
                    .faces()
                    .iter()
                    .map(|f| (f.link, f.point, f.force, f.residual)),
            );
        for (link, point, force, residual) in reported {
            let misfit = weighted_misfit(
                model,
                &kin,
                &case.tau,
                &IIWA_TORQUE_SIGMA,
                (link, &point, &force),
            );
            checked += 1;
            if (misfit - residual).abs() > 1e-6 * (1.0 + misfit) {
                wrong.push(format!(
                    "case {i}: link {link}, residual {residual:.3e} against {misfit:.3e}"
                ));
            }
        }
    }
    println!("{checked} candidates and set members checked");
    assert!(checked > 10_000, "{checked}");
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}
