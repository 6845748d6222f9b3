//! `contactid.logs`: the log pipeline of `contactid estimate` ([`contact_logs::estimate::run_on`]) from
//! Python.
//!
//! The keywords are the command's long options spelt with `_` for `-`; they are turned into the command
//! line they stand for and parsed by the command's own [`EstimateArgs`], so that Python and the CLI share
//! one list of options, its defaults and its checks. Errors name the keywords, not the flags.

use std::io::ErrorKind;
use std::path::{Path, PathBuf};

use clap::{ArgAction, Args, FromArgMatches};
use contact_core::ModelError;
use contact_core::handling::NetworkFileError;
use contact_logs::Error;
use contact_logs::episodes::{FILE_COLUMN, LOG_COLUMNS, fields, stored_table};
use contact_logs::error_distribution::ErrorDistribution;
use contact_logs::estimate::{self, EstimateArgs, Report};
use contact_logs::mcap_source::McapBytes;
use contact_logs::output_files::Output;
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::pybacked::PyBackedBytes;
use pyo3::types::{PyBytes, PyDict, PyList, PyTuple};

/// The log to estimate: a file, or its bytes already in memory.
enum Log {
    File(PathBuf),
    Bytes(PyBackedBytes),
}

/// Why a run failed, as the Python exception it becomes.
enum Failure {
    /// The input (the log, or the output whose episodes are read) could not be opened:
    /// `FileNotFoundError` when it is not there, else `OSError`.
    Input(Error),
    /// A file the run reads that is not there (the robot, inertias, state machine or network):
    /// `FileNotFoundError`.
    Missing(Error),
    /// Anything else: options, robot, outputs, or a log that cannot be estimated: `ValueError`, in the
    /// keywords' spelling.
    Invalid(Error),
}

impl From<Failure> for PyErr {
    fn from(failure: Failure) -> Self {
        match failure {
            Failure::Input(e) if is_missing(&e) => PyFileNotFoundError::new_err(e.to_string()),
            Failure::Input(e) => PyOSError::new_err(e.to_string()),
            Failure::Missing(e) => PyFileNotFoundError::new_err(e.to_string()),
            Failure::Invalid(e) => PyValueError::new_err(python_spelling(&e.to_string())),
        }
    }
}

/// Estimates the log `input` (a path, or its bytes) into `output`, as `contactid estimate` does with the
/// options given as keywords; the run's report as a dict.
#[pyfunction]
#[pyo3(signature = (input, output, *, force = false, **options))]
pub fn estimate_mcap<'py>(
    py: Python<'py>,
    input: &Bound<'py, PyAny>,
    output: PathBuf,
    force: bool,
    options: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let log = match input.cast::<PyBytes>() {
        Ok(bytes) => Log::Bytes(bytes.clone().into()),
        Err(_) => match input.extract() {
            Ok(path) => Log::File(path),
            Err(_) => {
                return Err(PyTypeError::new_err(format!(
                    "estimate_mcap() input must be a path or bytes, not {}",
                    input.get_type().name()?
                )));
            }
        },
    };
    let args = parse("estimate_mcap", &output, options)?;
    let name = match &log {
        Log::File(path) => Some(path.display().to_string()),
        Log::Bytes(_) => None,
    };
    let report = py.detach(|| run(&args, &log, force))?;
    report_dict(py, &report, name.as_deref())
}

/// Reads `options` as [`estimate_mcap`] does, without a log: the `TypeError` or `ValueError` it would
/// raise, in the words of `caller`'s keywords, before a run over many logs starts (`contactid.fleet`).
#[pyfunction]
#[pyo3(signature = (caller, **options))]
pub fn check_estimate_options(caller: &str, options: Option<&Bound<'_, PyDict>>) -> PyResult<()> {
    parse(caller, Path::new("output.mcap"), options).map(|_| ())
}

/// The run of [`estimate_mcap`], without the GIL: outputs checked, robot read, the log estimated.
fn run(args: &EstimateArgs, log: &Log, force: bool) -> Result<Report, Failure> {
    let inputs: Vec<&Path> = match log {
        Log::File(path) => vec![path.as_path()],
        Log::Bytes(_) => Vec::new(),
    };
    let written = [Output {
        option: "output",
        path: &args.output,
        bag: args.rosbag2,
    }];
    let prepared = args.prepare(&inputs, &written, force);
    let (model, options) = prepared.map_err(|e| {
        if is_missing(&e) {
            Failure::Missing(e)
        } else {
            Failure::Invalid(e)
        }
    })?;
    let (name, bytes) = match log {
        Log::File(path) => (
            path.display().to_string(),
            McapBytes::open(path).map_err(|source| {
                Failure::Input(Error::Read {
                    path: path.clone(),
                    source,
                })
            })?,
        ),
        Log::Bytes(bytes) => ("<bytes>".to_string(), McapBytes::from(&bytes[..])),
    };
    estimate::run_on(&model, &options, &name, bytes, &args.output, &()).map_err(Failure::Invalid)
}

