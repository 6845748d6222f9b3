//! A chunk's records unpacked with every length bounded by what holds it.
//!
//! A chunk (MCAP spec, "Chunk" record) holds `compressed_size` bytes that decompress to `uncompressed_size`
//! bytes of records, each an opcode, a u64 length and that many bytes. In a damaged file any of these
//! numbers may be anything: the decompressed bytes are read incrementally and never past the size the header
//! claims (itself capped at [`MAX_CHUNK`]), so no allocation follows a number read from the file; each
//! record's length is checked against the bytes left in the chunk before it is sliced; and the chunk's
//! CRC-32 of its uncompressed records (0: not computed) is checked before any of them is used.

use std::borrow::Cow;
use std::io::Read;

use mcap::records::{ChunkHeader, Record};

/// Largest uncompressed chunk unpacked \[bytes\]: writers use 0.1–100 MB; a larger claim is damage.
pub const MAX_CHUNK: u64 = 1 << 30;

/// Opcode byte and 8-byte little-endian body length before every record body.
pub const RECORD_PREFIX: usize = 9;

/// Why a chunk could not be unpacked.
#[derive(Debug, thiserror::Error)]
pub enum ChunkDamage {
    #[error("the chunk claims {0} bytes uncompressed, more than the {MAX_CHUNK} contactid unpacks")]
    TooLarge(u64),
    #[error("the chunk's compression {0:?} is not one of \"\", \"zstd\", \"lz4\"")]
    Compression(String),
    #[error("the chunk does not decompress: {0}")]
    Decompression(std::io::Error),
    #[error("the chunk decompresses to {got} bytes where its header says {claimed}")]
    Size { got: u64, claimed: u64 },
    #[error("the chunk's CRC-32 is {got:#010x} where its header says {claimed:#010x}")]
    Crc { got: u32, claimed: u32 },
    #[error("a record at byte {at} of the chunk runs past its end")]
    RecordCut { at: usize },
    #[error("a record at byte {at} of the chunk does not parse: {source}")]
    Record {
        at: usize,
        #[source]
        source: mcap::McapError,
    },
}

/// The chunk's records, decompressed and checked against its size and CRC.
pub fn decompress<'a>(header: &ChunkHeader, data: &'a [u8]) -> Result<Cow<'a, [u8]>, ChunkDamage> {
    let claimed = header.uncompressed_size;
    if claimed > MAX_CHUNK {
        return Err(ChunkDamage::TooLarge(claimed));
    }
    let records: Cow<[u8]> = match header.compression.as_str() {
        "" => Cow::Borrowed(data),
        "zstd" => {
            let decoder =
                zstd::stream::read::Decoder::new(data).map_err(ChunkDamage::Decompression)?;
            Cow::Owned(read_at_most(decoder, claimed)?)
        }
        "lz4" => {
            let decoder = lz4::Decoder::new(data).map_err(ChunkDamage::Decompression)?;
            Cow::Owned(read_at_most(decoder, claimed)?)
        }
        other => return Err(ChunkDamage::Compression(other.to_string())),
    };
    if records.len() as u64 != claimed {
        return Err(ChunkDamage::Size {
            got: records.len() as u64,
            claimed,
        });
    }
    if header.uncompressed_crc != 0 {
        let got = crc32fast::hash(&records);
        if got != header.uncompressed_crc {
            return Err(ChunkDamage::Crc {
                got,
                claimed: header.uncompressed_crc,
            });
        }
    }
    Ok(records)
}

/// Reads `reader` to its end or to one byte past `limit`, whichever comes first, growing the buffer as
/// bytes arrive (so a false `limit` allocates nothing it does not fill).
fn read_at_most(reader: impl Read, limit: u64) -> Result<Vec<u8>, ChunkDamage> {
    let mut out = Vec::new();
    reader
        .take(limit + 1)
        .read_to_end(&mut out)
        .map_err(ChunkDamage::Decompression)?;
    Ok(out)
}

/// Visits the records of decompressed chunk bytes in order; stops at the first that is cut or does not
/// parse, returning why.
pub fn for_each_record<'a>(
    records: &'a [u8],
    mut visit: impl FnMut(Record<'a>),
) -> Result<(), ChunkDamage> {
    let mut at = 0;
    while at < records.len() {
        let (opcode, body) = record_at(records, at).ok_or(ChunkDamage::RecordCut { at })?;
        let record = mcap::parse_record(opcode, body)
            .map_err(|source| ChunkDamage::Record { at, source })?;
        visit(record);
        at += RECORD_PREFIX + body.len();
    }
    Ok(())
}

