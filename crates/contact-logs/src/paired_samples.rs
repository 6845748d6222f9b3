//! The samples of a log paired as the log is read, in memory bounded by the reading window, not by the log.
//!
//! Joint states, torques and `/contact/truth` records arrive batch by batch, each in the model's joint
//! order ([`Decoded`]). A log is written in receive order, so its messages are almost in log-time order;
//! each series is kept sorted, and everything older than [`REORDER`] behind the latest message is final:
//! - raw joint measurements go through the torque observer in time order, at the median period of the
//!   first [`PERIOD_SAMPLES`] joint states;
//! - each torque sample is paired with the joint state nearest in log time, within the tolerance, and with
//!   the truth record nearest to it ([`Samples`]);
//! - what no later sample can pair with is dropped.
//!
//! A message that arrives more than [`REORDER`] after a later one is skipped, counted with its reason.

use std::collections::BTreeMap;

use contact_core::ExternalTorqueSource;
use nalgebra::Point3;

use crate::Error;

/// How far a message may arrive behind later ones in log time and still be used [ns].
pub const REORDER: u64 = 1_000_000_000;

/// The joint states whose median period the torque observer runs at.
const PERIOD_SAMPLES: usize = 4096;

/// Samples of one topic: log times and `stride` values each.
#[derive(Default)]
pub struct Series {
    pub times: Vec<u64>,
    pub values: Vec<f64>,
}

impl Series {
    /// Sample i's values, `stride` of them.
    pub fn values(&self, i: usize, stride: usize) -> &[f64] {
        &self.values[i * stride..(i + 1) * stride]
    }

    fn push(&mut self, time: u64, values: &[f64]) {
        self.times.push(time);
        self.values.extend_from_slice(values);
    }

    /// Sorted by time, stably (logs are almost always in order already).
    fn sort(&mut self, stride: usize) {
        if self.times.is_sorted() {
            return;
        }
        let mut order: Vec<usize> = (0..self.times.len()).collect();
        order.sort_by_key(|&i| self.times[i]);
        self.times = order.iter().map(|&i| self.times[i]).collect();
        self.values = order
            .iter()
            .flat_map(|&i| self.values(i, stride).iter().copied())
            .collect();
    }

    /// The first `count` samples removed.
    fn drop_first(&mut self, count: usize, stride: usize) {
        self.times.drain(..count);
        self.values.drain(..count * stride);
    }

    /// `other`'s samples appended, but those at or before `settled` (counted as late).
    fn append(&mut self, other: Series, stride: usize, settled: Option<u64>, late: &mut usize) {
        match settled {
            Some(settled) if other.times.iter().any(|&t| t <= settled) => {
                for (i, &t) in other.times.iter().enumerate() {
                    if t <= settled {
                        *late += 1;
                    } else {
                        self.push(t, other.values(i, stride));
                    }
                }
            }
            _ => {
                self.times.extend(other.times);
                self.values.extend(other.values);
            }
        }
    }
}

/// Link, point, stiffness (closed-loop logs) and |F| \[N\] of a true contact.
pub type TrueContact = (usize, Point3<f64>, Option<f64>, f64);

/// The truth at a sample: the active true contacts (none between contacts), and when the run of active
/// records it belongs to began [ns].
pub struct SampleTruth {
    pub contacts: Vec<TrueContact>,
    pub start: u64,
}

/// Paired samples in time order: sample i's q and τ_ext are n values each, from i·n on.
#[derive(Default)]
pub struct Samples {
    pub times: Vec<u64>,
    q: Vec<f64>,
    tau: Vec<f64>,
    /// The truth record within the tolerance of each sample, if any.
    pub truths: Vec<Option<SampleTruth>>,
    n: usize,
}

impl Samples {
    pub fn len(&self) -> usize {
        self.times.len()
    }

    pub fn q(&self, i: usize) -> &[f64] {
        &self.q[i * self.n..(i + 1) * self.n]
    }

    pub fn tau(&self, i: usize) -> &[f64] {
        &self.tau[i * self.n..(i + 1) * self.n]
    }

    pub fn clear(&mut self) {
        self.times.clear();
        self.q.clear();
        self.tau.clear();
        self.truths.clear();
    }
}

/// One batch of the log, decoded: joint states (q, or q, q̇ and the measured torque for the observer),
/// torques, truth records, and the messages skipped with their reasons.
#[derive(Default)]
pub struct Decoded {
    pub states: Series,
    pub torques: Series,
    pub truths: Series,
    /// The active true contacts of each truth record (`truths` has no values).
    pub true_contacts: Vec<Vec<TrueContact>>,
    pub skipped: BTreeMap<String, usize>,
}

