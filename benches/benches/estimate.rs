//! Criterion benches of one `estimate` call per method and mesh resolution.

use contact_benches::noisy_cases;
use contact_core::{Config, Estimator, Method, RobotModel};
use criterion::{Criterion, criterion_group, criterion_main};

fn estimate(c: &mut Criterion) {
    for (mesh, model) in [
        ("2k", RobotModel::iiwa14_2k().unwrap()),
        ("full", RobotModel::iiwa14().unwrap()),
    ] {
        let cases = noisy_cases(&model, 1000, 1);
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

criterion_group!(benches, estimate);
criterion_main!(benches);
