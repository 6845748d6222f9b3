//! `contactid inspect` (what an MCAP file holds) and `contactid robot` (what a robot model holds).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use contact_core::{ModelOptions, RobotModel, presets};

use mcap::records::Record;
use serde_json::{Value, json};

use crate::mcap_file::{Summary, for_each_record, summarize};
use crate::mcap_source::McapBytes;
use crate::ros_messages;

/// The report of one file: its summary, then the error that cut the reading short, if any.
pub fn inspect(path: &Path) -> Result<String, String> {
    let (size, bytes) = open(path)?;
    let (summary, error) = summarize(bytes);
    let mut out = report(path, size, &summary);
    match error {
        None => Ok(out),
        // Nothing was read: no summary to show.
        Some(e) if e.offset() == 0 => Err(format!("{}: {e}", path.display())),
        Some(e) => {
            let _ = writeln!(
                out,
                "(the summary covers the records before byte {})",
                e.offset()
            );
            print!("{out}");
            Err(format!("{}: {e}", path.display()))
        }
    }
}

/// `inspect --json`: one JSON object per file, on one line — the summary, per channel its topic,
/// encodings, message count, log-time range and joint names, and the damage that cut the reading short
/// (`null` when the file was read whole); with `joint_states` every JointState message decoded, in file
/// order (`message` null where it does not decode). A damaged file is printed, then returned as the error.
pub fn inspect_json(path: &Path, joint_states: bool) -> Result<String, String> {
    let (size, bytes) = open(path)?;
    let (s, error) = summarize(bytes);
    let channels: Vec<Value> = s
        .channels
        .iter()
        .map(|(id, c)| {
            json!({
                "id": id,
                "topic": c.topic,
                "message_encoding": c.message_encoding,
                "schema": c.schema.as_ref().map(|(name, _)| name),
                "schema_encoding": c.schema.as_ref().map(|(_, encoding)| encoding),
                "messages": c.messages,
                "log_time_range": c.time_range.map(|(a, b)| [a, b]),
                "joints": c.joints,
                "undecodable": c.undecodable,
            })
        })
        .collect();
    let mut report = json!({
        "file": path.display().to_string(),
        "bytes": size,
        "messages": s.messages,
        "schemas": s.schemas,
        "attachments": s.attachments,
        "metadata": s.metadata,
        "orphan_messages": s.orphan_messages,
        "log_time_range": s.time_range.map(|(a, b)| [a, b]),
        "channels": channels,
        "damage": error.as_ref().map(|e| json!({"offset": e.offset(), "error": e.to_string()})),
    });
    if joint_states {
        report["joint_states"] = Value::Array(decoded_joint_states(open(path)?.1, &s));
    }
    let line = format!("{report}\n");
    match error {
        None => Ok(line),
        Some(e) => {
            print!("{line}");
            Err(format!("{}: {e}", path.display()))
        }
    }
}

/// The file at `path`, its size and its bytes to read.
fn open(path: &Path) -> Result<(u64, McapBytes<'static>), String> {
    let bytes = McapBytes::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok((bytes.len(), bytes))
}

/// Every message of the JointState channels of `s`, decoded.
fn decoded_joint_states(bytes: McapBytes<'_>, s: &Summary) -> Vec<Value> {
    let mut out = Vec::new();
    let _ = for_each_record(bytes, |record| {
        if let Record::Message { header, data } = record
            && let Some(channel) = s.channels.get(&header.channel_id)
            && channel
                .schema
                .as_ref()
                .is_some_and(|(name, _)| name == ros_messages::JOINT_STATE)
        {
            let message = ros_messages::decode(&channel.message_encoding, data).ok();
            out.push(json!({
                "channel": header.channel_id,
                "log_time": header.log_time,
                "message": message,
            }));
        }
    });
    out
}

fn report(path: &Path, size: u64, s: &Summary) -> String {
    let mut out = String::new();
    let span = s.time_range.map_or("no messages".to_string(), |(a, b)| {
        format!("log time {a} … {b} ns ({:.3} s)", (b - a) as f64 * 1e-9)
    });
    let _ = writeln!(
        out,
        "{}: {size} bytes, {} messages on {} channels, {} schemas, {} attachments, {} metadata; {span}",
        path.display(),
        s.messages,
        s.channels.len(),
        s.schemas,
        s.attachments,
        s.metadata,
    );
    if !s.channels.is_empty() {
        let _ = writeln!(
            out,
            "\n| channel | topic | message encoding | schema (encoding) | messages |"
        );
        let _ = writeln!(out, "|---|---|---|---|---|");
        for (id, c) in &s.channels {
            let schema = c
                .schema
                .as_ref()
                .map_or("—".to_string(), |(name, encoding)| {
                    format!("{name} ({encoding})")
                });
            let _ = writeln!(
                out,
                "| {id} | {} | {} | {schema} | {} |",
                c.topic, c.message_encoding, c.messages
            );
        }
    }
    for (id, c) in &s.channels {
        if let Some(joints) = &c.joints {
            let _ = writeln!(
                out,
                "channel {id} ({}): joints {}",
                c.topic,
                joints.join(", ")
            );
        }
        if c.undecodable > 0 {
            let _ = writeln!(
                out,
                "channel {id} ({}): {} of {} messages are not decodable joint states",
                c.topic, c.undecodable, c.messages
            );
        }
    }
    if s.orphan_messages > 0 {
        let _ = writeln!(out, "{} messages on undeclared channels", s.orphan_messages);
    }
    out
}

