//! Where the bytes of an MCAP file come from while it is walked front to back: a buffer already in memory
//! (the tests, the mutation tests), or a file read as it is walked, so that reading a log costs the memory
//! of one record (a chunk of a few hundred kilobytes), not that of the whole log.

use std::borrow::Cow;
use std::fs::File;
use std::io::{self, BufReader, Read};
use std::path::Path;

/// Bytes read into a file's buffer at a time.
const READ_BUFFER: usize = 1 << 20;

/// The bytes of an MCAP file, taken in order.
pub enum McapBytes<'a> {
    /// A buffer already in memory.
    Buffer {
        /// The whole file.
        bytes: &'a [u8],
        /// The next byte to take.
        at: usize,
    },
    /// A file, read as it is taken.
    File {
        /// The file, buffered [`READ_BUFFER`] bytes at a time.
        reader: BufReader<File>,
        /// Its length when it was opened \[bytes\]: what is read of it.
        len: u64,
        /// The next byte to take.
        at: u64,
    },
}

impl<'a> From<&'a [u8]> for McapBytes<'a> {
    fn from(bytes: &'a [u8]) -> Self {
        McapBytes::Buffer { bytes, at: 0 }
    }
}

impl<'a> From<&'a Vec<u8>> for McapBytes<'a> {
    fn from(bytes: &'a Vec<u8>) -> Self {
        McapBytes::from(&bytes[..])
    }
}

impl McapBytes<'static> {
    /// The file at `path`, as long as it is now (a log still being written is read up to here).
    pub fn open(path: &Path) -> io::Result<Self> {
        let file = File::open(path)?;
        let len = file.metadata()?.len();
        Ok(McapBytes::File {
            reader: BufReader::with_capacity(READ_BUFFER, file),
            len,
            at: 0,
        })
    }
}

impl<'a> McapBytes<'a> {
    /// The file's size in bytes.
    pub fn size(&self) -> u64 {
        match self {
            McapBytes::Buffer { bytes, .. } => bytes.len() as u64,
            McapBytes::File { len, .. } => *len,
        }
    }

    /// Bytes not taken yet.
    pub fn remaining(&self) -> u64 {
        match self {
            McapBytes::Buffer { bytes, at } => (bytes.len() - at) as u64,
            McapBytes::File { len, at, .. } => len - at,
        }
    }

    /// The next `count` bytes, at most [`remaining`](Self::remaining) (callers bound every length read
    /// from the file by it, so nothing larger than the file is ever allocated). A file cut shorter while
    /// it is read gives an `UnexpectedEof` error.
    pub fn take(&mut self, count: u64) -> io::Result<Cow<'a, [u8]>> {
        let count = count.min(self.remaining());
        match self {
            McapBytes::Buffer { bytes, at } => {
                let start = *at;
                *at += count as usize;
                Ok(Cow::Borrowed(&bytes[start..*at]))
            }
            McapBytes::File { reader, at, .. } => {
                let mut out = vec![0; count as usize];
                reader.read_exact(&mut out)?;
                *at += count;
                Ok(Cow::Owned(out))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_and_its_bytes_give_the_same_pieces() {
        let dir = crate::test_support::scratch("mcap-source");
        let path = dir.join("bytes");
        let bytes: Vec<u8> = (0..3000u32).map(|i| (i * 7 % 251) as u8).collect();
        std::fs::write(&path, &bytes).unwrap();
        let mut file = McapBytes::open(&path).unwrap();
        let mut buffer = McapBytes::from(&bytes);
        assert_eq!((file.size(), buffer.size()), (3000, 3000));
        for count in [0, 1, 8, 1000, 2500] {
            let (a, b) = (file.take(count).unwrap(), buffer.take(count).unwrap());
            assert_eq!(a, b);
            assert_eq!(file.remaining(), buffer.remaining());
        }
        // Asked past the end, both give what is left, and then nothing.
        assert_eq!(file.remaining(), 0);
        assert!(file.take(5).unwrap().is_empty() && buffer.take(5).unwrap().is_empty());
        std::fs::remove_dir_all(dir).unwrap();
    }
}