/// Builds the torque observer once the joint states' period is known \[s\].
pub type ObserverFactory<'m> =
    Box<dyn FnOnce(f64) -> Result<Box<dyn ExternalTorqueSource + 'm>, Error> + 'm>;

/// Where τ_ext comes from.
enum Torques<'m> {
    /// The torque topic.
    Topic,
    /// The observer over the joint states, built at the first joint states' median period.
    Observer(ObserverFactory<'m>),
    Observing(Box<dyn ExternalTorqueSource + 'm>),
    /// Built and then failed: the error was returned.
    Failed,
}

pub struct PairedSamples<'m> {
    n: usize,
    tolerance: u64,
    torque_source: Torques<'m>,
    /// Sorted by time; the first `observed` went through the observer.
    states: Series,
    observed: usize,
    /// Sorted by time, not yet paired.
    torques: Series,
    /// Truth records sorted by time; the first `started` have their `starts`.
    truths: Series,
    true_contacts: Vec<Vec<TrueContact>>,
    starts: Vec<u64>,
    started: usize,
    /// The start of the run of active records the last started one belongs to (`None`: it has none).
    run_start: Option<u64>,
    /// The latest log time among states, torques and truths read [ns].
    latest: u64,
    /// Everything at or before this time has been used: a message arriving with it is late.
    settled: Option<u64>,
    /// Paired samples ready to estimate, taken by the caller.
    pub ready: Samples,
    /// Joint states read, and torque samples read (topic) or observed.
    pub joint_states: usize,
    pub torque_samples: usize,
    /// Torque samples paired with a joint state.
    pub paired: usize,
}

impl<'m> PairedSamples<'m> {
    /// Pairs for a model of `n` joints within `tolerance` [ns]; τ_ext from the torque topic, or from the
    /// observer that `observer` builds.
    pub fn new(n: usize, tolerance: u64, observer: Option<ObserverFactory<'m>>) -> Self {
        Self {
            n,
            tolerance,
            torque_source: observer.map_or(Torques::Topic, Torques::Observer),
            states: Series::default(),
            observed: 0,
            torques: Series::default(),
            truths: Series::default(),
            true_contacts: Vec::new(),
            starts: Vec::new(),
            started: 0,
            run_start: None,
            latest: 0,
            settled: None,
            ready: Samples {
                n,
                ..Samples::default()
            },
            joint_states: 0,
            torque_samples: 0,
            paired: 0,
        }
    }

    fn state_stride(&self) -> usize {
        match self.torque_source {
            Torques::Topic => self.n,
            _ => 3 * self.n,
        }
    }

    /// Takes a decoded batch in.
    pub fn push(&mut self, decoded: Decoded, skipped: &mut BTreeMap<String, usize>) {
        for (why, count) in decoded.skipped {
            *skipped.entry(why).or_default() += count;
        }
        let times = [&decoded.states, &decoded.torques, &decoded.truths];
        if let Some(&latest) = times.iter().filter_map(|s| s.times.iter().max()).max() {
            self.latest = self.latest.max(latest);
        }
        self.joint_states += decoded.states.times.len();
        self.torque_samples += decoded.torques.times.len();
        let mut late = 0;
        let stride = self.state_stride();
        self.states
            .append(decoded.states, stride, self.settled, &mut late);
        self.torques
            .append(decoded.torques, self.n, self.settled, &mut late);
        for (&t, contacts) in decoded.truths.times.iter().zip(decoded.true_contacts) {
            if self.settled.is_some_and(|s| t <= s) {
                late += 1;
            } else {
                self.truths.times.push(t);
                self.true_contacts.push(contacts);
            }
        }
        if late > 0 {
            let why = format!(
                "arrived more than {} s of log time after later messages",
                REORDER as f64 * 1e-9
            );
            *skipped.entry(why).or_default() += late;
        }
    }

