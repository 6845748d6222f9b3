//! ROS 2 `sensor_msgs/msg/JointState` messages as MCAP logs carry them: CDR-encoded (schema encoding
//! `ros2msg`, message encoding `cdr`) or JSON-encoded with the same field names.
//!
//! A CDR payload starts with a 4-byte encapsulation header (representation id 0x0001 little-endian,
//! 0x0000 big-endian; then two option bytes), after which every primitive is aligned to its own size
//! relative to the end of that header — what `cdr-encoding` implements.

use byteorder::{BigEndian, LittleEndian};
use serde::{Deserialize, Serialize};

/// The schema name ROS 2 logs record for joint states.
pub const SCHEMA: &str = "sensor_msgs/msg/JointState";

/// The `ros2msg` schema text of [`SCHEMA`] with its dependencies, as ROS 2 recorders write it.
pub const SCHEMA_TEXT: &str = "std_msgs/Header header\n\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n\
================================================================================\nMSG: std_msgs/Header\n\
builtin_interfaces/Time stamp\nstring frame_id\n\
================================================================================\nMSG: builtin_interfaces/Time\n\
int32 sec\nuint32 nanosec\n";

#[derive(Clone, Debug, Default, Deserialize, PartialEq, Serialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

#[derive(Clone, Debug, Default, Deserialize, PartialEq, Serialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

/// One joint-state sample: names and, per joint, position [rad], velocity [rad/s] and effort [N·m] (the
/// arrays may be empty when a driver does not publish them).
#[derive(Clone, Debug, Default, Deserialize, PartialEq, Serialize)]
pub struct JointState {
    pub header: Header,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub effort: Vec<f64>,
}

#[derive(Debug, thiserror::Error)]
pub enum DecodeError {
    #[error("{0}-byte CDR payload: shorter than its 4-byte encapsulation header")]
    NoEncapsulation(usize),
    #[error(
        "CDR encapsulation {0:#06x}: only plain CDR (0x0000 big-endian, 0x0001 little-endian) is read"
    )]
    Representation(u16),
    #[error("CDR: {0}")]
    Cdr(String),
    #[error("JSON: {0}")]
    Json(#[from] serde_json::Error),
    #[error("message encoding '{0}': expected cdr or json")]
    Encoding(String),
}

impl Time {
    /// The time `t` [ns] as ROS 2 stores it.
    pub fn from_nanos(t: u64) -> Self {
        Self {
            sec: (t / 1_000_000_000) as i32,
            nanosec: (t % 1_000_000_000) as u32,
        }
    }
}

/// Encodes `state` as little-endian CDR with its encapsulation header.
pub fn encode_cdr(state: &JointState) -> Vec<u8> {
    let mut out = vec![0x00, 0x01, 0x00, 0x00];
    // Writing into a Vec cannot fail, and every field of a JointState has a CDR form.
    if let Ok(body) = cdr_encoding::to_vec::<JointState, LittleEndian>(state) {
        out.extend_from_slice(&body);
    }
    out
}

/// Decodes one message of `message_encoding` ("cdr" or "json").
pub fn decode(message_encoding: &str, data: &[u8]) -> Result<JointState, DecodeError> {
    match message_encoding {
        "cdr" => decode_cdr(data),
        "json" => Ok(serde_json::from_slice(data)?),
        other => Err(DecodeError::Encoding(other.to_string())),
    }
}

fn decode_cdr(data: &[u8]) -> Result<JointState, DecodeError> {
    let (header, payload) = data
        .split_first_chunk::<4>()
        .ok_or(DecodeError::NoEncapsulation(data.len()))?;
    let cdr = |e: cdr_encoding::Error| DecodeError::Cdr(e.to_string());
    match u16::from_be_bytes([header[0], header[1]]) {
        0x0001 => cdr_encoding::from_bytes::<JointState, LittleEndian>(payload)
            .map(|(state, _)| state)
            .map_err(cdr),
        0x0000 => cdr_encoding::from_bytes::<JointState, BigEndian>(payload)
            .map(|(state, _)| state)
            .map_err(cdr),
        other => Err(DecodeError::Representation(other)),
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A little-endian CDR JointState written field by field, with the alignment padding ROS 2 emits.
    pub fn cdr_message(state: &JointState) -> Vec<u8> {
        let mut out = vec![0x00, 0x01, 0x00, 0x00];
        let align = |out: &mut Vec<u8>, n: usize| {
            while !(out.len() - 4).is_multiple_of(n) {
                out.push(0);
            }
        };
        let string = |out: &mut Vec<u8>, s: &str| {
            align(out, 4);
            out.extend_from_slice(&(s.len() as u32 + 1).to_le_bytes());
            out.extend_from_slice(s.as_bytes());
            out.push(0);
        };
        out.extend_from_slice(&state.header.stamp.sec.to_le_bytes());
        out.extend_from_slice(&state.header.stamp.nanosec.to_le_bytes());
        string(&mut out, &state.header.frame_id);
        align(&mut out, 4);
        out.extend_from_slice(&(state.name.len() as u32).to_le_bytes());
        for n in &state.name {
            string(&mut out, n);
        }
        for values in [&state.position, &state.velocity, &state.effort] {
            align(&mut out, 4);
            out.extend_from_slice(&(values.len() as u32).to_le_bytes());
            for v in values {
                align(&mut out, 8);
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
        out
    }

    pub fn sample() -> JointState {
        JointState {
            header: Header {
                stamp: Time {
                    sec: 17,
                    nanosec: 250_000_000,
                },
                frame_id: "base".into(),
            },
            name: (1..=7).map(|i| format!("iiwa_joint_{i}")).collect(),
            position: vec![0.1, 0.5, 0.0, -1.2, 0.3, 0.8, 0.0],
            velocity: vec![],
            effort: vec![1.5, -2.0, 0.25, 3.0, 0.0, 0.125, -0.5],
        }
    }

    #[test]
    fn cdr_and_json_decode_to_the_same_state() {
        let state = sample();
        assert_eq!(decode("cdr", &cdr_message(&state)).unwrap(), state);
        let json = r#"{"header":{"stamp":{"sec":17,"nanosec":250000000},"frame_id":"base"},
            "name":["iiwa_joint_1","iiwa_joint_2","iiwa_joint_3","iiwa_joint_4","iiwa_joint_5","iiwa_joint_6","iiwa_joint_7"],
            "position":[0.1,0.5,0.0,-1.2,0.3,0.8,0.0],"velocity":[],"effort":[1.5,-2.0,0.25,3.0,0.0,0.125,-0.5]}"#;
        assert_eq!(decode("json", json.as_bytes()).unwrap(), state);
    }

    #[test]
    fn encoding_writes_what_ros_2_writes() {
        let state = sample();
        assert_eq!(encode_cdr(&state), cdr_message(&state));
    }

    #[test]
    fn damaged_messages_are_errors() {
        let whole = cdr_message(&sample());
        for cut in 0..whole.len() {
            assert!(
                decode("cdr", &whole[..cut]).is_err(),
                "cut at {cut} decoded"
            );
        }
        let mut other = whole.clone();
        other[1] = 0x07;
        assert!(matches!(
            decode("cdr", &other),
            Err(DecodeError::Representation(7))
        ));
        assert!(matches!(
            decode("protobuf", &whole),
            Err(DecodeError::Encoding(_))
        ));
        assert!(decode("json", b"{\"name\": 3}").is_err());
    }
}
