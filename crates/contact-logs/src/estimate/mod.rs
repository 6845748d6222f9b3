//! The pipeline of `contactid estimate`: contact estimates over MCAP logs.
//!
//! Joint positions and external torques come as `sensor_msgs/msg/JointState` (CDR or JSON) on two topics,
//! the joints taken by name in the model's order; each torque sample is paired with the joint-state sample
//! nearest in log time (within a tolerance), and the pairs are estimated in time order with history
//! (Hypothesis 8). The estimator forgets its history at every sample where it feels no contact
//! ([`Estimator::ends_contact`](contact_core::Estimator::ends_contact)), so the log is cut there into
//! pieces of a few thousand samples that worker threads (as many as rayon's pool has) estimate apart, with
//! results identical to one pass; several files run in parallel too. The log streams through: it is read ([`McapBytes`]), paired ([`PairedSamples`]),
//! estimated and written a window of [`WINDOW_SAMPLES`] samples at a time, a piece going on from one window
//! into the next with its estimator, so that memory does not grow with the log.
//!
//! Out, in a new MCAP file written as `.partial` and renamed when complete: `/contact/estimate`,
//! `/contact/wrench` and `/contact/scene` ([`contact_messages`](crate::contact_messages)), optionally the
//! input channels copied through, and the episode table as the metadata record
//! [`EPISODES_METADATA`](crate::episodes::EPISODES_METADATA) (an output carries its episodes wherever it
//! goes: the metadata record is written once, after the estimates, from the same episodes as the report,
//! and no reader needs to re-derive them from the messages); and a [`Report`] of what was read, paired, estimated and skipped — with the accuracy against
//! `/contact/truth` when the log carries it (as `contactid simulate` writes it) — and the contact episodes.
//! A damaged input keeps what was read before the damage: it is estimated and written, and the damage
//! reported.

mod arguments;
mod copy_inputs;
mod decode;
mod estimation;
mod output_channels;

pub use arguments::{EstimateArgs, core_names};

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use contact_core::handling::{HandlerSession, Nature, NatureClassifier, NatureNetwork};
use contact_core::{
    Config, DirectEstimate, ExternalTorqueSource, JointFriction, MomentumObserver, RobotModel,
};
use rayon::prelude::*;

use crate::Error;
use crate::episodes::{self, Episode};
use crate::error_distribution::ErrorDistribution;
use crate::mcap_file::for_each_batch;
use crate::mcap_output::McapOutput;
use crate::mcap_source::McapBytes;
use crate::paired_samples::{ObserverFactory, PairedSamples};
use crate::progress::Progress;
use copy_inputs::Copier;
use decode::decode_batch;
use estimation::Estimation;

// Topics this command writes; input channels on them are not copied through.
/// Each sample's estimate as JSON: kind, selection, candidates, set sizes.
pub const ESTIMATE_TOPIC: &str = "/contact/estimate";
/// The selected contact's force F and moment p × F in the base frame (`geometry_msgs/msg/WrenchStamped`).
pub const WRENCH_TOPIC: &str = "/contact/wrench";
/// Foxglove's 3D scene of the estimate (`foxglove.SceneUpdate` JSON), at `--scene-rate`.
pub const SCENE_TOPIC: &str = "/contact/scene";
/// The link frames, on the topic ROS 2 tools read them from; the channel carries [`ours`] as metadata, so
/// that a log's own `/tf` is copied and ours is not copied twice.
pub const TF_TOPIC: &str = "/tf";
/// `--handle`: the handler's state, reaction and interaction classes at every sample, as JSON.
pub const MODE_TOPIC: &str = "/contact/mode";

/// The metadata of channels this command writes on topics it shares with other writers.
fn ours() -> BTreeMap<String, String> {
    BTreeMap::from([("writer".to_string(), "contactid estimate".to_string())])
}

/// Paired samples estimated and written at a time: 16 pieces of the core's `series::PIECE_ROWS` (pieces start
/// where no contact is felt, so a long contact makes a longer piece), a few megabytes of samples and
/// messages.
pub const WINDOW_SAMPLES: usize = 16 * contact_core::series::PIECE_ROWS;