    /// Pairs what is final — everything, at the end of the log — into [`ready`](Self::ready).
    pub fn advance(
        &mut self,
        end: bool,
        skipped: &mut BTreeMap<String, usize>,
    ) -> Result<(), Error> {
        let settled = match (end, self.latest.checked_sub(REORDER)) {
            (true, _) => u64::MAX,
            (false, Some(settled)) => settled,
            // Less than the reorder window read: nothing is final yet.
            (false, None) => return Ok(()),
        };
        let n = self.n;
        let stride = self.state_stride();
        self.states.sort(stride);
        self.torques.sort(n);
        self.sort_truths();
        let final_states = self.states.times.partition_point(|&t| t <= settled);
        self.observe(final_states, end, skipped)?;
        self.find_starts(settled);

        let pairable = match end {
            true => self.torques.times.len(),
            false => self
                .torques
                .times
                .partition_point(|&t| t.saturating_add(self.tolerance) <= settled),
        };
        for j in 0..pairable {
            let time = self.torques.times[j];
            let Some(state) = nearest(&self.states.times, time)
                .filter(|&i| self.states.times[i].abs_diff(time) <= self.tolerance)
            else {
                let why = "no joint state within the pairing tolerance";
                *skipped.entry(why.to_string()).or_default() += 1;
                continue;
            };
            let truth = nearest(&self.truths.times, time)
                .filter(|&i| self.truths.times[i].abs_diff(time) <= self.tolerance)
                .map(|i| SampleTruth {
                    contacts: self.true_contacts[i].clone(),
                    start: self.starts[i],
                });
            let ready = &mut self.ready;
            self.paired += 1;
            ready.times.push(time);
            ready
                .q
                .extend_from_slice(&self.states.values(state, stride)[..n]);
            ready.tau.extend_from_slice(self.torques.values(j, n));
            ready.truths.push(truth);
        }
        self.torques.drop_first(pairable, n);

        // A torque sample still to pair is later than `settled − tolerance`: nothing before its window is
        // needed again, but the states the observer has not taken yet and truths without their start.
        let needed = settled.saturating_sub(self.tolerance);
        let old = |times: &[u64], kept: usize| match end {
            true => times.len(),
            false => times.partition_point(|&t| t < needed).min(kept),
        };
        let observed = match self.torque_source {
            Torques::Topic => self.states.times.len(),
            _ => self.observed,
        };
        let states = old(&self.states.times, observed);
        self.states.drop_first(states, stride);
        self.observed = self.observed.saturating_sub(states);
        let truths = old(&self.truths.times, self.started);
        self.truths.drop_first(truths, 0);
        self.true_contacts.drain(..truths);
        self.starts.drain(..truths);
        self.started -= truths;
        self.settled = Some(settled);
        Ok(())
    }

    /// Runs the observer over the states before `final_states`; builds it first, once the period of the
    /// first [`PERIOD_SAMPLES`] states is known (or of all, at the end).
    fn observe(
        &mut self,
        final_states: usize,
        end: bool,
        skipped: &mut BTreeMap<String, usize>,
    ) -> Result<(), Error> {
        if final_states > PERIOD_SAMPLES || end {
            // Left `Failed` if building fails: the error ends the run.
            self.torque_source = match std::mem::replace(&mut self.torque_source, Torques::Failed) {
                Torques::Observer(build) => {
                    let Some(dt) = median_period(&self.states.times[..final_states]) else {
                        return Err(Error::ObserverPeriod);
                    };
                    Torques::Observing(build(dt)?)
                }
                other => other,
            };
        }
        let Torques::Observing(source) = &mut self.torque_source else {
            return Ok(());
        };
        let n = self.n;
        for i in self.observed..final_states {
            let values = self.states.values(i, 3 * n);
            let (q, rest) = values.split_at(n);
            let (v, effort) = rest.split_at(n);
            match source.update(q, v, effort) {
                Ok(tau) => {
                    self.torques.push(self.states.times[i], tau);
                    self.torque_samples += 1;
                }
                Err(e) => {
                    let why = format!("rejected by the torque observer: {e}");
                    *skipped.entry(why).or_default() += 1;
                }
            }
        }
        self.observed = final_states;
        Ok(())
    }

    /// Truth records stably sorted by time (the started ones are before any arrival, so they stay put).
    fn sort_truths(&mut self) {
        if self.truths.times.is_sorted() {
            return;
        }
        let mut order: Vec<usize> = (0..self.truths.times.len()).collect();
        order.sort_by_key(|&i| self.truths.times[i]);
        self.truths.times = order.iter().map(|&i| self.truths.times[i]).collect();
        let mut contacts: Vec<Option<Vec<TrueContact>>> =
            self.true_contacts.drain(..).map(Some).collect();
        self.true_contacts = order.iter().filter_map(|&i| contacts[i].take()).collect();
    }

    /// The start of each truth record's run of active records, for those at or before `settled`: a record
    /// starts a run when it is the first or follows one without contacts.
    fn find_starts(&mut self, settled: u64) {
        let last = self.truths.times.partition_point(|&t| t <= settled);
        for i in self.started..last {
            let active = !self.true_contacts[i].is_empty();
            let start = match (active, self.run_start) {
                (true, Some(start)) => start,
                _ => self.truths.times[i],
            };
            self.starts.push(start);
            self.run_start = active.then_some(start);
        }
        self.started = self.started.max(last);
    }
}

/// The median time between consecutive samples \[s\], if positive.
pub fn median_period(times: &[u64]) -> Option<f64> {
    let mut periods: Vec<u64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    periods.sort_unstable();
    let median = *periods.get(periods.len() / 2)?;
    (median > 0).then_some(median as f64 * 1e-9)
}

