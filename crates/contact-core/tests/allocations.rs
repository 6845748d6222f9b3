//! The real-time path allocates nothing: a counting global allocator watches 10⁴ calls of `estimate` on a
//! mix of unique, multiple, no-contact, singular (every 7th in the stretched pose), noisy and invalid
//! inputs, and two-contact calls with `multiple_contacts`, with the contact tracker on, each estimate handed
//! to the interaction handler;
//! the handler session over the Soft/Hard classifier; and the dynamics and torque observers.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use common::planar::{
    MU, bar_arm, gaussian, kinematics, random_configuration, random_contact, torques,
};
use contact_core::ExternalTorqueSource;
use contact_core::planar::{PlanarConfig, PlanarEstimator};
use contact_core::sim::{ForceDirection, Simulator};
use contact_core::{Config, Estimator, Method};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

struct Counting;

thread_local! {
    /// Allocations made by this thread: the tests run on parallel threads and must not count each other's.
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    // `try_with`: a thread being torn down may still free and allocate.
    let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
}

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn estimate_never_allocates() {
    let model = common::iiwa_2k();
    let mut sim = Simulator::new(model, 11);
    let sigma = contact_core::presets::iiwa::config().torque_sigma;
    // Inputs are prepared first: only the estimator calls are counted.
    let mut cases = Vec::new();
    for i in 0..10_000usize {
        let mut q = sim.random_configuration(0.01);
        if i % 7 == 3 {
            (q[1], q[3], q[5]) = (0.0, 0.0, 0.0);
        }
        let link = 1 + i % 7;
        let contact = sim
            .contact(&q, link, 100.0, ForceDirection::FrictionCone { mu: 0.6 })
            .unwrap();
        let mut tau = sim.torques(&q, &contact);
        if i % 11 == 0 {
            // A second contact on top of the previous one's torques: Algorithm 16's path.
            let second = sim.contact(&q, 7, 40.0, ForceDirection::Normal).unwrap();
            for (t, s) in tau.iter_mut().zip(sim.torques(&q, &second)) {
                *t += s;
            }
        }
        match i % 5 {
            0 => sim.add_noise(&mut tau, &sigma),
            1 => tau.iter_mut().for_each(|t| *t = 0.0),
            2 => tau[i % 7] = f64::NAN,
            _ => {}
        }
        cases.push((q, tau));
    }
    for method in Method::ALL {
        let mut estimator = Estimator::new(
            model,
            Config {
                method,
                multiple_contacts: true,
                ..contact_core::presets::iiwa::config()
            },
        )
        .unwrap();
        let mut handler = contact_core::handling::Handler::new(
            contact_core::handling::StateMachine::thesis(),
            contact_core::handling::HandlerConfig::iiwa(),
        );
        let mut context = contact_core::handling::Context {
            time: 0.0,
            intent: contact_core::handling::Intent::Accidental,
            nature: Some(contact_core::handling::Nature::Soft),
            operator_clear: false,
            contact_operation: false,
        };
        let before = allocations();
        let (mut answered, mut tracked) = (0usize, 0usize);
        for (q, tau) in &cases {
            if let Ok(e) = estimator.estimate(q, tau) {
                answered += e.candidates().len();
                tracked += e.hypotheses().len();
                context.time += 1e-3;
                handler.step(e, &context);
            }
        }
        let allocated = allocations() - before;
        assert!(answered > 1000, "the mix must exercise the candidate path");
        // The contact tracker (on by default) runs with the enhanced method.
        assert_eq!(
            tracked > 1000,
            method == Method::Enhanced,
            "{method:?}: {tracked} hypotheses"
        );
        assert_eq!(
            allocated, 0,
            "{method:?}: {allocated} allocations in 10⁴ calls"
        );
    }
}

#[test]
fn dynamics_and_observers_never_allocate() {
    let model = common::iiwa_2k();
    let mut sim = Simulator::new(model, 12);
    let states: Vec<(Vec<f64>, Vec<f64>)> = (0..1000)
        .map(|_| {
            let q = sim.random_configuration(0.0);
            let v = (0..7).map(|_| sim.standard_normal()).collect();
            (q, v)
        })
        .collect();
    let mut observer = contact_core::MomentumObserver::new(model, &[50.0; 7], 1e-3).unwrap();
    let mut direct = contact_core::DirectEstimate::new(model, 1e-3).unwrap();
    let mut dynamics = contact_core::Dynamics::new(model);
    let (mut tau, mut a) = ([0.0; 7], [0.0; 7]);
    let mut checksum = 0.0;
    let before = allocations();
    for (q, v) in &states {
        dynamics.inverse_dynamics(model, q, v, v, &mut tau).unwrap();
        dynamics.gravity(model, q, &mut tau).unwrap();
        dynamics.coriolis_torques(model, q, v, &mut tau).unwrap();
        checksum += dynamics.mass_matrix(model, q).unwrap()[(0, 0)];
        checksum += dynamics.coriolis_matrix(model, q, v).unwrap()[(1, 2)];
        dynamics
            .forward_dynamics(model, q, v, &tau, &mut a)
            .unwrap();
        checksum += a[0];
        checksum += observer.update(q, v, &tau).unwrap()[3];
        checksum += direct.update(q, v, &tau).unwrap()[3];
    }
    let allocated = allocations() - before;
    assert!(checksum.is_finite());
    assert_eq!(
        allocated, 0,
        "{allocated} allocations in 6000 dynamics calls"
    );
}

