//! The planar estimator (chapter 3) on the bench's cases and nothing else, for a profiler: the 1000 cases of
//! `benches/planar.rs` at one noise level σ (argument, N·m; default 0), each estimated alone (no history),
//! `ROUNDS` times over (second argument; default 1), so that a count of `PlanarEstimator::estimate`'s
//! instructions covers exactly those calls. Prints the number of calls.
//!
//! Run: `cargo build --release -p contact-benches --example planar_calls`, then
//! `valgrind --tool=callgrind --toggle-collect='*PlanarEstimator*estimate*' target/release/examples/planar_calls 0.5`

use contact_core::planar::{PlanarArm, PlanarEstimator, PlanarProtocol};

fn main() {
    let mut args = std::env::args().skip(1);
    let sigma: f64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(0.0);
    let rounds: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(1);
    let arm = PlanarArm::iiwa().expect("bundled planar iiwa");
    let protocol = PlanarProtocol {
        cases: 1000,
        sigmas: vec![0.0, sigma],
        ..PlanarProtocol::thesis(1)
    };
    let level = if sigma > 0.0 { 1 } else { 0 };
    let cases = protocol.draw(&arm, level).expect("valid protocol");
    let config = protocol.config(sigma).expect("valid σ");
    let mut estimator = PlanarEstimator::new(&arm, config);
    let mut calls = 0;
    for _ in 0..rounds {
        for case in &cases {
            estimator.clear_history();
            std::hint::black_box(estimator.estimate(&case.q, &case.tau).map(|e| e.kind)).ok();
            calls += 1;
        }
    }
    println!("{calls} calls");
}
