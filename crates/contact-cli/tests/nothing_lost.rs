//! The `contactid` binary loses nothing: an output that is an input, or that exists without `--force`, is
//! refused before anything is written; a failed or interrupted run leaves no partial file and every earlier
//! output byte-identical; `--copy-inputs` keeps attachments and metadata records.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::{contactid, refused, scratch, text};

/// A one-second simulated log in `dir`.
fn simulated_log(dir: &Path) -> PathBuf {
    let log = dir.join("sim.mcap");
    let run = contactid(&["simulate", "--duration", "1", "--quiet", "-o", text(&log)]);
    assert!(run.status.success(), "{run:?}");
    log
}

/// Every file of `dir` (name → bytes).
fn snapshot(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read(&p).unwrap())
        })
        .collect()
}

/// `contactid estimate LOG -o OUT --summary CSV --quiet` and `extra`.
fn estimate_with_summary<'a>(
    log: &'a Path,
    out: &'a Path,
    csv: &'a Path,
    extra: &[&'a str],
) -> Vec<&'a str> {
    let mut args = vec![
        "estimate",
        text(log),
        "-o",
        text(out),
        "--summary",
        text(csv),
        "--quiet",
    ];
    args.extend(extra);
    args
}

#[test]
fn an_input_is_never_the_output() {
    let dir = scratch("input-output");
    let log = simulated_log(&dir);
    let link = dir.join("link.mcap");
    std::fs::hard_link(&log, &link).unwrap();
    let before = snapshot(&dir);
    for output in [&log, &link] {
        for force in [false, true] {
            let mut args = vec!["estimate", text(&log), "-o", text(output), "--quiet"];
            if force {
                args.push("--force");
            }
            refused(&contactid(&args), "is the input");
            assert_eq!(snapshot(&dir), before, "{args:?} changed a file");
        }
    }
    // The summary is an output too; so is a simulated log written over the robot it reads.
    let out = dir.join("est.mcap");
    let summary = [
        "estimate",
        text(&log),
        "-o",
        text(&out),
        "--summary",
        text(&log),
    ];
    refused(&contactid(&summary), "--summary");
    assert_eq!(snapshot(&dir), before);
    let urdf = dir.join("arm.urdf");
    std::fs::copy(contact_core::assets::iiwa14_2k_urdf(), &urdf).unwrap();
    let urdf_before = std::fs::read(&urdf).unwrap();
    let args = [
        "simulate",
        "--robot",
        text(&urdf),
        "-o",
        text(&urdf),
        "--force",
    ];
    refused(&contactid(&args), "is the input");
    assert_eq!(std::fs::read(&urdf).unwrap(), urdf_before);
}

#[test]
fn an_existing_output_is_replaced_only_with_force() {
    let dir = scratch("existing");
    let log = simulated_log(&dir);
    let (out, csv) = (dir.join("est.mcap"), dir.join("episodes.csv"));
    let args = estimate_with_summary(&log, &out, &csv, &[]);
    let first = contactid(&args);
    assert!(first.status.success(), "{first:?}");
    std::fs::write(&csv, b"the user's notes").unwrap();
    let before = snapshot(&dir);
    refused(&contactid(&args), "exists: pass --force");
    // Only the summary exists now: still refused, and the estimates are not written either.
    std::fs::remove_file(&out).unwrap();
    let without_estimates = snapshot(&dir);
    refused(&contactid(&args), "--summary");
    assert_eq!(snapshot(&dir), without_estimates);
    std::fs::write(&out, &before["est.mcap"]).unwrap();
    assert_eq!(snapshot(&dir), before);
    let forced = contactid(&[&args[..], &["--force"]].concat());
    assert!(forced.status.success(), "{forced:?}");
    let after = snapshot(&dir);
    assert!(after["episodes.csv"].starts_with(b"file,episode,"));
    assert_eq!(after["est.mcap"], before["est.mcap"], "the same run twice");
    assert_eq!(
        after.len(),
        before.len(),
        "a partial file was left: {:?}",
        after.keys()
    );
    // eval's reports are outputs as well.
    let eval = ["eval", "--cases", "5", "--links", "7", "--csv", text(&csv)];
    refused(&contactid(&eval), "exists: pass --force");
    assert_eq!(std::fs::read(&csv).unwrap(), after["episodes.csv"]);
}

#[test]
fn a_failed_run_writes_nothing() {
    let dir = scratch("failed");
    let log = simulated_log(&dir);
    let before = snapshot(&dir);
    let (out, csv) = (dir.join("est.mcap"), dir.join("episodes.csv"));
    let args = estimate_with_summary(&log, &out, &csv, &["--joint-topic", "/no_such_topic"]);
    refused(&contactid(&args), "no usable channels");
    assert_eq!(snapshot(&dir), before, "a failed run left a file");
}

