//! The channels of the estimates in an output file, and each row's messages written on them.

use std::borrow::Cow;
use std::collections::BTreeMap;

use super::estimation::Row;
use super::{ESTIMATE_TOPIC, MODE_TOPIC, SCENE_TOPIC, TF_TOPIC, WRENCH_TOPIC, ours};
use crate::Error;
use crate::contact_messages;
use crate::mcap_output::McapOutput;
use crate::ros_messages;

/// The channels of the estimates in an output file.
#[derive(Clone, Copy)]
pub(super) struct OutputChannels {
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
    pub(super) fn add(out: &mut McapOutput, handling: bool, rosbag2: bool) -> Result<Self, Error> {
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

    pub(super) fn write(
        &self,
        out: &mut McapOutput,
        sequence: &mut [u32; 5],
        row: &Row,
        mode: Option<Vec<u8>>,
    ) -> Result<(), Error> {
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