/// Whether `e` is the read of a file that is not there: the log, inertias or state machine
/// ([`Error::Read`]), the robot's URDF or the Soft/Hard network. (A robot whose meshes are missing is
/// invalid, not missing: its URDF is there.)
fn is_missing(e: &Error) -> bool {
    let read = match e {
        Error::Read { source, .. }
        | Error::Robot {
            source: ModelError::Io { source, .. },
            ..
        }
        | Error::NetworkFile(NetworkFileError::Read { source, .. }) => source,
        _ => return false,
    };
    read.kind() == ErrorKind::NotFound
}

/// The keywords as the command line of `contactid estimate -o OUTPUT …`, parsed by [`EstimateArgs`]:
/// `flag=True` gives `--flag` (False, and None for any option: nothing, its default), a list or tuple
/// one occurrence per element, a dict one `NAME=VALUE` per item (`package_path`), anything else its
/// `str` (a path its `os.fspath`). A keyword is a long option spelt with `_`, never with `-`.
fn parse(
    caller: &str,
    output: &Path,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<EstimateArgs> {
    let command = EstimateArgs::augment_args(clap::Command::new("estimate_mcap"));
    let mut argv = vec![
        "estimate_mcap".to_string(),
        format!("--output={}", output.display()),
    ];
    for (key, value) in options.into_iter().flatten() {
        let keyword: String = key.extract()?;
        let long = keyword.replace('_', "-");
        let arg = command
            .get_arguments()
            .filter(|a| a.get_id() != "output" && !keyword.contains('-'))
            .find(|a| a.get_long() == Some(long.as_str()))
            .ok_or_else(|| {
                PyTypeError::new_err(format!(
                    "{caller}() got an unexpected keyword argument '{keyword}'"
                ))
            })?;
        if value.is_none() {
            continue;
        }
        match arg.get_action() {
            ArgAction::SetTrue => match value.extract::<bool>() {
                Ok(true) => argv.push(format!("--{long}")),
                Ok(false) => {}
                Err(_) => {
                    return Err(PyValueError::new_err(format!(
                        "{keyword}={} is not True or False",
                        value.repr()?
                    )));
                }
            },
            ArgAction::Append => {
                for one in occurrences(&value)? {
                    argv.push(format!("--{long}={one}"));
                }
            }
            _ => argv.push(format!("--{long}={}", text(&value)?)),
        }
    }
    command
        .try_get_matches_from(argv)
        .and_then(|matches| EstimateArgs::from_arg_matches(&matches))
        .map_err(|e| PyValueError::new_err(clap_message(&e)))
}

/// The values of a repeatable option.
fn occurrences(value: &Bound<'_, PyAny>) -> PyResult<Vec<String>> {
    if let Ok(dict) = value.cast::<PyDict>() {
        return dict
            .iter()
            .map(|(name, v)| Ok(format!("{}={}", text(&name)?, text(&v)?)))
            .collect();
    }
    if value.is_instance_of::<PyList>() || value.is_instance_of::<PyTuple>() {
        return value
            .try_iter()?
            .map(|item| {
                let item = item?;
                match item.cast::<PyTuple>() {
                    Ok(pair) if pair.len() == 2 => Ok(format!(
                        "{}={}",
                        text(&pair.get_item(0)?)?,
                        text(&pair.get_item(1)?)?
                    )),
                    _ => text(&item),
                }
            })
            .collect();
    }
    Ok(vec![text(value)?])
}

/// A value as the command line writes it: a path as `os.fspath` gives it, anything else its `str`.
fn text(value: &Bound<'_, PyAny>) -> PyResult<String> {
    if let Ok(path) = value.extract::<PathBuf>() {
        return Ok(path.display().to_string());
    }
    Ok(value.str()?.to_string())
}

/// clap's message on one line, without its usage and help hints, the flags in Python's spelling.
fn clap_message(e: &clap::Error) -> String {
    let rendered = e.render().to_string();
    let lines: Vec<&str> = rendered
        .lines()
        .map(str::trim)
        .filter(|l| {
            !l.is_empty() && !l.starts_with("For more information") && !l.starts_with("Usage:")
        })
        .collect();
    let message = lines.join(" ");
    python_spelling(message.strip_prefix("error: ").unwrap_or(&message))
}

/// `message` with every `--long-option` (and the `<VALUE>` clap writes after one) as the keyword
/// `long_option`, and `--force` as `force=True`.
fn python_spelling(message: &str) -> String {
    let mut out = String::with_capacity(message.len());
    let mut rest = message;
    while let Some(at) = rest.find("--") {
        let after = &rest[at + 2..];
        let starts_word = rest[..at]
            .chars()
            .next_back()
            .is_none_or(|c| c.is_whitespace() || "'\"(,".contains(c));
        let len = after
            .find(|c: char| !(c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-'))
            .unwrap_or(after.len());
        if !starts_word || len == 0 || !after.starts_with(|c: char| c.is_ascii_lowercase()) {
            out.push_str(&rest[..at + 2]);
            rest = after;
            continue;
        }
        out.push_str(&rest[..at]);
        let long = &after[..len];
        match long {
            "force" => out.push_str("force=True"),
            _ => out.push_str(&long.replace('-', "_")),
        }
        rest = &after[len..];
        if let Some(value) = rest.strip_prefix(" <")
            && let Some(end) = value.find('>')
        {
            rest = &value[end + 1..];
        }
    }
    out.push_str(rest);
    out
}

/// The report as a dict; `input`, the log's path as given (`None` for bytes), is the episodes' `file`.
fn report_dict<'py>(
    py: Python<'py>,
    report: &Report,
    input: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("joint_states", report.joint_states)?;
    d.set_item("torques", report.torques)?;
    d.set_item("paired", report.paired)?;
    d.set_item("estimated", report.estimated)?;
    d.set_item("skipped", &report.skipped)?;
    d.set_item("copied", report.copied)?;
    d.set_item("not_copied", &report.not_copied)?;
    d.set_item("pieces", report.pieces)?;
    d.set_item("damage", &report.damage)?;
    d.set_item("brief_detections", report.brief_detections)?;
    d.set_item("missed", report.missed)?;
    d.set_item("emergency_stops", report.emergency_stops)?;
    d.set_item(
        "emergency_stops_past_limit",
        report.emergency_stops_past_limit,
    )?;
    d.set_item("accuracy", accuracy(py, report)?)?;
    let rows = report
        .episodes
        .iter()
        .enumerate()
        .map(|(i, e)| episode_dict(py, input, &fields(i + 1, e)))
        .collect::<PyResult<Vec<_>>>()?;
    d.set_item("episodes", rows)?;
    Ok(d)
}

/// The accuracy against the log's truth (`None` without one): selected-point errors [m] over the samples
/// in true contact, and by true link from `settle_s` into each contact.
fn accuracy<'py>(py: Python<'py>, report: &Report) -> PyResult<Option<Bound<'py, PyDict>>> {
    let errors = &report.point_errors;
    if errors.is_empty() && report.missed == 0 {
        return Ok(None);
    }
    let d = distribution(py, errors)?;
    d.set_item("samples", errors.len() + report.missed)?;
    d.set_item("mean_m", errors.mean())?;
    let by_link = PyDict::new(py);
    for (link, e) in &report.errors_by_link {
        by_link.set_item(link, distribution(py, e)?)?;
    }
    d.set_item("by_link", by_link)?;
    d.set_item("settle_s", report.settle)?;
    Ok(Some(d))
}

