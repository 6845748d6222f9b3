//! The enhanced estimator on the evaluation protocol's mix and nothing else, for a profiler: `CASES` cases of
//! `contact_benches::protocol_cases` (seed 7, the latency example's), one independent call each on the 2k
//! mesh, so that a count of `Estimator::estimate`'s instructions covers exactly those calls. Prints the
//! number of calls.
//!
//! Run: `cargo build --release -p contact-benches --example protocol_calls`, then
//! `valgrind --tool=callgrind --toggle-collect='*Estimator::estimate*' target/release/examples/protocol_calls 300`

use contact_benches::protocol_cases;
use contact_core::{Config, Estimator, RobotModel, presets};

fn main() {
    let count: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(300);
    let truth = RobotModel::iiwa14().expect("bundled model");
    let model = RobotModel::iiwa14_2k().expect("bundled model");
    let cases = protocol_cases(&truth, count, 7);
    let config = Config {
        history_length: 0,
        tracking: false,
        ..presets::iiwa::config()
    };
    let mut estimator = Estimator::new(&model, config).expect("valid config");
    for case in &cases {
        std::hint::black_box(estimator.estimate(&case.q, &case.tau).map(|e| e.kind())).ok();
    }
    println!("{} calls", cases.len());
}
