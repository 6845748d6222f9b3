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

/// `contactid simulate --robot URDF --links LINKS --duration 8 --quiet -o LOG` and `extra`.
fn simulate(urdf: &Path, links: &str, log: &Path, extra: &[&str]) -> Output {
    let args = [
        &["simulate", "--robot", text(urdf), "--links", links][..],
        &["--duration", "8", "--quiet", "-o", text(log)],
        extra,
    ]
    .concat();
    contactid(&args)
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
    let simulate = |extra: &[&str]| simulate(&urdf, "4,5,6", &log, extra);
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

#[test]
fn the_panda_is_simulated_and_estimated_with_its_own_noise() {
    let dir = scratch("panda");
    let urdf = contact_core::assets::dir().join("panda/panda_2k.urdf");
    let (log, out) = (dir.join("sim.mcap"), dir.join("est.mcap"));
    let simulate = |extra: &[&str]| simulate(&urdf, "5,6,7", &log, extra);
    // Seven joints, but not the iiwa's: its Table 4.8 is not assumed.
    refused(
        &simulate(&[]),
        "--torque-sigma is required for a robot with 7 joints other than the iiwa ('panda')",
    );
    assert!(!log.exists());
    let run = simulate(&["--torque-sigma", "0.5"]);
    assert!(run.status.success(), "{run:?}");
    let run = estimate(&urdf, &log, &out, &["--torque-sigma", "0.5"]);
    assert!(run.status.success(), "{run:?}");
    let report = String::from_utf8_lossy(&run.stdout).into_owned();
    let median = median_error(&report);
    assert!(median < 15.0, "median {median} mm:\n{report}");
}

/// The bundled 2k iiwa written as a ROS description package would have it: meshes by `package://`, the
/// URDF in a folder of its own, and `extra` before `</robot>`.
fn iiwa_as_a_package(dir: &Path, extra: &str) -> PathBuf {
    let xml = std::fs::read_to_string(contact_core::assets::iiwa14_2k_urdf())
        .unwrap()
        .replace("meshes_2k/", "package://iiwa_description/meshes_2k/")
        .replace("</robot>", &format!("{extra}</robot>"));
    let urdf = dir.join("urdf/iiwa.urdf");
    std::fs::create_dir_all(urdf.parent().unwrap()).unwrap();
    std::fs::write(&urdf, xml).unwrap();
    urdf
}

#[test]
fn package_paths_and_the_tip_link_are_given_on_the_command_line() {
    let dir = scratch("package");
    let urdf = iiwa_as_a_package(&dir, "");
    let package = contact_core::assets::dir().join("iiwa");
    refused(
        &contactid(&["robot", text(&urdf)]),
        &format!(
            "uses package 'iiwa_description', which is neither in the package paths nor found at '{}'",
            dir.join("urdf/iiwa_description/meshes_2k/link_1.stl")
                .display()
        ),
    );
    let mapping = format!("iiwa_description={}", package.display());
    let run = contactid(&["robot", text(&urdf), "--package-path", &mapping]);
    assert!(run.status.success(), "{run:?}");
    let report = String::from_utf8_lossy(&run.stdout);
    assert!(
        report.contains("7 moving joints from iiwa_link_0 to iiwa_link_ee"),
        "{report}"
    );
    refused(
        &contactid(&["robot", text(&urdf), "--package-path", "iiwa_description"]),
        "'iiwa_description' is not NAME=DIR",
    );

    // A second arm on the base: the choice is the user's, and the error lists the tips.
    let two_arms = iiwa_as_a_package(
        &scratch("two-arms"),
        r#"<link name="second_arm"/>
  <joint name="second_joint" type="continuous"><parent link="iiwa_link_0"/><child link="second_arm"/><axis xyz="0 0 1"/></joint>
"#,
    );
    let robot = |extra: &[&str]| {
        contactid(
            &[
                &["robot", text(&two_arms), "--package-path", &mapping][..],
                extra,
            ]
            .concat(),
        )
    };
    refused(
        &robot(&[]),
        "link 'iiwa_link_0' branches into several chains of moving joints, ending at 'iiwa_link_7', \
         'second_arm'; give the tip link",
    );
    let run = robot(&["--tip-link", "iiwa_link_7"]);
    assert!(run.status.success(), "{run:?}");
    assert!(String::from_utf8_lossy(&run.stdout).contains("7 moving joints"));
}

/// `eval --estimator-friction` is the estimator's cone: one far narrower than the true forces' (μ = 0.5)
/// cannot hold their exact solutions, and the reported set's nearest force moves off the truth.
#[test]
fn eval_takes_the_estimators_friction() {
    let urdf = contact_core::assets::iiwa14_2k_urdf();
    let nearest_force = |mu: &str| {
        let run = contactid(&[
            "eval",
            "--robot",
            text(&urdf),
            "--truth",
            text(&urdf),
            "--links",
            "7",
            "--cases",
            "20",
            "--families",
            "random",
            "--methods",
            "enhanced",
            "--noise-free",
            "--estimator-friction",
            mu,
        ]);
        assert!(run.status.success(), "{run:?}");
        let table = String::from_utf8_lossy(&run.stdout).into_owned();
        assert!(table.contains(&format!("estimator μ = {mu};")), "{table}");
        let row = table
            .lines()
            .find(|l| l.starts_with("| enhanced | 7 |"))
            .unwrap_or_else(|| panic!("{table}"));
        let cells: Vec<&str> = row.trim_matches('|').split('|').map(str::trim).collect();
        cells[7].parse::<f64>().unwrap()
    };
    let (wide, narrow) = (nearest_force("0.6"), nearest_force("0.01"));
    assert!(wide < 1e-3, "μ 0.6: nearest |ΔF| {wide} N");
    assert!(narrow > 1.0, "μ 0.01: nearest |ΔF| {narrow} N");
}
