//! The samples of a batch of records decoded: `sensor_msgs/msg/JointState` (CDR or JSON) in the model's
//! joint order, taken by name, and `/contact/truth` records as `contactid simulate` writes them.

use std::collections::BTreeMap;

use mcap::records::Record;
use nalgebra::Point3;
use rayon::prelude::*;

use super::{Options, TorqueField, TorqueSource, skip};
use crate::paired_samples::{Decoded, TrueContact};
use crate::ros_messages::{self, JointField, JointStateView};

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

    /// Why the last message did not fit the model: the model's joints it does not name and the names it
    /// has (`None` when it names them all, and only a value was missing).
    fn mismatch(&self) -> Option<String> {
        self.index.is_none().then(|| {
            let missing: Vec<&str> = self
                .model
                .iter()
                .copied()
                .filter(|joint| !self.names.iter().any(|n| n == joint))
                .collect();
            format!(
                "the model's joints {} are not in the message, whose joints are [{}]",
                missing.join(", "),
                self.names.join(", ")
            )
        })
    }
}

/// Joint-state and torque messages decoded per rayon task.
const DECODE_TASK: usize = 2048;

/// The joint states, torques and truth records of a batch of records (channels recorded in `topics` as they
/// go by), decoded in parallel in the model's joint order and in file order.
pub(super) fn decode_batch(
    records: &[Record<'_>],
    options: &Options,
    joints: &[&str],
    topics: &mut BTreeMap<u16, (String, String)>,
) -> Vec<Decoded> {
    let mut samples: Vec<(usize, Sampled)> = Vec::new();
    for (i, record) in records.iter().enumerate() {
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
                } else if *topic == options.torque_topic
                    && options.torque_source == TorqueSource::Topic
                {
                    samples.push((i, Sampled::Torque));
                }
            }
            _ => {}
        }
    }
    let topics = &*topics;
    samples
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
                                decoded.true_contacts.push(contacts);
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
                        for field in [
                            JointField::Position,
                            JointField::Velocity,
                            JointField::Effort,
                        ] {
                            all = all.and_then(|ok| {
                                let order = &mut orders[0];
                                Ok(ok
                                    && decode_sample(
                                        encoding,
                                        data,
                                        field,
                                        order,
                                        &mut series.values,
                                    )?)
                            });
                        }
                        match all {
                            Ok(true) => series.times.push(header.log_time),
                            Ok(false) => {
                                series.values.truncate(start);
                                let why = format!(
                                    "a model joint without position, velocity and effort on {topic}"
                                );
                                skip(&mut decoded.skipped, why, 1)
                            }
                            Err(_) => {
                                series.values.truncate(start);
                                skip(&mut decoded.skipped, format!("undecodable on {topic}"), 1)
                            }
                        }
                        continue;
                    }
                    Sampled::State => (&mut decoded.states, &mut orders[0], JointField::Position),
                    Sampled::Torque => {
                        let field = options.torque_field.into();
                        (&mut decoded.torques, &mut orders[1], field)
                    }
                };
                match decode_sample(encoding, data, field, order, &mut series.values) {
                    Ok(true) => series.times.push(header.log_time),
                    Ok(false) => {
                        let why = match order.mismatch() {
                            Some(mismatch) => format!("on {topic}: {mismatch}"),
                            None => {
                                format!("a model joint without a value in a message on {topic}")
                            }
                        };
                        skip(&mut decoded.skipped, why, 1)
                    }
                    Err(_) => skip(&mut decoded.skipped, format!("undecodable on {topic}"), 1),
                }
            }
            decoded
        })
        .collect()
}

/// What a message of a batch holds, by its topic.
#[derive(Clone, Copy)]
enum Sampled {
    State,
    Torque,
    Truth,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joints_are_taken_by_name() {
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
}
