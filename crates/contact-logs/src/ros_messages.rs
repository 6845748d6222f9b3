//! The ROS 2 messages of the logs: `sensor_msgs/msg/JointState` read as MCAP logs carry it — CDR-encoded
//! (schema encoding `ros2msg`, message encoding `cdr`) or JSON-encoded with the same field names — and
//! `geometry_msgs/msg/WrenchStamped` written in CDR.
//!
//! A CDR payload starts with a 4-byte encapsulation header (representation id 0x0001 little-endian,
//! 0x0000 big-endian; then two option bytes), after which every primitive is aligned to its own size
//! relative to the end of that header — what `cdr-encoding` implements.

use byteorder::{BigEndian, LittleEndian};
use serde::{Deserialize, Serialize};

/// The schema name ROS 2 logs record for joint states.
pub const JOINT_STATE: &str = "sensor_msgs/msg/JointState";

/// The `ros2msg` schema text of [`JOINT_STATE`] with its dependencies, as ROS 2 recorders write it.
pub const JOINT_STATE_TEXT: &str = "std_msgs/Header header\n\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n\
================================================================================\nMSG: std_msgs/Header\n\
builtin_interfaces/Time stamp\nstring frame_id\n\
================================================================================\nMSG: builtin_interfaces/Time\n\
int32 sec\nuint32 nanosec\n";

/// The schema name of contact wrenches.
pub const WRENCH_STAMPED: &str = "geometry_msgs/msg/WrenchStamped";

/// The `ros2msg` schema text of [`WRENCH_STAMPED`] with its dependencies.
pub const WRENCH_STAMPED_TEXT: &str = "std_msgs/Header header\ngeometry_msgs/Wrench wrench\n\
================================================================================\nMSG: std_msgs/Header\n\
builtin_interfaces/Time stamp\nstring frame_id\n\
================================================================================\nMSG: builtin_interfaces/Time\n\
int32 sec\nuint32 nanosec\n\
================================================================================\nMSG: geometry_msgs/Wrench\n\
geometry_msgs/Vector3 force\ngeometry_msgs/Vector3 torque\n\
================================================================================\nMSG: geometry_msgs/Vector3\n\
float64 x\nfloat64 y\nfloat64 z\n";

/// The schema name of text messages: the JSON estimates in a rosbag2 bag.
pub const STRING: &str = "std_msgs/msg/String";

/// The `ros2msg` schema text of [`STRING`].
pub const STRING_TEXT: &str = "string data\n";

/// `json` (UTF-8 text) as a `std_msgs/msg/String` in CDR.
pub fn string_cdr(json: &[u8]) -> Vec<u8> {
    #[derive(Serialize)]
    struct Text<'a> {
        data: std::borrow::Cow<'a, str>,
    }
    encode_cdr(&Text {
        data: String::from_utf8_lossy(json),
    })
}

/// The schema name of the transforms on `/tf`.
pub const TF_MESSAGE: &str = "tf2_msgs/msg/TFMessage";

/// The `ros2msg` schema text of [`TF_MESSAGE`] with its dependencies.
pub const TF_MESSAGE_TEXT: &str = "geometry_msgs/TransformStamped[] transforms\n\
================================================================================\nMSG: geometry_msgs/TransformStamped\n\
std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n\
================================================================================\nMSG: std_msgs/Header\n\
builtin_interfaces/Time stamp\nstring frame_id\n\
================================================================================\nMSG: builtin_interfaces/Time\n\
int32 sec\nuint32 nanosec\n\
================================================================================\nMSG: geometry_msgs/Transform\n\
geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n\
================================================================================\nMSG: geometry_msgs/Vector3\n\
float64 x\nfloat64 y\nfloat64 z\n\
================================================================================\nMSG: geometry_msgs/Quaternion\n\
float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n";

/// `builtin_interfaces/msg/Time`: a time since the epoch.
#[derive(Clone, Debug, Default, Deserialize, PartialEq, Serialize)]
pub struct Time {
    /// Whole seconds \[s\].
    pub sec: i32,
    /// Nanoseconds past `sec`, below 10⁹ \[ns\].
    pub nanosec: u32,
}

