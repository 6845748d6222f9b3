//! Criterion benches of the rigid-body dynamics on the iiwa 14 (RNEA, gravity, mass matrix, Coriolis
//! matrix, forward dynamics) and of one momentum-observer step — the observer's step rate is 1 / its time.

use contact_core::sim::Simulator;
use contact_core::{Dynamics, ExternalTorqueSource, MomentumObserver, RobotModel};
use criterion::{Criterion, criterion_group, criterion_main};

fn dynamics(c: &mut Criterion) {
    let model = RobotModel::iiwa14_2k().unwrap();
    let mut sim = Simulator::new(&model, 8);
    let states: Vec<(Vec<f64>, Vec<f64>)> = (0..1000)
        .map(|_| {
            let q = sim.random_configuration(0.0);
            let v = (0..7).map(|_| sim.standard_normal()).collect();
            (q, v)
        })
        .collect();
    let mut dynamics = Dynamics::new(&model);
    let mut tau = [0.0; 7];
    let mut i = 0;
    let mut next = || {
        i += 1;
        &states[i % states.len()]
    };
    c.bench_function("dynamics/inverse_dynamics", |b| {
        b.iter(|| {
            let (q, v) = next();
            dynamics
                .inverse_dynamics(&model, q, v, v, &mut tau)
                .unwrap();
            std::hint::black_box(tau[0])
        })
    });
    c.bench_function("dynamics/gravity", |b| {
        b.iter(|| {
            let (q, _) = next();
            dynamics.gravity(&model, q, &mut tau).unwrap();
            std::hint::black_box(tau[0])
        })
    });
    c.bench_function("dynamics/mass_matrix", |b| {
        b.iter(|| std::hint::black_box(dynamics.mass_matrix(&model, &next().0).unwrap()[(0, 0)]))
    });
    c.bench_function("dynamics/coriolis_matrix", |b| {
        b.iter(|| {
            let (q, v) = next();
            std::hint::black_box(dynamics.coriolis_matrix(&model, q, v).unwrap()[(0, 1)])
        })
    });
    let mut a = [0.0; 7];
    c.bench_function("dynamics/forward_dynamics", |b| {
        b.iter(|| {
            let (q, v) = next();
            dynamics.forward_dynamics(&model, q, v, v, &mut a).unwrap();
            std::hint::black_box(a[0])
        })
    });
    let mut observer = MomentumObserver::new(&model, &[50.0; 7], 1e-3).unwrap();
    c.bench_function("observer/momentum_step", |b| {
        b.iter(|| {
            let (q, v) = next();
            std::hint::black_box(observer.update(q, v, v).unwrap()[0])
        })
    });
}

criterion_group!(benches, dynamics);
criterion_main!(benches);
