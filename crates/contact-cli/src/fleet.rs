//! `contactid fleet`: many logs estimated on Ray. Ray's API is Python, so the fleet is the Python module
//! `contactid.fleet`; this command runs it in the interpreter that has `contactid[fleet]` installed
//! (`$CONTACTID_PYTHON`, else `python3`), with the command's arguments, and ends with its exit code. The
//! child shares the terminal: its progress bar and its errors reach the user as they come.

use std::ffi::{OsStr, OsString};
use std::io::ErrorKind;
use std::process::{Command, ExitCode};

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

/// Runs `contactid.fleet`'s command line with `arguments` in `python` and waits for it: its exit code (1
/// when a signal ended it), or why it could not be started.
pub fn run(python: &OsStr, arguments: &[OsString]) -> Result<u8, String> {
    let status = Command::new(python)
        .arg("-c")
        .arg(BOOTSTRAP)
        .args(arguments)
        .status()
        .map_err(|e| match e.kind() {
            ErrorKind::NotFound => format!(
                "contactid fleet runs on Python, and {} was not found: install Python 3 and \
                 `pip install 'contactid[fleet]'`, or set CONTACTID_PYTHON to an interpreter that has it",
                python.display()
            ),
            _ => format!("cannot start {}: {e}", python.display()),
        })?;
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
        assert_eq!(run(python.as_os_str(), &arguments), Ok(3));
        assert_eq!(
            std::fs::read_to_string(&seen).unwrap(),
            "a.mcap\nlogs/b c.mcap\n-o\nout\n--copy-inputs\n"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
