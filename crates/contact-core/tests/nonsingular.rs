//! Exact recovery without noise (thesis §4.2): for contacts on links 5–7 of the iiwa whose linearised system
//! D_k (4.16) has rank deficiency exactly d = 1, the true (F, p) is among the candidates.

mod common;

use contact_core::sim::{Contact, ForceDirection, Simulator};
use contact_core::{Config, Estimator, Kinematics, Method, RobotModel};
use nalgebra::DMatrix;

/// Singular values of D_k = [J_kᵀ H_kᵀ] at the truth, computed independently of the estimator. The force
/// columns are scaled by |F| so that both blocks carry N·m per unit (δF/|F|, δp in m).
fn d_matrix_singular_values(model: &RobotModel, q: &[f64], c: &Contact) -> Vec<f64> {
    let mut kin = Kinematics::new(model);
    kin.update(model, q);
    let mut d = DMatrix::zeros(c.link, 6);
    for i in 1..=c.link {
        let e = kin.joint_axis(i);
        let lever = e.cross(&(c.point - kin.joint_origin(i)));
        let h = c.force.cross(&e);
        for j in 0..3 {
            d[(i - 1, j)] = lever[j] * c.force.norm();
            d[(i - 1, 3 + j)] = h[j];
        }
    }
    let mut s = d.singular_values().as_slice().to_vec();
    s.sort_by(|a, b| b.total_cmp(a));
    s
}

/// Non-singular: rank(D_k) = 5 with margin, and the k-th torque clearly above its detection threshold.
fn non_singular(model: &RobotModel, q: &[f64], c: &Contact, tau: &[f64], config: &Config) -> bool {
    let s = d_matrix_singular_values(model, q, c);
    s.len() >= 5
        && s[4] > 1e-2 * s[0]
        && tau[c.link - 1].abs() > 2.0 * config.detection_sigmas * config.torque_sigma[c.link - 1]
}

fn recovers_truth(method: Method) {
    let model = common::iiwa_2k();
    let config = Config {
        method,
        history_length: 0,
        tracking: false,
        ..contact_core::presets::iiwa::config()
    };
    let mut estimator = Estimator::new(model, config.clone()).unwrap();
    let mut sim = Simulator::new(model, 2024);
    let mut checked = [0usize; 8];
    let mut attempts = 0;
    while checked[5..=7].iter().any(|&c| c < 334) {
        attempts += 1;
        assert!(attempts < 50_000, "too few non-singular cases");
        let link = (5..=7).min_by_key(|&k| checked[k]).unwrap();
        let q = sim.random_configuration(0.05);
        let contact = sim
            .contact(&q, link, 100.0, ForceDirection::FrictionCone { mu: 0.6 })
            .unwrap();
        let tau = sim.torques(&q, &contact);
        if !non_singular(model, &q, &contact, &tau, &config) {
            continue;
        }
        let estimate = estimator.estimate(&q, &tau).unwrap();
        let nearest = estimate
            .candidates()
            .iter()
            .filter(|c| c.link == link)
            .min_by(|a, b| {
                (a.point - contact.point)
                    .norm()
                    .total_cmp(&(b.point - contact.point).norm())
            })
            .unwrap_or_else(|| {
                panic!("no candidate on link {link}: {estimate:?}, truth {contact:?}")
            });
        let dp = (nearest.point - contact.point).norm();
        let df = (nearest.force - contact.force).norm();
        assert!(
            dp < 1e-6 && df < 1e-6,
            "link {link}: |Δp| {dp:e} m, |ΔF| {df:e} N"
        );
        checked[link] += 1;
    }
}

#[test]
fn conventional_recovers_truth_without_noise() {
    recovers_truth(Method::Conventional);
}

#[test]
fn enhanced_recovers_truth_without_noise() {
    recovers_truth(Method::Enhanced);
}
