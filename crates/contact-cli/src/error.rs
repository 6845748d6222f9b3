//! The errors of `contactid`, as one [`Error`]: the log pipeline's and the core's with their sources, and
//! the command line's own, each naming the option and what it must be. `main` prints it as
//! `contactid: {error}`.

use std::ffi::OsString;
use std::path::PathBuf;

use contact_core::DynamicsError;
use contact_core::planar::PlanarEvaluationError;
use contact_logs::mcap_file::McapFileError;

/// Why a command failed.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The log pipeline's: outputs, robots, logs and their estimation.
    #[error(transparent)]
    Logs(#[from] contact_logs::Error),
    /// The core's: models, networks, estimators and evaluations.
    #[error(transparent)]
    Core(#[from] contact_core::Error),
    /// The planar study of `eval --planar` could not run.
    #[error(transparent)]
    PlanarEvaluation(#[from] PlanarEvaluationError),
    /// `inspect`: the MCAP file `path` is damaged, or is not MCAP.
    #[error("{}: {source}", path.display())]
    Mcap {
        /// The file inspected.
        path: PathBuf,
        /// Where and how the reading broke off.
        #[source]
        source: McapFileError,
    },
    /// The PNG encoder failed on the diagram for `path`.
    #[error("{}: {source}", path.display())]
    Png {
        /// The diagram's file.
        path: PathBuf,
        /// The encoder's error.
        #[source]
        source: png::EncodingError,
    },
    /// The handler of Ctrl-C, SIGTERM and SIGHUP, which removes partial files, could not be installed.
    #[error("cannot handle Ctrl-C and SIGTERM: {0}")]
    Signal(#[source] ctrlc::Error),
    /// `fleet`: the Python interpreter `python` is not there.
    #[error(
        "contactid fleet runs on Python, and {} was not found: install Python 3 and \
         `pip install 'contactid[fleet]'`, or set CONTACTID_PYTHON to an interpreter that has it",
        python.display()
    )]
    PythonNotFound {
        /// The interpreter looked for (`$CONTACTID_PYTHON`, else `python3`).
        python: OsString,
        /// The error of starting it.
        #[source]
        source: std::io::Error,
    },
    /// `fleet`: the Python interpreter `python` could not be started.
    #[error("cannot start {}: {source}", python.display())]
    PythonStart {
        /// The interpreter (`$CONTACTID_PYTHON`, else `python3`).
        python: OsString,
        /// The error of starting it.
        #[source]
        source: std::io::Error,
    },
    /// `simulate`: `--duration` \[s\] and `--rate` \[1/s\] are not positive, or give too many samples.
    #[error("duration and rate must be positive (and their product a sane sample count)")]
    SampleCount {
        /// `--duration` \[s\].
        duration: f64,
        /// `--rate` \[1/s\].
        rate: f64,
    },
    /// `simulate --dynamics` on a robot of `joints` joints: the impedance gains are the iiwa's, for 7.
    #[error("simulate --dynamics uses the iiwa's joint impedance gains and needs a 7-joint arm")]
    DynamicsNeedsIiwa {
        /// The robot's moving joints.
        joints: usize,
    },
    /// `simulate --links` empty, or naming a link beyond the robot's `joints` (links count from 1).
    #[error("--links must name links among 1..={joints}")]
    Links {
        /// The robot's moving joints, and so its last link.
        joints: usize,
    },
    /// `simulate --friction` not finite and ≥ 0.
    #[error("--friction is {0}: the friction coefficient must be finite and ≥ 0")]
    Friction(f64),
    /// `simulate --scenario multi` with fewer than two `--links`.
    #[error("the multi scenario needs two links or more (--links)")]
    MultiNeedsLinks,
    /// `simulate --dynamics`: the arm's dynamics failed.
    #[error("the arm simulation: {0}")]
    ArmSimulation(#[source] DynamicsError),
    /// `eval-tracking` on a robot of `joints` joints: its noise is the iiwa's, for 7.
    #[error("eval-tracking uses the iiwa noise of Table 4.8 and needs a 7-joint arm")]
    TrackingNeedsIiwa {
        /// The robot's moving joints.
        joints: usize,
    },
    /// `eval-soft-hard`: the network at `path` reads `network` joints where the iiwa has `robot`.
    #[error("{}: the network reads {network} joints, the iiwa has {robot}", path.display())]
    NetworkJoints {
        /// The network's file.
        path: PathBuf,
        /// The joints the network reads.
        network: usize,
        /// The iiwa's joints.
        robot: usize,
    },
    /// `eval-soft-hard`: `--first-seed` + `--episodes` is past the last seed.
    #[error("--first-seed + --episodes overflows")]
    SeedOverflow,
    /// `estimate`: a damaged input, estimated up to its damage (the report's account of it).
    #[error("{0}")]
    Damaged(String),
    /// `estimate --summary` was not written because an input could not be estimated.
    #[error("--summary {} not written: an input could not be estimated", .0.display())]
    SummaryNotWritten(PathBuf),
    /// Several inputs failed: one line each.
    #[error("{}", .0.iter().map(ToString::to_string).collect::<Vec<_>>().join("\n"))]
    Several(Vec<Error>),
}
