//! Criterion bench of one planar estimate (chapter 3; Table 3.7 gives 0.19 / 0.21 / 0.78 µs) on the planar
//! iiwa of Fig. 3.7: cycling over 1000 pre-drawn cases of the §3.5.1 protocol (links 3–4, |F| = 100 N in the
//! μ = 0.5 cone), each alone (no history), with exact torques and with σ = 0.5 N·m noise.

use contact_core::planar::{PlanarArm, PlanarEstimator, PlanarProtocol};
use criterion::{Criterion, criterion_group, criterion_main};

fn planar(c: &mut Criterion) {
    let arm = PlanarArm::iiwa().unwrap();
    let protocol = PlanarProtocol {
        cases: 1000,
        sigmas: vec![0.0, 0.5],
        ..PlanarProtocol::thesis(1)
    };
    for (level, &sigma) in protocol.sigmas.iter().enumerate() {
        let cases = protocol.draw(&arm, level).unwrap();
        let mut estimator = PlanarEstimator::new(&arm, protocol.config(sigma).unwrap());
        let mut i = 0;
        c.bench_function(&format!("planar_estimate/iiwa/sigma_{sigma:.1}"), |b| {
            b.iter(|| {
                let case = &cases[i % cases.len()];
                i += 1;
                estimator.clear_history();
                std::hint::black_box(estimator.estimate(&case.q, &case.tau).map(|e| e.kind))
            })
        });
    }
}

criterion_group!(benches, planar);
criterion_main!(benches);
