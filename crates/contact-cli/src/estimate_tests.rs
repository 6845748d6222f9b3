//! The `estimate` pipeline ([`contact_logs::estimate`]) on logs `simulate` writes, against one sequential
//! pass and the simulated truth (here, beside `simulate`, which the library does not hold).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use contact_core::handling::{
    Handler, HandlerConfig, HandlerSession, Intent, Nature, NatureSource, StateMachine,
};
use contact_logs::episodes::Episode;
use contact_logs::estimate::*;
use contact_logs::mcap_file::summarize;
use contact_logs::ros_messages;
use contact_logs::test_support::{iiwa_2k, messages, scratch};

use indicatif::ProgressBar;

use crate::simulate::{self, Scenario};

pub fn options() -> Options {
    Options {
        joint_topic: "/joint_states".into(),
        torque_topic: "/external_torque".into(),
        torque_field: TorqueField::Effort,
        torque_source: TorqueSource::Topic,
        observer_gain: 50.0,
        friction: (0.0, 0.0),
        truth_topic: "/contact/truth".into(),
        tolerance: 1_000_000,
        config: contact_core::presets::iiwa::config(),
        copy_inputs: false,
        rosbag2: false,
        full_sets: false,
        scene_rate: 50.0,
        episode_gap: 50_000_000,
        min_episode: 5_000_000,
        piece_samples: contact_core::series::PIECE_ROWS,
        window_samples: WINDOW_SAMPLES,
        handling: None,
        force: false,
    }
}

fn simulate_options(scenario: Scenario, duration: f64, seed: u64) -> simulate::Options {
    simulate::Options {
        torque_sigma: Vec::new(),
        scenario,
        duration,
        rate: 500.0,
        seed,
        links: vec![3, 4, 5, 6, 7],
        dynamics: false,
        obstacles: false,
        still: false,
        friction: simulate::FRICTION,
        force: false,
    }
}

fn simulated(dir: &Path, scenario: Scenario, duration: f64, seed: u64) -> PathBuf {
    let log = dir.join(format!("{scenario:?}-{seed}.mcap"));
    let sim = simulate_options(scenario, duration, seed);
    simulate::run(&iiwa_2k(), &sim, &log, &ProgressBar::hidden()).unwrap();
    log
}

