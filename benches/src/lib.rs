//! Workload shared by the criterion benches and the latency example: simulated contacts on links 5–7 of the
//! iiwa with Table 4.8 noise, forces of 100 N inside the friction cone (μ = 0.6), in random or in stretched
//! configurations.

use contact_core::RobotModel;
use contact_core::sim::{ForceDirection, Simulator};

/// One estimator input.
pub struct Case {
    pub link: usize,
    pub q: Vec<f64>,
    pub tau: Vec<f64>,
}

/// `count` noisy cases, links 5, 6, 7 in turn, from a fixed seed.
pub fn noisy_cases(model: &RobotModel, count: usize, seed: u64) -> Vec<Case> {
    cases(model, count, seed, false)
}

/// [`noisy_cases`] in the stretched pose q2 = q4 = q6 = 0 of the iiwa (its "candle" home pose), where axes
/// 1, 3, 5, 7 coincide: the exactly singular case whose solution set is a surface region.
pub fn stretched_cases(model: &RobotModel, count: usize, seed: u64) -> Vec<Case> {
    cases(model, count, seed, true)
}

fn cases(model: &RobotModel, count: usize, seed: u64, stretched: bool) -> Vec<Case> {
    let mut sim = Simulator::new(model, seed);
    let sigma = contact_core::IIWA_TORQUE_SIGMA;
    (0..count)
        .map(|i| {
            let link = 5 + i % 3;
            let mut q = sim.random_configuration(0.0);
            if stretched {
                (q[1], q[3], q[5]) = (0.0, 0.0, 0.0);
            }
            let contact = sim
                .contact(&q, link, 100.0, ForceDirection::FrictionCone { mu: 0.6 })
                .expect("iiwa links have surfaces");
            let mut tau = sim.torques(&q, &contact);
            sim.add_noise(&mut tau, &sigma);
            Case { link, q, tau }
        })
        .collect()
}
