//! The interaction handler (thesis ch. 5): the four stages of the experiment of §5.4.2 (Figs. 5.14–5.17)
//! scripted at 1 kHz end in the states the thesis reports; the emergency stop comes in the step the force
//! crosses its limit and only an operator clears it; a property test over random event sequences finds no
//! transition without a listed condition; user machines load from text, bad ones name their line.

mod common;

use contact_core::Estimator;
use contact_core::handling::{
    Context, Handler, HandlerConfig, Intent, Mode, Nature, Sensed, StateMachine,
};
use contact_core::sim::{ForceDirection, Simulator};
use nalgebra::Point3;
use proptest::prelude::*;

const DT: f64 = 1e-3;

/// One piece of a script: `seconds` of steps with this contact (None: nothing felt) of `force` on `link`,
/// the classifier's verdict known after `classified_after` seconds of contact.
#[derive(Clone, Copy)]
struct Piece {
    seconds: f64,
    contact: Option<(usize, f64)>,
    nature: Option<Nature>,
    classified_after: f64,
    /// The force grows linearly to this over the piece instead of staying at `contact`'s.
    ramp_to: Option<f64>,
}

fn free(seconds: f64) -> Piece {
    Piece {
        seconds,
        contact: None,
        nature: None,
        classified_after: 0.0,
        ramp_to: None,
    }
}

fn touch(seconds: f64, link: usize, force: f64, nature: Nature) -> Piece {
    Piece {
        seconds,
        contact: Some((link, force)),
        nature: Some(nature),
        classified_after: 0.05,
        ramp_to: None,
    }
}

/// Runs `script` with the program's `intent` from non-contact operation; returns the modes visited (each
/// change once) and the last reaction.
fn run(script: &[Piece], intent: Intent) -> (Vec<String>, contact_core::handling::Reaction) {
    let mut handler = Handler::new(StateMachine::thesis(), HandlerConfig::iiwa());
    let mut visited = vec![handler.machine().name(handler.state()).to_string()];
    let mut t = 0.0;
    let mut last = None;
    for piece in script {
        let steps = (piece.seconds / DT).round() as usize;
        for i in 0..steps {
            let elapsed = i as f64 * DT;
            let sensed = match piece.contact {
                None => Sensed::default(),
                Some((link, force)) => Sensed {
                    detected: true,
                    link: Some(link),
                    point: Some(Point3::new(0.5, 0.0, 0.6)),
                    force: piece
                        .ramp_to
                        .map_or(force, |end| force + (end - force) * i as f64 / steps as f64),
                },
            };
            let context = Context {
                time: t,
                intent,
                nature: piece.nature.filter(|_| elapsed >= piece.classified_after),
                operator_clear: false,
                contact_operation: false,
            };
            let reaction = handler.step_sensed(&sensed, &context);
            let name = handler.machine().name(reaction.state).to_string();
            if visited.last() != Some(&name) {
                visited.push(name);
            }
            last = Some(reaction);
            t += DT;
        }
    }
    (visited, last.expect("a script with steps"))
}

#[test]
fn stage_1_accidental_touches_of_the_tool() {
    // Soft/Short/Accd/Tool: the touch pauses, a second brief touch resumes.
    let (visited, _) = run(
        &[
            free(0.5),
            touch(0.2, 7, 20.0, Nature::Soft),
            free(1.0),
            touch(0.2, 7, 20.0, Nature::Soft),
            free(0.5),
        ],
        Intent::Accidental,
    );
    assert_eq!(
        visited,
        [
            "non_contact",
            "pause_until_release",
            "pause_until_touch",
            "non_contact"
        ]
    );
    // A noise blip of 3 ms while paused is no second touch, nor is a 30 ms dip in a touch its end.
    let (visited, reaction) = run(
        &[
            free(0.5),
            touch(0.2, 7, 20.0, Nature::Soft),
            free(0.5),
            touch(0.003, 7, 5.0, Nature::Soft),
            free(0.5),
        ],
        Intent::Accidental,
    );
    assert_eq!(
        visited,
        ["non_contact", "pause_until_release", "pause_until_touch"]
    );
    assert!(reaction.stop);
    let (visited, _) = run(
        &[
            free(0.2),
            touch(0.3, 7, 20.0, Nature::Soft),
            free(0.03),
            touch(0.3, 7, 20.0, Nature::Soft),
        ],
        Intent::Accidental,
    );
    assert_eq!(visited, ["non_contact", "pause_until_release"]);
    // Soft/Long/Accd/Tool, held: paused until released.
    let (visited, _) = run(
        &[free(0.2), touch(2.0, 7, 20.0, Nature::Soft), free(0.2)],
        Intent::Accidental,
    );
    assert_eq!(
        visited,
        ["non_contact", "pause_until_release", "non_contact"]
    );
    // Soft/Long/Accd/Tool, pulled harder and harder: compliant once past the guiding force.
    let mut pull = touch(2.0, 7, 10.0, Nature::Soft);
    pull.ramp_to = Some(60.0);
    let (visited, reaction) = run(&[free(0.2), pull], Intent::Accidental);
    assert_eq!(visited, ["non_contact", "pause_until_release", "compliant"]);
    assert_eq!(reaction.mode, Mode::Compliant);
    assert!(reaction.stiffness_scale < 0.1 && !reaction.follow_trajectory);
}