#[test]
fn a_simulated_contact_is_tracked_through_the_log_and_damage_keeps_what_came_before() {
    let model = iiwa_2k();
    let dir = scratch("estimate");
    let log = simulated(&dir, Scenario::Track, 2.0, 4);
    let out = dir.join("estimates.mcap");
    let hidden = ();
    let report = run(&model, &options(), &log, &out, &hidden).unwrap();
    assert_eq!((report.joint_states, report.torques), (1000, 1000));
    assert_eq!((report.paired, report.estimated), (1000, 1000));
    assert!(
        report.skipped.is_empty() && report.damage.is_none(),
        "{report:?}"
    );
    let errors = &report.point_errors;
    assert!(
        errors.len() > 900,
        "{} samples with a selection",
        errors.len()
    );
    assert!(
        errors.quantile(0.5) < 0.01,
        "median selected error {} m",
        errors.quantile(0.5)
    );
    // One contact from the first ramp to the end of the log.
    assert_eq!(report.episodes.len(), 1, "{:?}", report.episodes);
    assert_eq!(report.episodes[0].link, Some(6));
    assert_eq!(report.episodes[0].true_link, Some(6));
    let written = messages(&std::fs::read(&out).unwrap());
    assert_eq!(written[ESTIMATE_TOPIC].len(), 1000);
    // A scene per 20 ms of log time.
    assert_eq!(written[SCENE_TOPIC].len(), 100);
    assert!(describe(&report).contains("paired 1000; estimated 1000"));

    // A log cut in half: the estimates of what was read are written, and the damage names the offset.
    let bytes = std::fs::read(&log).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let report = run(&model, &options(), &cut, &out, &hidden).unwrap();
    let damage = report.damage.unwrap();
    assert!(
        damage.contains("truncated at byte") || damage.contains("corrupt record at byte"),
        "{damage}"
    );
    let (partial, _) = summarize(&std::fs::read(&out).unwrap());
    let estimates = partial
        .channels
        .values()
        .find(|c| c.topic == ESTIMATE_TOPIC)
        .unwrap();
    assert!(
        estimates.messages > 0 && estimates.messages < 1000,
        "{}",
        estimates.messages
    );

    // Other topics: nothing to estimate is an error, not an empty output, and leaves no file behind.
    let other = Options {
        torque_topic: "/nothing".into(),
        ..options()
    };
    let none = dir.join("none.mcap");
    let error = run(&model, &other, &log, &none, &hidden).unwrap_err();
    assert!(
        matches!(error, contact_logs::Error::NoUsableChannels { .. }),
        "{error}"
    );
    assert!(error.to_string().contains("no usable channels"), "{error}");
    assert!(!none.exists() && !none.with_extension("mcap.partial").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Every message of every topic, in file order.
fn all_messages(path: &Path) -> BTreeMap<String, Vec<Vec<u8>>> {
    messages(&std::fs::read(path).unwrap())
}

#[test]
fn pieces_in_parallel_and_files_in_parallel_equal_one_sequential_pass() {
    let model = iiwa_2k();
    let dir = scratch("parallel");
    let logs = [
        simulated(&dir, Scenario::Random, 12.0, 7),
        simulated(&dir, Scenario::Multi, 12.0, 8),
    ];
    let hidden = ();
    let one_pass = Options {
        piece_samples: usize::MAX,
        window_samples: usize::MAX,
        ..options()
    };
    // Windows that cut pieces, some of them where a piece was about to end.
    let small_pieces = Options {
        piece_samples: 50,
        window_samples: 173,
        ..options()
    };
    let sequential: Vec<PathBuf> = logs
        .iter()
        .map(|log| {
            let out = log.with_extension("sequential.mcap");
            let report = run(&model, &one_pass, log, &out, &hidden).unwrap();
            assert_eq!(report.pieces, 1);
            out
        })
        .collect();
    let parallel: Vec<PathBuf> = logs
        .iter()
        .map(|l| l.with_extension("parallel.mcap"))
        .collect();
    let reports = run_all(&model, &small_pieces, &logs, &parallel, &hidden);
    let one_window = Options {
        window_samples: usize::MAX,
        ..small_pieces
    };
    for (((log, a), b), report) in logs.iter().zip(&sequential).zip(&parallel).zip(&reports) {
        let report = report.as_ref().unwrap();
        assert!(report.episodes.len() >= 3, "{:?}", report.episodes);
        assert!(report.pieces > 20, "{} pieces", report.pieces);
        // Pieces continue across windows: cut where one window would cut them.
        let out = log.with_extension("one-window.mcap");
        let whole = run(&model, &one_window, log, &out, &hidden).unwrap();
        assert_eq!(whole.pieces, report.pieces);
        assert_eq!(all_messages(&out), all_messages(b));
        let (a, b) = (all_messages(a), all_messages(b));
        assert_eq!(a.len(), 4, "estimate, wrench, scene, tf");
        assert_eq!(a, b);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn outputs_carry_the_estimate_the_wrench_and_the_scene_and_inputs_are_copied() {
    let model = iiwa_2k();
    let dir = scratch("outputs");
    let log = simulated(&dir, Scenario::Random, 6.0, 3);
    let out = dir.join("out.mcap");
    let copy = Options {
        copy_inputs: true,
        full_sets: true,
        ..options()
    };
    let report = run(&model, &copy, &log, &out, &()).unwrap();
    assert_eq!(report.copied, 3 * 3000);
    let written = all_messages(&out);
    let input = all_messages(&log);
    for topic in ["/joint_states", "/external_torque", "/contact/truth"] {
        assert_eq!(written[topic], input[topic], "{topic}");
    }
    let mut wrenches = written[WRENCH_TOPIC].iter();
    let mut selected = 0;
    for message in &written[ESTIMATE_TOPIC] {
        let e: serde_json::Value = serde_json::from_slice(message).unwrap();
        if e["selected"].is_null() {
            continue;
        }
        selected += 1;
        let v = |x: &serde_json::Value| {
            nalgebra::Vector3::new(
                x[0].as_f64().unwrap(),
                x[1].as_f64().unwrap(),
                x[2].as_f64().unwrap(),
            )
        };
        let (p, f) = (v(&e["selected"]["point"]), v(&e["selected"]["force"]));
        let (w, _) =
            cdr_encoding::from_bytes::<ros_messages::WrenchStamped, byteorder::LittleEndian>(
                &wrenches.next().unwrap()[4..],
            )
            .unwrap();
        assert_eq!(w.header.frame_id, model.base_link());
        let force = w.wrench.force;
        let torque = w.wrench.torque;
        assert_eq!([force.x, force.y, force.z], [f.x, f.y, f.z]);
        let moment = p.cross(&f);
        assert!((nalgebra::Vector3::new(torque.x, torque.y, torque.z) - moment).norm() < 1e-12);
        let segments = e["segments"].as_array().unwrap().len();
        assert_eq!(segments as u64, e["segment_count"].as_u64().unwrap());
        assert!(e["candidates"].as_array().unwrap().len() + segments > 0);
    }
    assert!(selected > 500, "{selected} estimates with a selection");
    assert!(wrenches.next().is_none(), "a wrench without an estimate");
    // Scenes: an arrow onto the selected point while in contact, an empty entity otherwise.
    let (mut arrows, mut empty) = (0, 0);
    for message in &written[SCENE_TOPIC] {
        let s: serde_json::Value = serde_json::from_slice(message).unwrap();
        let entity = &s["entities"][0];
        assert_eq!(entity["frame_id"], model.base_link());
        match entity["arrows"].as_array().unwrap().len() {
            0 => empty += 1,
            _ => arrows += 1,
        }
    }
    assert!(
        arrows > 50 && empty > 50,
        "{arrows} scenes with a force, {empty} without"
    );
    // Re-estimating the output copies its inputs but not its own estimate topics.
    let again = dir.join("again.mcap");
    let report = run(&model, &copy, &out, &again, &()).unwrap();
    assert_eq!(report.copied, 3 * 3000);
    assert_eq!(all_messages(&again), written);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A closed-loop log with raw joint measurements only: the observer's τ_ext places the contacts as well
/// as the arm's own (noisy) τ_ext does, the direct estimate worse.
#[test]
fn raw_joint_measurements_are_estimated_through_the_observer() {
    let model = iiwa_2k();
    let dir = scratch("observer");
    let log = dir.join("dynamics.mcap");
    let sim = simulate::Options {
        torque_sigma: Vec::new(),
        scenario: Scenario::Random,
        duration: 20.0,
        rate: 1000.0,
        seed: 6,
        links: vec![6, 7],
        dynamics: true,
        obstacles: false,
        still: false,
        friction: simulate::FRICTION,
        force: false,
    };
    simulate::run(&model, &sim, &log, &ProgressBar::hidden()).unwrap();
    let median = |report: &Report, k: usize| {
        report
            .errors_by_link
            .get(&k)
            .map_or(f64::NAN, |e| e.quantile(0.5))
    };
    let mut medians = BTreeMap::new();
    for source in [
        TorqueSource::Topic,
        TorqueSource::Observer,
        TorqueSource::Direct,
    ] {
        let options = Options {
            torque_source: source,
            ..options()
        };
        let out = dir.join(format!("{source:?}.mcap"));
        let report = run(&model, &options, &log, &out, &()).unwrap();
        assert_eq!(
            (report.joint_states, report.torques),
            (20000, 20000),
            "{source:?}"
        );
        assert!(
            report.skipped.is_empty(),
            "{source:?}: {:?}",
            report.skipped
        );
        assert_eq!(
            report.settle,
            if source == TorqueSource::Observer {
                0.1
            } else {
                0.0
            }
        );
        medians.insert(
            format!("{source:?}"),
            [median(&report, 6), median(&report, 7)],
        );
    }
    println!("median selected error by link 6, 7 [m]: {medians:?}");
    for k in 0..2 {
        assert!(medians["Observer"][k] < 0.015, "{medians:?}");
        assert!(medians["Observer"][k] < medians["Direct"][k], "{medians:?}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `--handle` without `--nature`: the bundled network classifies each contact of a closed-loop log from
/// its torques, and its verdicts mostly match the simulated stiffness; a log at another rate than the
/// network's is refused.
#[test]
fn the_handler_classifies_soft_and_hard_contacts_from_their_torques() {
    let model = iiwa_2k();
    let dir = scratch("classify");
    let log = dir.join("closed-loop.mcap");
    let sim = simulate::Options {
        torque_sigma: Vec::new(),
        rate: 1000.0,
        dynamics: true,
        obstacles: true,
        still: false,
        ..simulate_options(Scenario::Random, 60.0, 4)
    };
    simulate::run(&model, &sim, &log, &ProgressBar::hidden()).unwrap();
    let config = options().config;
    let classifier = nature_classifier(
        None,
        TorqueSource::Topic,
        &config,
        HandlerConfig::iiwa().release_after,
    );
    let options = Options {
        handling: Some(HandlerSession::new(
            Handler::new(StateMachine::thesis(), HandlerConfig::iiwa()),
            Intent::Accidental,
            NatureSource::Classified(Box::new(classifier.unwrap())),
            true,
        )),
        copy_inputs: true,
        ..options()
    };
    let out = dir.join("classified.mcap");
    let report = run(&model, &options, &log, &out, &()).unwrap();
    // The summary's episodes carry the verdict and the truth's class.
    let labelled: Vec<&Episode> = report
        .episodes
        .iter()
        .filter(|e| e.nature.is_some() && e.true_nature.is_some())
        .collect();
    let agreeing = labelled
        .iter()
        .filter(|e| e.nature == e.true_nature)
        .count();
    assert!(labelled.len() >= 15 && agreeing * 10 >= labelled.len() * 7);
    assert!(describe(&report).contains("as the truth's stiffness says"));
    let written = all_messages(&out);
    let json = |topic: &str| -> Vec<serde_json::Value> {
        written[topic]
            .iter()
            .map(|m| serde_json::from_slice(m).unwrap())
            .collect()
    };
    let (modes, truths) = (json(MODE_TOPIC), json("/contact/truth"));
    assert_eq!(modes.len(), truths.len());
    // Each true episode: its label, and the first verdict from its start to 0.1 s past its end.
    let (mut episodes, mut agree, mut classified) = (0, 0, 0);
    let mut i = 0;
    while i < truths.len() {
        if !truths[i]["active"].as_bool().unwrap() {
            i += 1;
            continue;
        }
        let hard = truths[i]["contacts"][0]["stiffness"].as_f64().unwrap() >= 1e5;
        let end = (i..truths.len())
            .find(|&j| !truths[j]["active"].as_bool().unwrap())
            .unwrap_or(truths.len());
        let verdict = modes[i..(end + 100).min(modes.len())]
            .iter()
            .find_map(|m| m["classes"]["nature"].as_str());
        episodes += 1;
        if let Some(verdict) = verdict {
            classified += 1;
            agree += usize::from((verdict == "hard") == hard);
        }
        i = end;
    }
    println!("{episodes} episodes, {classified} classified, {agree} agree with the stiffness");
    assert!(
        episodes >= 15 && classified * 10 >= episodes * 8,
        "{classified} of {episodes}"
    );
    assert!(agree * 10 >= classified * 7, "{agree} of {classified}");
    assert!(modes.iter().any(|m| m["probability_hard"].is_number()));
    // With the operator standing by, emergency stops end once the force is back under the limit.
    let stopped = |m: &serde_json::Value| m["mode"] == "emergency_stop";
    let first_stop = modes
        .iter()
        .position(stopped)
        .expect("a collision past 150 N");
    assert!(modes[first_stop..].iter().any(|m| !stopped(m)));
    assert!(report.emergency_stops >= 1);
    assert!(report.emergency_stops_past_limit <= report.emergency_stops);

    let slow = dir.join("slow.mcap");
    let sim = simulate::Options {
        torque_sigma: Vec::new(),
        duration: 2.0,
        ..simulate_options(Scenario::Random, 2.0, 4)
    };
    simulate::run(&model, &sim, &slow, &ProgressBar::hidden()).unwrap();
    let refused = run(&model, &options, &slow, &dir.join("no.mcap"), &());
    let refused = refused.unwrap_err();
    assert!(
        matches!(&refused, contact_logs::Error::InLog { source, .. }
            if matches!(**source, contact_logs::Error::SampleRate { .. })),
        "{refused}"
    );
    assert!(refused.to_string().contains("Soft/Hard network"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `--handle`: accidental contacts on the tool pause the robot until they are released; a mode per
/// sample, and the output can be estimated again without copying its own topics.
#[test]
fn the_handler_pauses_for_accidental_contacts_until_they_end() {
    let model = iiwa_2k();
    let dir = scratch("handle");
    let log = dir.join("tool.mcap");
    let sim = simulate::Options {
        torque_sigma: Vec::new(),
        links: vec![7],
        ..simulate_options(Scenario::Random, 12.0, 9)
    };
    simulate::run(&model, &sim, &log, &ProgressBar::hidden()).unwrap();
    let options = Options {
        handling: Some(HandlerSession::new(
            Handler::new(StateMachine::thesis(), HandlerConfig::iiwa()),
            Intent::Accidental,
            NatureSource::Given(Nature::Soft),
            false,
        )),
        copy_inputs: true,
        ..options()
    };
    let out = dir.join("handled.mcap");
    run(&model, &options, &log, &out, &()).unwrap();
    let written = all_messages(&out);
    let modes: Vec<serde_json::Value> = written[MODE_TOPIC]
        .iter()
        .map(|m| serde_json::from_slice(m).unwrap())
        .collect();
    let truths: Vec<serde_json::Value> = written["/contact/truth"]
        .iter()
        .map(|m| serde_json::from_slice(m).unwrap())
        .collect();
    assert_eq!(modes.len(), truths.len());
    // Compare where the truth has been steady for 200 samples, 0.4 s (the handler waits 10 ms to begin
    // and 50 ms to end; the torques ramp over 0.1 s).
    let active = |j: usize| truths[j]["active"].as_bool().unwrap();
    let (mut paused, mut free, mut tool) = (0, 0, 0);
    for (i, message) in modes.iter().enumerate().skip(200) {
        if (i - 200..=i).any(|j| active(j) != active(i)) {
            continue;
        }
        let mode = message["mode"].as_str().unwrap();
        if active(i) {
            assert_eq!(mode, "pause", "sample {i}");
            paused += 1;
            tool += usize::from(message["classes"]["location"] == "tool");
        } else {
            assert_eq!(mode, "non_contact", "sample {i}");
            free += 1;
        }
    }
    assert!(paused > 1000 && free > 1000, "{paused} paused, {free} free");
    // Mostly placed on the tool (link 7); noise moves some estimates to link 6.
    assert!(tool > paused / 2, "{tool} of {paused} on the tool");
    let again = dir.join("again.mcap");
    run(&model, &options, &out, &again, &()).unwrap();
    assert_eq!(all_messages(&again)[MODE_TOPIC], written[MODE_TOPIC]);
    std::fs::remove_dir_all(&dir).unwrap();
}
