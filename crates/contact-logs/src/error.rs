//! The errors of the log pipeline, as one [`Error`]: each says what was wrong in the user's words (the
//! file, the option and the value given, the joint counted from 1 and named) and keeps what went wrong
//! underneath as its source (the `io::Error` with its path, the MCAP reader's or writer's error, the
//! core's).

use std::collections::BTreeMap;
use std::io;
use std::path::{Path, PathBuf};

use contact_core::handling::{MachineError, NatureError, NetworkFileError};
use contact_core::{ConfigError, ModelError, ObserverError};

use crate::episodes::{EPISODES_METADATA, LOG_COLUMNS};
use crate::mcap_file::McapFileError;

/// Why a command of the log pipeline could not run, or could not finish.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file or folder the run reads could not be read.
    #[error("{}: {source}", path.display())]
    Read {
        /// The file or folder.
        path: PathBuf,
        /// The reading error.
        #[source]
        source: io::Error,
    },
    /// A file or folder the run writes could not be created, written or renamed into place.
    #[error("{}: {source}", path.display())]
    Write {
        /// The file or folder (a partial file while it is written, the destination when it is renamed).
        path: PathBuf,
        /// The writing error.
        #[source]
        source: io::Error,
    },
    /// The partial file of an output is there already, left by a run that was killed.
    #[error("{} exists (left by an interrupted run?): remove it, or pass --force", path.display())]
    PartialExists {
        /// The partial file, `DESTINATION.partial`.
        path: PathBuf,
        /// The error of creating it anew (`AlreadyExists`).
        #[source]
        source: io::Error,
    },
    /// The MCAP writer failed on the partial file `path` of an output.
    #[error("{}: {source}", path.display())]
    McapWrite {
        /// The partial file being written.
        path: PathBuf,
        /// The MCAP writer's error.
        #[source]
        source: mcap::McapError,
    },
    /// A file that is not MCAP, or is damaged where it is read (`input`: its path, or `<bytes>`).
    #[error("{input}: {source}")]
    Mcap {
        /// The log as the messages name it: its path, or `<bytes>`.
        input: String,
        /// Where and how the reading broke off.
        #[source]
        source: McapFileError,
    },

    /// An output (`option` names it: `-o`, `--summary`, …) is a file the run reads.
    #[error(
        "{option} {} is the input {}: the output would replace what is read; choose another output path",
        path.display(),
        input.display()
    )]
    OutputIsInput {
        /// The option naming the output.
        option: String,
        /// The output, as given.
        path: PathBuf,
        /// The input it is, as given.
        input: PathBuf,
    },
    /// Two outputs, `option`'s and `other`'s, are one file.
    #[error("{option} {} and {other} name the same file: give each output its own path", path.display())]
    OutputTwice {
        /// The option naming the later output.
        option: String,
        /// The file both name.
        path: PathBuf,
        /// The option naming the earlier output.
        other: String,
    },
    /// An output is a folder (a rosbag2 output: a folder that is not a bag).
    #[error(
        "{option} {} is a folder{}",
        path.display(),
        if *bag { " that is not a rosbag2 bag" } else { "" }
    )]
    OutputIsFolder {
        /// The option naming the output.
        option: String,
        /// The folder.
        path: PathBuf,
        /// The output is a rosbag2 bag (which may replace an earlier bag only).
        bag: bool,
    },
    /// An output exists and `--force` was not given.
    #[error("{option} {} exists: pass --force to replace it, or choose another path", path.display())]
    OutputExists {
        /// The option naming the output.
        option: String,
        /// The output that exists.
        path: PathBuf,
    },
    /// Several inputs, and `-o` is a file where their estimates need a folder.
    #[error(
        "-o {} is a file: several inputs need a folder for their estimates",
        .0.display()
    )]
    OutputNotFolder(PathBuf),
    /// Two inputs of one stem would write the same output.
    #[error("two inputs would write {}: give them distinct names", .0.display())]
    SameOutput(PathBuf),

    /// `--package-path` given something other than NAME=DIR.
    #[error(
        "'{0}' is not NAME=DIR (e.g. --package-path ur_description=/opt/ros/share/ur_description)"
    )]
    PackagePath(String),
    /// A folder given as the robot holds no URDF.
    #[error("{}: no .urdf file in this folder", .0.display())]
    NoUrdf(PathBuf),
    /// A folder given as the robot holds several URDFs.
    #[error(
        "{}: {} URDFs here, name one: {}",
        folder.display(),
        urdfs.len(),
        urdfs.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
    )]
    SeveralUrdfs {
        /// The folder given as the robot.
        folder: PathBuf,
        /// The URDFs in it, sorted.
        urdfs: Vec<PathBuf>,
    },
    /// The URDF `urdf` gave no robot model.
    #[error("{}: {source}", urdf.display())]
    Robot {
        /// The URDF.
        urdf: PathBuf,
        /// The model's error.
        #[source]
        source: ModelError,
    },
    /// The inertias of `--inertias` (the file `path`) do not fit the robot.
    #[error("{}: {source}", path.display())]
    Inertias {
        /// The inertia fragment.
        path: PathBuf,
        /// The model's error.
        #[source]
        source: ModelError,
    },
    /// No `--torque-sigma` for a robot that is not the iiwa (`robot`: its URDF name, with `joints`).
    #[error(
        "--torque-sigma is required for a robot with {joints} joints other than the iiwa ('{robot}'): \
         one value [N·m] for every joint, or {joints} comma-separated (the default is the iiwa's Table \
         4.8)"
    )]
    TorqueSigmaRequired {
        /// The robot's name in its URDF.
        robot: String,
        /// Its moving joints.
        joints: usize,
    },
    /// `--torque-sigma` with `given` values for a robot of `joints` joints.
    #[error(
        "--torque-sigma has {given} values: give one for every joint, or one per joint ({joints})"
    )]
    TorqueSigmaCount {
        /// The values given.
        given: usize,
        /// The robot's moving joints.
        joints: usize,
    },
    /// A σ of `--torque-sigma` that is not finite and positive: `joint` counted from 1, named `name`.
    #[error("--torque-sigma for joint {joint} ({name}) is {value}: each σ must be finite and > 0")]
    TorqueSigmaValue {
        /// The joint, counted from 1.
        joint: usize,
        /// The joint's name in the URDF.
        name: String,
        /// The σ given \[N·m\].
        value: f64,
    },

    /// The estimator refused its configuration.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// `--torque-source direct` could not be set up at the log's sample period.
    #[error(transparent)]
    DirectEstimate(ObserverError),
    /// The momentum observer refused `--observer-gain` (`gain` \[1/s\]) at the log's sample period.
    #[error("--observer-gain {gain}: {source}")]
    ObserverGain {
        /// `--observer-gain` \[1/s\].
        gain: f64,
        /// The observer's error.
        #[source]
        source: ObserverError,
    },
    /// The momentum observer refused `--viscous-friction` and `--coulomb-friction`.
    #[error("--viscous-friction, --coulomb-friction: {0}")]
    ObserverFriction(#[source] ObserverError),
    /// The log's sample period, which the observer needs, is unknown: fewer than two joint states at
    /// distinct times.
    #[error("the observer needs two joint states or more, at distinct times")]
    ObserverPeriod,
    /// Estimators for only `written` of a window's `samples` samples could be set up.
    #[error("estimated {written} of {samples} samples: the estimator could not be set up")]
    EstimatorSetup {
        /// The samples estimated and written.
        written: usize,
        /// The window's samples.
        samples: usize,
    },

    /// `--machine`'s file `path` is no state machine.
    #[error("{}: {source}", path.display())]
    Machine {
        /// The machine's file.
        path: PathBuf,
        /// The line that is wrong, and why.
        #[source]
        source: MachineError,
    },
    /// The Soft/Hard network could not be read.
    #[error(transparent)]
    NetworkFile(#[from] NetworkFileError),
    /// The Soft/Hard network of the file `path`, or the bundled one, does not fit the estimator (its
    /// joints, its window), or the bundled one does not parse.
    #[error("{}: {source}", network_name(path.as_deref()))]
    Classifier {
        /// The network's file; `None`: the bundled network.
        path: Option<PathBuf>,
        /// What does not fit.
        #[source]
        source: NatureError,
    },
    /// The Soft/Hard network reads windows sampled every `network` seconds, the log's samples are `log`
    /// seconds apart.
    #[error(
        "the Soft/Hard network reads windows sampled every {network} s, this log's samples are {log:.6} s apart — give --nature, or a network trained at this rate (--soft-hard-network)"
    )]
    SampleRate {
        /// The network's sample period \[s\].
        network: f64,
        /// The median period of the log's joint states \[s\].
        log: f64,
    },

    /// `source` happened while the log `input` was estimated.
    #[error("{input}: {source}")]
    InLog {
        /// The log: its path, or `<bytes>`.
        input: String,
        /// What happened.
        #[source]
        source: Box<Error>,
    },
    /// The log `input` is damaged before its first joint states and torques.
    #[error("{input}: {source}; no joint states and torques before it")]
    DamagedBeforeSamples {
        /// The log: its path, or `<bytes>`.
        input: String,
        /// Where and how the reading broke off.
        #[source]
        source: McapFileError,
    },
    /// The log `input` has no joint states, or no torques where they come from a topic: the counts of
    /// each on their topics, and the samples skipped with their reasons.
    #[error(
        "{input}: no usable channels: {joint_states} joint states on {joint_topic}, {torques} torque samples on {torque_topic}{}",
        skipped.iter().map(|(why, count)| format!("; skipped {count}: {why}")).collect::<String>()
    )]
    NoUsableChannels {
        /// The log: its path, or `<bytes>`.
        input: String,
        /// Joint-state messages read.
        joint_states: usize,
        /// `--joint-topic`.
        joint_topic: String,
        /// Torque samples read.
        torques: usize,
        /// `--torque-topic`.
        torque_topic: String,
        /// Samples skipped: reason → count.
        skipped: BTreeMap<String, usize>,
    },

    /// A rosbag2 folder that does not hold exactly one MCAP storage file.
    #[error("{}: not a bag of one MCAP storage file", .0.display())]
    NotABag(PathBuf),
    /// An MCAP file without the episode table of `contactid estimate`.
    #[error(
        "{}: no episode table (metadata record {EPISODES_METADATA}): not an output of contactid estimate",
        .0.display()
    )]
    NoEpisodeTable(PathBuf),
    /// The episode table of `file` does not start with the columns `contactid estimate` writes.
    #[error("{}: {EPISODES_METADATA}: not the columns {}", file.display(), LOG_COLUMNS.join(","))]
    EpisodeColumns {
        /// The MCAP file holding the table.
        file: PathBuf,
    },
    /// A row of the episode table of `file` has `fields` fields, not one per column.
    #[error("{}: {EPISODES_METADATA}: a row of {fields} fields: {line}", file.display())]
    EpisodeRow {
        /// The MCAP file holding the table.
        file: PathBuf,
        /// The fields of the row.
        fields: usize,
        /// The row.
        line: String,
    },
}

/// How a message names a Soft/Hard network: its file, or the bundled one when no file was given.
fn network_name(path: Option<&Path>) -> String {
    match path {
        Some(path) => path.display().to_string(),
        None => "the bundled iiwa 14 Soft/Hard network".to_string(),
    }
}
