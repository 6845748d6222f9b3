//! Criterion bench of the Soft/Hard network on one 64-sample window (once per contact, when its window is
//! complete) and of the classifier's per-sample update while no window is being collected.

use contact_core::RobotModel;
use contact_core::handling::nature::NatureWorkspace;
use contact_core::handling::{NatureClassifier, NatureNetwork};
use contact_core::interaction_episodes::{EpisodeOptions, simulate_episode};
use criterion::{Criterion, criterion_group, criterion_main};

fn soft_hard(c: &mut Criterion) {
    let model = RobotModel::iiwa14_2k().unwrap();
    let network = NatureNetwork::from_file(&contact_core::assets::iiwa14_nature_network()).unwrap();
    let options = EpisodeOptions::iiwa(network.window());
    let window = (0..)
        .find_map(|seed| simulate_episode(&model, &options, seed).unwrap())
        .unwrap();
    let mut workspace = NatureWorkspace::default();
    c.bench_function("soft_hard/window", |b| {
        b.iter(|| {
            std::hint::black_box(
                network
                    .probability_hard(&window.torques, &mut workspace)
                    .unwrap(),
            )
        })
    });
    let thresholds = contact_core::presets::iiwa::config().detection_thresholds();
    let mut classifier = NatureClassifier::new(network, &thresholds, 50).unwrap();
    let quiet = [0.0; 7];
    c.bench_function("soft_hard/update_without_contact", |b| {
        b.iter(|| std::hint::black_box(classifier.update(&quiet).unwrap()))
    });
}

criterion_group!(benches, soft_hard);
criterion_main!(benches);
