//! `contactid estimate`: contact estimates over MCAP logs.
//!
//! Joint positions and external torques come as `sensor_msgs/msg/JointState` (CDR or JSON) on two topics,
//! the joints taken by name in the model's order; each torque sample is paired with the joint-state sample
//! nearest in log time (within a tolerance), and the pairs are estimated in time order with history
//! (Hypothesis 8). The estimator forgets its history at every sample where it feels no contact
//! ([`Estimator::ends_contact`]), so the log is cut there into pieces of a few thousand samples that worker
//! threads (as many as rayon's pool has) estimate apart, with results identical to one pass; several files
//! run in parallel too.
//!
//! Out, in a new MCAP file written as `.partial` and renamed when complete: `/contact/estimate`,
//! `/contact/wrench` and `/contact/scene` ([`contact_messages`]), optionally the input channels copied
//! through; and a [`Report`] of what was read, paired, estimated and skipped — with the accuracy against
//! `/contact/truth` when the log carries it (as `contactid simulate` writes it) — and the contact episodes.
//! A damaged input keeps what was read before the damage: it is estimated and written, and the damage
//! reported.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;

use contact_core::{
    Config, DirectEstimate, EstimateError, Estimator, ExternalTorqueSource, JointFriction, Kind,
    MomentumObserver, RobotModel,
};
use indicatif::ProgressBar;
use mcap::records::Record;
use nalgebra::Point3;
use rayon::prelude::*;

use crate::contact_messages;
use crate::episodes::{self, Episode, Outcome};
use crate::mcap_file::{McapOutput, for_each_batch};
use crate::ros_messages::{self, JointField, JointStateView};
use contact_core::handling::{
    Context, Handler, HandlerConfig, Intent, Mode, Nature, NatureClassifier, NatureNetwork, Sensed,
    StateMachine,
};
use contact_core::interaction_episodes::nature_of_stiffness;

/// Topics this command writes; input channels on them are not copied through.
const ESTIMATE_TOPIC: &str = "/contact/estimate";
const WRENCH_TOPIC: &str = "/contact/wrench";
const SCENE_TOPIC: &str = "/contact/scene";
/// The link frames, on the topic ROS 2 tools read them from; the channel carries [`ours`] as metadata, so
/// that a log's own `/tf` is copied and ours is not copied twice.
const TF_TOPIC: &str = "/tf";

/// The metadata of channels this command writes on topics it shares with other writers.
fn ours() -> BTreeMap<String, String> {
    BTreeMap::from([("writer".to_string(), "contactid estimate".to_string())])
}
const MODE_TOPIC: &str = "/contact/mode";

/// Samples per piece of a log estimated on one thread (pieces start where no contact is felt, so a long
/// contact makes a longer piece).
pub const PIECE_SAMPLES: usize = 2048;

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
    Effort,
    Position,
    Velocity,
}

pub struct Options {
    pub joint_topic: String,
    pub torque_topic: String,
    pub torque_field: TorqueField,
    pub torque_source: TorqueSource,
    /// K_O of the momentum observer, every joint \[1/s\].
    pub observer_gain: f64,
    /// Viscous \[N·m·s/rad\] and Coulomb \[N·m\] joint friction the observer subtracts, every joint.
    pub friction: (f64, f64),
    pub truth_topic: String,
    /// Largest log-time difference of a joint-state and a torque sample that are paired [ns].
    pub tolerance: u64,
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
    /// Samples per piece estimated on one thread ([`PIECE_SAMPLES`]; `usize::MAX`: one pass).
    pub piece_samples: usize,
    /// Run the interaction handler over the estimates and write `/contact/mode`.
    pub handling: Option<Handling>,
    /// Replace a partial file left by a killed run (the outputs themselves are checked before the run).
    pub force: bool,
}

/// How `--handle` runs the interaction handler (thesis ch. 5) over a log.
#[derive(Clone, Debug)]
pub struct Handling {
    pub machine: StateMachine,
    pub config: HandlerConfig,
    /// What the program declares for every contact of the log.
    pub intent: Intent,
    /// Soft/Hard for every contact, when the caller knows it; else the classifier's verdict.
    pub nature: Option<Nature>,
    /// The Soft/Hard network on the external torques of each contact.
    pub classifier: Option<NatureClassifier>,
    /// Acknowledge every emergency stop once the force has stayed under the limit for
    /// [`OPERATOR_WAITS`], as an operator standing by would: the log's later contacts are then handled too.
    pub operator_clears: bool,
}

/// How long `--operator-clears` waits with the force under the limit before acknowledging a stop \[s\].
pub const OPERATOR_WAITS: f64 = 0.5;

/// The Soft/Hard classifier of `--handle`: the network in `path`, starting windows at the estimator's
/// detection thresholds, releasing a verdict `release_after` seconds after the torques last reached them.
pub fn nature_classifier(
    path: &Path,
    config: &contact_core::Config,
    release_after: f64,
) -> Result<NatureClassifier, String> {
    let network = NatureNetwork::from_file(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let release = (release_after / network.period()).round() as usize;
    NatureClassifier::new(network, &config.detection_thresholds(), release)
        .map_err(|e| format!("{}: {e}", path.display()))
}

/// What a run did, for the report.
#[derive(Debug, Default, PartialEq)]
pub struct Report {
    pub joint_states: usize,
    pub torques: usize,
    pub paired: usize,
    pub estimated: usize,
    /// Reason → count.
    pub skipped: BTreeMap<String, usize>,
    /// Input messages copied into the output.
    pub copied: usize,
    /// Input topics not copied into a rosbag2 bag: their messages are not CDR.
    pub not_copied: Vec<String>,
    /// Selected-point errors [m] at samples whose truth is an active contact and whose estimate selected one
    /// (distance to the nearest true contact).
    pub point_errors: Vec<f64>,
    /// Samples with an active true contact where nothing was selected.
    pub missed: usize,
    /// Selected-point errors [m] by true link, from `settle` seconds into each true contact on.
    pub errors_by_link: BTreeMap<usize, Vec<f64>>,
    /// How long into a contact `errors_by_link` starts \[s\]: five observer time constants, 0 for the topic.
    pub settle: f64,
    pub episodes: Vec<Episode>,
    /// Detections shorter than [`Options::min_episode`], left out of `episodes`.
    pub brief_detections: usize,
    /// `--handle`: entries into the emergency stop, and those where the truth's force was over the limit.
    pub emergency_stops: usize,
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

/// Samples of one topic: log times and n values each, in the model's joint order.
#[derive(Default)]
struct Series {
    times: Vec<u64>,
    values: Vec<f64>,
}

impl Series {
    fn extend(&mut self, other: Series) {
        self.times.extend(other.times);
        self.values.extend(other.values);
    }

    /// Sample i's values, `stride` of them.
    fn values(&self, i: usize, stride: usize) -> &[f64] {
        &self.values[i * stride..(i + 1) * stride]
    }

    /// Sorted by time (logs are almost always in order already).
    fn sort(&mut self, n: usize) {
        if self.times.is_sorted() {
            return;
        }
        let mut order: Vec<usize> = (0..self.times.len()).collect();
        order.sort_by_key(|&i| self.times[i]);
        self.times = order.iter().map(|&i| self.times[i]).collect();
        self.values = order
            .iter()
            .flat_map(|&i| self.values[i * n..(i + 1) * n].iter().copied())
            .collect();
    }
}

/// The model's joint order of the joints a message names: the message's names are kept for the next
/// message, which almost always names the same joints in the same order.
struct JointOrder<'a> {
    model: &'a [&'a str],
    names: Vec<String>,
    /// Message index of each model joint; `None` when a model joint is missing.
    index: Option<Vec<usize>>,
}

