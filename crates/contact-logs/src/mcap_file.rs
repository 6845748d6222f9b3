//! MCAP files read record by record: the top-level records are walked here (opcode, length, body), each body
//! parsed by the `mcap` crate and each chunk unpacked by `mcap_chunk` with every length bounded by what
//! holds it, so that a truncated or corrupted file is reported at the byte offset of the record where it
//! breaks, after everything before it was visited. The CRCs a writer stored are checked: each chunk's, the
//! data section's (in the Data End record) and the summary section's (in the footer); 0 means "not
//! computed". Nothing here panics on any input, and no length read from the file is allocated before it is
//! checked against the bytes that remain.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::ops::ControlFlow;

use mcap::records::Record;
use rayon::prelude::*;

use crate::mcap_chunk::{self, ChunkDamage, RECORD_PREFIX};
use crate::mcap_source::McapBytes;
use crate::ros_messages;

/// Opcode of the footer record, after which only the closing magic follows.
const FOOTER: u8 = 0x02;
/// Opcode of the Data End record, which closes the data section.
const DATA_END: u8 = 0x0F;
/// The footer's body before its CRC: summary start and summary offset start.
const FOOTER_BEFORE_CRC: usize = 16;

/// Why a file could not be read as MCAP (any further): the byte where the reading stopped
/// ([`offset`](Self::offset)) and what was found there.
#[derive(Debug, thiserror::Error)]
pub enum McapFileError {
    /// The file does not start with the MCAP magic.
    #[error("not an MCAP file: the first 8 bytes are not the MCAP magic")]
    BadMagic,
    /// The file is a Git LFS pointer, not the log it stands for.
    #[error(
        "not MCAP data but a Git LFS pointer to a {size}-byte file: fetch the file itself (git lfs pull)"
    )]
    LfsPointer {
        /// The size of the file it points to \[bytes\].
        size: u64,
    },
    /// The file could not be read at `offset`.
    #[error("unreadable at byte {offset}: {source}")]
    Read {
        /// The byte where the reading failed.
        offset: u64,
        /// The reading error.
        #[source]
        source: std::io::Error,
    },
    /// The file ends before it should.
    #[error("truncated at byte {offset}: {what}")]
    Truncated {
        /// The byte where the file ends or the cut record starts.
        offset: u64,
        /// What is cut.
        what: &'static str,
    },
    /// A record that does not parse.
    #[error("corrupt record at byte {offset}: {source}")]
    Corrupt {
        /// The record's first byte.
        offset: u64,
        /// The parser's error.
        #[source]
        source: mcap::McapError,
    },
    /// A chunk that does not unpack, or holds a record that does not parse.
    #[error("damaged chunk at byte {offset}: {source}")]
    Chunk {
        /// The chunk record's first byte.
        offset: u64,
        /// What is wrong in it.
        #[source]
        source: ChunkDamage,
    },
    /// The data or summary section does not match its CRC-32.
    #[error(
        "damaged {section} section: its CRC-32 is {got:#010x} where byte {offset} says {claimed:#010x}"
    )]
    Crc {
        /// "data" or "summary".
        section: &'static str,
        /// The byte of the record that gives the CRC.
        offset: u64,
        /// The CRC-32 of the section as read.
        got: u32,
        /// The CRC-32 the file gives.
        claimed: u32,
    },
}

impl McapFileError {
    /// The byte offset where reading stopped.
    pub fn offset(&self) -> u64 {
        match self {
            McapFileError::BadMagic | McapFileError::LfsPointer { .. } => 0,
            McapFileError::Truncated { offset, .. }
            | McapFileError::Read { offset, .. }
            | McapFileError::Corrupt { offset, .. }
            | McapFileError::Chunk { offset, .. }
            | McapFileError::Crc { offset, .. } => *offset,
        }
    }
}

/// Chunks unpacked ahead of their visit, in parallel, per batch.
const CHUNKS_PER_BATCH: usize = 64;

/// Visits every record of the file in order, the records inside a chunk in place of the chunk. Fails, with the
/// byte offset of the top-level record concerned, at the first record that is cut short or does not parse,
/// and when the file ends without its footer and closing magic.
pub fn for_each_record<'a>(
    bytes: impl Into<McapBytes<'a>>,
    mut visit: impl FnMut(&Record<'_>),
) -> Result<(), McapFileError> {
    for_each_batch(bytes, |records| {
        records.iter().for_each(&mut visit);
        ControlFlow::Continue(())
    })
}

