//! The Soft/Hard classifier: the network arithmetic against hand-computed cases, the text form's errors,
//! the onset window's rules, the verdict's life cycle, and the bundled network's accuracy on held-out
//! simulated episodes.

mod common;

use contact_core::handling::nature::{NatureWorkspace, RESTART_AFTER, network_input};
use contact_core::handling::{
    Nature, NatureClassifier, NatureError, NatureNetwork, NetworkFileError, OnsetWindow,
};
use contact_core::interaction_episodes::{
    Approach, EpisodeOptions, TorqueSensing, accuracy, evaluate_soft_hard, simulate_episode,
};
use proptest::prelude::*;

fn sigmoid(z: f64) -> f64 {
    1.0 / (1.0 + (-z).exp())
}

/// One joint, a window of 4: `conv 2 1 3 2` with taps (1, 2, 3) on τ/S (the ‖τ‖/S channel weighted 0),
/// then the dense weight 2 and bias −1.
const TINY: &str = "contactid-nature 1
joints 1
window 4
period 0.001
conv 2 1 3 2   # w[0][0][·] then w[0][1][·]
1 2 3  0 0 0
0.5            # bias
dense 1
2 -1
";

#[test]
fn a_tiny_network_computes_what_its_layers_say() {
    let network = NatureNetwork::parse(TINY).unwrap();
    let mut workspace = NatureWorkspace::default();
    // S = 4: x = (−1, 2, 3, 4)/4. Stride 2, padding 1: t = 0 reads (0, x0, x1), t = 1 reads (x1, x2, x3).
    let x: [f64; 4] = [-0.25, 0.5, 0.75, 1.0];
    let y0 = (0.5 + 2.0 * x[0] + 3.0 * x[1]).max(0.0);
    let y1 = (0.5 + 1.0 * x[1] + 2.0 * x[2] + 3.0 * x[3]).max(0.0);
    let expected = sigmoid(2.0 * (y0 + y1) / 2.0 - 1.0);
    let p = network
        .probability_hard(&[-1.0, 2.0, 3.0, 4.0], &mut workspace)
        .unwrap();
    assert!((p - expected).abs() < 1e-15, "{p} vs {expected}");
    // Scaling the torques changes nothing: the network sees the window's shape.
    let scaled = network
        .probability_hard(&[-30.0, 60.0, 90.0, 120.0], &mut workspace)
        .unwrap();
    assert!((scaled - p).abs() < 1e-15);
}

#[test]
fn the_input_is_the_window_over_its_largest_norm() {
    // Two joints, three samples; norms 5, 10, 0.
    let window = [3.0, 4.0, -6.0, 8.0, 0.0, 0.0];
    let mut input = [0.0; 9];
    network_input(&window, 2, &mut input).unwrap();
    assert!(network_input(&window, 4, &mut input).is_err());
    assert!(network_input(&window, 0, &mut input).is_err());
    assert!(network_input(&window, 2, &mut input[..8]).is_err());
    let expected = [0.3, -0.6, 0.0, 0.4, 0.8, 0.0, 0.5, 1.0, 0.0];
    for (got, want) in input.iter().zip(expected) {
        assert!((got - want).abs() < 1e-15, "{input:?}");
    }
}