/// Runs a long `simulate` onto an existing output, interrupts it with `signal` once its partial file
/// exists, and checks that the partial is gone and the earlier output untouched.
fn interrupted(signal: &str) {
    let dir = scratch(&format!("signal-{signal}"));
    let out = dir.join("sim.mcap");
    std::fs::write(&out, b"an earlier log").unwrap();
    let partial = dir.join("sim.mcap.partial");
    let child = Command::new(env!("CARGO_BIN_EXE_contactid"))
        .args(["simulate", "--duration", "3600", "--quiet", "--force", "-o"])
        .arg(&out)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while !partial.exists() {
        assert!(start.elapsed() < Duration::from_secs(60), "no partial file");
        std::thread::sleep(Duration::from_millis(20));
    }
    // Well into the writing, past the first chunks.
    std::thread::sleep(Duration::from_millis(300));
    let sent = Command::new("kill")
        .args([&format!("-{signal}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let output = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(130), "{stderr}");
    assert!(stderr.contains("interrupted"), "{stderr}");
    assert!(!partial.exists(), "{signal} left the partial file");
    assert_eq!(std::fs::read(&out).unwrap(), b"an earlier log");
}

#[test]
fn sigterm_removes_the_partial_file_and_keeps_the_earlier_output() {
    interrupted("TERM");
}

#[test]
fn ctrl_c_removes_the_partial_file_and_keeps_the_earlier_output() {
    interrupted("INT");
}

#[test]
fn copy_inputs_keeps_attachments_and_metadata() {
    let dir = scratch("copy-inputs");
    let log = std::fs::read(simulated_log(&dir)).unwrap();
    // The simulated log again, with an attachment and a metadata record.
    let mut writer = mcap::Writer::new(std::io::Cursor::new(Vec::new())).unwrap();
    for message in mcap::MessageStream::new(&log).unwrap() {
        writer.write(&message.unwrap()).unwrap();
    }
    let attachment = mcap::Attachment {
        log_time: 5,
        create_time: 7,
        name: "calibration.yaml".into(),
        media_type: "application/yaml".into(),
        data: std::borrow::Cow::Borrowed(b"k_o: 50\n"),
    };
    writer.attach(&attachment).unwrap();
    let metadata = mcap::records::Metadata {
        name: "robot".into(),
        metadata: BTreeMap::from([("serial".into(), "R-17".into())]),
    };
    writer.write_metadata(&metadata).unwrap();
    writer.finish().unwrap();
    let input = dir.join("with-attachments.mcap");
    std::fs::write(&input, writer.into_inner().into_inner()).unwrap();
    let out = dir.join("est.mcap");
    let run = contactid(&[
        "estimate",
        text(&input),
        "-o",
        text(&out),
        "--copy-inputs",
        "--quiet",
    ]);
    assert!(run.status.success(), "{run:?}");
    let bytes = std::fs::read(&out).unwrap();
    let (mut attachments, mut metadatas) = (Vec::new(), Vec::new());
    for record in mcap::read::LinearReader::new(&bytes).unwrap() {
        match record.unwrap() {
            mcap::records::Record::Attachment { header, data, .. } => {
                attachments.push((header, data.into_owned()))
            }
            mcap::records::Record::Metadata(m) => metadatas.push(m),
            _ => {}
        }
    }
    assert_eq!(attachments.len(), 1);
    let (header, data) = &attachments[0];
    assert_eq!(
        (header.log_time, header.create_time, header.name.as_str()),
        (5, 7, "calibration.yaml")
    );
    assert_eq!(header.media_type, "application/yaml");
    assert_eq!(data, b"k_o: 50\n");
    // The input's metadata copied, then the output's own episode table.
    assert_eq!(metadatas[..1], [metadata]);
    assert_eq!(metadatas.len(), 2);
    assert_eq!(metadatas[1].name, "contactid.episodes");
}

/// SIGTERM to `contactid fleet` reaches its Python child as Ctrl-C, and the command ends after the child
/// has: no module left running on its own.
#[cfg(unix)]
#[test]
fn an_interrupted_fleet_ends_its_python_child_first() {
    use std::os::unix::fs::PermissionsExt;

    let dir = scratch("fleet-signal");
    let (started, interrupted) = (dir.join("started"), dir.join("interrupted"));
    // An interpreter standing for the module: it records its process id, and on Ctrl-C records that it was
    // interrupted and ends as Python does (status 130).
    let python = dir.join("python3");
    std::fs::write(
        &python,
        format!(
            "#!/bin/sh\ntrap 'echo $$ > {interrupted}; exit 130' INT\necho $$ > {started}.tmp\n\
             mv {started}.tmp {started}\nwhile :; do sleep 0.05; done\n",
            interrupted = text(&interrupted),
            started = text(&started),
        ),
    )
    .unwrap();
    std::fs::set_permissions(&python, std::fs::Permissions::from_mode(0o755)).unwrap();
    let child = Command::new(env!("CARGO_BIN_EXE_contactid"))
        .args(["fleet", "shift-*.mcap", "-o", text(&dir)])
        .env("CONTACTID_PYTHON", &python)
        // Not piped: a child left running would hold the pipe open, and reading it would never end.
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while !started.exists() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the child never started"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let sent = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let status = child.wait_with_output().unwrap().status;
    let pid = std::fs::read_to_string(&started).unwrap();
    let outlived = Path::new(&format!("/proc/{}", pid.trim())).exists();
    if outlived {
        Command::new("kill")
            .args(["-KILL", pid.trim()])
            .status()
            .unwrap();
    }
    assert!(!outlived, "the child outlived contactid fleet");
    assert!(interrupted.exists(), "the child was not interrupted");
    assert_eq!(status.code(), Some(130));
    std::fs::remove_dir_all(&dir).unwrap();
}