#[test]
fn the_soft_hard_classifier_never_allocates() {
    use contact_core::handling::{NatureClassifier, NatureNetwork};
    use contact_core::interaction_episodes::{EpisodeOptions, simulate_episode};
    let model = common::iiwa_2k();
    let network = NatureNetwork::from_file(&contact_core::assets::iiwa14_nature_network()).unwrap();
    let options = EpisodeOptions::iiwa(network.window());
    let windows: Vec<Vec<f64>> = (0..8)
        .filter_map(|seed| simulate_episode(model, &options, seed).unwrap())
        .map(|w| w.torques)
        .collect();
    let thresholds = contact_core::presets::iiwa::config().detection_thresholds();
    let mut classifier = NatureClassifier::new(network, &thresholds, 50).unwrap();
    let (quiet, invalid) = ([0.0; 7], [f64::NAN; 7]);
    let mut verdicts = 0;
    let before = allocations();
    for window in &windows {
        // The contact's window, a rejected sample, then quiet until the verdict is released.
        for sample in window.chunks(7) {
            classifier.update(sample).unwrap();
        }
        verdicts += classifier.nature().is_some() as usize;
        assert!(classifier.update(&invalid).is_err());
        for _ in 0..60 {
            classifier.update(&quiet).unwrap();
        }
    }
    let allocated = allocations() - before;
    assert_eq!(verdicts, windows.len());
    assert_eq!(classifier.nature(), None);
    assert_eq!(allocated, 0, "{allocated} allocations in the classifier");
}

/// The handler session allocates nothing per sample either: the classifier on each contact's torques, the
/// force limit's clock, the operator's clears and the handler's step, over contacts alternately over and
/// under the force limit, each followed by quiet until the operator has cleared the stop.
#[test]
fn the_handler_session_never_allocates() {
    use contact_core::handling::{
        Handler, HandlerConfig, HandlerSession, Intent, Mode, NatureClassifier, NatureNetwork,
        NatureSource, Sensed, StateMachine,
    };
    use contact_core::interaction_episodes::{EpisodeOptions, simulate_episode};
    let model = common::iiwa_2k();
    let network = NatureNetwork::from_file(&contact_core::assets::iiwa14_nature_network()).unwrap();
    let options = EpisodeOptions::iiwa(network.window());
    let windows: Vec<Vec<f64>> = (0..4)
        .filter_map(|seed| simulate_episode(model, &options, seed).unwrap())
        .map(|w| w.torques)
        .collect();
    let thresholds = contact_core::presets::iiwa::config().detection_thresholds();
    let classifier = NatureClassifier::new(network, &thresholds, 50).unwrap();
    let handler = Handler::new(StateMachine::thesis(), HandlerConfig::iiwa());
    let nature = NatureSource::Classified(Box::new(classifier));
    let mut session = HandlerSession::new(handler, Intent::Accidental, nature, true);
    let quiet = [0.0; 7];
    let (mut time, mut stopped, mut classified, mut cleared) = (0.0, 0, 0, 0);
    let before = allocations();
    for (k, window) in windows.iter().enumerate() {
        let force = if k % 2 == 0 { 200.0 } else { 20.0 };
        let felt = Sensed {
            detected: true,
            link: Some(5),
            point: None,
            force,
        };
        for sample in window.chunks(7) {
            time += 1e-3;
            let mode = session.step(time, &felt, sample).mode;
            stopped += usize::from(mode == Mode::EmergencyStop);
        }
        classified += usize::from(session.probability_hard().is_some());
        let mut mode = Mode::EmergencyStop;
        for _ in 0..700 {
            time += 1e-3;
            mode = session.step(time, &Sensed::default(), &quiet).mode;
        }
        cleared += usize::from(mode != Mode::EmergencyStop);
    }
    let allocated = allocations() - before;
    assert!(
        stopped > 0 && classified == windows.len(),
        "{stopped} stops, {classified} classified"
    );
    assert_eq!(cleared, windows.len(), "the operator clears every stop");
    assert_eq!(
        allocated, 0,
        "{allocated} allocations in the handler session"
    );
}

/// No estimate allocates: 10⁴ calls over unique, singular (all three kinds), noisy, undetected and refused
/// inputs, with and without history.
#[test]
fn planar_estimate_never_allocates() {
    let arm = bar_arm();
    let mut estimator = PlanarEstimator::new(
        &arm,
        PlanarConfig::new(MU)
            .unwrap()
            .with_torque_sigma(0.5)
            .unwrap(),
    );
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut inputs = Vec::new();
    for i in 0..10_000 {
        let mut q = random_configuration(&mut rng);
        if i % 5 == 1 {
            (q[1], q[2]) = (0.0, 0.0);
        }
        let truth = random_contact(&mut rng, &arm, &q, 1 + i % 4, 1.0);
        let (joints, _) = kinematics(&arm, &q);
        let mut tau = torques(&joints, 4, &truth);
        match i % 7 {
            0 => tau.iter_mut().for_each(|t| *t += 0.5 * gaussian(&mut rng)),
            1 => tau = vec![0.0; 4],
            2 => tau[1] = f64::NAN,
            3 => tau.push(1.0),
            _ => {}
        }
        inputs.push((q, tau));
    }
    let before = allocations();
    let mut contacts = 0;
    for (i, (q, tau)) in inputs.iter().enumerate() {
        if i % 11 == 0 {
            estimator.clear_history();
        }
        if let Ok(estimate) = estimator.estimate(q, tau) {
            contacts += usize::from(estimate.contact.is_some());
        }
    }
    assert_eq!(allocations() - before, 0);
    assert!(contacts > 5000, "{contacts}");
}