impl<'a> JointOrder<'a> {
    fn new(model: &'a [&'a str]) -> Self {
        Self {
            model,
            names: Vec::new(),
            index: None,
        }
    }

    /// The values of a message naming `names`, `value(i)` for its joint i, appended to `out` in the model's
    /// order; false (and nothing appended) if a model joint has no value.
    fn append<'n>(
        &mut self,
        names: impl Iterator<Item = &'n str> + Clone,
        value: impl Fn(usize) -> Option<f64>,
        out: &mut Vec<f64>,
    ) -> bool {
        if self.names.is_empty() || !self.names.iter().map(String::as_str).eq(names.clone()) {
            self.names = names.map(str::to_string).collect();
            self.index = self
                .model
                .iter()
                .map(|joint| self.names.iter().position(|n| n == joint))
                .collect();
        }
        let Some(index) = &self.index else {
            return false;
        };
        let start = out.len();
        for &i in index {
            match value(i) {
                Some(v) => out.push(v),
                None => {
                    out.truncate(start);
                    return false;
                }
            }
        }
        true
    }
}

/// True contacts at each `/contact/truth` time: (link, point); empty when no contact is active.
#[derive(Default)]
struct Truths {
    times: Vec<u64>,
    /// Link, point, stiffness (closed-loop logs) and force of each active true contact.
    contacts: Vec<Vec<TrueContact>>,
    /// When the contact at each time began (the first of the run of active records it belongs to).
    starts: Vec<u64>,
}

impl Truths {
    fn sort(&mut self) {
        if self.times.is_sorted() {
            return;
        }
        let times = std::mem::take(&mut self.times);
        let mut both: Vec<_> = times.into_iter().zip(self.contacts.drain(..)).collect();
        both.sort_by_key(|(t, _)| *t);
        (self.times, self.contacts) = both.into_iter().unzip();
    }

    /// Fills `starts` (after sorting).
    fn find_starts(&mut self) {
        let mut start = 0;
        self.starts = self
            .times
            .iter()
            .zip(&self.contacts)
            .enumerate()
            .map(|(i, (&t, contacts))| {
                if contacts.is_empty() || i == 0 || self.contacts[i - 1].is_empty() {
                    start = t;
                }
                start
            })
            .collect();
    }
}

/// Copies input schemas, channels, messages, attachments and metadata records into the output as they are
/// read.
struct Copier<'o> {
    out: &'o mut McapOutput,
    schemas: BTreeMap<u16, (String, String, Vec<u8>)>,
    /// Input channel id → output channel id (`None`: not copied, its topic is written by this command).
    channels: BTreeMap<u16, Option<u16>>,
    copied: usize,
    /// Into a rosbag2 bag only CDR channels go; the topics of the others.
    cdr_only: bool,
    not_cdr: Vec<String>,
    error: Option<String>,
}

impl Copier<'_> {
    fn visit(&mut self, record: &Record<'_>) {
        if self.error.is_some() {
            return;
        }
        let result = match record {
            Record::Schema { header, data } => {
                self.schemas.entry(header.id).or_insert_with(|| {
                    (header.name.clone(), header.encoding.clone(), data.to_vec())
                });
                Ok(())
            }
            Record::Channel(c) if !self.channels.contains_key(&c.id) => {
                let written_here = [ESTIMATE_TOPIC, WRENCH_TOPIC, SCENE_TOPIC, MODE_TOPIC]
                    .contains(&c.topic.as_str())
                    || (c.topic == TF_TOPIC && c.metadata == ours());
                let not_cdr = self.cdr_only && c.message_encoding != "cdr";
                if not_cdr && !written_here {
                    self.not_cdr.push(c.topic.clone());
                }
                let copy = (!written_here && !not_cdr).then(|| {
                    let schema = match self.schemas.get(&c.schema_id) {
                        Some((name, encoding, data)) => self.out.schema(name, encoding, data)?,
                        None => 0,
                    };
                    self.out
                        .channel(schema, &c.topic, &c.message_encoding, &c.metadata)
                });
                copy.transpose().map(|id| {
                    self.channels.insert(c.id, id);
                })
            }
            Record::Message { header, data } => match self.channels.get(&header.channel_id) {
                Some(Some(id)) => {
                    let mut header = *header;
                    header.channel_id = *id;
                    self.copied += 1;
                    self.out.write_with_header(&header, data)
                }
                _ => Ok(()),
            },
            Record::Attachment { header, data, .. } => self.out.attach(&mcap::Attachment {
                log_time: header.log_time,
                create_time: header.create_time,
                name: header.name.clone(),
                media_type: header.media_type.clone(),
                data: Cow::Borrowed(&data[..]),
            }),
            Record::Metadata(metadata) => self.out.metadata(metadata),
            _ => Ok(()),
        };
        if let Err(e) = result {
            self.error = Some(e);
        }
    }
}

/// What was read from one file.
#[derive(Default)]
struct Input {
    /// Joint states: q, or q, q̇ and the measured torque for an observer (`state_stride` values each).
    states: Series,
    state_stride: usize,
    torques: Series,
    truths: Truths,
}

/// Joint-state and torque messages decoded per rayon task.
const DECODE_TASK: usize = 2048;

/// Reads joint states, torques and truth from `bytes`, copying everything through `copier` if given. The
/// file is walked batch by batch ([`for_each_batch`]); within a batch the joint-state and torque messages are
/// decoded in parallel and appended in file order.
fn read(
    bytes: &[u8],
    options: &Options,
    joints: &[&str],
    report: &mut Report,
    mut copier: Option<&mut Copier<'_>>,
) -> (Input, Result<(), String>) {
    let mut input = Input::default();
    let mut topics: BTreeMap<u16, (String, String)> = BTreeMap::new();
    let read = for_each_batch(bytes, |records| {
        let mut samples: Vec<(usize, Sampled)> = Vec::new();
        for (i, record) in records.iter().enumerate() {
            if let Some(copier) = copier.as_deref_mut() {
                copier.visit(record);
            }
            match record {
                Record::Channel(c) => {
                    topics
                        .entry(c.id)
                        .or_insert_with(|| (c.topic.clone(), c.message_encoding.clone()));
                }
                Record::Message { header, .. } => {
                    let Some((topic, _)) = topics.get(&header.channel_id) else {
                        continue;
                    };
                    if *topic == options.truth_topic {
                        samples.push((i, Sampled::Truth));
                    } else if *topic == options.joint_topic {
                        samples.push((i, Sampled::State));
                    } else if *topic == options.torque_topic {
                        samples.push((i, Sampled::Torque));
                    }
                }
                _ => {}
            }
        }
        let decoded: Vec<Decoded> = samples
            .par_chunks(DECODE_TASK)
            .map(|task| {
                let mut decoded = Decoded::default();
                let mut orders = [JointOrder::new(joints), JointOrder::new(joints)];
                for &(i, sampled) in task {
                    let Record::Message { header, data } = &records[i] else {
                        continue;
                    };
                    let Some((topic, encoding)) = topics.get(&header.channel_id) else {
                        continue;
                    };
                    let (series, order, field) = match sampled {
                        Sampled::Truth => {
                            match truth_contacts(data) {
                                Some(contacts) => {
                                    decoded.truths.times.push(header.log_time);
                                    decoded.truths.contacts.push(contacts);
                                }
                                None => {
                                    skip(&mut decoded.skipped, format!("undecodable on {topic}"), 1)
                                }
                            }
                            continue;
                        }
                        Sampled::State if options.torque_source != TorqueSource::Topic => {
                            let series = &mut decoded.states;
                            let start = series.values.len();
                            let mut all: Result<bool, ros_messages::DecodeError> = Ok(true);
                            for field in [JointField::Position, JointField::Velocity, JointField::Effort] {
                                all = all.and_then(|ok| {
                                    let order = &mut orders[0];
                                    Ok(ok && decode_sample(encoding, data, field, order, &mut series.values)?)
                                });
                            }
                            match all {
                                Ok(true) => series.times.push(header.log_time),
                                Ok(false) => {
                                    series.values.truncate(start);
                                    let why = format!("a model joint without position, velocity and effort on {topic}");
                                    skip(&mut decoded.skipped, why, 1)
                                }
                                Err(_) => {
                                    series.values.truncate(start);
                                    skip(&mut decoded.skipped, format!("undecodable on {topic}"), 1)
                                }
                            }
                            continue;
                        }
                        Sampled::State => {
                            (&mut decoded.states, &mut orders[0], JointField::Position)
                        }
                        Sampled::Torque => {
                            let field = options.torque_field.into();
                            (&mut decoded.torques, &mut orders[1], field)
                        }
                    };
                    match decode_sample(encoding, data, field, order, &mut series.values) {
                        Ok(true) => series.times.push(header.log_time),
                        Ok(false) => {
                            let why = format!("a model joint missing from a message on {topic}");
                            skip(&mut decoded.skipped, why, 1)
                        }
                        Err(_) => skip(&mut decoded.skipped, format!("undecodable on {topic}"), 1),
                    }
                }
                decoded
            })
            .collect();
        for part in decoded {
            input.states.extend(part.states);
            input.torques.extend(part.torques);
            input.truths.times.extend(part.truths.times);
            input.truths.contacts.extend(part.truths.contacts);
            for (why, count) in part.skipped {
                skip(&mut report.skipped, why, count);
            }
        }
    });
    (input, read.map_err(|e| e.to_string()))
}