/// Median and p90 [m] of `errors`, and how many there are (`selected`).
fn distribution<'py>(py: Python<'py>, errors: &ErrorDistribution) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("selected", errors.len())?;
    d.set_item("median_m", errors.quantile(0.5))?;
    d.set_item("p90_m", errors.quantile(0.9))?;
    Ok(d)
}

/// One episode under the `--summary` columns: `file`, then its fields as the summary writes them, typed
/// (int, float or str; an empty field `None`).
fn episode_dict<'py>(
    py: Python<'py>,
    file: Option<&str>,
    fields: &[String],
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item(FILE_COLUMN, file)?;
    for (column, field) in LOG_COLUMNS.iter().zip(fields) {
        let value: Option<Bound<'py, PyAny>> = match (*column, field.as_str()) {
            (_, "") => None,
            ("episode" | "samples" | "link" | "true_link", f) => Some(
                f.parse::<usize>()
                    .map_err(bad_field(column, f))?
                    .into_pyobject(py)?
                    .into_any(),
            ),
            ("start_s" | "end_s" | "peak_force_n" | "median_error_mm", f) => Some(
                f.parse::<f64>()
                    .map_err(bad_field(column, f))?
                    .into_pyobject(py)?
                    .into_any(),
            ),
            (_, f) => Some(f.into_pyobject(py)?.into_any()),
        };
        d.set_item(*column, value)?;
    }
    Ok(d)
}

fn bad_field<E: std::fmt::Display>(column: &str, field: &str) -> impl FnOnce(E) -> PyErr {
    let message = format!("episode table: {column} '{field}'");
    move |e| PyValueError::new_err(format!("{message}: {e}"))
}

/// The episode table stored in the output `output` (a file `estimate_mcap` or `contactid estimate` wrote),
/// one dict per episode under the `--summary` columns, `file` being `output`.
#[pyfunction]
pub fn episodes(py: Python<'_>, output: PathBuf) -> PyResult<Vec<Bound<'_, PyDict>>> {
    let rows = py.detach(|| match std::fs::metadata(&output) {
        Ok(_) => stored_table(&output).map_err(Failure::Invalid),
        Err(source) => Err(Failure::Input(Error::Read {
            path: output.clone(),
            source,
        })),
    })?;
    let file = output.display().to_string();
    rows.iter()
        .map(|fields| episode_dict(py, Some(&file), fields))
        .collect()
}
