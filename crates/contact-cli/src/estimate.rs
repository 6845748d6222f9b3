//! `contactid estimate`: contact estimates over MCAP logs. Joint positions and external torques come as
//! `sensor_msgs/msg/JointState` (CDR or JSON) on two topics; each torque sample is paired with the joint-state
//! sample nearest in log time (within a tolerance), the joints taken by name in the model's order, and the
//! pairs estimated in time order with history (Hypothesis 8; it resets by itself when a contact ends). Out:
//! `/contact/estimate` (JSON with a JSON schema) in a new MCAP file, written as `.partial` and renamed when
//! complete; and a report of what was read, paired, estimated and skipped — with the accuracy against
//! `/contact/truth` when the log carries it (as `contactid simulate` writes it).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use contact_core::{Config, Estimator, Method, RobotModel};
use mcap::records::Record;
use nalgebra::{Point3, Vector3};

use crate::joint_state::{self, JointState};
use crate::mcap_file::{McapOutput, for_each_record};

pub struct Options {
    pub joint_topic: String,
    pub torque_topic: String,
    pub truth_topic: String,
    /// Largest log-time difference of a joint-state and a torque sample that are paired [ns].
    pub tolerance: u64,
    pub method: Method,
}

/// The JSON schema of `/contact/estimate` messages.
const ESTIMATE_SCHEMA: &str = r#"{"type":"object","title":"contactid estimate","properties":{"time":{"type":"number","description":"log time, s"},"kind":{"type":"string"},"link":{"type":["integer","null"]},"point":{"type":["array","null"],"items":{"type":"number"},"description":"world frame, m"},"force":{"type":["array","null"],"items":{"type":"number"},"description":"world frame, N"},"candidates":{"type":"integer"}},"required":["time","kind"]}"#;

/// What a run did, for the report.
#[derive(Debug, Default, PartialEq)]
pub struct Report {
    pub joint_states: usize,
    pub torques: usize,
    pub paired: usize,
    pub estimated: usize,
    /// Reason → count.
    pub skipped: BTreeMap<String, usize>,
    /// Selected-point errors [m] at samples whose truth is an active contact and whose estimate selected one.
    pub point_errors: Vec<f64>,
    /// Samples with an active true contact where nothing was selected.
    pub missed: usize,
}

struct Sample {
    time: u64,
    state: JointState,
}

struct Truth {
    point: Point3<f64>,
}

