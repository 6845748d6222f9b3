//! Real MCAP files, and mutants of them: every file other writers wrote is read whole with the message and
//! topic counts of the official Python reader, and no mutant — bit flips and random bytes anywhere (inside
//! compressed chunks too), huge values in length fields, cuts — makes the reader panic, abort or hang: each
//! is read whole or stops at an offset inside the file. The JointState decoder is fuzzed the same way from
//! the real messages.

use std::collections::BTreeMap;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

use mcap::records::Record;
use rayon::prelude::*;

use crate::mcap_chunk::{RECORD_PREFIX, record_at};
use crate::mcap_file::{McapFileError, for_each_record, summarize};
use crate::ros_messages;

fn data_dir(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data")
        .join(name)
}

/// The `.mcap` files under `dir`, sorted.
fn mcap_files(dir: &Path) -> Vec<PathBuf> {
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            files.extend(mcap_files(&path));
        } else if path.extension().is_some_and(|x| x == "mcap") {
            files.push(path);
        }
    }
    files.sort();
    files
}

/// (messages, topics with messages) per file name, from the table of `tests/data/mcap-real/SOURCES.md`
/// (the official Python `mcap` reader's counts; `None` where it reports a reader error).
fn official_counts() -> BTreeMap<String, Option<(u64, usize)>> {
    let table = std::fs::read_to_string(data_dir("mcap-real/SOURCES.md")).unwrap();
    table
        .lines()
        .filter(|l| l.starts_with("| ") && l.contains(".mcap"))
        .map(|row| {
            let cells: Vec<&str> = row.split('|').map(str::trim).collect();
            let content = cells[cells.len() - 2];
            // "2172 msgs, 649 topics, protobuf", or "reader error: InvalidMagic".
            let mut words = content.split([' ', ',']).filter(|w| !w.is_empty());
            let messages = words.next().and_then(|w| w.parse().ok());
            let topics = words.nth(1).and_then(|w| w.parse().ok());
            let counts = messages.zip(topics);
            (cells[2].to_string(), counts)
        })
        .collect()
}

#[test]
fn every_real_file_is_read_with_the_official_readers_counts() {
    let official = official_counts();
    let files = mcap_files(&data_dir("mcap-real"));
    assert_eq!(files.len(), official.len(), "files against SOURCES.md rows");
    for path in &files {
        let name = path.file_name().unwrap().to_str().unwrap();
        let (summary, error) = summarize(&std::fs::read(path).unwrap());
        match official[name] {
            Some((messages, topics)) => {
                assert!(error.is_none(), "{name}: {error:?}");
                let read: std::collections::BTreeSet<&str> = summary
                    .channels
                    .values()
                    .filter(|c| c.messages > 0)
                    .map(|c| c.topic.as_str())
                    .collect();
                assert_eq!((summary.messages, read.len()), (messages, topics), "{name}");
            }
            None => assert!(matches!(error, Some(McapFileError::BadMagic)), "{name}"),
        }
    }
}

/// xorshift64: the mutants are the same on every run.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Offsets of the record prefixes of `buf`: the top-level records, and those inside uncompressed chunks.
fn record_offsets(buf: &[u8]) -> Vec<usize> {
    let mut offsets = Vec::new();
    let mut at = mcap::MAGIC.len();
    while let Some((opcode, body)) = record_at(buf, at) {
        offsets.push(at);
        if let Ok(Record::Chunk { header, data }) = mcap::parse_record(opcode, body)
            && header.compression.is_empty()
        {
            let start = data.as_ptr() as usize - buf.as_ptr() as usize;
            let mut inner = 0;
            while let Some((_, record)) = record_at(&data, inner) {
                offsets.push(start + inner);
                inner += RECORD_PREFIX + record.len();
            }
        }
        at += RECORD_PREFIX + body.len();
    }
    offsets
}

/// One mutant of `original`.
fn mutant(original: &[u8], offsets: &[usize], rng: &mut Rng) -> Vec<u8> {
    let mut m = original.to_vec();
    let len = m.len();
    let huge = [
        u64::MAX,
        u64::MAX >> 1,
        1 << 32,
        1 << 40,
        len as u64,
        rng.next(),
    ];
    match rng.below(6) {
        0 => m[rng.below(len)] ^= 1 << rng.below(8),
        1 => m[rng.below(len)] = rng.next() as u8,
        // A record's u64 length.
        2 if !offsets.is_empty() => {
            let at = offsets[rng.below(offsets.len())] + 1;
            let value = huge[rng.below(huge.len())];
            m[at..at + 8].copy_from_slice(&value.to_le_bytes());
        }
        // A u32 anywhere: string, map and array lengths.
        3 if len >= 4 => {
            let at = rng.below(len - 3);
            let value = [u32::MAX, u32::MAX >> 1, len as u32, rng.next() as u32][rng.below(4)];
            m[at..at + 4].copy_from_slice(&value.to_le_bytes());
        }
        4 => m.truncate(rng.below(len)),
        // Several flips at once.
        _ => {
            for _ in 0..1 + rng.below(8) {
                m[rng.below(len)] ^= rng.next() as u8 | 1;
            }
        }
    }
    m
}

