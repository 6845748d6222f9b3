//! Latency distribution of `estimate`: p50 / p99 / max and heap allocations per call over every call of the
//! evaluation protocol's mix (`contact_benches::protocol_cases`: links 3–7; random, normal, through-axis and
//! stretched-pose cases in turn; Table 4.8 noise), on the 2k and on the full-resolution meshes, then the
//! enhanced method on the 2k meshes family by family — single samples, tracking off; then the contact
//! tracker's cost: every call of 1 kHz push series on links 3–7 (`tracking_evaluation::push_series`, a
//! swinging arm, Table 4.8 noise) with tracking off, on, and on with the single-sample search every 32nd
//! call of a settled contact (`Config::search_every`).
//!
//! Run: `cargo run --release -p contact-benches --example latency [-- CASES]`

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use contact_benches::{family_cases, protocol_cases};
use contact_core::evaluation::{Case, Family};
use contact_core::tracking_evaluation::{TrackingProtocol, push_series};
use contact_core::{Config, Estimator, Method, RobotModel};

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
        .unwrap_or(20_000);
    let truth = RobotModel::iiwa14().expect("bundled model");
    let coarse = RobotModel::iiwa14_2k().expect("bundled model");
    let cases = protocol_cases(&truth, count, 7);
    println!(
        "| mesh | method | cases | calls | p50 [µs] | p99 [µs] | max [µs] | allocations/call |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for (mesh, model) in [("2k", &coarse), ("full", &truth)] {
        for method in [Method::Conventional, Method::Enhanced] {
            run(mesh, "all", model, &cases, method);
        }
    }
    for family in Family::ALL {
        let cases = family_cases(&truth, (count / 4).max(10), 7, family);
        run("2k", family.as_str(), &coarse, &cases, Method::Enhanced);
    }
    // Two pushes of 1 s per link: 10⁴ calls.
    let protocol = TrackingProtocol {
        contacts_per_link: 2,
        seeds: vec![1],
        ..TrackingProtocol::default()
    };
    let series = push_series(&truth, &protocol);
    println!();
    println!("| push series (2k) | calls | p50 [µs] | p99 [µs] | max [µs] | allocations/call |");
    println!("|---|---|---|---|---|---|");
    for (tracking, search_every) in [(false, 1), (true, 1), (true, 32)] {
        time_series(&coarse, &series, tracking, search_every);
    }
}

/// Every call of the push series in order, each series from a fresh track.
fn time_series(
    model: &RobotModel,
    series: &[Vec<(Vec<f64>, Vec<f64>)>],
    tracking: bool,
    search_every: usize,
) {
    let mut estimator = Estimator::new(
        model,
        Config {
            tracking,
            search_every,
            ..contact_core::presets::iiwa::config()
        },
    )
    .expect("valid config");
    let mut micros = Vec::with_capacity(series.iter().map(Vec::len).sum());
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    for push in series {
        estimator.reset();
        for (q, tau) in push {
            let start = Instant::now();
            let result = estimator.estimate(q, tau);
            micros.push(start.elapsed().as_secs_f64() * 1e6);
            std::hint::black_box(result.map(|e| e.kind())).ok();
        }
    }
    let allocations = ALLOCATIONS.load(Ordering::SeqCst) - before;
    micros.sort_by(f64::total_cmp);
    println!(
        "| tracking {}, search every {search_every} | {} | {:.1} | {:.1} | {:.1} | {:.4} |",
        if tracking { "on" } else { "off" },
        micros.len(),
        percentile(&micros, 0.5),
        percentile(&micros, 0.99),
        micros[micros.len() - 1],
        allocations as f64 / micros.len() as f64
    );
}

fn run(mesh: &str, label: &str, model: &RobotModel, cases: &[Case], method: Method) {
    let mut estimator = Estimator::new(
        model,
        // Independent random cases: no history (Hypothesis 8) nor track across them.
        Config {
            method,
            history_length: 0,
            tracking: false,
            ..contact_core::presets::iiwa::config()
        },
    )
    .expect("valid config");
    let mut micros = Vec::with_capacity(cases.len());
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    for case in cases {
        let start = Instant::now();
        let result = estimator.estimate(&case.q, &case.tau);
        micros.push(start.elapsed().as_secs_f64() * 1e6);
        std::hint::black_box(result.map(|e| e.kind())).ok();
    }
    let allocations = ALLOCATIONS.load(Ordering::SeqCst) - before;
    micros.sort_by(f64::total_cmp);
    println!(
        "| {mesh} | {} | {label} | {} | {:.1} | {:.1} | {:.1} | {:.4} |",
        method.as_str(),
        micros.len(),
        percentile(&micros, 0.5),
        percentile(&micros, 0.99),
        micros[micros.len() - 1],
        allocations as f64 / cases.len() as f64
    );
}