/// A top-level record read but not yet visited; chunks still packed.
enum Pending<'a> {
    Record(Record<'a>),
    Chunk {
        offset: u64,
        header: mcap::records::ChunkHeader,
        data: Cow<'a, [u8]>,
    },
}

impl<'a> Pending<'a> {
    /// The records it stands for, up to the first that does not unpack or parse (then with the error).
    fn unpack(self) -> (Vec<Record<'a>>, Option<McapFileError>) {
        match self {
            Pending::Record(record) => (vec![record], None),
            Pending::Chunk {
                offset,
                header,
                data,
            } => {
                let mut records = Vec::new();
                let unpacked = mcap_chunk::decompress(&header, &data).and_then(|bytes| {
                    mcap_chunk::for_each_record(&bytes, |record| records.push(record.into_owned()))
                });
                let error = unpacked
                    .err()
                    .map(|source| McapFileError::Chunk { offset, source });
                (records, error)
            }
        }
    }
}

/// [`for_each_record`] a batch at a time: `visit` receives, in file order, the records of up to
/// [`CHUNKS_PER_BATCH`] chunks — unpacked in parallel — and the top-level records among them. On damage
/// the records before it are visited first. A file is read as it is walked: what is held at a time is one
/// batch, whatever the file's size. `visit` breaks to stop the reading (then `Ok`).
pub fn for_each_batch<'a>(
    bytes: impl Into<McapBytes<'a>>,
    mut visit: impl FnMut(&[Record<'_>]) -> ControlFlow<()>,
) -> Result<(), McapFileError> {
    let mut bytes = bytes.into();
    let read_error = |offset, source: std::io::Error| McapFileError::Read { offset, source };
    let magic = mcap::MAGIC;
    let head = bytes
        .take(magic.len() as u64)
        .map_err(|e| read_error(0, e))?;
    if *head != *magic {
        let mut start = head.into_owned();
        if let Ok(rest) = bytes.take(1024) {
            start.extend_from_slice(&rest);
        }
        return Err(
            lfs_pointer_size(&start).map_or(McapFileError::BadMagic, |size| {
                McapFileError::LfsPointer { size }
            }),
        );
    }
    let mut pending = Vec::new();
    let mut chunks = 0;
    // `Ok(Break)`: the visitor stopped the reading.
    let mut flush = |pending: &mut Vec<Pending<'_>>| -> Result<ControlFlow<()>, McapFileError> {
        let unpacked: Vec<_> = std::mem::take(pending)
            .into_par_iter()
            .map(Pending::unpack)
            .collect();
        let mut records = Vec::new();
        for (part, error) in unpacked {
            records.extend(part);
            if let Some(e) = error {
                let _ = visit(&records);
                return Err(e);
            }
        }
        Ok(visit(&records))
    };
    // The CRC of the data section (from the file's first byte up to the Data End record) and of the
    // summary section (after it, up to the footer's CRC field), as the records go by.
    let mut data_crc = crc32fast::Hasher::new();
    data_crc.update(magic);
    let mut summary_crc = None::<crc32fast::Hasher>;
    loop {
        let offset = bytes.size() - bytes.remaining();
        if bytes.remaining() < RECORD_PREFIX as u64 {
            let _ = flush(&mut pending)?;
            return Err(McapFileError::Truncated {
                offset,
                what: "the file ends before its footer",
            });
        };
        let prefix = match bytes.take(RECORD_PREFIX as u64) {
            Ok(prefix) => prefix,
            Err(e) => {
                let _ = flush(&mut pending)?;
                return Err(read_error(offset, e));
            }
        };
        let opcode = prefix[0];
        let length = u64::from_le_bytes(prefix[1..].try_into().unwrap_or_default());
        if length > bytes.remaining() {
            let _ = flush(&mut pending)?;
            return Err(McapFileError::Truncated {
                offset,
                what: "a record runs past the end of the file",
            });
        }
        let body = match bytes.take(length) {
            Ok(body) => body,
            Err(e) => {
                let _ = flush(&mut pending)?;
                return Err(read_error(offset, e));
            }
        };
        let parsed = match &body {
            Cow::Borrowed(body) => mcap::parse_record(opcode, body),
            Cow::Owned(body) => mcap::parse_record(opcode, body).map(Record::into_owned),
        };
        let claimed_crc = match &parsed {
            Ok(Record::DataEnd(end)) => Some(("data", end.data_section_crc, data_crc.clone())),
            Ok(Record::Footer(footer)) => {
                let mut crc = summary_crc.take().unwrap_or_default();
                crc.update(&prefix);
                crc.update(&body[..body.len().min(FOOTER_BEFORE_CRC)]);
                Some(("summary", footer.summary_crc, crc))
            }
            _ => None,
        };
        if let Some((section, claimed, crc)) = claimed_crc.filter(|c| c.1 != 0) {
            let got = crc.finalize();
            if got != claimed {
                let _ = flush(&mut pending)?;
                return Err(McapFileError::Crc {
                    section,
                    offset,
                    got,
                    claimed,
                });
            }
        }
        let crc = summary_crc.as_mut().unwrap_or(&mut data_crc);
        crc.update(&prefix);
        crc.update(&body);
        if opcode == DATA_END {
            summary_crc = Some(crc32fast::Hasher::new());
        }
        match parsed {
            Ok(Record::Chunk { header, data }) => {
                pending.push(Pending::Chunk {
                    offset,
                    header,
                    data,
                });
                chunks += 1;
            }
            Ok(record) => pending.push(Pending::Record(record)),
            Err(source) => {
                let _ = flush(&mut pending)?;
                return Err(McapFileError::Corrupt { offset, source });
            }
        }
        if chunks == CHUNKS_PER_BATCH {
            if flush(&mut pending)?.is_break() {
                return Ok(());
            }
            chunks = 0;
        }
        if opcode == FOOTER {
            if flush(&mut pending)?.is_break() {
                return Ok(());
            }
            let end = bytes.size() - bytes.remaining();
            let rest = bytes
                .take(magic.len() as u64 + 1)
                .map_err(|e| read_error(end, e))?;
            return if *rest == *magic {
                Ok(())
            } else {
                Err(McapFileError::Truncated {
                    offset: end,
                    what: "the closing magic after the footer is missing or cut",
                })
            };
        }
    }
}