/// Estimates `input` into `output` with `model`.
pub fn run(
    model: &RobotModel,
    options: &Options,
    input: &Path,
    output: &Path,
) -> Result<Report, String> {
    let bytes = std::fs::read(input).map_err(|e| format!("{}: {e}", input.display()))?;
    let mut report = Report::default();
    let (mut states, mut torques, mut truths) = (Vec::new(), Vec::new(), BTreeMap::new());
    let mut topics: BTreeMap<u16, (String, String)> = BTreeMap::new();
    let read = for_each_record(&bytes, |record| match record {
        Record::Channel(c) => {
            topics
                .entry(c.id)
                .or_insert_with(|| (c.topic.clone(), c.message_encoding.clone()));
        }
        Record::Message { header, data } => {
            let Some((topic, encoding)) = topics.get(&header.channel_id) else {
                return;
            };
            let time = header.log_time;
            if *topic == options.truth_topic {
                if let Some(t) = truth_point(data) {
                    truths.insert(time, t);
                }
                return;
            }
            let target = if *topic == options.joint_topic {
                &mut states
            } else if *topic == options.torque_topic {
                &mut torques
            } else {
                return;
            };
            match joint_state::decode(encoding, data) {
                Ok(state) => target.push(Sample { time, state }),
                Err(_) => {
                    *report
                        .skipped
                        .entry(format!("undecodable on {topic}"))
                        .or_default() += 1
                }
            }
        }
        _ => {}
    });
    // After damage, what was read before it is still estimated; the error is returned at the end.
    report.joint_states = states.len();
    report.torques = torques.len();
    if let (Err(e), true) = (&read, states.is_empty() || torques.is_empty()) {
        return Err(format!(
            "{}: {e}; no joint states and torques before it",
            input.display()
        ));
    }
    if states.is_empty() || torques.is_empty() {
        return Err(format!(
            "{}: no usable channels: {} joint states on {}, {} torque samples on {}",
            input.display(),
            states.len(),
            options.joint_topic,
            torques.len(),
            options.torque_topic
        ));
    }
    states.sort_by_key(|s| s.time);
    torques.sort_by_key(|s| s.time);

    let names: Vec<&str> = model.joints().iter().map(|j| j.name.as_str()).collect();
    let config = Config {
        method: options.method,
        ..Config::default()
    };
    let mut estimator = Estimator::new(model, config).map_err(|e| e.to_string())?;
    let mut out = McapOutput::create(output)?;
    let schema = out.schema(
        "contactid.Estimate",
        "jsonschema",
        ESTIMATE_SCHEMA.as_bytes(),
    )?;
    let channel = out.channel(schema, "/contact/estimate", "json")?;
    for (sequence, torque) in torques.iter().enumerate() {
        let Some(state) = nearest(&states, torque.time)
            .filter(|s| s.time.abs_diff(torque.time) <= options.tolerance)
        else {
            skip(&mut report, "no joint state within the pairing tolerance");
            continue;
        };
        report.paired += 1;
        let (Some(q), Some(tau)) = (
            by_name(&names, &state.state.name, &state.state.position),
            by_name(&names, &torque.state.name, &torque.state.effort),
        ) else {
            skip(&mut report, "a model joint missing from the message");
            continue;
        };
        let estimate = match estimator.estimate(&q, &tau) {
            Ok(e) => e,
            Err(e) => {
                skip(&mut report, &format!("rejected by the estimator: {e}"));
                continue;
            }
        };
        report.estimated += 1;
        let selected = estimate.selected();
        if let Some(truth) = truths.get(&torque.time) {
            match selected {
                Some(c) => report.point_errors.push((c.point - truth.point).norm()),
                None => report.missed += 1,
            }
        }
        let json = estimate_json(
            torque.time,
            estimate.kind().as_str(),
            selected,
            estimate.candidates().len() + estimate.segments().len() + estimate.faces().len(),
        );
        out.write(channel, sequence as u32, torque.time, json.as_bytes())?;
    }
    out.finish()?;
    match read {
        Ok(()) => Ok(report),
        Err(e) => Err(format!(
            "{}: {e} — the {} estimates made from the records before it are in {}",
            input.display(),
            report.estimated,
            output.display()
        )),
    }
}

fn skip(report: &mut Report, why: &str) {
    *report.skipped.entry(why.to_string()).or_default() += 1;
}

/// The sample nearest in time to `t` (`samples` sorted by time).
fn nearest(samples: &[Sample], t: u64) -> Option<&Sample> {
    let i = samples.partition_point(|s| s.time < t);
    [i.checked_sub(1), Some(i)]
        .into_iter()
        .flatten()
        .filter_map(|j| samples.get(j))
        .min_by_key(|s| s.time.abs_diff(t))
}

/// `values` reordered to the model's joints by name, if every joint is there with a value.
fn by_name(model_joints: &[&str], names: &[String], values: &[f64]) -> Option<Vec<f64>> {
    model_joints
        .iter()
        .map(|joint| {
            let i = names.iter().position(|n| n == joint)?;
            values.get(i).copied()
        })
        .collect()
}

/// The true contact point of an active `/contact/truth` record.
fn truth_point(data: &[u8]) -> Option<Truth> {
    let v: serde_json::Value = serde_json::from_slice(data).ok()?;
    if !v["active"].as_bool()? {
        return None;
    }
    let p = v["point"].as_array()?;
    let x = |i: usize| p.get(i)?.as_f64();
    Some(Truth {
        point: Point3::new(x(0)?, x(1)?, x(2)?),
    })
}

fn estimate_json(
    time: u64,
    kind: &str,
    selected: Option<&contact_core::Candidate>,
    candidates: usize,
) -> String {
    let t = time as f64 * 1e-9;
    match selected {
        None => format!(
            r#"{{"time":{t},"kind":"{kind}","link":null,"point":null,"force":null,"candidates":{candidates}}}"#
        ),
        Some(c) => {
            let (p, f): (Point3<f64>, Vector3<f64>) = (c.point, c.force);
            format!(
                r#"{{"time":{t},"kind":"{kind}","link":{},"point":[{},{},{}],"force":[{},{},{}],"candidates":{candidates}}}"#,
                c.link, p.x, p.y, p.z, f.x, f.y, f.z
            )
        }
    }
}

