//! Criterion benches of one `estimate` call (the evaluation protocol's mix of cases) per method and mesh resolution, and of Approach 1 over a batch
//! of cases serially and with `estimate_batch` (rayon, all cores).

use contact_benches::protocol_cases;
use contact_core::{Config, Estimator, Method, RobotModel, estimate_batch};
use criterion::{Criterion, criterion_group, criterion_main};

fn estimate(c: &mut Criterion) {
    for (mesh, model) in [
        ("2k", RobotModel::iiwa14_2k().unwrap()),
        ("full", RobotModel::iiwa14().unwrap()),
    ] {
        let cases = protocol_cases(&model, 1000, 1);
        for method in [Method::Conventional, Method::Enhanced] {
            let mut estimator = Estimator::new(
                &model,
                // Independent random cases: no history (Hypothesis 8) across them.
                Config {
                    method,
                    history_length: 0,
                    tracking: false,
                    ..contact_core::presets::iiwa::config()
                },
            )
            .unwrap();
            let mut i = 0;
            c.bench_function(&format!("estimate/{method:?}/{mesh}"), |b| {
                b.iter(|| {
                    let case = &cases[i % cases.len()];
                    i += 1;
                    std::hint::black_box(estimator.estimate(&case.q, &case.tau).map(|e| e.kind()))
                })
            });
        }
    }
}

fn batch(c: &mut Criterion) {
    let model = RobotModel::iiwa14_2k().unwrap();
    let cases = protocol_cases(&model, 256, 3);
    let q: Vec<f64> = cases.iter().flat_map(|c| c.q.clone()).collect();
    let tau: Vec<f64> = cases.iter().flat_map(|c| c.tau.clone()).collect();
    let config = Config {
        method: Method::Approach1,
        history_length: 0,
        tracking: false,
        ..contact_core::presets::iiwa::config()
    };
    let mut group = c.benchmark_group("approach1_256_cases");
    group.sample_size(10);
    let mut estimator = Estimator::new(&model, config.clone()).unwrap();
    group.bench_function("serial", |b| {
        b.iter(|| {
            for case in &cases {
                std::hint::black_box(estimator.estimate(&case.q, &case.tau).map(|e| e.kind())).ok();
            }
        })
    });
    group.bench_function("estimate_batch", |b| {
        b.iter(|| std::hint::black_box(estimate_batch(&model, &config, &q, &tau).map(|r| r.len())))
    });
    group.finish();
}

criterion_group!(benches, estimate, batch);
criterion_main!(benches);