/// The size a Git LFS pointer file announces ("version https://git-lfs…", "oid …", "size N"), if `buf` is one.
fn lfs_pointer_size(buf: &[u8]) -> Option<u64> {
    let text = std::str::from_utf8(buf.get(..buf.len().min(1024))?).ok()?;
    if !text.starts_with("version https://git-lfs.github.com/spec/") {
        return None;
    }
    text.lines()
        .find_map(|line| line.strip_prefix("size "))
        .and_then(|size| size.trim().parse().ok())
}

/// One channel of a file and how many messages it carries.
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelSummary {
    /// The channel's topic.
    pub topic: String,
    /// How its messages are encoded: "cdr", "json", ….
    pub message_encoding: String,
    /// Schema name and encoding; `None` for a schemaless channel (schema id 0) or a schema never seen.
    pub schema: Option<(String, String)>,
    /// Messages on the channel.
    pub messages: u64,
    /// First and last message log time on the channel [ns].
    pub time_range: Option<(u64, u64)>,
    /// For a `sensor_msgs/msg/JointState` channel: the joint names of its first decodable message, and how
    /// many of its messages did not decode.
    pub joints: Option<Vec<String>>,
    /// Of a `JointState` channel, the messages that did not decode (0 for other channels).
    pub undecodable: u64,
}

/// What `contactid inspect` reports of a file: channels by id (a channel repeated in the summary section
/// counts once), schemas, message counts, the log-time range, attachments and metadata records.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Summary {
    /// The channels, by channel id.
    pub channels: BTreeMap<u16, ChannelSummary>,
    /// Schemas declared (by distinct id).
    pub schemas: usize,
    /// Messages in the file.
    pub messages: u64,
    /// Messages on a channel id no channel record declared.
    pub orphan_messages: u64,
    /// First and last message log time [ns].
    pub time_range: Option<(u64, u64)>,
    /// Attachment records.
    pub attachments: u64,
    /// Metadata records.
    pub metadata: u64,
}