/// The report as text: counts, skips with their reasons, and the accuracy against the truth if any.
pub fn describe(report: &Report) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "read {} joint states and {} torque samples; paired {}; estimated {}",
        report.joint_states, report.torques, report.paired, report.estimated
    );
    for (why, count) in &report.skipped {
        let _ = writeln!(out, "skipped {count}: {why}");
    }
    if !report.point_errors.is_empty() || report.missed > 0 {
        let mut e = report.point_errors.clone();
        e.sort_by(f64::total_cmp);
        let at = |p: f64| {
            e.get(((e.len().max(1) - 1) as f64 * p).round() as usize)
                .copied()
                .unwrap_or(f64::NAN)
        };
        let _ = writeln!(
            out,
            "against the truth: {} samples in contact, selected point error median {:.1} mm, p90 {:.1} mm, mean {:.1} mm; nothing selected in {}",
            e.len() + report.missed,
            1e3 * at(0.5),
            1e3 * at(0.9),
            1e3 * e.iter().sum::<f64>() / e.len().max(1) as f64,
            report.missed
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mcap_file::summarize;
    use crate::simulate::{self, Scenario};
    use crate::test_support::{iiwa_2k, scratch};

    fn options() -> Options {
        Options {
            joint_topic: "/joint_states".into(),
            torque_topic: "/external_torque".into(),
            truth_topic: "/contact/truth".into(),
            tolerance: 1_000_000,
            method: Method::Enhanced,
        }
    }

    #[test]
    fn a_simulated_contact_is_tracked_through_the_log_and_damage_keeps_what_came_before() {
        let model = iiwa_2k();
        let dir = scratch("estimate");
        let (log, out) = (dir.join("track.mcap"), dir.join("estimates.mcap"));
        let sim = simulate::Options {
            scenario: Scenario::Track,
            duration: 2.0,
            rate: 500.0,
            seed: 4,
        };
        simulate::run(&model, &sim, &log).unwrap();
        let report = run(&model, &options(), &log, &out).unwrap();
        assert_eq!((report.joint_states, report.torques), (1000, 1000));
        assert_eq!((report.paired, report.estimated), (1000, 1000));
        assert!(report.skipped.is_empty(), "{report:?}");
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
        let (written, error) = summarize(&std::fs::read(&out).unwrap());
        assert!(error.is_none());
        assert_eq!(written.messages, 1000);
        assert!(describe(&report).contains("paired 1000; estimated 1000"));

        // A log cut in half: the estimates of what was read are written, and the error names the offset.
        let bytes = std::fs::read(&log).unwrap();
        let cut = dir.join("cut.mcap");
        std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
        let error = run(&model, &options(), &cut, &out).unwrap_err();
        assert!(
            error.contains("truncated at byte") || error.contains("corrupt record at byte"),
            "{error}"
        );
        let (partial, _) = summarize(&std::fs::read(&out).unwrap());
        assert!(
            partial.messages > 0 && partial.messages < 1000,
            "{}",
            partial.messages
        );

        // Other topics: nothing to estimate is an error, not an empty output.
        let other = Options {
            torque_topic: "/nothing".into(),
            ..options()
        };
        assert!(
            run(&model, &other, &log, &dir.join("none.mcap"))
                .unwrap_err()
                .contains("no usable channels")
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn samples_pair_by_nearest_time_and_joints_by_name() {
        let sample = |time: u64| Sample {
            time,
            state: JointState::default(),
        };
        let states = [sample(10), sample(20), sample(40)];
        assert_eq!(nearest(&states, 24).map(|s| s.time), Some(20));
        assert_eq!(nearest(&states, 31).map(|s| s.time), Some(40));
        assert_eq!(nearest(&states, 0).map(|s| s.time), Some(10));
        assert_eq!(nearest(&states, 99).map(|s| s.time), Some(40));
        assert!(nearest(&[], 5).is_none());
        let names = ["b".to_string(), "a".to_string()];
        assert_eq!(
            by_name(&["a", "b"], &names, &[2.0, 1.0]),
            Some(vec![1.0, 2.0])
        );
        assert_eq!(by_name(&["a", "c"], &names, &[2.0, 1.0]), None);
        assert_eq!(by_name(&["a", "b"], &names, &[2.0]), None);
    }
}