/// The robot at `target` (a URDF, or a folder holding exactly one), or the bundled full-resolution iiwa 14,
/// read with `options` (`--package-path`, `--tip-link`).
pub fn load_robot(target: Option<&Path>, options: &ModelOptions) -> Result<RobotModel, String> {
    let urdf = match target {
        Some(target) => urdf_in(target)?,
        None => contact_core::assets::iiwa14_urdf(),
    };
    RobotModel::from_urdf(&urdf, options).map_err(|e| format!("{}: {e}", urdf.display()))
}

/// The noise σ \[N·m\] of `model`'s joint torque sensors from `--torque-sigma`: one value for every joint,
/// or one per joint; without it, the iiwa's Table 4.8 for the iiwa
/// ([`presets::iiwa::torque_sigma_for`]).
pub fn torque_sigma(model: &RobotModel, given: &[f64]) -> Result<Vec<f64>, String> {
    let n = model.n_joints();
    let sigma = match given {
        [] => match presets::iiwa::torque_sigma_for(model) {
            Some(iiwa) => iiwa,
            None => {
                return Err(format!(
                    "--torque-sigma is required for a robot with {n} joints other than the iiwa ('{}'): \
                     one value [N·m] for every joint, or {n} comma-separated (the default is the iiwa's \
                     Table 4.8)",
                    model.name()
                ));
            }
        },
        [one] => vec![*one; n],
        values if values.len() == n => values.to_vec(),
        values => {
            return Err(format!(
                "--torque-sigma has {} values: give one for every joint, or one per joint ({n})",
                values.len()
            ));
        }
    };
    match sigma.iter().position(|s| !(s.is_finite() && *s > 0.0)) {
        Some(j) => Err(format!(
            "--torque-sigma for joint {} ({}) is {}: each σ must be finite and > 0",
            j + 1,
            model.joints()[j].name,
            sigma[j]
        )),
        None => Ok(sigma),
    }
}

/// `model` with the body inertias of the URDF fragment at `path` (see [`RobotModel::override_inertias`]).
pub fn with_inertias(mut model: RobotModel, path: Option<&Path>) -> Result<RobotModel, String> {
    if let Some(path) = path {
        let xml = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        model
            .override_inertias(&xml)
            .map_err(|e| format!("{}: {e}", path.display()))?;
    }
    Ok(model)
}

/// The report of a robot: `target` is a URDF, or a folder holding exactly one.
pub fn robot(target: &Path, options: &ModelOptions) -> Result<String, String> {
    let urdf = urdf_in(target)?;
    let model = load_robot(Some(&urdf), options)?;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{} ({}): {} moving joints from {} to {}",
        model.name(),
        urdf.display(),
        model.n_joints(),
        model.base_link(),
        model.tip_link()
    );
    let _ = writeln!(
        out,
        "\n| k | joint | limits [rad] | link | triangles | internal faces excluded | area [m²] |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|");
    for (i, (joint, link)) in model.joints().iter().zip(model.link_names()).enumerate() {
        let k = i + 1;
        let (faces, excluded, area) = model.surface(k).map_or((0, 0, 0.0), |s| {
            (s.face_count(), s.excluded_face_count(), s.total_area())
        });
        let _ = writeln!(
            out,
            "| {k} | {} | [{:.4}, {:.4}] | {link} | {faces} | {excluded} | {area:.4} |",
            joint.name, joint.lower, joint.upper
        );
    }
    Ok(out)
}

fn urdf_in(target: &Path) -> Result<PathBuf, String> {
    if !target.is_dir() {
        return Ok(target.to_path_buf());
    }
    let mut urdfs: Vec<PathBuf> = std::fs::read_dir(target)
        .map_err(|e| format!("{}: {e}", target.display()))?
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "urdf"))
        .collect();
    urdfs.sort();
    match urdfs.as_slice() {
        [one] => Ok(one.clone()),
        [] => Err(format!(
            "{}: no .urdf file in this folder",
            target.display()
        )),
        many => Err(format!(
            "{}: {} URDFs here, name one: {}",
            target.display(),
            many.len(),
            many.iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{iiwa_2k, scratch};

    #[test]
    fn inertias_come_from_a_urdf_fragment_file() {
        let dir = scratch("inertias");
        let file = dir.join("identified.urdf");
        std::fs::write(
            &file,
            r#"<robot name="identified"><link name="iiwa_link_6"><inertial><mass value="2.5"/>
            <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link></robot>"#,
        )
        .unwrap();
        let model = with_inertias(iiwa_2k(), Some(&file)).unwrap();
        assert_eq!(model.inertia(6).unwrap().mass, 2.5);
        assert_eq!(
            with_inertias(iiwa_2k(), None)
                .unwrap()
                .inertia(6)
                .unwrap()
                .mass,
            1.8
        );
        let missing = with_inertias(iiwa_2k(), Some(&dir.join("none.urdf"))).unwrap_err();
        assert!(missing.contains("none.urdf"), "{missing}");
        std::fs::write(&file, "<robot").unwrap();
        assert!(with_inertias(iiwa_2k(), Some(&file)).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