#[test]
fn stage_2_accidental_contacts_of_links_and_obstacles() {
    // Soft/Long/Accd/Link: the redundancy carries on.
    let (visited, reaction) = run(
        &[free(0.2), touch(2.0, 4, 25.0, Nature::Soft)],
        Intent::Accidental,
    );
    assert_eq!(visited, ["non_contact", "pause_until_release", "redundant"]);
    assert!(reaction.use_redundancy && reaction.follow_trajectory);
    // Hard/Long/Accd/Tool and Hard/Long/Accd/Link: paused until the force goes.
    for link in [7, 3] {
        let (visited, reaction) = run(
            &[free(0.2), touch(1.5, link, 60.0, Nature::Hard)],
            Intent::Accidental,
        );
        assert_eq!(
            visited,
            ["non_contact", "pause_until_release"],
            "link {link}"
        );
        assert!(reaction.stop);
        let (visited, _) = run(
            &[free(0.2), touch(1.5, link, 60.0, Nature::Hard), free(0.1)],
            Intent::Accidental,
        );
        assert_eq!(visited.last().map(String::as_str), Some("non_contact"));
    }
}

#[test]
fn stage_3_intentional_guiding() {
    // Soft/Long/Intl/Tool: compliant when the force passes the threshold.
    let mut guide = touch(2.0, 7, 10.0, Nature::Soft);
    guide.ramp_to = Some(50.0);
    let (visited, _) = run(&[free(0.2), guide, free(0.2)], Intent::Intentional);
    assert_eq!(visited, ["non_contact", "compliant", "non_contact"]);
    // Soft/Long/Intl/Link: redundant once it is long.
    let (visited, _) = run(
        &[free(0.2), touch(2.0, 4, 25.0, Nature::Soft)],
        Intent::Intentional,
    );
    assert_eq!(visited, ["non_contact", "redundant"]);
}

#[test]
fn stage_4_intentional_contacts_with_the_environment() {
    // Hard/Short/Intl/Tool: avoid the obstacle, located at the contact point.
    let (visited, reaction) = run(
        &[free(0.2), touch(0.2, 7, 40.0, Nature::Hard)],
        Intent::Intentional,
    );
    assert_eq!(visited, ["non_contact", "obstacle_avoidance"]);
    assert_eq!(reaction.obstacle, Some(Point3::new(0.5, 0.0, 0.6)));
    // Hard/Long/Intl/Link: redundant.
    let (visited, _) = run(
        &[free(0.2), touch(2.0, 3, 40.0, Nature::Hard)],
        Intent::Intentional,
    );
    assert_eq!(visited, ["non_contact", "redundant"]);
}

#[test]
fn the_emergency_stop_comes_at_once_and_only_an_operator_clears_it() {
    let config = HandlerConfig::iiwa();
    for (intent, nature) in [
        (Intent::Accidental, Nature::Soft),
        (Intent::Intentional, Nature::Hard),
    ] {
        let mut handler = Handler::new(StateMachine::thesis(), config.clone());
        let mut context = Context {
            time: 0.0,
            intent,
            nature: Some(nature),
            operator_clear: false,
            contact_operation: false,
        };
        let mut force = 0.0;
        let mut crossed = None;
        for step in 0..3000 {
            context.time = step as f64 * DT;
            force += 0.1; // 100 N/s
            let sensed = Sensed {
                detected: step > 10,
                link: Some(4),
                point: Some(Point3::origin()),
                force: if step > 10 { force } else { 0.0 },
            };
            let reaction = handler.step_sensed(&sensed, &context);
            if sensed.force > config.force_limit && crossed.is_none() {
                crossed = Some(step);
                assert_eq!(reaction.mode, Mode::EmergencyStop, "in the very step");
                assert!(reaction.stop && reaction.requires_operator);
            }
        }
        assert!(crossed.is_some());
        // The contact goes; the stop stays.
        for step in 0..1000 {
            context.time += DT;
            let reaction = handler.step_sensed(&Sensed::default(), &context);
            assert_eq!(reaction.mode, Mode::EmergencyStop, "step {step}");
        }
        context.operator_clear = true;
        assert_eq!(
            handler.step_sensed(&Sensed::default(), &context).mode,
            Mode::NonContact
        );
    }
}

