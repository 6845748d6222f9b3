//! The `contactid` binary on damaged real logs: `inspect` and `estimate` of byte-flipped, length-smashed
//! and cut copies of real MCAP files with JointState channels exit 0 or with a clean error (status 1),
//! never by a panic (101), an abort (134) or a hang, and a failed `estimate` leaves no file behind.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn real_file(folder: &str, name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/mcap-real")
        .join(folder)
        .join(name)
}

/// Runs the binary with `args`, killing it after `limit`; returns its exit status code (None: a signal).
fn run(args: &[&str], limit: Duration) -> (Option<i32>, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_contactid"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let mut stderr = String::new();
            std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut stderr).unwrap();
            return (status.code(), stderr);
        }
        if start.elapsed() > limit {
            child.kill().unwrap();
            panic!("{args:?} hung for {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn inspect_and_estimate_exit_cleanly_on_damaged_real_logs() {
    let dir = std::env::temp_dir().join(format!("contactid-damaged-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let sources = [
        real_file(
            "rerun",
            "rerun__crates_store_re_data_loader_tests_assets_rosbag2_2025_09_10-13_03_56_0.mcap",
        ),
        real_file(
            "rosbags-rs",
            "rosbags-rs__tests_test_bags_test_bag_mcap_test_bag_mcap.mcap",
        ),
    ];
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed
    };
    let (mut clean_errors, mut whole) = (0, 0);
    for source in &sources {
        let original = std::fs::read(source).unwrap();
        for k in 0..24 {
            let mut m = original.clone();
            let at = (next() % m.len() as u64) as usize;
            match k % 3 {
                0 => m[at] ^= 1 << (next() % 8),
                1 => m[at..(at + 8).min(original.len())].fill(0xFF),
                _ => m.truncate(at),
            }
            let input = dir.join("damaged.mcap");
            std::fs::write(&input, &m).unwrap();
            let out = dir.join("est.mcap");
            let input = input.to_str().unwrap();
            for args in [
                vec!["inspect", input],
                vec![
                    "estimate",
                    input,
                    "-o",
                    out.to_str().unwrap(),
                    "--quiet",
                    "--force",
                ],
            ] {
                let (code, stderr) = run(&args, Duration::from_secs(120));
                match code {
                    Some(0) => whole += 1,
                    Some(1) => {
                        assert!(stderr.starts_with("contactid: "), "{args:?}: {stderr}");
                        clean_errors += 1;
                    }
                    other => {
                        panic!("{args:?} (mutant {k} of {source:?}): exit {other:?}\n{stderr}")
                    }
                }
                assert!(
                    !dir.join("est.mcap.partial").exists(),
                    "{args:?} left a partial file"
                );
            }
            let _ = std::fs::remove_file(&out);
        }
    }
    assert!(
        clean_errors > 0 && whole > 0,
        "{clean_errors} errors, {whole} whole"
    );
}