/// Where the external torques come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum TorqueSource {
    /// The torque topic (a robot that reports τ_ext, or `contactid simulate` without `--dynamics`).
    Topic,
    /// The momentum observer over the joint topic's position, velocity and effort (measured torque).
    Observer,
    /// The direct model-based estimate M q̈ + C q̇ + g − τ over the same (q̈ by differencing; noisy).
    Direct,
}

/// Which `JointState` array of the torque topic holds τ_ext.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum TorqueField {
    /// The array a torque topic fills (the usual).
    Effort,
    /// The position array, for drivers that publish τ_ext there.
    Position,
    /// The velocity array, for drivers that publish τ_ext there.
    Velocity,
}

/// How `estimate` reads, estimates and writes a log: [`EstimateArgs`] once its robot is read
/// ([`EstimateArgs::prepare`]), times in nanoseconds of log time.
pub struct Options {
    /// The topic of the joint states (`sensor_msgs/msg/JointState`): positions, and for the observer
    /// velocities and measured torques.
    pub joint_topic: String,
    /// The topic of the external torques τ_ext (`sensor_msgs/msg/JointState`), with
    /// [`TorqueSource::Topic`].
    pub torque_topic: String,
    /// The array of the torque topic's messages that holds τ_ext.
    pub torque_field: TorqueField,
    /// Where τ_ext comes from.
    pub torque_source: TorqueSource,
    /// K_O of the momentum observer, every joint \[1/s\].
    pub observer_gain: f64,
    /// Viscous \[N·m·s/rad\] and Coulomb \[N·m\] joint friction the observer subtracts, every joint.
    pub friction: (f64, f64),
    /// The topic of the simulated truth (`contactid simulate`'s JSON), scored against when the log has it.
    pub truth_topic: String,
    /// Largest log-time difference of a joint-state and a torque sample that are paired [ns].
    pub tolerance: u64,
    /// The estimator's configuration.
    pub config: Config,
    /// Copy every input channel into the output next to the estimates.
    pub copy_inputs: bool,
    /// Write a rosbag2 bag of ROS 2 messages only (see `--rosbag2`).
    pub rosbag2: bool,
    /// Every segment of a solution set in every `/contact/estimate` message, not only their number.
    pub full_sets: bool,
    /// `/contact/scene` updates per second of log time (0: none). Foxglove draws at display rate; a scene
    /// per 1 kHz sample would only multiply the file size.
    pub scene_rate: f64,
    /// Contacts closer in time than this are one episode of the summary [ns].
    pub episode_gap: u64,
    /// Episodes shorter than this are counted as brief detections, not listed [ns]: at the 4σ threshold
    /// of Table 4.4 the noise alone crosses it about once per 2000 samples.
    pub min_episode: u64,
    /// Samples per piece estimated on one thread (`contact_core::series::PIECE_ROWS`; `usize::MAX`: one
    /// pass).
    pub piece_samples: usize,
    /// Paired samples estimated at a time ([`WINDOW_SAMPLES`]): what is held of the log.
    pub window_samples: usize,
    /// Run the interaction handler over the estimates and write `/contact/mode`: the session each log
    /// starts from (`--handle`; `None`: no handler).
    pub handling: Option<HandlerSession>,
    /// Replace a partial file left by a killed run (the outputs themselves are checked before the run).
    pub force: bool,
}

/// The Soft/Hard classifier of `--handle`: the network in the file `path` (`--soft-hard-network`), or
/// without one the bundled iiwa 14 network trained on the torques `torque_source` gives (compiled in: no
/// file is read); windows start at the estimator's detection thresholds, and a verdict is released
/// `release_after` seconds after the torques last reached them.
pub fn nature_classifier(
    path: Option<&Path>,
    torque_source: TorqueSource,
    config: &contact_core::Config,
    release_after: f64,
) -> Result<NatureClassifier, Error> {
    let unusable = |source| Error::Classifier {
        path: path.map(Path::to_path_buf),
        source,
    };
    let network = match path {
        Some(path) => NatureNetwork::from_file(path)?,
        None => match torque_source {
            TorqueSource::Observer => NatureNetwork::iiwa14_observer(),
            TorqueSource::Topic | TorqueSource::Direct => NatureNetwork::iiwa14(),
        }
        .map_err(unusable)?,
    };
    let release = (release_after / network.period()).round() as usize;
    NatureClassifier::new(network, &config.detection_thresholds(), release).map_err(unusable)
}