/// What a message of a batch holds, by its topic.
#[derive(Clone, Copy)]
enum Sampled {
    State,
    Torque,
    Truth,
}

/// Samples and skips decoded by one task.
#[derive(Default)]
struct Decoded {
    states: Series,
    torques: Series,
    truths: Truths,
    skipped: BTreeMap<String, usize>,
}

/// One message's `field` appended to `out` in the model's joint order: `Ok(false)` if a model joint is
/// missing from it.
fn decode_sample(
    encoding: &str,
    data: &[u8],
    field: JointField,
    order: &mut JointOrder<'_>,
    out: &mut Vec<f64>,
) -> Result<bool, ros_messages::DecodeError> {
    if encoding == "cdr" {
        let view = JointStateView::parse(data)?;
        return Ok(order.append(view.names(), |i| view.value(field, i), out));
    }
    let state = ros_messages::decode(encoding, data)?;
    let values = match field {
        JointField::Position => &state.position,
        JointField::Velocity => &state.velocity,
        JointField::Effort => &state.effort,
    };
    let names = state.name.iter().map(String::as_str);
    Ok(order.append(names, |i| values.get(i).copied(), out))
}

impl From<TorqueField> for JointField {
    fn from(field: TorqueField) -> Self {
        match field {
            TorqueField::Effort => JointField::Effort,
            TorqueField::Position => JointField::Position,
            TorqueField::Velocity => JointField::Velocity,
        }
    }
}

/// One torque sample and the joint-state sample it is paired with (indices into their series).
#[derive(Clone, Copy)]
struct Pair {
    time: u64,
    state: usize,
    torque: usize,
}

/// One estimated sample: its summary and the messages to write (none for a rejected sample).
struct Row {
    time: u64,
    outcome: Result<Outcome, String>,
    /// What the interaction handler reads of the estimate.
    sensed: Option<Sensed>,
    estimate: Option<Vec<u8>>,
    wrench: Option<Vec<u8>>,
    scene: Option<Vec<u8>>,
    /// `/tf`, with each scene.
    tf: Option<Vec<u8>>,
}

/// Estimates `input` into `output` with `model`. `Err` when nothing could be estimated (unreadable or
/// without usable channels; no output is left behind); a damaged file gives `Ok` with
/// [`Report::damage`] set, the estimates of what came before the damage written.
pub fn run(
    model: &RobotModel,
    options: &Options,
    input: &Path,
    output: &Path,
    progress: &ProgressBar,
) -> Result<Report, String> {
    let bytes = std::fs::read(input).map_err(|e| format!("{}: {e}", input.display()))?;
    let joints: Vec<&str> = model.joints().iter().map(|j| j.name.as_str()).collect();
    let n = joints.len();
    let probe = Estimator::new(model, options.config.clone()).map_err(|e| e.to_string())?;
    let mut report = Report::default();
    let mut out = McapOutput::create(output, options.force, options.rosbag2)?;
    let (mut data, read) = if options.copy_inputs {
        let mut copier = Copier {
            out: &mut out,
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            copied: 0,
            cdr_only: options.rosbag2,
            not_cdr: Vec::new(),
            error: None,
        };
        let read = read(&bytes, options, &joints, &mut report, Some(&mut copier));
        if let Some(e) = copier.error {
            return Err(e);
        }
        report.copied = copier.copied;
        report.not_copied = copier.not_cdr;
        read
    } else {
        read(&bytes, options, &joints, &mut report, None)
    };
    drop(bytes);
    report.joint_states = data.states.times.len();
    report.torques = data.torques.times.len();
    // Raw joint measurements: τ_ext comes from the observer, not from a torque topic.
    let raw = options.torque_source != TorqueSource::Topic;
    let unusable = report.joint_states == 0 || (report.torques == 0 && !raw);
    if let (Err(e), true) = (&read, unusable) {
        return Err(format!(
            "{}: {e}; no joint states and torques before it",
            input.display()
        ));
    }
    if unusable {
        return Err(format!(
            "{}: no usable channels: {} joint states on {}, {} torque samples on {}",
            input.display(),
            report.joint_states,
            options.joint_topic,
            report.torques,
            options.torque_topic
        ));
    }
    let state_stride = if raw { 3 * n } else { n };
    data.state_stride = state_stride;
    data.states.sort(state_stride);
    data.truths.sort();
    data.truths.find_starts();
    if raw {
        data.torques = external_torques(model, options, &data.states, &mut report)?;
        report.torques = data.torques.times.len();
        report.settle = if options.torque_source == TorqueSource::Observer {
            5.0 / options.observer_gain
        } else {
            0.0
        };
    }
    data.torques.sort(n);

    let pairs = pair(&data, options.tolerance, &mut report);
    report.paired = pairs.len();
    progress.inc_length(pairs.len() as u64);

    let ends_contact: Vec<bool> = pairs
        .par_iter()
        .map(|p| {
            probe.ends_contact(
                &data.states.values(p.state, state_stride)[..n],
                data.torques.values(p.torque, n),
            )
        })
        .collect();
    if let Some(network) = options
        .handling
        .as_ref()
        .and_then(|h| h.classifier.as_ref())
        .map(|c| c.network())
    {
        let times: Vec<u64> = pairs.iter().map(|p| p.time).collect();
        let period = median_period(&times).unwrap_or(network.period());
        if (period / network.period() - 1.0).abs() > 0.05 {
            return Err(format!(
                "{}: the Soft/Hard network reads windows sampled every {} s, this log's samples are {period:.6} s apart — give --nature, or a network trained at this rate (--soft-hard-network)",
                input.display(),
                network.period()
            ));
        }
    }
    let pieces = pieces(&ends_contact, options.piece_samples);
    report.pieces = pieces.len();

    let outcomes = estimate_pieces(model, options, &data, &pairs, &pieces, &mut out, progress)?;
    if outcomes.len() < pairs.len() {
        return Err(format!(
            "{}: estimated {} of {} samples: the estimator could not be set up",
            input.display(),
            outcomes.len(),
            pairs.len()
        ));
    }
    for outcome in outcomes.iter() {
        match outcome {
            Ok(o) => {
                report.estimated += 1;
                match (o.error, o.true_link) {
                    (Some(e), _) => report.point_errors.push(e),
                    (None, Some(_)) => report.missed += 1,
                    _ => {}
                }
                if let (Some(e), Some(k), Some(age)) = (o.error, o.true_link, o.contact_age)
                    && age >= report.settle
                {
                    report.errors_by_link.entry(k).or_default().push(e);
                }
            }
            Err(why) => skip(&mut report.skipped, why.clone(), 1),
        }
    }
    let estimated: Vec<Outcome> = outcomes.into_iter().flatten().collect();
    if let Some(handling) = &options.handling {
        let stop = Some(Mode::EmergencyStop);
        for pair in estimated
            .windows(2)
            .filter(|w| w[1].mode == stop && w[0].mode != stop)
        {
            report.emergency_stops += 1;
            let limit = handling.config.force_limit;
            report.emergency_stops_past_limit += usize::from(pair[1].true_force > Some(limit));
        }
    }
    let (kept, brief): (Vec<Episode>, Vec<Episode>) =
        episodes::episodes(&estimated, options.episode_gap)
            .into_iter()
            .partition(|e| e.end - e.start >= options.min_episode);
    report.episodes = kept;
    report.brief_detections = brief.len();
    out.finish()?;
    if let Err(e) = read {
        report.damage = Some(format!(
            "{}: {e} — the {} estimates made from the records before it are in {}",
            input.display(),
            report.estimated,
            output.display()
        ));
    }
    Ok(report)
}

