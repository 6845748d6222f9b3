//! A log estimated a window at a time: the window cut into pieces where no contact is felt, the pieces
//! estimated in parallel by worker threads, the rows written in order through the interaction handler,
//! and what carries from one window to the next (the open piece's estimator, the handler, the summaries).

use std::collections::BTreeMap;
use std::ops::Range;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, mpsc};

use contact_core::handling::{HandlerSession, Mode, Sensed, nature_of_stiffness};
use contact_core::series::contact_pieces;
use contact_core::{EstimateError, Estimator, RobotModel};
use nalgebra::Point3;
use rayon::prelude::*;

use super::output_channels::OutputChannels;
use super::{Options, Report, skip};
use crate::Error;
use crate::contact_messages;
use crate::episodes::{Episode, EpisodeFinder, Outcome};
use crate::mcap_output::McapOutput;
use crate::paired_samples::{Samples, median_period};
use crate::progress::Progress;

/// One estimated sample: its summary and the messages to write (none for a rejected sample).
pub(super) struct Row {
    pub(super) time: u64,
    /// The sample's summary, or why the estimator rejected it.
    pub(super) outcome: Result<Outcome, EstimateError>,
    /// What the interaction handler reads of the estimate.
    pub(super) sensed: Option<Sensed>,
    pub(super) estimate: Option<Vec<u8>>,
    pub(super) wrench: Option<Vec<u8>>,
    pub(super) scene: Option<Vec<u8>>,
    /// `/tf`, with each scene.
    pub(super) tf: Option<Vec<u8>>,
}

/// What carries from one window of a log to the next: the estimator of the piece still open, the handler
/// and the summaries.
pub(super) struct Estimation<'m> {
    model: &'m RobotModel,
    options: &'m Options,
    ids: OutputChannels,
    /// Tells where a piece may start ([`Estimator::ends_contact`]). Estimators are boxed: each is a
    /// quarter megabyte of fixed workspace, too much to move around a thread's stack.
    probe: Box<Estimator<'m>>,
    /// The estimator of the piece the last window ended in, and its samples so far.
    open: Option<Box<Estimator<'m>>>,
    open_samples: usize,
    /// The last sample's time, for the scene's rate.
    previous_time: Option<u64>,
    /// `--handle`: the interaction handler over the rows, in time order.
    session: Option<HandlerSession>,
    sequence: [u32; 5],
    period_checked: bool,
    episodes: EpisodeFinder,
    /// The handler's mode at the last estimated sample (`None` before the first).
    previous_mode: Option<Option<Mode>>,
    progress: &'m dyn Progress,
}

impl<'m> Estimation<'m> {
    pub(super) fn new(
        model: &'m RobotModel,
        options: &'m Options,
        out: &mut McapOutput,
        progress: &'m dyn Progress,
    ) -> Result<Self, Error> {
        let probe = Box::new(Estimator::new(model, options.config.clone())?);
        Ok(Self {
            model,
            options,
            ids: OutputChannels::add(out, options.handling.is_some(), options.rosbag2)?,
            probe,
            open: None,
            open_samples: 0,
            previous_time: None,
            session: options.handling.clone(),
            sequence: [0; 5],
            period_checked: false,
            episodes: EpisodeFinder::new(options.episode_gap),
            previous_mode: None,
            progress,
        })
    }

    /// The Soft/Hard network reads windows at its own rate: a log at another is refused (checked on the
    /// first window's samples).
    fn check_period(&mut self, times: &[u64]) -> Result<(), Error> {
        if std::mem::replace(&mut self.period_checked, true) {
            return Ok(());
        }
        let Some(network) = self
            .session
            .as_ref()
            .and_then(HandlerSession::classifier)
            .map(|c| c.network())
        else {
            return Ok(());
        };
        let period = median_period(times).unwrap_or(network.period());
        if (period / network.period() - 1.0).abs() > 0.05 {
            return Err(Error::SampleRate {
                network: network.period(),
                log: period,
            });
        }
        Ok(())
    }

    /// Cuts `samples` into pieces, the first continuing the piece the last window ended in, a new one
    /// starting where no contact is felt once the one before holds [`Options::piece_samples`], so that a
    /// fresh estimator starting there estimates exactly what one pass would. The first piece is empty when
    /// the open one ends with the last window; the last piece stays open.
    fn cut(&mut self, samples: &Samples, report: &mut Report) -> Vec<Range<usize>> {
        let ends: Vec<bool> = (0..samples.len())
            .into_par_iter()
            .map(|i| self.probe.ends_contact(samples.q(i), samples.tau(i)))
            .collect();
        if self.previous_time.is_none() {
            report.pieces += 1;
        }
        let (pieces, open) = contact_pieces(&ends, self.open_samples, self.options.piece_samples);
        report.pieces += pieces.len() - 1;
        self.open_samples = open;
        pieces
    }