/// Mutants per file: ≥ 20 000 in all, the most on the real files.
const REAL_MUTANTS: usize = 560;
const CONFORMANCE_MUTANTS: usize = 24;

#[test]
fn no_mutant_of_a_real_or_conformance_file_panics() {
    let mut files: Vec<(PathBuf, usize)> = mcap_files(&data_dir("mcap-real"))
        .into_iter()
        .map(|f| (f, REAL_MUTANTS))
        .collect();
    files.extend(
        mcap_files(&data_dir("mcap-conformance/TenMessages"))
            .into_iter()
            .map(|f| (f, CONFORMANCE_MUTANTS)),
    );
    let outcomes: Vec<(usize, usize, Vec<String>)> = files
        .par_iter()
        .enumerate()
        .map(|(i, (path, count))| {
            let original = std::fs::read(path).unwrap();
            let offsets = record_offsets(&original);
            let mut rng = Rng(0x9e37_79b9_7f4a_7c15 ^ ((i as u64 + 1) * 0x2545_f491_4f6c_dd1d));
            let (mut damaged, mut failures) = (0, Vec::new());
            for k in 0..*count {
                let m = mutant(&original, &offsets, &mut rng);
                match catch_unwind(AssertUnwindSafe(|| summarize(&m))) {
                    Ok((_, Some(e))) if e.offset() > m.len() as u64 => failures.push(format!(
                        "{} #{k}: offset past the data: {e}",
                        path.display()
                    )),
                    Ok((_, Some(_))) => damaged += 1,
                    Ok((_, None)) => {}
                    Err(_) => failures.push(format!("{} #{k}: panicked", path.display())),
                }
            }
            (*count, damaged, failures)
        })
        .collect();
    let mutants: usize = outcomes.iter().map(|o| o.0).sum();
    let damaged: usize = outcomes.iter().map(|o| o.1).sum();
    let failures: Vec<&String> = outcomes.iter().flat_map(|o| &o.2).collect();
    println!(
        "{mutants} mutants of {} files: {damaged} reported as damage at an offset, {} read whole, {} panics",
        files.len(),
        mutants - damaged - failures.len(),
        failures.len()
    );
    assert!(mutants >= 20_000, "{mutants} mutants");
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn the_joint_state_decoder_takes_mutants_of_real_messages_without_panicking() {
    let mut seeds = Vec::new();
    for path in mcap_files(&data_dir("mcap-real")) {
        let buf = std::fs::read(&path).unwrap();
        let mut joint_states = BTreeMap::new();
        let mut schemas = BTreeMap::new();
        let _ = for_each_record(&buf, |record| match record {
            Record::Schema { header, .. } => {
                schemas.insert(header.id, header.name.clone());
            }
            Record::Channel(c)
                if schemas.get(&c.schema_id).map(String::as_str)
                    == Some(ros_messages::JOINT_STATE) =>
            {
                joint_states.insert(c.id, c.message_encoding.clone());
            }
            Record::Message { header, data } => {
                if let Some(encoding) = joint_states.get(&header.channel_id) {
                    seeds.push((encoding.clone(), data.to_vec()));
                }
            }
            _ => {}
        });
    }
    assert!(
        seeds.len() >= 15,
        "{} real JointState messages",
        seeds.len()
    );
    for (encoding, seed) in &seeds {
        assert!(
            ros_messages::decode(encoding, seed).is_ok(),
            "a real message"
        );
    }
    let mut rng = Rng(0x1234_5678_9abc_def1);
    let mut failures = 0;
    for k in 0..20_000 {
        let (encoding, seed) = &seeds[k % seeds.len()];
        let m = mutant(seed, &[], &mut rng);
        if catch_unwind(|| ros_messages::decode(encoding, &m)).is_err() {
            failures += 1;
        }
    }
    assert_eq!(
        failures, 0,
        "mutated JointState messages that panicked the decoder"
    );
}