/// What a run did, for the report.
#[derive(Debug, Default, PartialEq)]
pub struct Report {
    /// Joint-state messages read on the joint topic.
    pub joint_states: usize,
    /// Torque samples: messages read on the torque topic, or τ_ext computed from the joint states.
    pub torques: usize,
    /// Torque samples paired with a joint state.
    pub paired: usize,
    /// Paired samples the estimator took (the others are in `skipped`).
    pub estimated: usize,
    /// Reason → count.
    pub skipped: BTreeMap<String, usize>,
    /// Input messages copied into the output.
    pub copied: usize,
    /// Input topics not copied into a rosbag2 bag: their messages are not CDR.
    pub not_copied: Vec<String>,
    /// Selected-point errors [m] at samples whose truth is an active contact and whose estimate selected one
    /// (distance to the nearest true contact).
    pub point_errors: ErrorDistribution,
    /// Samples with an active true contact where nothing was selected.
    pub missed: usize,
    /// Selected-point errors [m] by true link, from `settle` seconds into each true contact on.
    pub errors_by_link: BTreeMap<usize, ErrorDistribution>,
    /// How long into a contact `errors_by_link` starts \[s\]: five observer time constants, 0 for the topic.
    pub settle: f64,
    /// The contact episodes of at least [`Options::min_episode`], in time order.
    pub episodes: Vec<Episode>,
    /// Detections shorter than [`Options::min_episode`], left out of `episodes`.
    pub brief_detections: usize,
    /// `--handle`: entries into the emergency stop.
    pub emergency_stops: usize,
    /// `--handle`: entries into the emergency stop where the truth's force was over the limit.
    pub emergency_stops_past_limit: usize,
    /// Pieces the log was cut into for parallel estimation.
    pub pieces: usize,
    /// Where the input broke off: what was read before it was estimated and written.
    pub damage: Option<String>,
}

/// Adds `count` samples skipped for `why`.
fn skip(skipped: &mut BTreeMap<String, usize>, why: impl Into<String>, count: usize) {
    *skipped.entry(why.into()).or_default() += count;
}

/// Estimates `input` into `output` with `model`. `Err` when nothing could be estimated (unreadable or
/// without usable channels; no output is left behind); a damaged file gives `Ok` with
/// [`Report::damage`] set, the estimates of what came before the damage written.
///
/// The log is read, paired ([`PairedSamples`]), estimated and written as it goes, [`WINDOW_SAMPLES`] paired
/// samples at a time, so that memory is that of a window whatever the log's length.
pub fn run(
    model: &RobotModel,
    options: &Options,
    input: &Path,
    output: &Path,
    progress: &dyn Progress,
) -> Result<Report, Error> {
    let bytes = McapBytes::open(input).map_err(|source| Error::Read {
        path: input.to_path_buf(),
        source,
    })?;
    run_on(
        model,
        options,
        &input.display().to_string(),
        bytes,
        output,
        progress,
    )
}