/// The summary of everything read, and the error that stopped the reading if the file is damaged: the
/// summary then covers the records before it.
pub fn summarize<'a>(bytes: impl Into<McapBytes<'a>>) -> (Summary, Option<McapFileError>) {
    let mut summary = Summary::default();
    let mut schemas: BTreeMap<u16, (String, String)> = BTreeMap::new();
    let result = for_each_record(bytes, |record| match record {
        Record::Schema { header, .. } => {
            schemas.insert(header.id, (header.name.clone(), header.encoding.clone()));
        }
        Record::Channel(c) => {
            // A channel repeated in the summary section is the same channel.
            summary
                .channels
                .entry(c.id)
                .or_insert_with(|| ChannelSummary {
                    topic: c.topic.clone(),
                    message_encoding: c.message_encoding.clone(),
                    schema: schemas.get(&c.schema_id).cloned(),
                    messages: 0,
                    time_range: None,
                    joints: None,
                    undecodable: 0,
                });
        }
        Record::Message { header, data } => {
            summary.messages += 1;
            let t = header.log_time;
            let widen = |range: Option<(u64, u64)>| {
                Some(range.map_or((t, t), |(a, b): (u64, u64)| (a.min(t), b.max(t))))
            };
            match summary.channels.get_mut(&header.channel_id) {
                Some(channel) => {
                    channel.messages += 1;
                    channel.time_range = widen(channel.time_range);
                    let joint_states = channel
                        .schema
                        .as_ref()
                        .is_some_and(|(name, _)| name == ros_messages::JOINT_STATE);
                    if joint_states {
                        match ros_messages::decode(&channel.message_encoding, data) {
                            Ok(state) => {
                                channel.joints.get_or_insert(state.name);
                            }
                            Err(_) => channel.undecodable += 1,
                        }
                    }
                }
                None => summary.orphan_messages += 1,
            }
            summary.time_range = widen(summary.time_range);
        }
        Record::Attachment { .. } => summary.attachments += 1,
        Record::Metadata(_) => summary.metadata += 1,
        _ => {}
    });
    summary.schemas = schemas.len();
    (summary, result.err())
}

#[cfg(test)]
mod tests {
    use std::collections::{BTreeMap, BTreeSet};
    use std::io::Cursor;
    use std::path::PathBuf;

    use serde_json::Value;

    use super::*;

