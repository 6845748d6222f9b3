//! `contactid fleet`: many logs estimated on Ray. Ray's API is Python, so the fleet is the Python module
//! `contactid.fleet`; this command runs it in the interpreter that has `contactid[fleet]` installed
//! (`$CONTACTID_PYTHON`, else `python3`), with the command's arguments, and ends with its exit code. The
//! child shares the terminal: its progress bar and its errors reach the user as they come.
//!
//! An interruption of `contactid fleet` (Ctrl-C, SIGTERM, SIGHUP) is passed on to the module as one Ctrl-C
//! ([`interrupt_running`]), which ends the run the way Python ends it — this run's temporary files removed,
//! a Ray it started shut down — and `contactid fleet` exits when the module has, with its status: the
//! module never outlives the command. The child runs in a process group of its own so that a Ctrl-C typed
//! in the terminal reaches it once, through the command, and not a second time in the middle of that
//! clean-up.

use std::ffi::{OsStr, OsString};
use std::io::ErrorKind;
use std::process::{Command, ExitCode};
use std::sync::atomic::{AtomicU32, Ordering};

use crate::error::Error;

/// Runs `contactid.fleet`'s command line, as `python3 -m contactid.fleet` does, but telling the user what
/// to install when the interpreter cannot import it (Ray, pyarrow or contactid itself missing) rather than
/// Python's bare `No module named …`. Exits 1 then, as the module does when a log fails.
const BOOTSTRAP: &str = "\
import sys
try:
    from contactid.fleet import main
except ImportError as e:
    sys.exit(
        f\"contactid fleet: {sys.executable} cannot import contactid.fleet ({e}): pip install 'contactid[fleet]' \"
        \"into it, or set CONTACTID_PYTHON to an interpreter that has it\"
    )
sys.exit(main(sys.argv[1:], prog='contactid fleet'))
";

/// The process id of the running `contactid.fleet` child; 0 while none runs.
static RUNNING: AtomicU32 = AtomicU32::new(0);

/// Passes an interruption on to the running `contactid.fleet` child as Ctrl-C (SIGINT, which Python turns
/// into the `KeyboardInterrupt` the module ends on cleanly). Returns whether a child was running; the
/// command then waits for it to end rather than exiting first.
pub fn interrupt_running() -> bool {
    let pid = RUNNING.load(Ordering::SeqCst);
    if pid == 0 {
        return false;
    }
    #[cfg(unix)]
    if let Ok(pid) = libc::pid_t::try_from(pid) {
        // SAFETY: kill(2) sends a signal to a process id; it reads and writes no memory of this process.
        unsafe {
            libc::kill(pid, libc::SIGINT);
        }
    }
    true
}

/// The interpreter `contactid fleet` runs: `$CONTACTID_PYTHON`, else `python3` on the PATH.
pub fn python() -> OsString {
    std::env::var_os("CONTACTID_PYTHON").unwrap_or_else(|| "python3".into())
}

/// `contactid fleet ARGUMENTS…` (with the global `--force` passed on): the module's exit code, or 1 with
/// the reason when the interpreter cannot be started.
pub fn forward(arguments: &[OsString], force: bool) -> ExitCode {
    let mut arguments = arguments.to_vec();
    if force {
        arguments.push("--force".into());
    }
    match run(&python(), &arguments) {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            eprintln!("contactid: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Runs `contactid.fleet`'s command line with `arguments` in `python` and waits for it: its exit code
/// (128 + the signal's number when a signal ended it, as a shell reports it), or why it could not be
/// started.
pub fn run(python: &OsStr, arguments: &[OsString]) -> Result<u8, Error> {
    let start_error = |source: std::io::Error| {
        let python = python.to_os_string();
        match source.kind() {
            ErrorKind::NotFound => Error::PythonNotFound { python, source },
            _ => Error::PythonStart { python, source },
        }
    };
    let mut command = Command::new(python);
    command.arg("-c").arg(BOOTSTRAP).args(arguments);
    #[cfg(unix)]
    std::os::unix::process::CommandExt::process_group(&mut command, 0);
    let mut child = command.spawn().map_err(start_error)?;
    RUNNING.store(child.id(), Ordering::SeqCst);
    let status = child.wait();
    RUNNING.store(0, Ordering::SeqCst);
    let status = status.map_err(start_error)?;
    #[cfg(unix)]
    if let Some(signal) = std::os::unix::process::ExitStatusExt::signal(&status) {
        return Ok(u8::try_from(128 + signal).unwrap_or(1));
    }
    Ok(status
        .code()
        .map_or(1, |code| u8::try_from(code).unwrap_or(1)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_interpreter_is_named_with_what_to_do() {
        let error = run(OsStr::new("/nonexistent/python3"), &[]).unwrap_err();
        assert!(matches!(error, Error::PythonNotFound { .. }), "{error}");
        let error = error.to_string();
        assert!(
            error.contains("/nonexistent/python3 was not found"),
            "{error}"
        );
        assert!(error.contains("CONTACTID_PYTHON"), "{error}");
    }

    #[cfg(unix)]
    #[test]
    fn the_arguments_go_through_in_order_and_the_exit_code_comes_back() {
        use std::os::unix::fs::PermissionsExt;

        let dir = std::env::temp_dir().join(format!("contactid-fleet-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // An interpreter that records what it was given (after `-c BOOTSTRAP`) and fails with 3.
        let python = dir.join("python3");
        let seen = dir.join("arguments");
        std::fs::write(
            &python,
            format!(
                "#!/bin/sh\nshift 2\nprintf '%s\\n' \"$@\" > '{}'\nexit 3\n",
                seen.display()
            ),
        )
        .unwrap();
        std::fs::set_permissions(&python, std::fs::Permissions::from_mode(0o755)).unwrap();

        let arguments: Vec<OsString> = ["a.mcap", "logs/b c.mcap", "-o", "out", "--copy-inputs"]
            .map(OsString::from)
            .to_vec();
        assert_eq!(run(python.as_os_str(), &arguments).unwrap(), 3);
        assert_eq!(
            std::fs::read_to_string(&seen).unwrap(),
            "a.mcap\nlogs/b c.mcap\n-o\nout\n--copy-inputs\n"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