/// Index of the time nearest to `t` in the sorted `times`.
pub fn nearest(times: &[u64], t: u64) -> Option<usize> {
    let i = times.partition_point(|&s| s < t);
    [i.checked_sub(1), Some(i)]
        .into_iter()
        .flatten()
        .filter(|&j| j < times.len())
        .min_by_key(|&j| times[j].abs_diff(t))
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    /// A batch of one-joint samples at the given times [ms]: q = t, τ = −t, a truth record at every
    /// sample, active from 2 s to 7 s.
    fn batch(times: &[u64]) -> Decoded {
        let mut decoded = Decoded::default();
        for &t in times {
            decoded.states.push(t * MS, &[t as f64]);
            decoded.torques.push(t * MS + 200_000, &[-(t as f64)]);
            decoded.truths.times.push(t * MS);
            let active = (2000..7000).contains(&t);
            let contact = (6, Point3::origin(), None, t as f64);
            decoded
                .true_contacts
                .push(active.then_some(contact).into_iter().collect());
        }
        decoded
    }

    /// A paired sample: time [ms], q, τ, and when its true contact began [ms].
    type Paired = (u64, f64, f64, Option<u64>);

    /// Every paired sample of the batches, what was skipped, and the most joint states and torques held.
    fn pair_all(
        batches: impl Iterator<Item = Vec<u64>>,
    ) -> (Vec<Paired>, BTreeMap<String, usize>, usize) {
        let mut paired = PairedSamples::new(1, MS, None);
        let mut skipped = BTreeMap::new();
        let mut out = Vec::new();
        let mut held = 0;
        let mut take = |p: &mut PairedSamples<'_>| {
            let r = &mut p.ready;
            for i in 0..r.len() {
                let start = r.truths[i].as_ref().filter(|t| !t.contacts.is_empty());
                out.push((
                    r.times[i] / MS,
                    r.q(i)[0],
                    r.tau(i)[0],
                    start.map(|t| t.start / MS),
                ));
            }
            r.clear();
        };
        for times in batches {
            paired.push(batch(&times), &mut skipped);
            paired.advance(false, &mut skipped).unwrap();
            take(&mut paired);
            held = held.max(paired.states.times.len() + paired.torques.times.len());
        }
        paired.advance(true, &mut skipped).unwrap();
        take(&mut paired);
        (out, skipped, held)
    }

    #[test]
    fn samples_pair_in_time_order_within_the_reorder_window_holding_only_that_window() {
        // 10 s at 1 kHz in batches of 100 ms, every batch's samples reversed, and every other batch swapped
        // with the next (arriving 100 ms behind later ones).
        let mut batches: Vec<Vec<u64>> = (0..100)
            .map(|b| (100 * b..100 * (b + 1)).rev().collect())
            .collect();
        for pair in batches.chunks_mut(2) {
            pair.swap(0, 1);
        }
        let (out, skipped, held) = pair_all(batches.into_iter());
        assert!(skipped.is_empty(), "{skipped:?}");
        assert_eq!(out.len(), 10_000);
        for (i, &(t, q, tau, start)) in out.iter().enumerate() {
            let i = i as u64;
            // Each torque 0.2 ms after its joint state: paired with it, in time order.
            assert_eq!((t, q, tau), (i, i as f64, -(i as f64)));
            // The truth's run began at 2 s, whichever window the sample fell in.
            assert_eq!(
                start,
                (2000..7000).contains(&i).then_some(2000),
                "at {i} ms"
            );
        }
        // What is held: the reorder window (1 s) and a batch, not the log.
        assert!(held < 2 * 1300, "{held} samples held");
    }

    #[test]
    fn a_message_later_than_the_reorder_window_is_skipped_and_counted() {
        let mut batches: Vec<Vec<u64>> = (0..30)
            .map(|b| (100 * b..100 * (b + 1)).collect())
            .collect();
        // 50 ms of samples arrive 2 s after their time.
        let late: Vec<u64> = batches[5].drain(..50).collect();
        batches[25].extend(late);
        let (out, skipped, _) = pair_all(batches.into_iter());
        assert_eq!(out.len(), 3000 - 50);
        assert!(out.iter().all(|&(t, ..)| !(500..550).contains(&t)));
        // Each late sample: its joint state, its torque and its truth record.
        assert_eq!(
            skipped,
            BTreeMap::from([(
                "arrived more than 1 s of log time after later messages".to_string(),
                150
            )])
        );
    }

    #[test]
    fn nearest_finds_the_closest_time() {
        let times = [10, 20, 40];
        assert_eq!(nearest(&times, 24), Some(1));
        assert_eq!(nearest(&times, 31), Some(2));
        assert_eq!(nearest(&times, 0), Some(0));
        assert_eq!(nearest(&times, 99), Some(2));
        assert!(nearest(&[], 5).is_none());
    }
}