/// The median time between consecutive samples \[s\], if positive.
fn median_period(times: &[u64]) -> Option<f64> {
    let mut periods: Vec<u64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    periods.sort_unstable();
    let median = *periods.get(periods.len() / 2)?;
    (median > 0).then_some(median as f64 * 1e-9)
}

/// τ_ext at every joint-state sample from its position, velocity and effort (`states` holds the three,
/// n each): the momentum observer or the direct estimate, run in time order with the median sample period.
fn external_torques(
    model: &RobotModel,
    options: &Options,
    states: &Series,
    report: &mut Report,
) -> Result<Series, String> {
    let n = model.n_joints();
    let Some(dt) = median_period(&states.times) else {
        return Err("the observer needs two joint states or more, at distinct times".into());
    };
    let mut source: Box<dyn ExternalTorqueSource> = match options.torque_source {
        TorqueSource::Direct => {
            Box::new(DirectEstimate::new(model, dt).map_err(|e| e.to_string())?)
        }
        _ => {
            let observer = MomentumObserver::new(model, &vec![options.observer_gain; n], dt)
                .map_err(|e| format!("--observer-gain {}: {e}", options.observer_gain))?;
            let (viscous, coulomb) = options.friction;
            let observer = if viscous == 0.0 && coulomb == 0.0 {
                observer
            } else {
                let friction = JointFriction {
                    viscous: vec![viscous; n],
                    coulomb: vec![coulomb; n],
                    smoothing: 0.01,
                };
                observer
                    .with_friction(friction)
                    .map_err(|e| format!("--viscous-friction, --coulomb-friction: {e}"))?
            };
            Box::new(observer)
        }
    };
    let mut torques = Series::default();
    for (i, &time) in states.times.iter().enumerate() {
        let values = states.values(i, 3 * n);
        let (q, rest) = values.split_at(n);
        let (v, effort) = rest.split_at(n);
        match source.update(q, v, effort) {
            Ok(tau) => {
                torques.times.push(time);
                torques.values.extend_from_slice(tau);
            }
            Err(e) => skip(
                &mut report.skipped,
                format!("rejected by the torque observer: {e}"),
                1,
            ),
        }
    }
    Ok(torques)
}

/// Each torque sample paired with the joint state nearest in time, if within `tolerance`; the others are
/// counted as skipped.
fn pair(data: &Input, tolerance: u64, report: &mut Report) -> Vec<Pair> {
    let mut pairs = Vec::with_capacity(data.torques.times.len());
    for (torque, &time) in data.torques.times.iter().enumerate() {
        match nearest(&data.states.times, time)
            .filter(|&i| data.states.times[i].abs_diff(time) <= tolerance)
        {
            Some(state) => pairs.push(Pair {
                time,
                state,
                torque,
            }),
            None => skip(
                &mut report.skipped,
                "no joint state within the pairing tolerance",
                1,
            ),
        }
    }
    pairs
}

/// Estimates the pieces and writes their messages to `out` in order; returns each sample's outcome.
fn estimate_pieces(
    model: &RobotModel,
    options: &Options,
    data: &Input,
    pairs: &[Pair],
    pieces: &[Range<usize>],
    out: &mut McapOutput,
    progress: &ProgressBar,
) -> Result<Vec<Result<Outcome, String>>, String> {
    let frame = model.base_link();
    let ids = OutputChannels::add(out, options.handling.is_some(), options.rosbag2)?;
    let mut handler = options.handling.as_ref().map(|h| {
        let handler = Handler::new(h.machine.clone(), h.config.clone());
        (handler, h, h.classifier.clone())
    });
    // When the force was last over the handler's limit [s].
    let mut last_over_limit = f64::NEG_INFINITY;
    let n = model.n_joints();
    // Workers take the pieces in order from a shared counter, so the pieces finish nearly in order and this
    // thread, writing them in order, holds back few; no worker waits for another.
    let workers = rayon::current_num_threads().max(1);
    let next_piece = AtomicUsize::new(0);
    let (finished, received) = mpsc::sync_channel::<(usize, Vec<Row>)>(2 * workers);
    std::thread::scope(|scope| {
        for _ in 0..workers {
            let finished = finished.clone();
            let next_piece = &next_piece;
            scope.spawn(move || {
                while let Some(piece) = pieces.get(next_piece.fetch_add(1, Ordering::Relaxed)) {
                    let Ok(mut estimator) = Estimator::new(model, options.config.clone()) else {
                        return;
                    };
                    let rows = piece
                        .clone()
                        .map(|i| {
                            let previous = i.checked_sub(1).map(|j| pairs[j].time);
                            estimate_row(&mut estimator, data, &pairs[i], previous, options, frame)
                        })
                        .collect();
                    progress.inc(piece.len() as u64);
                    // A closed channel: the writer stopped on an error.
                    if finished.send((piece.start, rows)).is_err() {
                        return;
                    }
                }
            });
        }
        drop(finished);
        let mut sequence = [0u32; 5];
        let mut outcomes = Vec::with_capacity(pairs.len());
        let mut waiting = BTreeMap::new();
        for (start, rows) in received {
            waiting.insert(start, rows);
            while let Some(rows) = waiting.remove(&outcomes.len()) {
                for mut row in rows {
                    let mode = match (&mut handler, &row.sensed) {
                        (Some((handler, handling, classifier)), Some(sensed)) => {
                            let nature = match classifier {
                                // The torques passed the estimator's checks: the classifier takes them.
                                Some(classifier) => classifier
                                    .update(data.torques.values(pairs[outcomes.len()].torque, n))
                                    .ok()
                                    .flatten(),
                                None => handling.nature.filter(|_| sensed.detected),
                            };
                            let time = row.time as f64 * 1e-9;
                            if sensed.force > handling.config.force_limit {
                                last_over_limit = time;
                            }
                            let context = Context {
                                time,
                                intent: handling.intent,
                                nature,
                                operator_clear: handling.operator_clears
                                    && time - last_over_limit >= OPERATOR_WAITS,
                                contact_operation: false,
                            };
                            let reaction = handler.step_sensed(sensed, &context);
                            let classes = handler.last_step().map(|s| s.classes);
                            if let Ok(outcome) = &mut row.outcome {
                                outcome.nature = classes.and_then(|c| c.nature);
                                outcome.mode = Some(reaction.mode);
                            }
                            Some(contact_messages::mode_json(
                                row.time,
                                handler.machine().name(reaction.state),
                                &reaction,
                                classes.unwrap_or_default(),
                                classifier.as_ref().and_then(|c| c.probability_hard()),
                            ))
                        }
                        _ => None,
                    };
                    ids.write(out, &mut sequence, &row, mode)?;
                    outcomes.push(row.outcome);
                }
            }
        }
        Ok(outcomes)
    })
}