    /// Estimates the window `samples` and writes it in order; `samples` is left empty.
    pub(super) fn window(
        &mut self,
        samples: &mut Samples,
        out: &mut McapOutput,
        report: &mut Report,
    ) -> Result<(), Error> {
        if samples.len() == 0 {
            return Ok(());
        }
        self.check_period(&samples.times)?;
        self.progress.add_work(samples.len() as u64);
        let mut pieces = self.cut(samples, report);
        // A piece cut at the window's first sample ends the open one there.
        // The first piece's estimator, when it continues the open piece.
        let continued = Mutex::new(match pieces.first() {
            Some(first) if first.is_empty() => {
                pieces.remove(0);
                None
            }
            _ => self.open.take(),
        });
        let (model, options, progress) = (self.model, self.options, self.progress);
        let frame = model.base_link();
        let previous_time = self.previous_time;
        // Workers take the pieces in order from a shared counter, so the pieces finish nearly in order and
        // this thread, writing them in order, holds back few; no worker waits for another.
        let workers = rayon::current_num_threads().max(1);
        let next_piece = AtomicUsize::new(0);
        type Finished<'e> = (usize, Vec<Row>, Option<Box<Estimator<'e>>>);
        let (finished, received) = mpsc::sync_channel::<Finished<'m>>(2 * workers);
        let samples_in: &Samples = samples;
        let (pieces, continued) = (&pieces, &continued);
        let written = std::thread::scope(|scope| -> Result<usize, Error> {
            for _ in 0..workers {
                let finished = finished.clone();
                let next_piece = &next_piece;
                scope.spawn(move || {
                    loop {
                        let k = next_piece.fetch_add(1, Ordering::Relaxed);
                        let Some(piece) = pieces.get(k) else { return };
                        let carried = (k == 0)
                            .then(|| continued.lock().map(|mut e| e.take()).ok().flatten())
                            .flatten();
                        let Some(mut estimator) = carried.or_else(|| {
                            Estimator::new(model, options.config.clone())
                                .ok()
                                .map(Box::new)
                        }) else {
                            return;
                        };
                        let rows = piece
                            .clone()
                            .map(|i| {
                                let previous = i.checked_sub(1).map(|j| samples_in.times[j]);
                                let previous = previous.or(previous_time);
                                estimate_row(
                                    &mut estimator,
                                    samples_in,
                                    i,
                                    previous,
                                    options,
                                    frame,
                                )
                            })
                            .collect();
                        progress.done(piece.len() as u64);
                        // The last piece goes on in the next window.
                        let open = (k + 1 == pieces.len()).then_some(estimator);
                        // A closed channel: the writer stopped on an error.
                        if finished.send((k, rows, open)).is_err() {
                            return;
                        }
                    }
                });
            }
            drop(finished);
            let mut waiting = BTreeMap::new();
            let (mut next, mut written) = (0, 0);
            for (k, rows, open) in received {
                if open.is_some() {
                    self.open = open;
                }
                waiting.insert(k, rows);
                while let Some(rows) = waiting.remove(&next) {
                    next += 1;
                    for row in rows {
                        self.write(samples_in.tau(written), row, out, report)?;
                        written += 1;
                    }
                }
            }
            Ok(written)
        })?;
        if written < samples.len() {
            return Err(Error::EstimatorSetup {
                written,
                samples: samples.len(),
            });
        }
        self.previous_time = samples.times.last().copied();
        samples.clear();
        Ok(())
    }

    /// Runs the handler on `row` (τ_ext `tau`), writes its messages and adds its outcome to the summaries.
    fn write(
        &mut self,
        tau: &[f64],
        mut row: Row,
        out: &mut McapOutput,
        report: &mut Report,
    ) -> Result<(), Error> {
        let mode = match (&mut self.session, &row.sensed) {
            (Some(session), Some(sensed)) => {
                let reaction = session.step(row.time as f64 * 1e-9, sensed, tau);
                let handler = session.handler();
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
                    session.probability_hard(),
                ))
            }
            _ => None,
        };
        self.ids.write(out, &mut self.sequence, &row, mode)?;
        let o = match row.outcome {
            Ok(o) => o,
            Err(rejected) => {
                skip(&mut report.skipped, rejection(&rejected, self.model), 1);
                return Ok(());
            }
        };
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
        if let Some(session) = &self.session {
            let stop = Some(Mode::EmergencyStop);
            if o.mode == stop && self.previous_mode.is_some_and(|m| m != stop) {
                report.emergency_stops += 1;
                let limit = session.handler().config().force_limit;
                report.emergency_stops_past_limit += usize::from(o.true_force > Some(limit));
            }
        }
        self.previous_mode = Some(o.mode);
        self.episodes.push(&o);
        Ok(())
    }

    /// The episodes, into the report.
    pub(super) fn finish(self, report: &mut Report) {
        let (kept, brief): (Vec<Episode>, Vec<Episode>) = self
            .episodes
            .finish()
            .into_iter()
            .partition(|e| e.end - e.start >= self.options.min_episode);
        report.episodes = kept;
        report.brief_detections = brief.len();
    }
}

