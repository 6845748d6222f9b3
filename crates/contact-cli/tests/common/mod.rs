//! What the `contactid` binary's integration tests share: running it, a scratch folder, and the check of a
//! refused run.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The binary run with `args`, its output captured.
pub fn contactid(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_contactid"))
        .args(args)
        .output()
        .expect("the contactid binary runs")
}

/// An empty folder of this test process, named `name`.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("contactid-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

pub fn text(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// The run failed, and its error says `why`.
pub fn refused(run: &Output, why: &str) {
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success(), "exit 0: {stderr}");
    assert!(stderr.contains(why), "{stderr}");
}