#[test]
fn bad_network_files_are_refused_with_their_line() {
    let cases: [(&str, &str, usize); 7] = [
        ("contactid-nature 1", "contactid-nature 2", 1),
        ("joints 1", "joints 0", 2),
        ("conv 2 1 3 2", "conv 3 1 3 2", 5),
        ("conv 2 1 3 2", "conv 2 1 4 2", 5),
        ("1 2 3  0 0 0", "1 2 x  0 0 0", 6),
        ("2 -1\n", "2 -1 7\n", 9),
        ("dense 1\n2 -1\n", "dense 1\n", 8),
    ];
    for (from, to, line) in cases {
        let text = TINY.replace(from, to);
        match NatureNetwork::parse(&text) {
            Err(NatureError::Parse { line: got, what }) => {
                assert_eq!(got, line, "{to:?}: {what}");
            }
            other => panic!("{to:?}: {other:?}"),
        }
    }
    // A file that cannot be read or parsed is named, with the cause as the error's source.
    let missing =
        NatureNetwork::from_file(std::path::Path::new("/nonexistent/net.txt")).unwrap_err();
    assert!(
        matches!(&missing, NetworkFileError::Read { source, .. } if source.kind() == std::io::ErrorKind::NotFound),
        "{missing:?}"
    );
    assert!(
        missing.to_string().starts_with("/nonexistent/net.txt: "),
        "{missing}"
    );
    assert_eq!(
        missing.to_string().matches("net.txt").count(),
        1,
        "{missing}"
    );
    let garbled =
        std::env::temp_dir().join(format!("contactid-garbled-{}.txt", std::process::id()));
    std::fs::write(&garbled, "not a network").unwrap();
    let parse = NatureNetwork::from_file(&garbled).unwrap_err();
    std::fs::remove_file(&garbled).unwrap();
    assert!(
        matches!(
            &parse,
            NetworkFileError::Parse {
                source: NatureError::Parse { line: 1, .. },
                ..
            }
        ),
        "{parse:?}"
    );
    assert!(std::error::Error::source(&parse).is_some());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]
    /// Any cut or byte change of a valid file is parsed or refused, never a panic.
    #[test]
    fn damaged_network_files_never_panic(cut in 0usize..TINY.len(), at in 0usize..TINY.len(), byte in 0u8..128) {
        let _ = NatureNetwork::parse(&String::from_utf8_lossy(&TINY.as_bytes()[..cut]));
        let mut bytes = TINY.as_bytes().to_vec();
        bytes[at] = byte;
        if let Ok(text) = String::from_utf8(bytes) {
            let _ = NatureNetwork::parse(&text);
        }
    }
}

#[test]
fn the_window_starts_at_the_first_detection_and_drops_noise() {
    let mut window = OnsetWindow::new(&[1.0, 1.0], 8).unwrap();
    let quiet = [0.5, -0.5];
    let felt = [0.0, 2.0];
    assert!(!window.push(&quiet));
    assert!(window.samples().is_empty());
    // A blip, then quiet for RESTART_AFTER samples: it was noise.
    window.push(&felt);
    for _ in 0..RESTART_AFTER - 1 {
        window.push(&quiet);
    }
    assert_eq!(window.samples().len(), 2 * RESTART_AFTER);
    window.push(&quiet);
    assert!(window.samples().is_empty());
    // A contact: its first felt sample opens the window; short dips inside it are kept.
    let onset = [1.5, 0.0];
    assert!(!window.push(&onset));
    for i in 1..8 {
        let complete = window.push(if i % 3 == 0 { &quiet } else { &felt });
        assert_eq!(complete, i == 7);
    }
    assert_eq!(&window.samples()[..2], &onset);
    assert!(window.push(&quiet), "a complete window stays complete");
}

#[test]
fn a_verdict_is_held_through_the_contact_and_released_after_it() {
    let network = NatureNetwork::parse(TINY).unwrap();
    let mut classifier = NatureClassifier::new(network.clone(), &[1.0], 3).unwrap();
    let contact = [2.0, 3.0, 4.0, 5.0];
    let mut workspace = NatureWorkspace::default();
    let expected = network.probability_hard(&contact, &mut workspace).unwrap();
    for (i, tau) in contact.iter().enumerate() {
        let verdict = classifier.update(&[*tau]).unwrap();
        assert_eq!(verdict.is_some(), i == 3);
    }
    assert_eq!(classifier.probability_hard(), Some(expected));
    let nature = classifier.nature().unwrap();
    assert_eq!(nature == Nature::Hard, expected >= 0.5);
    // Felt again within the release time: still the same contact.
    for tau in [0.0, 0.0, 2.0, 0.0, 0.0] {
        assert_eq!(classifier.update(&[tau]).unwrap(), Some(nature));
    }
    assert_eq!(classifier.update(&[0.0]).unwrap(), None);
    // Bad samples are refused and change nothing.
    assert!(matches!(
        classifier.update(&[f64::INFINITY]),
        Err(NatureError::NotFinite { index: 0, .. })
    ));
    assert!(matches!(
        classifier.update(&[1.0, 2.0]),
        Err(NatureError::Joints {
            got: 2,
            expected: 1
        })
    ));
    assert!(NatureClassifier::new(network.clone(), &[1.0, 1.0], 3).is_err());
    assert!(NatureClassifier::new(network, &[0.0], 3).is_err());
}