/// Estimates several files in parallel, `inputs[i]` into `outputs[i]`.
pub fn run_all(
    model: &RobotModel,
    options: &Options,
    inputs: &[PathBuf],
    outputs: &[PathBuf],
    progress: &ProgressBar,
) -> Vec<Result<Report, String>> {
    inputs
        .par_iter()
        .zip(outputs)
        .map(|(input, output)| run(model, options, input, output, progress))
        .collect()
}

/// The channels of the estimates in an output file.
#[derive(Clone, Copy)]
struct OutputChannels {
    estimate: u16,
    wrench: u16,
    /// `/contact/scene`; none in a rosbag2 bag.
    scene: Option<u16>,
    tf: u16,
    /// `/contact/mode`, with `--handle`.
    mode: Option<u16>,
    /// The JSON messages as `std_msgs/msg/String` (CDR): a rosbag2 bag holds ROS 2 messages only.
    json_as_string: bool,
}

impl OutputChannels {
    fn add(out: &mut McapOutput, handling: bool, rosbag2: bool) -> Result<Self, String> {
        let none = BTreeMap::new();
        let string_schema = match rosbag2 {
            true => Some(out.schema(
                ros_messages::STRING,
                "ros2msg",
                ros_messages::STRING_TEXT.as_bytes(),
            )?),
            false => None,
        };
        // A JSON channel: its own JSON schema, or std_msgs/msg/String in a bag.
        let json_channel = |out: &mut McapOutput, name, schema: &str, topic| match string_schema {
            Some(string) => out.channel(string, topic, "cdr", &none),
            None => {
                let schema = out.schema(name, "jsonschema", schema.as_bytes())?;
                out.channel(schema, topic, "json", &none)
            }
        };
        let estimate = json_channel(
            out,
            "contactid.Estimate",
            contact_messages::ESTIMATE_SCHEMA,
            ESTIMATE_TOPIC,
        )?;
        let schema = out.schema(
            ros_messages::WRENCH_STAMPED,
            "ros2msg",
            ros_messages::WRENCH_STAMPED_TEXT.as_bytes(),
        )?;
        let wrench = out.channel(schema, WRENCH_TOPIC, "cdr", &none)?;
        let scene = if rosbag2 {
            None
        } else {
            Some(json_channel(
                out,
                "foxglove.SceneUpdate",
                contact_messages::SCENE_SCHEMA,
                SCENE_TOPIC,
            )?)
        };
        let schema = out.schema(
            ros_messages::TF_MESSAGE,
            "ros2msg",
            ros_messages::TF_MESSAGE_TEXT.as_bytes(),
        )?;
        let tf = out.channel(schema, TF_TOPIC, "cdr", &ours())?;
        let mode = if handling {
            Some(json_channel(
                out,
                "contactid.Mode",
                contact_messages::MODE_SCHEMA,
                MODE_TOPIC,
            )?)
        } else {
            None
        };
        Ok(Self {
            estimate,
            wrench,
            scene,
            tf,
            mode,
            json_as_string: rosbag2,
        })
    }

    /// A JSON message as this output's channels carry it: as it is, or as `std_msgs/msg/String` in a bag.
    fn json<'a>(&self, json: &'a [u8]) -> Cow<'a, [u8]> {
        match self.json_as_string {
            true => Cow::Owned(ros_messages::string_cdr(json)),
            false => Cow::Borrowed(json),
        }
    }

    fn write(
        &self,
        out: &mut McapOutput,
        sequence: &mut [u32; 5],
        row: &Row,
        mode: Option<Vec<u8>>,
    ) -> Result<(), String> {
        // Only a bag's JSON is re-encoded; everything else is written as the row holds it.
        let messages = [
            (
                Some(self.estimate),
                row.estimate.as_deref().map(|j| self.json(j)),
            ),
            (Some(self.wrench), row.wrench.as_deref().map(Cow::Borrowed)),
            (self.scene, row.scene.as_deref().map(Cow::Borrowed)),
            (Some(self.tf), row.tf.as_deref().map(Cow::Borrowed)),
            (self.mode, mode.as_deref().map(|j| self.json(j))),
        ];
        for (i, (channel, data)) in messages.into_iter().enumerate() {
            if let (Some(channel), Some(data)) = (channel, data) {
                out.write(channel, sequence[i], row.time, &data)?;
                sequence[i] = sequence[i].wrapping_add(1);
            }
        }
        Ok(())
    }
}

/// Estimates one pair and encodes its messages.
fn estimate_row(
    estimator: &mut Estimator<'_>,
    data: &Input,
    pair: &Pair,
    previous: Option<u64>,
    options: &Options,
    frame: &str,
) -> Row {
    let n = estimator.model().n_joints();
    let q = &data.states.values(pair.state, data.state_stride)[..n];
    let tau = data.torques.values(pair.torque, n);
    if let Err(e) = estimator.estimate(q, tau) {
        return Row {
            time: pair.time,
            outcome: Err(rejection(&e)),
            sensed: None,
            estimate: None,
            wrench: None,
            scene: None,
            tf: None,
        };
    }
    let estimate = estimator.last_estimate();
    let truth_index = nearest(&data.truths.times, pair.time)
        .filter(|&i| data.truths.times[i].abs_diff(pair.time) <= options.tolerance);
    let truth = truth_index.map_or(&[][..], |i| &data.truths.contacts[i][..]);
    let contact_age = truth_index
        .filter(|_| !truth.is_empty())
        .map(|i| pair.time.saturating_sub(data.truths.starts[i]) as f64 * 1e-9);
    let selected = estimate.reported();
    let nearest_truth = selected.and_then(|c| {
        truth
            .iter()
            .map(|(k, p, ..)| (*k, (c.point - p).norm()))
            .min_by(|a, b| a.1.total_cmp(&b.1))
    });
    let outcome = Outcome {
        time: pair.time,
        kind: estimate.kind(),
        link: selected.map(|c| c.link),
        // A single sample's force on a solution set is one of many; a tracked one is fused over the calls.
        force: selected
            .filter(|c| {
                c.tracked
                    || matches!(
                        estimate.kind(),
                        Kind::Unique | Kind::Multiple | Kind::NoIntersection
                    )
            })
            .map(|c| c.force.norm()),
        true_link: nearest_truth.map(|(k, _)| k).or(truth.first().map(|t| t.0)),
        error: nearest_truth.map(|(_, e)| e),
        true_nature: truth.iter().find_map(|t| t.2).map(nature_of_stiffness),
        true_force: truth.iter().map(|t| t.3).reduce(f64::max),
        nature: None,
        mode: None,
        contact_age,
    };
    let scene_due = options.scene_rate > 0.0
        && previous.is_none_or(|t| {
            let slot = |t: u64| (t as f64 * 1e-9 * options.scene_rate).floor();
            slot(t) != slot(pair.time)
        });
    // A bag has no scene channel.
    let scene = (scene_due && !options.rosbag2).then(|| {
        let points: Vec<Point3<f64>> = truth.iter().map(|t| t.1).collect();
        contact_messages::scene_json(
            pair.time,
            estimator.model(),
            estimator.kinematics(),
            estimate,
            &points,
        )
    });
    Row {
        time: pair.time,
        outcome: Ok(outcome),
        sensed: Some(Sensed::from(estimate)),
        estimate: Some(contact_messages::estimate_json(
            pair.time,
            estimate,
            options.full_sets,
        )),
        wrench: selected.map(|c| contact_messages::wrench_cdr(pair.time, frame, &c)),
        tf: scene_due.then(|| {
            contact_messages::tf_cdr(pair.time, estimator.model(), estimator.kinematics())
        }),
        scene,
    }
}

