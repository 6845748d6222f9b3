//! `--copy-inputs`: the input's schemas, channels, messages, attachments and metadata records written into
//! the output as they are read (but an episode table, which the output writes its own of).

use std::borrow::Cow;
use std::collections::BTreeMap;

use mcap::records::Record;

use super::{ESTIMATE_TOPIC, MODE_TOPIC, SCENE_TOPIC, TF_TOPIC, WRENCH_TOPIC, ours};
use crate::Error;
use crate::episodes::EPISODES_METADATA;
use crate::mcap_output::McapOutput;

/// Copies input schemas, channels, messages, attachments and metadata records into the output as they are
/// read.
pub(super) struct Copier {
    schemas: BTreeMap<u16, (String, String, Vec<u8>)>,
    /// Input channel id → output channel id (`None`: not copied, its topic is written by this command).
    channels: BTreeMap<u16, Option<u16>>,
    pub(super) copied: usize,
    /// Into a rosbag2 bag only CDR channels go; the topics of the others.
    cdr_only: bool,
    pub(super) not_cdr: Vec<String>,
    pub(super) error: Option<Error>,
}

impl Copier {
    pub(super) fn new(cdr_only: bool) -> Self {
        Self {
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            copied: 0,
            cdr_only,
            not_cdr: Vec::new(),
            error: None,
        }
    }

    pub(super) fn visit(&mut self, out: &mut McapOutput, record: &Record<'_>) {
        if self.error.is_some() {
            return;
        }
        let result = match record {
            Record::Schema { header, data } => {
                self.schemas.entry(header.id).or_insert_with(|| {
                    (header.name.clone(), header.encoding.clone(), data.to_vec())
                });
                Ok(())
            }
            Record::Channel(c) if !self.channels.contains_key(&c.id) => {
                let written_here = [ESTIMATE_TOPIC, WRENCH_TOPIC, SCENE_TOPIC, MODE_TOPIC]
                    .contains(&c.topic.as_str())
                    || (c.topic == TF_TOPIC && c.metadata == ours());
                let not_cdr = self.cdr_only && c.message_encoding != "cdr";
                if not_cdr && !written_here {
                    self.not_cdr.push(c.topic.clone());
                }
                let copy = (!written_here && !not_cdr).then(|| {
                    let schema = match self.schemas.get(&c.schema_id) {
                        Some((name, encoding, data)) => out.schema(name, encoding, data)?,
                        None => 0,
                    };
                    out.channel(schema, &c.topic, &c.message_encoding, &c.metadata)
                });
                copy.transpose().map(|id| {
                    self.channels.insert(c.id, id);
                })
            }
            Record::Message { header, data } => match self.channels.get(&header.channel_id) {
                Some(Some(id)) => {
                    let mut header = *header;
                    header.channel_id = *id;
                    self.copied += 1;
                    out.write_with_header(&header, data)
                }
                _ => Ok(()),
            },
            Record::Attachment { header, data, .. } => out.attach(&mcap::Attachment {
                log_time: header.log_time,
                create_time: header.create_time,
                name: header.name.clone(),
                media_type: header.media_type.clone(),
                data: Cow::Borrowed(&data[..]),
            }),
            // An input that is itself an output keeps its episode table out: the output's own replaces it.
            Record::Metadata(metadata) if metadata.name == EPISODES_METADATA => Ok(()),
            Record::Metadata(metadata) => out.metadata(metadata),
            _ => Ok(()),
        };
        if let Err(e) = result {
            self.error = Some(e);
        }
    }
}