    fn conformance_dir() -> PathBuf {
        PathBuf::from(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../tests/data/mcap-conformance"
        ))
    }

    /// Every (`.mcap`, its `.json`) pair of the conformance set.
    fn conformance_files() -> Vec<(PathBuf, Value)> {
        let mut files = Vec::new();
        for dir in std::fs::read_dir(conformance_dir()).unwrap() {
            let dir = dir.unwrap().path();
            if !dir.is_dir() {
                continue;
            }
            for file in std::fs::read_dir(&dir).unwrap() {
                let mcap = file.unwrap().path();
                if mcap.extension().is_some_and(|x| x == "mcap") {
                    let json = std::fs::read_to_string(mcap.with_extension("json")).unwrap();
                    files.push((mcap, serde_json::from_str(&json).unwrap()));
                }
            }
        }
        files.sort_by(|a, b| a.0.cmp(&b.0));
        files
    }

    /// The `(type, fields)` of the expected records.
    fn records(expected: &Value) -> Vec<(&str, BTreeMap<&str, &Value>)> {
        expected["records"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| {
                let fields = r["fields"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|f| (f[0].as_str().unwrap(), &f[1]))
                    .collect();
                (r["type"].as_str().unwrap(), fields)
            })
            .collect()
    }

    fn number(v: &Value) -> u64 {
        v.as_str().unwrap().parse().unwrap()
    }

    fn bytes(v: &Value) -> Vec<u8> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|b| b.as_str().unwrap().parse().unwrap())
            .collect()
    }

    fn text(v: &Value) -> &str {
        v.as_str().unwrap()
    }

    fn map(v: &Value) -> BTreeMap<String, String> {
        v.as_object()
            .unwrap()
            .iter()
            .map(|(k, v)| (k.clone(), text(v).to_string()))
            .collect()
    }

    /// The file a conformance case describes, written again with the `mcap` crate's writer and the options
    /// its name lists (ch chunked, mx/chx message/chunk indexes, rch/rsh repeated channels/schemas, st
    /// statistics, sum summary offsets, ax/mdx attachment/metadata indexes): the checkout holds the
    /// reference files only as Git LFS pointers.
    fn rewrite(name: &str, expected: &Value) -> Vec<u8> {
        let options: BTreeSet<&str> = name.split('-').skip(1).collect();
        let has = |o: &str| options.contains(o);
        let mut writer = mcap::WriteOptions::new()
            .compression(None)
            .use_chunks(has("ch"))
            .emit_message_indexes(has("mx"))
            .emit_chunk_indexes(has("chx"))
            .repeat_channels(has("rch"))
            .repeat_schemas(has("rsh"))
            .emit_statistics(has("st"))
            .emit_summary_offsets(has("sum"))
            .emit_attachment_indexes(has("ax"))
            .emit_metadata_indexes(has("mdx"))
            .create(Cursor::new(Vec::new()))
            .unwrap();
        for (kind, f) in records(expected) {
            match kind {
                "Schema" => {
                    writer
                        .add_schema_with_id(
                            number(f["id"]) as u16,
                            text(f["name"]),
                            text(f["encoding"]),
                            &bytes(f["data"]),
                        )
                        .unwrap();
                }
                "Channel" => {
                    writer
                        .add_channel_with_id(
                            number(f["id"]) as u16,
                            number(f["schema_id"]) as u16,
                            text(f["topic"]),
                            text(f["message_encoding"]),
                            &map(f["metadata"]),
                        )
                        .unwrap();
                }
                "Message" => {
                    let header = mcap::records::MessageHeader {
                        channel_id: number(f["channel_id"]) as u16,
                        sequence: number(f["sequence"]) as u32,
                        log_time: number(f["log_time"]),
                        publish_time: number(f["publish_time"]),
                    };
                    writer
                        .write_to_known_channel(&header, &bytes(f["data"]))
                        .unwrap();
                }
                "Attachment" => writer
                    .attach(&mcap::Attachment {
                        log_time: number(f["log_time"]),
                        create_time: number(f["create_time"]),
                        name: text(f["name"]).into(),
                        media_type: text(f["media_type"]).into(),
                        data: bytes(f["data"]).into(),
                    })
                    .unwrap(),
                "Metadata" => writer
                    .write_metadata(&mcap::records::Metadata {
                        name: text(f["name"]).into(),
                        metadata: map(f["metadata"]),
                    })
                    .unwrap(),
                _ => {}
            }
        }
        writer.finish().unwrap();
        writer.into_inner().into_inner()
    }

    /// What the expected records say `summarize` must find.
    fn expected_summary(expected: &Value) -> (u64, BTreeMap<u16, (String, u64)>, u64, u64) {
        let (mut messages, mut channels, mut attachments, mut metadata) =
            (0, BTreeMap::new(), 0, 0);
        let mut per_channel: BTreeMap<u16, u64> = BTreeMap::new();
        for (kind, f) in records(expected) {
            match kind {
                "Message" => {
                    messages += 1;
                    *per_channel
                        .entry(number(f["channel_id"]) as u16)
                        .or_default() += 1;
                }
                "Channel" => {
                    channels.insert(number(f["id"]) as u16, text(f["topic"]).to_string());
                }
                "Attachment" => attachments += 1,
                "Metadata" => metadata += 1,
                _ => {}
            }
        }
        let channels = channels
            .into_iter()
            .map(|(id, topic)| (id, (topic, per_channel.get(&id).copied().unwrap_or(0))))
            .collect();
        (messages, channels, attachments, metadata)
    }

    #[test]
    fn every_conformance_case_is_read_with_its_messages_and_channels() {
        let files = conformance_files();
        assert!(files.len() >= 400, "{} conformance files", files.len());
        let (mut pointers, mut real) = (0, 0);
        for (path, expected) in &files {
            let name = path.file_stem().unwrap().to_str().unwrap();
            let (messages, channels, attachments, metadata) = expected_summary(expected);
            let check = |buf: &[u8], what: &str| {
                let (s, error) = summarize(buf);
                assert!(error.is_none(), "{name} ({what}): {error:?}");
                assert_eq!(s.messages, messages, "{name} ({what})");
                let got: BTreeMap<u16, (String, u64)> = s
                    .channels
                    .iter()
                    .map(|(&id, c)| (id, (c.topic.clone(), c.messages)))
                    .collect();
                assert_eq!(got, channels, "{name} ({what})");
                assert_eq!(
                    (s.attachments, s.metadata),
                    (attachments, metadata),
                    "{name} ({what})"
                );
                assert_eq!(s.orphan_messages, 0, "{name} ({what})");
            };
            let original = std::fs::read(path).unwrap();
            match summarize(&original) {
                // The reference bytes are absent from this checkout (Git LFS): the pointer must be named.
                (_, Some(McapFileError::LfsPointer { size })) => {
                    assert!(size > 0, "{name}");
                    pointers += 1;
                }
                _ => {
                    check(&original, "reference file");
                    real += 1;
                }
            }
            check(&rewrite(name, expected), "rewritten");
        }
        println!(
            "{real} reference files read, {pointers} Git LFS pointers named; all {} rewritten and read",
            files.len()
        );
    }

    #[test]
    fn joint_state_channels_report_their_joints() {
        let state = ros_messages::tests::sample();
        let mut writer = mcap::WriteOptions::new()
            .create(Cursor::new(Vec::new()))
            .unwrap();
        let schema = writer
            .add_schema(ros_messages::JOINT_STATE, "ros2msg", b"# JointState")
            .unwrap();
        let cdr = writer
            .add_channel(schema, "/joint_states", "cdr", &BTreeMap::new())
            .unwrap();
        let json = writer
            .add_channel(schema, "/joint_states_json", "json", &BTreeMap::new())
            .unwrap();
        let good = ros_messages::tests::cdr_message(&state);
        for (i, (channel, data)) in [
            (cdr, good.clone()),
            (cdr, good[..good.len() - 3].to_vec()),
            (json, b"{\"header\":{\"stamp\":{\"sec\":1,\"nanosec\":0},\"frame_id\":\"\"},\"name\":[\"a\",\"b\"],\"position\":[0,1],\"velocity\":[],\"effort\":[]}".to_vec()),
        ]
        .into_iter()
        .enumerate()
        {
            let header = mcap::records::MessageHeader {
                channel_id: channel,
                sequence: i as u32,
                log_time: i as u64,
                publish_time: i as u64,
            };
            writer.write_to_known_channel(&header, &data).unwrap();
        }
        writer.finish().unwrap();
        let (s, error) = summarize(&writer.into_inner().into_inner());
        assert!(error.is_none());
        assert_eq!(s.channels[&cdr].joints.as_ref(), Some(&state.name));
        assert_eq!(s.channels[&cdr].undecodable, 1);
        assert_eq!(
            s.channels[&json].joints,
            Some(vec!["a".to_string(), "b".to_string()])
        );
        assert_eq!(s.channels[&json].undecodable, 0);
    }

    /// TenMessages written chunked and unchunked, every cut of it and single-byte flips: an error naming an
    /// offset inside the bytes read, or a summary — never a panic, never an offset past the data.
    #[test]
    fn cut_and_flipped_files_fail_at_an_offset_without_panicking() {
        let files = conformance_files();
        for variant in ["TenMessages-ch-chx-mx-rch-rsh-st-sum", "TenMessages-st-sum"] {
            let (_, expected) = files
                .iter()
                .find(|(p, _)| p.file_stem().unwrap() == variant)
                .unwrap();
            let whole = rewrite(variant, expected);
            assert!(summarize(&whole).1.is_none());
            for cut in 0..whole.len() {
                let (s, error) = summarize(&whole[..cut]);
                let error =
                    error.unwrap_or_else(|| panic!("{variant} cut at {cut} read as complete"));
                assert!(
                    error.offset() <= cut as u64,
                    "{variant} cut at {cut}: {error}"
                );
                assert!(s.messages <= 10);
            }
            let mut seed = 0x9e37_79b9_7f4a_7c15u64;
            for _ in 0..2000 {
                seed ^= seed << 13;
                seed ^= seed >> 7;
                seed ^= seed << 17;
                let mut damaged = whole.clone();
                let at = (seed % damaged.len() as u64) as usize;
                damaged[at] ^= 1 << (seed >> 61);
                if let (_, Some(error)) = summarize(&damaged) {
                    assert!(
                        error.offset() <= damaged.len() as u64,
                        "{variant} flip at {at}: {error}"
                    );
                }
            }
        }
    }
}