/// `std_msgs/msg/Header`: when a message's data was taken, and in which frame.
#[derive(Clone, Debug, Default, Deserialize, PartialEq, Serialize)]
pub struct Header {
    /// The time of the data.
    pub stamp: Time,
    /// The frame the data is expressed in (empty for joint states).
    pub frame_id: String,
}

/// One joint-state sample: names and, per joint, position [rad], velocity [rad/s] and effort [N·m] (the
/// arrays may be empty when a driver does not publish them).
#[derive(Clone, Debug, Default, Deserialize, PartialEq, Serialize)]
pub struct JointState {
    /// The time of the sample.
    pub header: Header,
    /// The joints' names, in the order of the arrays.
    pub name: Vec<String>,
    /// Joint positions \[rad\] (empty: not published).
    pub position: Vec<f64>,
    /// Joint velocities \[rad/s\] (empty: not published).
    pub velocity: Vec<f64>,
    /// Joint efforts \[N·m\]: the measured torques, or τ_ext on a torque topic (empty: not published).
    pub effort: Vec<f64>,
}

/// `geometry_msgs/msg/Vector3`: a vector in the message's frame (its unit set by its use).
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Serialize)]
pub struct Vector3 {
    /// The x component.
    pub x: f64,
    /// The y component.
    pub y: f64,
    /// The z component.
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`: a rotation, as the unit quaternion x i + y j + z k + w.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Serialize)]
pub struct Quaternion {
    /// The i component.
    pub x: f64,
    /// The j component.
    pub y: f64,
    /// The k component.
    pub z: f64,
    /// The real part.
    pub w: f64,
}

/// `geometry_msgs/msg/Transform`: a child frame's pose in its parent frame.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Serialize)]
pub struct Transform {
    /// The child frame's origin in the parent frame \[m\].
    pub translation: Vector3,
    /// The child frame's orientation in the parent frame.
    pub rotation: Quaternion,
}

/// `geometry_msgs/msg/TransformStamped`: one frame of `/tf`, the parent being `header.frame_id`.
#[derive(Clone, Debug, Default, Deserialize, PartialEq, Serialize)]
pub struct TransformStamped {
    /// The time, and the parent frame.
    pub header: Header,
    /// The frame placed.
    pub child_frame_id: String,
    /// Its pose in the parent frame.
    pub transform: Transform,
}

/// `tf2_msgs/msg/TFMessage`: the frames of one `/tf` message.
#[derive(Clone, Debug, Default, Deserialize, PartialEq, Serialize)]
pub struct TfMessage {
    /// The frames, each in its parent.
    pub transforms: Vec<TransformStamped>,
}

/// `geometry_msgs/msg/Wrench`: a force and a moment in the message's frame.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Serialize)]
pub struct Wrench {
    /// The force \[N\].
    pub force: Vector3,
    /// The moment about the frame's origin \[N·m\].
    pub torque: Vector3,
}

/// `geometry_msgs/msg/WrenchStamped`: a wrench with its time and frame.
#[derive(Clone, Debug, Default, Deserialize, PartialEq, Serialize)]
pub struct WrenchStamped {
    /// The time, and the frame the wrench is expressed in.
    pub header: Header,
    /// The force and the moment about the frame's origin.
    pub wrench: Wrench,
}

impl From<nalgebra::Vector3<f64>> for Vector3 {
    fn from(v: nalgebra::Vector3<f64>) -> Self {
        Self {
            x: v.x,
            y: v.y,
            z: v.z,
        }
    }
}

/// Why a message is not a `JointState`.
#[derive(Debug, thiserror::Error)]
pub enum DecodeError {
    /// A CDR payload of this many bytes: too short for its encapsulation header.
    #[error("{0}-byte CDR payload: shorter than its 4-byte encapsulation header")]
    NoEncapsulation(usize),
    /// A CDR encapsulation other than plain CDR.
    #[error(
        "CDR encapsulation {0:#06x}: only plain CDR (0x0000 big-endian, 0x0001 little-endian) is read"
    )]
    Representation(u16),
    /// The CDR decoder's error.
    #[error("CDR: {0}")]
    Cdr(#[from] cdr_encoding::Error),
    /// The CDR payload ends inside this field.
    #[error("CDR: the payload ends inside {0}")]
    Truncated(&'static str),
    /// The JSON decoder's error.
    #[error("JSON: {0}")]
    Json(#[from] serde_json::Error),
    /// A message encoding other than CDR and JSON.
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

/// Encodes `message` as little-endian CDR with its encapsulation header.
pub fn encode_cdr<T: Serialize>(message: &T) -> Vec<u8> {
    let mut out = vec![0x00, 0x01, 0x00, 0x00];
    // Writing into a Vec cannot fail, and every field of these messages has a CDR form.
    if let Ok(body) = cdr_encoding::to_vec::<T, LittleEndian>(message) {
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
    match u16::from_be_bytes([header[0], header[1]]) {
        0x0001 => cdr_encoding::from_bytes::<JointState, LittleEndian>(payload)
            .map(|(state, _)| state)
            .map_err(DecodeError::Cdr),
        0x0000 => cdr_encoding::from_bytes::<JointState, BigEndian>(payload)
            .map(|(state, _)| state)
            .map_err(DecodeError::Cdr),
        other => Err(DecodeError::Representation(other)),
    }
}

/// A CDR `JointState` read in place: the bounds of every field checked once, names and values then read
/// from the payload without copying — what `contactid estimate` does with millions of messages, where
/// [`decode`] would allocate a dozen strings and vectors for each.
#[derive(Clone, Copy, Debug)]
pub struct JointStateView<'a> {
    body: &'a [u8],
    little_endian: bool,
    /// Offset of the first name's length and the number of names.
    names: (usize, usize),
    /// Offset of the first value and the number of values of position, velocity and effort.
    arrays: [(usize, usize); 3],
}

/// Which array of a `JointState`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointField {
    /// `position` \[rad\].
    Position = 0,
    /// `velocity` \[rad/s\].
    Velocity = 1,
    /// `effort` \[N·m\].
    Effort = 2,
}

impl<'a> JointStateView<'a> {
    /// Checks a CDR payload (with its encapsulation header) and locates its fields.
    pub fn parse(data: &'a [u8]) -> Result<Self, DecodeError> {
        let (header, body) = data
            .split_first_chunk::<4>()
            .ok_or(DecodeError::NoEncapsulation(data.len()))?;
        let little_endian = match u16::from_be_bytes([header[0], header[1]]) {
            0x0001 => true,
            0x0000 => false,
            other => return Err(DecodeError::Representation(other)),
        };
        let mut view = Self {
            body,
            little_endian,
            names: (0, 0),
            arrays: [(0, 0); 3],
        };
        let mut at = 8; // stamp: int32 sec, uint32 nanosec
        if body.len() < at {
            return Err(DecodeError::Truncated("header.stamp"));
        }
        at = view
            .string_end(at)
            .ok_or(DecodeError::Truncated("header.frame_id"))?;
        let (count, mut first) = view.count(at).ok_or(DecodeError::Truncated("name"))?;
        view.names = (first, count);
        for _ in 0..count {
            first = view
                .string_end(first)
                .ok_or(DecodeError::Truncated("name"))?;
        }
        at = first;
        for i in 0..view.arrays.len() {
            let (count, start) = view.count(at).ok_or(DecodeError::Truncated("values"))?;
            let start = if count > 0 {
                start.next_multiple_of(8)
            } else {
                start
            };
            let end = count
                .checked_mul(8)
                .and_then(|bytes| start.checked_add(bytes))
                .filter(|&end| end <= body.len())
                .ok_or(DecodeError::Truncated("values"))?;
            view.arrays[i] = (start, count);
            at = end;
        }
        Ok(view)
    }

    fn u32_at(&self, at: usize) -> Option<u32> {
        let bytes: [u8; 4] = self.body.get(at..at.checked_add(4)?)?.try_into().ok()?;
        Some(if self.little_endian {
            u32::from_le_bytes(bytes)
        } else {
            u32::from_be_bytes(bytes)
        })
    }

    /// A sequence length at `at` (aligned to 4) and the offset after it.
    fn count(&self, at: usize) -> Option<(usize, usize)> {
        let at = at.next_multiple_of(4);
        Some((self.u32_at(at)? as usize, at + 4))
    }

    /// The string at `at` (aligned to 4): its text and the offset after it.
    fn string_at(&self, at: usize) -> Option<(&'a str, usize)> {
        let (length, start) = self.count(at)?;
        let end = start.checked_add(length)?;
        let bytes = self.body.get(start..end)?;
        // The length counts the terminating NUL.
        let text = bytes.strip_suffix(&[0]).unwrap_or(bytes);
        Some((std::str::from_utf8(text).ok()?, end))
    }

    fn string_end(&self, at: usize) -> Option<usize> {
        self.string_at(at).map(|(_, end)| end)
    }

    /// The joint names, in message order.
    pub fn names(&self) -> impl Iterator<Item = &'a str> + Clone + 'a {
        let view = *self;
        let (mut at, count) = self.names;
        (0..count).map_while(move |_| {
            let (name, end) = view.string_at(at)?;
            at = end;
            Some(name)
        })
    }

    /// Value `i` of `field` (`None` past its end).
    pub fn value(&self, field: JointField, i: usize) -> Option<f64> {
        let (start, count) = self.arrays[field as usize];
        if i >= count {
            return None;
        }
        let at = start + 8 * i;
        let bytes: [u8; 8] = self.body.get(at..at + 8)?.try_into().ok()?;
        Some(if self.little_endian {
            f64::from_le_bytes(bytes)
        } else {
            f64::from_be_bytes(bytes)
        })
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
        // WrenchStamped: stamp, frame_id "base" (length 5 with its NUL) ending at offset 17 after the
        // encapsulation, 7 padding bytes to the 8-byte alignment of the six float64 that follow.
        let wrench = WrenchStamped {
            header: state.header.clone(),
            wrench: Wrench {
                force: Vector3 {
                    x: 1.0,
                    y: 2.0,
                    z: 3.0,
                },
                torque: Vector3 {
                    x: -1.0,
                    y: -2.0,
                    z: -3.0,
                },
            },
        };
        let mut expected = vec![0, 1, 0, 0, 17, 0, 0, 0];
        expected.extend_from_slice(&250_000_000u32.to_le_bytes());
        expected.extend_from_slice(&5u32.to_le_bytes());
        expected.extend_from_slice(b"base\0\0\0\0\0\0\0\0");
        for v in [1.0f64, 2.0, 3.0, -1.0, -2.0, -3.0] {
            expected.extend_from_slice(&v.to_le_bytes());
        }
        assert_eq!(encode_cdr(&wrench), expected);
    }

    /// The view reads what the full decoder reads, field by field, in both byte orders and for every cut.
    #[test]
    fn the_view_reads_what_the_decoder_reads() {
        let check = |data: &[u8], state: &JointState| {
            let view = JointStateView::parse(data).unwrap();
            assert_eq!(view.names().collect::<Vec<_>>(), state.name);
            for (field, values) in [
                (JointField::Position, &state.position),
                (JointField::Velocity, &state.velocity),
                (JointField::Effort, &state.effort),
            ] {
                let read: Vec<f64> = (0..).map_while(|i| view.value(field, i)).collect();
                assert_eq!(&read, values);
            }
        };
        let mut state = sample();
        state.velocity = vec![0.5; 7];
        for names in [0, 1, 3, 7] {
            let mut s = state.clone();
            s.name.truncate(names);
            s.name
                .iter_mut()
                .enumerate()
                .for_each(|(i, n)| n.push_str(&"x".repeat(i)));
            let little = encode_cdr(&s);
            check(&little, &s);
            let mut big = vec![0x00, 0x00, 0x00, 0x00];
            big.extend_from_slice(&cdr_encoding::to_vec::<JointState, BigEndian>(&s).unwrap());
            assert_eq!(decode("cdr", &big).unwrap(), s);
            check(&big, &s);
            for cut in 0..little.len() {
                assert!(
                    JointStateView::parse(&little[..cut]).is_err(),
                    "cut at {cut} parsed"
                );
            }
        }
        let mut other = encode_cdr(&state);
        other[1] = 0x07;
        assert!(matches!(
            JointStateView::parse(&other),
            Err(DecodeError::Representation(7))
        ));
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
