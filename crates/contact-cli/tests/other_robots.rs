//! Robots other than the iiwa from the command line: `--torque-sigma` gives their sensors' noise to
//! `simulate`, `estimate` and `eval`, and without it a robot that is not a 7-joint arm is refused with a
//! message that says what to give.

use std::path::{Path, PathBuf};
use std::process::Output;

mod common;
use common::{contactid, refused, scratch, text};

/// The bundled UR10e with its 2k-triangle meshes (6 joints).
fn ur10e_2k() -> PathBuf {
    contact_core::assets::dir().join("ur10e/ur10e_2k.urdf")
}

/// `contactid estimate LOG -o OUT --robot URDF --force` and `extra`.
fn estimate(urdf: &Path, log: &Path, out: &Path, extra: &[&str]) -> Output {
    let args = [
        "estimate",
        text(log),
        "-o",
        text(out),
        "--robot",
        text(urdf),
        "--force",
    ];
    contactid(&[&args[..], extra].concat())
}

/// The median selected-point error of `estimate`'s report against the truth [mm].
fn median_error(report: &str) -> f64 {
    let line = report
        .lines()
        .find(|l| l.starts_with("against the truth:"))
        .unwrap_or_else(|| panic!("no accuracy in the report:\n{report}"));
    let after = line.split("median ").nth(1).expect("a median");
    after
        .split(' ')
        .next()
        .and_then(|x| x.parse().ok())
        .unwrap_or_else(|| panic!("{line}"))
}

#[test]
fn a_six_joint_arm_is_simulated_and_estimated_with_its_own_noise() {
    let dir = scratch("ur10e");
    let (urdf, log, out) = (ur10e_2k(), dir.join("sim.mcap"), dir.join("est.mcap"));
    let simulate = |extra: &[&str]| {
        let args = [
            &["simulate", "--robot", text(&urdf), "--links", "4,5,6"][..],
            &["--duration", "8", "--quiet", "-o", text(&log)],
            extra,
        ]
        .concat();
        contactid(&args)
    };
    // Without its noise the run is refused before anything is written.
    refused(
        &simulate(&[]),
        "--torque-sigma is required for a robot with 6 joints",
    );
    assert!(!log.exists());
    refused(
        &simulate(&["--torque-sigma", "0.5,0.5"]),
        "--torque-sigma has 2 values",
    );
    refused(
        &simulate(&["--torque-sigma", "0.5,0.5,0.5,0,0.5,0.5"]),
        "--torque-sigma for joint 4 (wrist_1_joint) is 0",
    );
    let run = simulate(&["--torque-sigma", "0.5"]);
    assert!(run.status.success(), "{run:?}");
    refused(
        &estimate(&urdf, &log, &out, &[]),
        "--torque-sigma is required",
    );
    let run = estimate(&urdf, &log, &out, &["--torque-sigma", "0.5"]);
    assert!(run.status.success(), "{run:?}");
    let report = String::from_utf8_lossy(&run.stdout).into_owned();
    // Links 4–6 of the UR10e fix a contact's point from one sample: a few millimetres.
    let median = median_error(&report);
    assert!(median < 15.0, "median {median} mm:\n{report}");
}

#[test]
fn eval_runs_on_a_six_joint_arm() {
    let urdf = ur10e_2k();
    let args = [
        "eval",
        "--robot",
        text(&urdf),
        "--truth",
        text(&urdf),
        "--links",
        "5,6",
        "--cases",
        "20",
        "--methods",
        "enhanced",
    ];
    refused(&contactid(&args), "--torque-sigma is required");
    let run = contactid(&[&args[..], &["--torque-sigma", "0.5"]].concat());
    assert!(run.status.success(), "{run:?}");
    let table = String::from_utf8_lossy(&run.stdout);
    assert!(table.contains("| enhanced | 6 | 10 |"), "{table}");
}

#[test]
fn a_log_of_another_robot_names_the_joints_it_lacks_and_those_it_has() {
    let dir = scratch("names");
    let (log, out) = (dir.join("iiwa.mcap"), dir.join("est.mcap"));
    let run = contactid(&["simulate", "--duration", "1", "--quiet", "-o", text(&log)]);
    assert!(run.status.success(), "{run:?}");
    let iiwa = contact_core::RobotModel::iiwa14_2k().unwrap();
    let names: Vec<&str> = iiwa.joints().iter().map(|j| j.name.as_str()).collect();
    refused(
        &estimate(&ur10e_2k(), &log, &out, &["--torque-sigma", "0.5"]),
        &format!(
            "the model's joints shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, \
             wrist_2_joint, wrist_3_joint are not in the message, whose joints are [{}]",
            names.join(", ")
        ),
    );
    assert!(!out.exists());
}
