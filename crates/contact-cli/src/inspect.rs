//! `contactid inspect` (what an MCAP file holds) and `contactid robot` (what a robot model holds).

use std::fmt::Write as _;
use std::path::Path;

use contact_core::ModelOptions;
use contact_logs::mcap_file::{McapFileError, Summary, for_each_record, summarize};
use contact_logs::mcap_source::McapBytes;
use contact_logs::robot_files::{load_robot, urdf_in};
use contact_logs::ros_messages;
use mcap::records::Record;
use serde_json::{Value, json};

use crate::error::Error;

/// The report of one file: its summary, then the error that cut the reading short, if any.
pub fn inspect(path: &Path) -> Result<String, Error> {
    let (size, bytes) = open(path)?;
    let (summary, error) = summarize(bytes);
    let mut out = report(path, size, &summary);
    match error {
        None => Ok(out),
        // Nothing was read: no summary to show.
        Some(e) if e.offset() == 0 => Err(damaged(path, e)),
        Some(e) => {
            let _ = writeln!(
                out,
                "(the summary covers the records before byte {})",
                e.offset()
            );
            print!("{out}");
            Err(damaged(path, e))
        }
    }
}

/// `inspect --json`: one JSON object per file, on one line — the summary, per channel its topic,
/// encodings, message count, log-time range and joint names, and the damage that cut the reading short
/// (`null` when the file was read whole); with `joint_states` every JointState message decoded, in file
/// order (`message` null where it does not decode). A damaged file is printed, then returned as the error.
pub fn inspect_json(path: &Path, joint_states: bool) -> Result<String, Error> {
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
            Err(damaged(path, e))
        }
    }
}

/// The file at `path`, its size and its bytes to read.
fn open(path: &Path) -> Result<(u64, McapBytes<'static>), Error> {
    let bytes = McapBytes::open(path).map_err(|source| contact_logs::Error::Read {
        path: path.to_path_buf(),
        source,
    })?;
    Ok((bytes.size(), bytes))
}

/// The damage `e` that cut the reading of `path` short, as the command's error.
fn damaged(path: &Path, source: McapFileError) -> Error {
    Error::Mcap {
        path: path.to_path_buf(),
        source,
    }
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

/// The report of a robot: `target` is a URDF, or a folder holding exactly one.
pub fn robot(target: &Path, options: &ModelOptions) -> Result<String, Error> {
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
        "\n| k | joint | limits [rad] | link | triangles | internal faces excluded | area [m²] | set patches |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|---|");
    for (i, (joint, link)) in model.joints().iter().zip(model.link_names()).enumerate() {
        let k = i + 1;
        let (faces, excluded, area, patches) = model.surface(k).map_or((0, 0, 0.0, 0), |s| {
            (
                s.face_count(),
                s.excluded_face_count(),
                s.total_area(),
                s.patch_count(),
            )
        });
        let _ = writeln!(
            out,
            "| {k} | {} | [{:.4}, {:.4}] | {link} | {faces} | {excluded} | {area:.4} | {patches} |",
            joint.name, joint.lower, joint.upper
        );
    }
    Ok(out)
}