/// [`run`] on the log `bytes` (a file, or a buffer already in memory), named `input` in the messages.
pub fn run_on(
    model: &RobotModel,
    options: &Options,
    input: &str,
    bytes: McapBytes<'_>,
    output: &Path,
    progress: &dyn Progress,
) -> Result<Report, Error> {
    let joints: Vec<&str> = model.joints().iter().map(|j| j.name.as_str()).collect();
    let mut report = Report {
        settle: match options.torque_source {
            TorqueSource::Observer => 5.0 / options.observer_gain,
            _ => 0.0,
        },
        ..Report::default()
    };
    let mut out = McapOutput::create(output, options.force, options.rosbag2)?;
    let mut estimation = Estimation::new(model, options, &mut out, progress)?;
    let observer = (options.torque_source != TorqueSource::Topic).then(|| {
        let build: ObserverFactory<'_> = Box::new(move |dt| external_torques(model, options, dt));
        build
    });
    let mut samples = PairedSamples::new(model.n_joints(), options.tolerance, observer);
    let mut copier = options.copy_inputs.then(|| Copier::new(options.rosbag2));
    let mut topics = BTreeMap::new();
    let mut failure = None;
    let read = for_each_batch(bytes, |records| {
        if let Some(copier) = &mut copier {
            records.iter().for_each(|r| copier.visit(&mut out, r));
        }
        for decoded in decode_batch(records, options, &joints, &mut topics) {
            samples.push(decoded, &mut report.skipped);
        }
        let step = samples.advance(false, &mut report.skipped).and_then(|()| {
            match samples.ready.len() >= options.window_samples {
                true => estimation.window(&mut samples.ready, &mut out, &mut report),
                false => Ok(()),
            }
        });
        match step
            .err()
            .or_else(|| copier.as_mut().and_then(|c| c.error.take()))
        {
            Some(e) => {
                failure = Some(e);
                ControlFlow::Break(())
            }
            None => ControlFlow::Continue(()),
        }
    });
    let in_log = |source| Error::InLog {
        input: input.to_string(),
        source: Box::new(source),
    };
    if let Some(e) = failure {
        return Err(in_log(e));
    }
    if let Some(copier) = copier {
        report.copied = copier.copied;
        report.not_copied = copier.not_cdr;
    }
    report.joint_states = samples.joint_states;
    report.torques = samples.torque_samples;
    // Raw joint measurements: τ_ext comes from the observer, not from a torque topic.
    let raw = options.torque_source != TorqueSource::Topic;
    let unusable = report.joint_states == 0 || (report.torques == 0 && !raw);
    if unusable {
        return Err(match read {
            Err(source) => Error::DamagedBeforeSamples {
                input: input.to_string(),
                source,
            },
            Ok(()) => Error::NoUsableChannels {
                input: input.to_string(),
                joint_states: report.joint_states,
                joint_topic: options.joint_topic.clone(),
                torques: report.torques,
                torque_topic: options.torque_topic.clone(),
                skipped: report.skipped,
            },
        });
    }
    samples
        .advance(true, &mut report.skipped)
        .and_then(|()| estimation.window(&mut samples.ready, &mut out, &mut report))
        .map_err(in_log)?;
    report.torques = samples.torque_samples;
    report.paired = samples.paired;
    estimation.finish(&mut report);
    out.metadata(&mcap::records::Metadata {
        name: episodes::EPISODES_METADATA.into(),
        metadata: BTreeMap::from([(
            episodes::EPISODES_KEY.into(),
            episodes::log_table(&report.episodes),
        )]),
    })?;
    out.finish()?;
    if let Err(e) = read {
        report.damage = Some(format!(
            "{}: {e} — the {} estimates made from the records before it are in {}",
            input,
            report.estimated,
            output.display()
        ));
    }
    Ok(report)
}

/// τ_ext from raw joint measurements at the sample period `dt` \[s\]: the momentum observer or the direct
/// estimate, with the friction the options give.
fn external_torques<'m>(
    model: &'m RobotModel,
    options: &Options,
    dt: f64,
) -> Result<Box<dyn ExternalTorqueSource + 'm>, Error> {
    let n = model.n_joints();
    if options.torque_source == TorqueSource::Direct {
        return Ok(Box::new(
            DirectEstimate::new(model, dt).map_err(Error::DirectEstimate)?,
        ));
    }
    let observer =
        MomentumObserver::new(model, &vec![options.observer_gain; n], dt).map_err(|source| {
            Error::ObserverGain {
                gain: options.observer_gain,
                source,
            }
        })?;
    let (viscous, coulomb) = options.friction;
    if viscous == 0.0 && coulomb == 0.0 {
        return Ok(Box::new(observer));
    }
    let friction = JointFriction {
        viscous: vec![viscous; n],
        coulomb: vec![coulomb; n],
        smoothing: 0.01,
    };
    let observer = observer
        .with_friction(friction)
        .map_err(Error::ObserverFriction)?;
    Ok(Box::new(observer))
}

/// Estimates several files in parallel, `inputs[i]` into `outputs[i]`.
pub fn run_all(
    model: &RobotModel,
    options: &Options,
    inputs: &[PathBuf],
    outputs: &[PathBuf],
    progress: &dyn Progress,
) -> Vec<Result<Report, Error>> {
    inputs
        .par_iter()
        .zip(outputs)
        .map(|(input, output)| run(model, options, input, output, progress))
        .collect()
}