/// The opcode and body of the record at `at` of `buf`, if its prefix and body lie inside `buf`.
pub fn record_at(buf: &[u8], at: usize) -> Option<(u8, &[u8])> {
    let prefix = buf.get(at..at.checked_add(RECORD_PREFIX)?)?;
    let mut length = [0u8; 8];
    length.copy_from_slice(&prefix[1..]);
    let start = at + RECORD_PREFIX;
    let end = usize::try_from(u64::from_le_bytes(length))
        .ok()
        .and_then(|len| start.checked_add(len))?;
    Some((prefix[0], buf.get(start..end)?))
}

#[cfg(test)]
mod tests {
    use std::io::Cursor;

    use super::*;

    /// A chunk of `records` as a writer stores it.
    fn chunk(compression: &str, records: &[u8], crc: u32) -> (ChunkHeader, Vec<u8>) {
        let data = match compression {
            "zstd" => zstd::encode_all(Cursor::new(records), 3).unwrap(),
            "lz4" => {
                let mut encoder = lz4::EncoderBuilder::new().build(Vec::new()).unwrap();
                std::io::Write::write_all(&mut encoder, records).unwrap();
                encoder.finish().0
            }
            _ => records.to_vec(),
        };
        let header = ChunkHeader {
            message_start_time: 0,
            message_end_time: 0,
            uncompressed_size: records.len() as u64,
            uncompressed_crc: crc,
            compression: compression.into(),
            compressed_size: data.len() as u64,
        };
        (header, data)
    }

    /// Two metadata records.
    fn records() -> Vec<u8> {
        let mut out = Vec::new();
        for name in ["a", "bb"] {
            let body: Vec<u8> = [
                &(name.len() as u32).to_le_bytes()[..],
                name.as_bytes(),
                &0u32.to_le_bytes(),
            ]
            .concat();
            out.push(0x0C);
            out.extend((body.len() as u64).to_le_bytes());
            out.extend(body);
        }
        out
    }

    fn names(buf: &[u8]) -> Result<Vec<String>, ChunkDamage> {
        let mut names = Vec::new();
        for_each_record(buf, |r| {
            if let Record::Metadata(m) = r {
                names.push(m.name)
            }
        })?;
        Ok(names)
    }

    #[test]
    fn every_compression_unpacks_and_its_crc_is_checked() {
        let records = records();
        let crc = crc32fast::hash(&records);
        for compression in ["", "zstd", "lz4"] {
            for stored_crc in [crc, 0] {
                let (header, data) = chunk(compression, &records, stored_crc);
                let unpacked = decompress(&header, &data).unwrap();
                assert_eq!(names(&unpacked).unwrap(), ["a", "bb"], "{compression}");
            }
            let (header, data) = chunk(compression, &records, crc ^ 1);
            let e = decompress(&header, &data).unwrap_err();
            assert!(matches!(e, ChunkDamage::Crc { .. }), "{compression}: {e}");
        }
    }

    #[test]
    fn false_sizes_are_damage_and_allocate_nothing_they_claim() {
        let records = records();
        for compression in ["", "zstd", "lz4"] {
            for claimed in [
                0,
                records.len() as u64 - 1,
                records.len() as u64 + 1,
                MAX_CHUNK,
            ] {
                let (mut header, data) = chunk(compression, &records, 0);
                header.uncompressed_size = claimed;
                let e = decompress(&header, &data).unwrap_err();
                assert!(
                    matches!(e, ChunkDamage::Size { .. }),
                    "{compression} {claimed}: {e}"
                );
            }
            let (mut header, data) = chunk(compression, &records, 0);
            header.uncompressed_size = u64::MAX;
            assert!(matches!(
                decompress(&header, &data),
                Err(ChunkDamage::TooLarge(_))
            ));
        }
        let (mut header, data) = chunk("zstd", &records, 0);
        header.compression = "brotli".into();
        assert!(matches!(
            decompress(&header, &data),
            Err(ChunkDamage::Compression(_))
        ));
    }

    #[test]
    fn a_record_length_past_the_chunk_is_damage_at_its_offset() {
        let mut buf = records();
        let second = RECORD_PREFIX + 9;
        for length in [u64::MAX, u64::MAX / 2, 1 << 40, buf.len() as u64] {
            buf[second + 1..second + RECORD_PREFIX].copy_from_slice(&length.to_le_bytes());
            match names(&buf) {
                Err(ChunkDamage::RecordCut { at }) => assert_eq!(at, second),
                other => panic!("length {length}: {other:?}"),
            }
        }
        assert!(matches!(
            names(&buf[..5]),
            Err(ChunkDamage::RecordCut { at: 0 })
        ));
    }
}
