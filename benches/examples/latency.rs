//! Latency distribution of `estimate`: p50 / p99 / max and heap allocations per call over 10⁵ simulated
//! noisy contacts on iiwa links 5–7, for the 2k and the full-resolution meshes. "all" counts every call;
//! "intersecting" only the calls whose action line met a feasible surface point (the non-singular path of
//! §4.2, without the no-intersection fallback).
//!
//! Run: `cargo run --release -p contact-benches --example latency [-- CASES]`

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use contact_benches::noisy_cases;
use contact_core::{Config, Estimator, Kind, Method, RobotModel};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn main() {
    let count: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(100_000);
    println!(
        "| mesh | method | calls | count | p50 [µs] | p99 [µs] | max [µs] | allocations/call |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for (mesh, model) in [
        ("2k", RobotModel::iiwa14_2k().expect("bundled model")),
        ("full", RobotModel::iiwa14().expect("bundled model")),
    ] {
        let cases = noisy_cases(&model, count, 7);
        for method in [Method::Conventional, Method::Enhanced] {
            let mut estimator = Estimator::new(
                &model,
                // Independent random cases: no history (Hypothesis 8) across them.
                Config {
                    method,
                    history_length: 0,
                    ..Config::default()
                },
            )
            .expect("valid config");
            let mut all = Vec::with_capacity(cases.len());
            let mut intersecting = Vec::with_capacity(cases.len());
            let before = ALLOCATIONS.load(Ordering::SeqCst);
            for case in &cases {
                let start = Instant::now();
                let result = estimator.estimate(&case.q, &case.tau);
                let micros = start.elapsed().as_secs_f64() * 1e6;
                all.push(micros);
                if matches!(result.map(|e| e.kind()), Ok(Kind::Unique | Kind::Multiple)) {
                    intersecting.push(micros);
                }
            }
            let allocations = ALLOCATIONS.load(Ordering::SeqCst) - before;
            for (calls, micros) in [("all", &mut all), ("intersecting", &mut intersecting)] {
                micros.sort_by(f64::total_cmp);
                println!(
                    "| {mesh} | {method:?} | {calls} | {} | {:.2} | {:.2} | {:.2} | {:.4} |",
                    micros.len(),
                    percentile(micros, 0.5),
                    percentile(micros, 0.99),
                    micros[micros.len() - 1],
                    allocations as f64 / cases.len() as f64
                );
            }
        }
    }
}