/// The report as text: counts, skips with their reasons, episodes, and the accuracy against the truth if
/// any.
pub fn describe(report: &Report) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "read {} joint states and {} torque samples; paired {}; estimated {}",
        report.joint_states, report.torques, report.paired, report.estimated
    );
    if !report.not_copied.is_empty() {
        let _ = writeln!(
            out,
            "not copied into the rosbag2 bag (not CDR): {}",
            report.not_copied.join(", ")
        );
    }
    if report.copied > 0 {
        let _ = writeln!(out, "copied {} input messages", report.copied);
    }
    for (why, count) in &report.skipped {
        let _ = writeln!(out, "skipped {count}: {why}");
    }
    let in_contact: usize = report.episodes.iter().map(|e| e.samples).sum();
    let _ = writeln!(
        out,
        "{} contact episodes, {in_contact} samples in contact; {} brief detections left out",
        report.episodes.len(),
        report.brief_detections
    );
    let classified: Vec<&Episode> = report
        .episodes
        .iter()
        .filter(|e| e.nature.is_some())
        .collect();
    if !classified.is_empty() {
        let hard = classified
            .iter()
            .filter(|e| e.nature == Some(Nature::Hard))
            .count();
        let _ = write!(
            out,
            "Soft/Hard: {} soft, {hard} hard, {} unclassified",
            classified.len() - hard,
            report.episodes.len() - classified.len()
        );
        let labelled: Vec<&&Episode> = classified
            .iter()
            .filter(|e| e.true_nature.is_some())
            .collect();
        let agree = labelled
            .iter()
            .filter(|e| e.nature == e.true_nature)
            .count();
        if !labelled.is_empty() {
            let _ = write!(
                out,
                "; {agree} of {} as the truth's stiffness says",
                labelled.len()
            );
        }
        let _ = writeln!(out);
    }
    if report.emergency_stops > 0 {
        let _ = writeln!(
            out,
            "emergency stops: {}, {} of them with the truth's force over the limit",
            report.emergency_stops, report.emergency_stops_past_limit
        );
    }
    if !report.point_errors.is_empty() || report.missed > 0 {
        let e = &report.point_errors;
        let at = |p: f64| e.quantile(p);
        let _ = writeln!(
            out,
            "against the truth: {} samples in contact, selected point error median {:.1} mm, p90 {:.1} mm, mean {:.1} mm; nothing selected in {}",
            e.len() + report.missed,
            1e3 * at(0.5),
            1e3 * at(0.9),
            1e3 * e.mean(),
            report.missed
        );
        let by_link: Vec<String> = report
            .errors_by_link
            .iter()
            .map(|(k, e)| {
                format!(
                    "link {k}: median {:.1} mm, p90 {:.1} mm ({} samples)",
                    1e3 * e.quantile(0.5),
                    1e3 * e.quantile(0.9),
                    e.len()
                )
            })
            .collect();
        if !by_link.is_empty() {
            let _ = writeln!(
                out,
                "by true link, from {:.2} s into each contact: {}",
                report.settle,
                by_link.join("; ")
            );
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use contact_core::assets;

    /// Without `--soft-hard-network` the classifier runs the bundled network of the torque source, the
    /// network of the file it is compiled from, and a robot it does not fit is refused naming it.
    #[test]
    fn the_default_classifier_runs_the_bundled_network_of_the_torque_source() {
        let config = contact_core::presets::iiwa::config();
        for (source, file) in [
            (TorqueSource::Topic, assets::iiwa14_nature_network()),
            (TorqueSource::Direct, assets::iiwa14_nature_network()),
            (
                TorqueSource::Observer,
                assets::iiwa14_nature_network_observer(),
            ),
        ] {
            let bundled = nature_classifier(None, source, &config, 0.05).unwrap();
            let read = nature_classifier(Some(&file), source, &config, 0.05).unwrap();
            assert_eq!(bundled.network(), read.network(), "{source:?}");
        }
        let six_joints = contact_core::Config::new(vec![0.5; 6]);
        let refused = nature_classifier(None, TorqueSource::Topic, &six_joints, 0.05).unwrap_err();
        assert!(matches!(refused, Error::Classifier { path: None, .. }));
        assert!(
            refused
                .to_string()
                .starts_with("the bundled iiwa 14 Soft/Hard network: "),
            "{refused}"
        );
    }
}