/// Estimates sample `i` and encodes its messages (`previous`: the time of the sample before it).
fn estimate_row(
    estimator: &mut Estimator<'_>,
    samples: &Samples,
    i: usize,
    previous: Option<u64>,
    options: &Options,
    frame: &str,
) -> Row {
    let time = samples.times[i];
    if let Err(e) = estimator.estimate(samples.q(i), samples.tau(i)) {
        return Row {
            time,
            outcome: Err(e),
            sensed: None,
            estimate: None,
            wrench: None,
            scene: None,
            tf: None,
        };
    }
    let estimate = estimator.last_estimate();
    let sample_truth = samples.truths[i].as_ref();
    let truth = sample_truth.map_or(&[][..], |t| &t.contacts[..]);
    let contact_age = sample_truth
        .filter(|_| !truth.is_empty())
        .map(|t| time.saturating_sub(t.start) as f64 * 1e-9);
    let selected = estimate.reported();
    let nearest_truth = selected.and_then(|c| {
        truth
            .iter()
            .map(|(k, p, ..)| (*k, (c.point - p).norm()))
            .min_by(|a, b| a.1.total_cmp(&b.1))
    });
    let outcome = Outcome {
        time,
        kind: estimate.kind(),
        link: selected.map(|c| c.link),
        // A single sample's force on a solution set is one of many; a tracked one is fused over the calls.
        force: selected
            .filter(|c| c.tracked || estimate.kind().determines_force())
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
            slot(t) != slot(time)
        });
    // A bag has no scene channel.
    let scene = (scene_due && !options.rosbag2).then(|| {
        let points: Vec<Point3<f64>> = truth.iter().map(|t| t.1).collect();
        contact_messages::scene_json(
            time,
            estimator.model(),
            estimator.kinematics(),
            estimate,
            &points,
        )
    });
    Row {
        time,
        outcome: Ok(outcome),
        sensed: Some(Sensed::from(estimate)),
        estimate: Some(contact_messages::estimate_json(
            time,
            estimate,
            options.full_sets,
        )),
        wrench: selected.map(|c| contact_messages::wrench_cdr(time, frame, &c)),
        tf: scene_due
            .then(|| contact_messages::tf_cdr(time, estimator.model(), estimator.kinematics())),
        scene,
    }
}

/// The skip reason of a sample the estimator rejects, without the values (one line per kind of fault),
/// the joint named and counted from 1.
fn rejection(e: &EstimateError, model: &RobotModel) -> String {
    let joint = |index: usize| {
        let name = model.joints().get(index).map_or("?", |j| j.name.as_str());
        format!("joint {} ({name})", index + 1)
    };
    let what = match e {
        EstimateError::QLength { .. } | EstimateError::TauLength { .. } => {
            "wrong number of joints".to_string()
        }
        EstimateError::QNotFinite { index, .. } => {
            format!("the position of {} not finite", joint(*index))
        }
        EstimateError::TauNotFinite { index, .. } => {
            format!("the torque of {} not finite", joint(*index))
        }
        EstimateError::JointLimit { index, .. } => {
            format!("the position of {} outside its limits", joint(*index))
        }
    };
    format!("rejected by the estimator: {what}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::iiwa_2k;

    /// A log's user reads joints by their names and counts them from 1, as the URDF lists them.
    #[test]
    fn a_rejected_sample_names_its_joint_counting_from_one() {
        let model = iiwa_2k();
        let limit = EstimateError::JointLimit {
            index: 1,
            value: 2.2,
            lower: -2.09,
            upper: 2.09,
        };
        assert_eq!(
            rejection(&limit, &model),
            "rejected by the estimator: the position of joint 2 (iiwa_joint_2) outside its limits"
        );
        let torque = EstimateError::TauNotFinite {
            index: 6,
            value: f64::NAN,
        };
        assert_eq!(
            rejection(&torque, &model),
            "rejected by the estimator: the torque of joint 7 (iiwa_joint_7) not finite"
        );
    }
}