#[test]
fn real_estimates_drive_the_handler() {
    let model = common::iiwa_2k();
    let mut sim = Simulator::new(model, 4);
    let q = sim.random_configuration(0.3);
    let contact = sim.contact(&q, 4, 40.0, ForceDirection::Normal).unwrap();
    let tau = sim.torques(&q, &contact);
    let mut estimator = Estimator::new(model, contact_core::presets::iiwa::config()).unwrap();
    let mut handler = Handler::new(StateMachine::thesis(), HandlerConfig::iiwa());
    let mut context = Context {
        time: 0.0,
        intent: Intent::Intentional,
        nature: Some(Nature::Soft),
        operator_clear: false,
        contact_operation: false,
    };
    let mut modes = Vec::new();
    for step in 0..1000 {
        context.time = step as f64 * DT;
        let estimate = estimator.estimate(&q, &tau).unwrap();
        modes.push(handler.step(estimate, &context).mode);
    }
    let selected = estimator.last_estimate().selected().map(|c| c.link);
    // An intentional soft contact held on link 4 (the estimate may place it on a neighbouring
    // intermediate link): the redundancy takes it once it is long.
    assert!(selected.is_some_and(|k| k < 7), "{selected:?}");
    assert_eq!(modes[0], Mode::NonContact);
    assert_eq!(*modes.last().unwrap(), Mode::Redundant);
}

#[test]
fn user_machines_load_and_bad_ones_name_their_line() {
    let machine = StateMachine::parse(
        "state idle non_contact\nstate stopped pause\ninitial idle\nidle began -> stopped\nstopped ended long -> idle\n",
    )
    .unwrap();
    let mut handler = Handler::new(machine, HandlerConfig::iiwa());
    let context = |time| Context {
        time,
        intent: Intent::Accidental,
        nature: None,
        operator_clear: false,
        contact_operation: false,
    };
    let felt = Sensed {
        detected: true,
        link: Some(2),
        point: None,
        force: 5.0,
    };
    // Felt for less than 10 ms: noise, not yet a touch; from 10 ms on it is one.
    for step in 0..10 {
        let mode = handler.step_sensed(&felt, &context(step as f64 * DT)).mode;
        assert_eq!(mode, Mode::NonContact, "step {step}");
    }
    assert_eq!(
        handler.step_sensed(&felt, &context(0.010)).mode,
        Mode::Pause
    );
    // A short contact does not satisfy `long`: still stopped once it has ended (50 ms unfelt).
    for step in 11..200 {
        let mode = handler
            .step_sensed(&Sensed::default(), &context(step as f64 * DT))
            .mode;
        assert_eq!(mode, Mode::Pause, "step {step}");
    }
    for (text, line) in [
        ("state a pause\ninitial b\n", 2),
        ("state a flying\n", 1),
        ("state a pause\ninitial a\na wobbled -> a\n", 3),
        ("state a pause\ninitial a\na began soft\n", 3),
        ("state a pause\ninitial a\n\na began fuzzy -> a\n", 4),
        ("state a pause\nstate a compliant\n", 2),
    ] {
        let error = StateMachine::parse(text).unwrap_err();
        assert_eq!(error.line, line, "{text:?}: {error}");
    }
    assert!(
        StateMachine::parse("state a pause\n").is_err(),
        "no initial state"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// Random sequences of contacts, forces, classes, program changes and operator acknowledgements: the
    /// state changes exactly when a listed transition of the current state fires with its conditions
    /// holding, and an over-limit force is an emergency stop at once.
    #[test]
    fn no_transition_without_a_listed_condition(
        events in prop::collection::vec(
            (any::<bool>(), 1usize..=7, 0.0f64..200.0, 0u8..3, any::<bool>(), 0u8..20, any::<bool>(), any::<bool>()),
            1..400,
        )
    ) {
        let config = HandlerConfig::iiwa();
        let mut handler = Handler::new(StateMachine::thesis(), config.clone());
        let mut time = 0.0;
        for (detected, link, force, nature, intentional, hold, clear, contact_operation) in events {
            // Each event lasts 1–20 steps, so durations cross the long threshold now and then.
            for _ in 0..=hold {
                time += 0.05;
                let sensed = Sensed { detected, link: Some(link), point: None, force: if detected { force } else { 0.0 } };
                let context = Context {
                    time,
                    intent: if intentional { Intent::Intentional } else { Intent::Accidental },
                    nature: [None, Some(Nature::Soft), Some(Nature::Hard)][nature as usize],
                    operator_clear: clear,
                    contact_operation,
                };
                let before = handler.state();
                let reaction = handler.step_sensed(&sensed, &context);
                let step = *handler.last_step().unwrap();
                prop_assert_eq!(step.from, before);
                match step.transition {
                    None => prop_assert_eq!(reaction.state, before),
                    Some(t) => {
                        let row = &handler.machine().transitions()[t];
                        prop_assert!(row.from.is_none_or(|f| f == before));
                        prop_assert!(step.fired[row.trigger as usize]);
                        prop_assert!(row.conditions.hold(&step.classes));
                        prop_assert_eq!(reaction.state, row.to);
                        // The first listed transition that fits is the one taken.
                        prop_assert_eq!(handler.machine().next(before, &step.fired, &step.classes), Some(t));
                    }
                }
                if sensed.force > config.force_limit {
                    prop_assert_eq!(reaction.mode, Mode::EmergencyStop);
                }
                if handler.machine().mode(before) == Mode::EmergencyStop && !clear {
                    prop_assert_eq!(reaction.mode, Mode::EmergencyStop);
                }
            }
        }
    }
}
