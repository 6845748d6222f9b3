//! The `metadata.yaml` of a rosbag2 bag (a folder holding it and the `.mcap` storage file), as `ros2 bag`
//! writes it (format version 5, storage `mcap`): the topics with their types and message counts, the start
//! time and duration, and the one storage file. `rosbags.rosbag2.Reader` and `ros2 bag info` read it.

use std::fmt::Write as _;

/// The `metadata.yaml` of a bag whose only storage file, `mcap_name`, was written with `summary`.
pub fn metadata_yaml(mcap_name: &str, summary: &mcap::Summary) -> String {
    let stats = summary.stats.clone().unwrap_or_default();
    let (start, duration) = match stats.message_count {
        0 => (0, 0),
        _ => (
            stats.message_start_time,
            stats.message_end_time - stats.message_start_time,
        ),
    };
    let mut channels: Vec<_> = summary.channels.values().collect();
    channels.sort_by_key(|c| c.id);
    let mut yaml =
        String::from("rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n");
    let _ = writeln!(yaml, "  duration:\n    nanoseconds: {duration}");
    let _ = writeln!(
        yaml,
        "  starting_time:\n    nanoseconds_since_epoch: {start}"
    );
    let _ = writeln!(yaml, "  message_count: {}", stats.message_count);
    yaml.push_str("  topics_with_message_count:\n");
    for c in channels {
        let kind = c.schema.as_ref().map_or("", |s| s.name.as_str());
        let _ = writeln!(
            yaml,
            "    - topic_metadata:\n        name: {}\n        type: {}\n        serialization_format: {}\n        offered_qos_profiles: \"\"\n      message_count: {}",
            quoted(&c.topic),
            quoted(kind),
            quoted(&c.message_encoding),
            stats
                .channel_message_counts
                .get(&c.id)
                .copied()
                .unwrap_or(0)
        );
    }
    yaml.push_str("  compression_format: \"\"\n  compression_mode: \"\"\n");
    let _ = writeln!(yaml, "  relative_file_paths:\n    - {}", quoted(mcap_name));
    let _ = writeln!(
        yaml,
        "  files:\n    - path: {}\n      starting_time:\n        nanoseconds_since_epoch: {start}\n      duration:\n        nanoseconds: {duration}\n      message_count: {}",
        quoted(mcap_name),
        stats.message_count
    );
    yaml
}

/// `s` as a YAML double-quoted scalar (JSON's string syntax is one).
fn quoted(s: &str) -> String {
    serde_json::to_string(s).unwrap_or_default()
}
