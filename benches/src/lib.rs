//! Workload shared by the criterion benches and the latency example: the cases of `contactid eval`'s
//! protocol — iiwa links 3–7, the families random, normal, through-axis and stretched in turn, |F| = 100 N in
//! the μ = 0.5 cone, Table 4.8 noise — drawn on the full-resolution model.

use contact_core::RobotModel;
use contact_core::evaluation::{Case, Family, Protocol, draw_cases};

/// `count` cases of the whole protocol mix from a fixed seed, drawn on `truth`.
pub fn protocol_cases(truth: &RobotModel, count: usize, seed: u64) -> Vec<Case> {
    cases(truth, count, seed, Family::ALL.to_vec())
}

/// `count` cases of one family.
pub fn family_cases(truth: &RobotModel, count: usize, seed: u64, family: Family) -> Vec<Case> {
    cases(truth, count, seed, vec![family])
}

fn cases(truth: &RobotModel, count: usize, seed: u64, families: Vec<Family>) -> Vec<Case> {
    let protocol = Protocol {
        cases: count,
        links: vec![3, 4, 5, 6, 7],
        families,
        noise: Some(contact_core::IIWA_TORQUE_SIGMA.to_vec()),
        force: 100.0,
        mu: 0.5,
        seed,
    };
    draw_cases(truth, &protocol).expect("the bundled iiwa draws every family")
}