/// The skip reason of a sample the estimator rejects, without the values (one line per kind of fault).
fn rejection(e: &EstimateError) -> String {
    let what = match e {
        EstimateError::QLength { .. } | EstimateError::TauLength { .. } => {
            "wrong number of joints".to_string()
        }
        EstimateError::QNotFinite { index, .. } => format!("q[{index}] not finite"),
        EstimateError::TauNotFinite { index, .. } => format!("tau_ext[{index}] not finite"),
        EstimateError::JointLimit { index, .. } => {
            format!("q[{index}] outside the joint limits")
        }
    };
    format!("rejected by the estimator: {what}")
}

/// `0..len` cut into consecutive pieces of at least `target` samples (the last may be shorter), each
/// starting at 0 or at a sample where `ends_contact` holds, so that a fresh estimator starting there
/// estimates exactly what one pass would.
fn pieces(ends_contact: &[bool], target: usize) -> Vec<Range<usize>> {
    let mut out = Vec::new();
    let mut start = 0;
    for (i, &ends) in ends_contact.iter().enumerate() {
        if ends && i - start >= target.max(1) {
            out.push(start..i);
            start = i;
        }
    }
    if start < ends_contact.len() {
        out.push(start..ends_contact.len());
    }
    out
}

/// Index of the time nearest to `t` in the sorted `times`.
fn nearest(times: &[u64], t: u64) -> Option<usize> {
    let i = times.partition_point(|&s| s < t);
    [i.checked_sub(1), Some(i)]
        .into_iter()
        .flatten()
        .filter(|&j| j < times.len())
        .min_by_key(|&j| times[j].abs_diff(t))
}

/// A `/contact/truth` record as `contactid simulate` writes it (the fields read here).
#[derive(serde::Deserialize)]
struct TruthRecord {
    active: bool,
    #[serde(default)]
    contacts: Vec<TruthContact>,
}

#[derive(serde::Deserialize)]
struct TruthContact {
    link: usize,
    point: [f64; 3],
    #[serde(default)]
    force: [f64; 3],
    stiffness: Option<f64>,
}

/// Link, point, stiffness and |F| \[N\] of a true contact.
type TrueContact = (usize, Point3<f64>, Option<f64>, f64);

/// The active true contacts of a `/contact/truth` record (empty when none is), `None` if it is not one.
fn truth_contacts(data: &[u8]) -> Option<Vec<TrueContact>> {
    let record: TruthRecord = serde_json::from_slice(data).ok()?;
    let active = record.contacts.iter().filter(|_| record.active);
    Some(
        active
            .map(|c| {
                let force = nalgebra::Vector3::from(c.force).norm();
                (c.link, Point3::from(c.point), c.stiffness, force)
            })
            .collect(),
    )
}

fn sorted(values: &[f64]) -> Vec<f64> {
    let mut out = values.to_vec();
    out.sort_by(f64::total_cmp);
    out
}

