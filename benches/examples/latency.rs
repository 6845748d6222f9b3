//! Latency distribution of `estimate`: p50 / p99 / max and heap allocations per call over 10⁵ simulated
//! noisy contacts on iiwa links 5–7, for the 2k and the full-resolution meshes. "all" counts every call;
//! "intersecting" only the calls whose action line met a feasible surface point (the non-singular path of
//! §4.2, without the no-intersection fallback). A last row times the stretched pose q2 = q4 = q6 = 0
//! (2k mesh, CASES/100 calls), whose surface-region sets test every face of the k-range.
//!
//! Run: `cargo run --release -p contact-benches --example latency [-- CASES]`

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use contact_benches::{Case, noisy_cases, stretched_cases};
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
    let mut workloads = Vec::new();
    for (mesh, model) in [
        ("2k", RobotModel::iiwa14_2k().expect("bundled model")),
        ("full", RobotModel::iiwa14().expect("bundled model")),
    ] {
        let cases = noisy_cases(&model, count, 7);
        workloads.push((
            mesh,
            model,
            cases,
            [Method::Conventional, Method::Enhanced].as_slice(),
        ));
    }
    let model = RobotModel::iiwa14_2k().expect("bundled model");
    let cases = stretched_cases(&model, (count / 100).max(10), 7);
    workloads.push(("2k stretched", model, cases, [Method::Enhanced].as_slice()));
    for (mesh, model, cases, methods) in &workloads {
        for &method in *methods {
            run(mesh, model, cases, method);
        }
    }
}

fn run(mesh: &str, model: &RobotModel, cases: &[Case], method: Method) {
    let mut estimator = Estimator::new(
        model,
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
    for case in cases {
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
        if micros.is_empty() {
            continue;
        }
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