#[test]
fn episodes_are_labelled_by_their_stiffness_and_felt_after_they_begin() {
    let model = common::iiwa_2k();
    let options = EpisodeOptions::iiwa(64);
    let mut seen = std::collections::HashSet::new();
    for seed in 0..40 {
        let Some(w) = simulate_episode(model, &options, seed).unwrap() else {
            continue;
        };
        seen.insert((w.nature, w.approach));
        let hard = w.stiffness >= 1e5;
        assert_eq!(w.nature == Nature::Hard, hard, "seed {seed}");
        assert!((2..=7).contains(&w.link));
        assert!(w.delay >= 0.0 && w.delay < 1.0);
        assert_eq!(w.torques.len(), 64 * 7);
        // The window opens on a torque at its threshold (4σ, Table 4.8).
        let thresholds = contact_core::presets::iiwa::config().detection_thresholds();
        assert!(
            w.torques[..7]
                .iter()
                .zip(&thresholds)
                .any(|(t, d)| t.abs() >= *d)
        );
    }
    assert_eq!(
        seen.len(),
        4,
        "soft and hard, pressing and colliding: {seen:?}"
    );
}

/// Held-out seeds (training used seeds below 1 000 000): accuracy and each class's recall, on the torques
/// of the joint torque sensors and of the momentum observer, each with its bundled network.
#[test]
fn the_bundled_network_tells_soft_from_hard_on_held_out_simulated_contacts() {
    let model = common::iiwa_2k();
    let network = NatureNetwork::from_file(&contact_core::assets::iiwa14_nature_network()).unwrap();
    let options = EpisodeOptions::iiwa(network.window());
    let evaluation = evaluate_soft_hard(model, &network, &options, 3_000_000..3_000_400).unwrap();
    let all = evaluation.confusion(|_| true);
    let recall = |row: [usize; 2], hit: usize| row[hit] as f64 / (row[0] + row[1]) as f64;
    println!(
        "confusion {all:?}, accuracy {:.3}, undetected {}",
        accuracy(&all),
        evaluation.undetected
    );
    assert!(all.iter().flatten().sum::<usize>() >= 300);
    assert!(accuracy(&all) >= 0.85, "{all:?}");
    assert!(
        recall(all[0], 0) >= 0.8 && recall(all[1], 1) >= 0.75,
        "{all:?}"
    );
    for approach in [Approach::Pressing, Approach::Collision] {
        let c = evaluation.confusion(|v| v.approach == approach);
        assert!(accuracy(&c) >= 0.8, "{approach:?}: {c:?}");
    }
    // Through the momentum observer (lagging the torques by 1/K_O): the network trained on its torques.
    let path = contact_core::assets::iiwa14_nature_network_observer();
    let network = NatureNetwork::from_file(&path).unwrap();
    let observed = EpisodeOptions {
        sensing: TorqueSensing::Observer { gain: 50.0 },
        ..options
    };
    let evaluation = evaluate_soft_hard(model, &network, &observed, 3_000_000..3_000_200).unwrap();
    let c = evaluation.confusion(|_| true);
    println!("observer: confusion {c:?}, accuracy {:.3}", accuracy(&c));
    assert!(accuracy(&c) >= 0.8, "observer: {c:?}");
}

#[test]
fn bad_episode_options_are_refused() {
    use contact_core::interaction_episodes::EpisodeError;
    let model = common::iiwa_2k();
    let good = EpisodeOptions::iiwa(64);
    let with = |change: &dyn Fn(&mut EpisodeOptions)| {
        let mut options = good.clone();
        change(&mut options);
        simulate_episode(model, &options, 1).unwrap_err()
    };
    assert_eq!(with(&|o| o.links.clear()), EpisodeError::NoLinks);
    assert_eq!(with(&|o| o.links = vec![0]), EpisodeError::Link(0, 7));
    assert_eq!(with(&|o| o.links = vec![3, 8]), EpisodeError::Link(8, 7));
    assert_eq!(
        with(&|o| o.period = f64::NAN).to_string(),
        "period NaN s: must be finite, positive and at most 0.1 s"
    );
    assert_eq!(
        with(&|o| o.thresholds.pop().map_or((), drop)),
        EpisodeError::PerJoint(7)
    );
    assert!(matches!(
        with(&|o| o.window = 0),
        EpisodeError::Window(NatureError::WindowLength(0))
    ));
}