/// The `p` quantile of `sorted` (nearest rank; NaN when empty).
fn quantile(sorted: &[f64], p: f64) -> f64 {
    let last = sorted.len().saturating_sub(1);
    sorted
        .get((last as f64 * p).round() as usize)
        .copied()
        .unwrap_or(f64::NAN)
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
        let e = sorted(&report.point_errors);
        let at = |p: f64| quantile(&e, p);
        let _ = writeln!(
            out,
            "against the truth: {} samples in contact, selected point error median {:.1} mm, p90 {:.1} mm, mean {:.1} mm; nothing selected in {}",
            e.len() + report.missed,
            1e3 * at(0.5),
            1e3 * at(0.9),
            1e3 * e.iter().sum::<f64>() / e.len().max(1) as f64,
            report.missed
        );
        let by_link: Vec<String> = report
            .errors_by_link
            .iter()
            .map(|(k, errors)| {
                let e = sorted(errors);
                format!(
                    "link {k}: median {:.1} mm, p90 {:.1} mm ({} samples)",
                    1e3 * quantile(&e, 0.5),
                    1e3 * quantile(&e, 0.9),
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
    use crate::mcap_file::summarize;
    use crate::simulate::{self, Scenario};
    use crate::test_support::{iiwa_2k, messages, scratch};

    pub fn options() -> Options {
        Options {
            joint_topic: "/joint_states".into(),
            torque_topic: "/external_torque".into(),
            torque_field: TorqueField::Effort,
            torque_source: TorqueSource::Topic,
            observer_gain: 50.0,
            friction: (0.0, 0.0),
            truth_topic: "/contact/truth".into(),
            tolerance: 1_000_000,
            config: Config::default(),
            copy_inputs: false,
            rosbag2: false,
            full_sets: false,
            scene_rate: 50.0,
            episode_gap: 50_000_000,
            min_episode: 5_000_000,
            piece_samples: PIECE_SAMPLES,
            handling: None,
            force: false,
        }
    }

    fn simulate_options(scenario: Scenario, duration: f64, seed: u64) -> simulate::Options {
        simulate::Options {
            scenario,
            duration,
            rate: 500.0,
            seed,
            links: vec![3, 4, 5, 6, 7],
            dynamics: false,
            obstacles: false,
            still: false,
            force: false,
        }
    }

    fn simulated(dir: &Path, scenario: Scenario, duration: f64, seed: u64) -> PathBuf {
        let log = dir.join(format!("{scenario:?}-{seed}.mcap"));
        let sim = simulate_options(scenario, duration, seed);
        simulate::run(&iiwa_2k(), &sim, &log, &ProgressBar::hidden()).unwrap();
        log
    }

    #[test]
    fn a_simulated_contact_is_tracked_through_the_log_and_damage_keeps_what_came_before() {
        let model = iiwa_2k();
        let dir = scratch("estimate");
        let log = simulated(&dir, Scenario::Track, 2.0, 4);
        let out = dir.join("estimates.mcap");
        let hidden = ProgressBar::hidden();
        let report = run(&model, &options(), &log, &out, &hidden).unwrap();
        assert_eq!((report.joint_states, report.torques), (1000, 1000));
        assert_eq!((report.paired, report.estimated), (1000, 1000));
        assert!(
            report.skipped.is_empty() && report.damage.is_none(),
            "{report:?}"
        );
        let mut errors = report.point_errors.clone();
        errors.sort_by(f64::total_cmp);
        assert!(
            errors.len() > 900,
            "{} samples with a selection",
            errors.len()
        );
        assert!(
            errors[errors.len() / 2] < 0.01,
            "median selected error {} m",
            errors[errors.len() / 2]
        );
        // One contact from the first ramp to the end of the log.
        assert_eq!(report.episodes.len(), 1, "{:?}", report.episodes);
        assert_eq!(report.episodes[0].link, Some(6));
        assert_eq!(report.episodes[0].true_link, Some(6));
        let written = messages(&std::fs::read(&out).unwrap());
        assert_eq!(written[ESTIMATE_TOPIC].len(), 1000);
        // A scene per 20 ms of log time.
        assert_eq!(written[SCENE_TOPIC].len(), 100);
        assert!(describe(&report).contains("paired 1000; estimated 1000"));

        // A log cut in half: the estimates of what was read are written, and the damage names the offset.
        let bytes = std::fs::read(&log).unwrap();
        let cut = dir.join("cut.mcap");
        std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
        let report = run(&model, &options(), &cut, &out, &hidden).unwrap();
        let damage = report.damage.unwrap();
        assert!(
            damage.contains("truncated at byte") || damage.contains("corrupt record at byte"),
            "{damage}"
        );
        let (partial, _) = summarize(&std::fs::read(&out).unwrap());
        let estimates = partial
            .channels
            .values()
            .find(|c| c.topic == ESTIMATE_TOPIC)
            .unwrap();
        assert!(
            estimates.messages > 0 && estimates.messages < 1000,
            "{}",
            estimates.messages
        );

        // Other topics: nothing to estimate is an error, not an empty output, and leaves no file behind.
        let other = Options {
            torque_topic: "/nothing".into(),
            ..options()
        };
        let none = dir.join("none.mcap");
        let error = run(&model, &other, &log, &none, &hidden).unwrap_err();
        assert!(error.contains("no usable channels"), "{error}");
        assert!(!none.exists() && !none.with_extension("mcap.partial").exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// Every message of every topic, in file order.
    fn all_messages(path: &Path) -> BTreeMap<String, Vec<Vec<u8>>> {
        messages(&std::fs::read(path).unwrap())
    }

    #[test]
    fn pieces_in_parallel_and_files_in_parallel_equal_one_sequential_pass() {
        let model = iiwa_2k();
        let dir = scratch("parallel");
        let logs = [
            simulated(&dir, Scenario::Random, 12.0, 7),
            simulated(&dir, Scenario::Multi, 12.0, 8),
        ];
        let hidden = ProgressBar::hidden();
        let one_pass = Options {
            piece_samples: usize::MAX,
            ..options()
        };
        let small_pieces = Options {
            piece_samples: 50,
            ..options()
        };
        let sequential: Vec<PathBuf> = logs
            .iter()
            .map(|log| {
                let out = log.with_extension("sequential.mcap");
                let report = run(&model, &one_pass, log, &out, &hidden).unwrap();
                assert_eq!(report.pieces, 1);
                out
            })
            .collect();
        let parallel: Vec<PathBuf> = logs
            .iter()
            .map(|l| l.with_extension("parallel.mcap"))
            .collect();
        let reports = run_all(&model, &small_pieces, &logs, &parallel, &hidden);
        for ((a, b), report) in sequential.iter().zip(&parallel).zip(&reports) {
            let report = report.as_ref().unwrap();
            assert!(report.episodes.len() >= 3, "{:?}", report.episodes);
            assert!(report.pieces > 20, "{} pieces", report.pieces);
            let (a, b) = (all_messages(a), all_messages(b));
            assert_eq!(a.len(), 4, "estimate, wrench, scene, tf");
            assert_eq!(a, b);
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn outputs_carry_the_estimate_the_wrench_and_the_scene_and_inputs_are_copied() {
        let model = iiwa_2k();
        let dir = scratch("outputs");
        let log = simulated(&dir, Scenario::Random, 6.0, 3);
        let out = dir.join("out.mcap");
        let copy = Options {
            copy_inputs: true,
            full_sets: true,
            ..options()
        };
        let report = run(&model, &copy, &log, &out, &ProgressBar::hidden()).unwrap();
        assert_eq!(report.copied, 3 * 3000);
        let written = all_messages(&out);
        let input = all_messages(&log);
        for topic in ["/joint_states", "/external_torque", "/contact/truth"] {
            assert_eq!(written[topic], input[topic], "{topic}");
        }
        let mut wrenches = written[WRENCH_TOPIC].iter();
        let mut selected = 0;
        for message in &written[ESTIMATE_TOPIC] {
            let e: serde_json::Value = serde_json::from_slice(message).unwrap();
            if e["selected"].is_null() {
                continue;
            }
            selected += 1;
            let v = |x: &serde_json::Value| {
                nalgebra::Vector3::new(
                    x[0].as_f64().unwrap(),
                    x[1].as_f64().unwrap(),
                    x[2].as_f64().unwrap(),
                )
            };
            let (p, f) = (v(&e["selected"]["point"]), v(&e["selected"]["force"]));
            let (w, _) = cdr_encoding::from_bytes::<
                ros_messages::WrenchStamped,
                byteorder::LittleEndian,
            >(&wrenches.next().unwrap()[4..])
            .unwrap();
            assert_eq!(w.header.frame_id, model.base_link());
            let force = w.wrench.force;
            let torque = w.wrench.torque;
            assert_eq!([force.x, force.y, force.z], [f.x, f.y, f.z]);
            let moment = p.cross(&f);
            assert!((nalgebra::Vector3::new(torque.x, torque.y, torque.z) - moment).norm() < 1e-12);
            let segments = e["segments"].as_array().unwrap().len();
            assert_eq!(segments as u64, e["segment_count"].as_u64().unwrap());
            assert!(e["candidates"].as_array().unwrap().len() + segments > 0);
        }
        assert!(selected > 500, "{selected} estimates with a selection");
        assert!(wrenches.next().is_none(), "a wrench without an estimate");
        // Scenes: an arrow onto the selected point while in contact, an empty entity otherwise.
        let (mut arrows, mut empty) = (0, 0);
        for message in &written[SCENE_TOPIC] {
            let s: serde_json::Value = serde_json::from_slice(message).unwrap();
            let entity = &s["entities"][0];
            assert_eq!(entity["frame_id"], model.base_link());
            match entity["arrows"].as_array().unwrap().len() {
                0 => empty += 1,
                _ => arrows += 1,
            }
        }
        assert!(
            arrows > 50 && empty > 50,
            "{arrows} scenes with a force, {empty} without"
        );
        // Re-estimating the output copies its inputs but not its own estimate topics.
        let again = dir.join("again.mcap");
        let report = run(&model, &copy, &out, &again, &ProgressBar::hidden()).unwrap();
        assert_eq!(report.copied, 3 * 3000);
        assert_eq!(all_messages(&again), written);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A closed-loop log with raw joint measurements only: the observer's τ_ext places the contacts as well
    /// as the arm's own (noisy) τ_ext does, the direct estimate worse.
    #[test]
    fn raw_joint_measurements_are_estimated_through_the_observer() {
        let model = iiwa_2k();
        let dir = scratch("observer");
        let log = dir.join("dynamics.mcap");
        let sim = simulate::Options {
            scenario: Scenario::Random,
            duration: 20.0,
            rate: 1000.0,
            seed: 6,
            links: vec![6, 7],
            dynamics: true,
            obstacles: false,
            still: false,
            force: false,
        };
        simulate::run(&model, &sim, &log, &ProgressBar::hidden()).unwrap();
        let median = |report: &Report, k: usize| {
            let mut e = report.errors_by_link.get(&k).cloned().unwrap_or_default();
            e.sort_by(f64::total_cmp);
            e.get(e.len() / 2).copied().unwrap_or(f64::NAN)
        };
        let mut medians = BTreeMap::new();
        for source in [
            TorqueSource::Topic,
            TorqueSource::Observer,
            TorqueSource::Direct,
        ] {
            let options = Options {
                torque_source: source,
                ..options()
            };
            let out = dir.join(format!("{source:?}.mcap"));
            let report = run(&model, &options, &log, &out, &ProgressBar::hidden()).unwrap();
            assert_eq!(
                (report.joint_states, report.torques),
                (20000, 20000),
                "{source:?}"
            );
            assert!(
                report.skipped.is_empty(),
                "{source:?}: {:?}",
                report.skipped
            );
            assert_eq!(
                report.settle,
                if source == TorqueSource::Observer {
                    0.1
                } else {
                    0.0
                }
            );
            medians.insert(
                format!("{source:?}"),
                [median(&report, 6), median(&report, 7)],
            );
        }
        println!("median selected error by link 6, 7 [m]: {medians:?}");
        for k in 0..2 {
            assert!(medians["Observer"][k] < 0.015, "{medians:?}");
            assert!(medians["Observer"][k] < medians["Direct"][k], "{medians:?}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// `--handle` without `--nature`: the bundled network classifies each contact of a closed-loop log from
    /// its torques, and its verdicts mostly match the simulated stiffness; a log at another rate than the
    /// network's is refused.
    #[test]
    fn the_handler_classifies_soft_and_hard_contacts_from_their_torques() {
        let model = iiwa_2k();
        let dir = scratch("classify");
        let log = dir.join("closed-loop.mcap");
        let sim = simulate::Options {
            rate: 1000.0,
            dynamics: true,
            obstacles: true,
            still: false,
            ..simulate_options(Scenario::Random, 60.0, 4)
        };
        simulate::run(&model, &sim, &log, &ProgressBar::hidden()).unwrap();
        let config = options().config;
        let network = contact_core::assets::iiwa14_nature_network();
        let classifier = nature_classifier(&network, &config, HandlerConfig::iiwa().release_after);
        let options = Options {
            handling: Some(Handling {
                machine: StateMachine::thesis(),
                config: HandlerConfig::iiwa(),
                intent: Intent::Accidental,
                nature: None,
                classifier: Some(classifier.unwrap()),
                operator_clears: true,
            }),
            copy_inputs: true,
            ..options()
        };
        let out = dir.join("classified.mcap");
        let report = run(&model, &options, &log, &out, &ProgressBar::hidden()).unwrap();
        // The summary's episodes carry the verdict and the truth's class.
        let labelled: Vec<&Episode> = report
            .episodes
            .iter()
            .filter(|e| e.nature.is_some() && e.true_nature.is_some())
            .collect();
        let agreeing = labelled
            .iter()
            .filter(|e| e.nature == e.true_nature)
            .count();
        assert!(labelled.len() >= 15 && agreeing * 10 >= labelled.len() * 7);
        assert!(describe(&report).contains("as the truth's stiffness says"));
        let written = all_messages(&out);
        let json = |topic: &str| -> Vec<serde_json::Value> {
            written[topic]
                .iter()
                .map(|m| serde_json::from_slice(m).unwrap())
                .collect()
        };
        let (modes, truths) = (json(MODE_TOPIC), json("/contact/truth"));
        assert_eq!(modes.len(), truths.len());
        // Each true episode: its label, and the first verdict from its start to 0.1 s past its end.
        let (mut episodes, mut agree, mut classified) = (0, 0, 0);
        let mut i = 0;
        while i < truths.len() {
            if !truths[i]["active"].as_bool().unwrap() {
                i += 1;
                continue;
            }
            let hard = truths[i]["contacts"][0]["stiffness"].as_f64().unwrap() >= 1e5;
            let end = (i..truths.len())
                .find(|&j| !truths[j]["active"].as_bool().unwrap())
                .unwrap_or(truths.len());
            let verdict = modes[i..(end + 100).min(modes.len())]
                .iter()
                .find_map(|m| m["classes"]["nature"].as_str());
            episodes += 1;
            if let Some(verdict) = verdict {
                classified += 1;
                agree += usize::from((verdict == "hard") == hard);
            }
            i = end;
        }
        println!("{episodes} episodes, {classified} classified, {agree} agree with the stiffness");
        assert!(
            episodes >= 15 && classified * 10 >= episodes * 8,
            "{classified} of {episodes}"
        );
        assert!(agree * 10 >= classified * 7, "{agree} of {classified}");
        assert!(modes.iter().any(|m| m["probability_hard"].is_number()));
        // With the operator standing by, emergency stops end once the force is back under the limit.
        let stopped = |m: &serde_json::Value| m["mode"] == "emergency_stop";
        let first_stop = modes
            .iter()
            .position(stopped)
            .expect("a collision past 150 N");
        assert!(modes[first_stop..].iter().any(|m| !stopped(m)));
        assert!(report.emergency_stops >= 1);
        assert!(report.emergency_stops_past_limit <= report.emergency_stops);

        let slow = dir.join("slow.mcap");
        let sim = simulate::Options {
            duration: 2.0,
            ..simulate_options(Scenario::Random, 2.0, 4)
        };
        simulate::run(&model, &sim, &slow, &ProgressBar::hidden()).unwrap();
        let refused = run(
            &model,
            &options,
            &slow,
            &dir.join("no.mcap"),
            &ProgressBar::hidden(),
        );
        assert!(refused.unwrap_err().contains("Soft/Hard network"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// `--handle`: accidental contacts on the tool pause the robot until they are released; a mode per
    /// sample, and the output can be estimated again without copying its own topics.
    #[test]
    fn the_handler_pauses_for_accidental_contacts_until_they_end() {
        let model = iiwa_2k();
        let dir = scratch("handle");
        let log = dir.join("tool.mcap");
        let sim = simulate::Options {
            links: vec![7],
            ..simulate_options(Scenario::Random, 12.0, 9)
        };
        simulate::run(&model, &sim, &log, &ProgressBar::hidden()).unwrap();
        let options = Options {
            handling: Some(Handling {
                machine: StateMachine::thesis(),
                config: HandlerConfig::iiwa(),
                intent: Intent::Accidental,
                nature: Some(Nature::Soft),
                classifier: None,
                operator_clears: false,
            }),
            copy_inputs: true,
            ..options()
        };
        let out = dir.join("handled.mcap");
        run(&model, &options, &log, &out, &ProgressBar::hidden()).unwrap();
        let written = all_messages(&out);
        let modes: Vec<serde_json::Value> = written[MODE_TOPIC]
            .iter()
            .map(|m| serde_json::from_slice(m).unwrap())
            .collect();
        let truths: Vec<serde_json::Value> = written["/contact/truth"]
            .iter()
            .map(|m| serde_json::from_slice(m).unwrap())
            .collect();
        assert_eq!(modes.len(), truths.len());
        // Compare where the truth has been steady for 200 samples, 0.4 s (the handler waits 10 ms to begin
        // and 50 ms to end; the torques ramp over 0.1 s).
        let active = |j: usize| truths[j]["active"].as_bool().unwrap();
        let (mut paused, mut free, mut tool) = (0, 0, 0);
        for (i, message) in modes.iter().enumerate().skip(200) {
            if (i - 200..=i).any(|j| active(j) != active(i)) {
                continue;
            }
            let mode = message["mode"].as_str().unwrap();
            if active(i) {
                assert_eq!(mode, "pause", "sample {i}");
                paused += 1;
                tool += usize::from(message["classes"]["location"] == "tool");
            } else {
                assert_eq!(mode, "non_contact", "sample {i}");
                free += 1;
            }
        }
        assert!(paused > 1000 && free > 1000, "{paused} paused, {free} free");
        // Mostly placed on the tool (link 7); noise moves some estimates to link 6.
        assert!(tool > paused / 2, "{tool} of {paused} on the tool");
        let again = dir.join("again.mcap");
        run(&model, &options, &out, &again, &ProgressBar::hidden()).unwrap();
        assert_eq!(all_messages(&again)[MODE_TOPIC], written[MODE_TOPIC]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn samples_pair_by_nearest_time_and_joints_by_name() {
        let times = [10, 20, 40];
        assert_eq!(nearest(&times, 24), Some(1));
        assert_eq!(nearest(&times, 31), Some(2));
        assert_eq!(nearest(&times, 0), Some(0));
        assert_eq!(nearest(&times, 99), Some(2));
        assert!(nearest(&[], 5).is_none());
        let model = ["a", "b"];
        let mut order = JointOrder::new(&model);
        let mut out = Vec::new();
        let mut append = |names: &[&str], values: &[f64]| {
            order.append(names.iter().copied(), |i| values.get(i).copied(), &mut out)
        };
        assert!(append(&["b", "a"], &[2.0, 1.0]));
        assert!(append(&["b", "a"], &[4.0, 3.0]));
        assert!(!append(&["b", "a"], &[2.0]));
        assert!(!append(&["a", "c"], &[2.0, 1.0]));
        assert!(append(&["c", "b", "a"], &[0.0, 6.0, 5.0]));
        assert_eq!(out, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    }

    #[test]
    fn pieces_start_only_where_no_contact_is_felt() {
        let ends = [false, true, false, false, true, true, false, true, false];
        assert_eq!(pieces(&ends, 2), vec![0..4, 4..7, 7..9]);
        assert_eq!(pieces(&ends, usize::MAX), vec![0..9]);
        assert_eq!(pieces(&ends, 0), vec![0..1, 1..4, 4..5, 5..7, 7..9]);
        assert!(pieces(&[], 3).is_empty());
        for piece in pieces(&ends, 1).iter().skip(1) {
            assert!(ends[piece.start]);
        }
    }
}
