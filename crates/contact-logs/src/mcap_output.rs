//! An MCAP file or rosbag2 bag being written: under a partial name until it is complete, so that nothing
//! half-written is ever left under the name a user asked for.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use crate::Error;
use crate::output_files::PartialFile;
use crate::rosbag2;

/// An MCAP file being written as `OUT.mcap.partial` next to its destination and renamed onto it by
/// [`finish`](Self::finish), so that a reader never sees a half-written file under the final name; dropped
/// unfinished (an error on the way), the partial file is removed ([`PartialFile`]). Chunks of 128 KiB: a
/// file damaged later loses little of what comes before the damage. A rosbag2 bag is the folder
/// `OUT.partial` holding `OUT_0.mcap` (profile `ros2`) and, once finished, its `metadata.yaml`, renamed
/// onto `OUT`.
pub struct McapOutput {
    writer: mcap::Writer<BufWriter<File>>,
    temp: PartialFile,
    /// The storage file's name inside the bag folder, for a bag.
    bag_file: Option<String>,
}

impl McapOutput {
    /// `force` replaces a partial file left by a killed run (the destination itself was checked by
    /// [`check_outputs`](crate::output_files::check_outputs)).
    pub fn create(destination: &Path, force: bool, bag: bool) -> Result<Self, Error> {
        let options = mcap::WriteOptions::new()
            .chunk_size(Some(128 * 1024))
            .compression_level(1);
        let (temp, file, bag_file, options) = if bag {
            let temp = PartialFile::create_dir(destination, force)?;
            let stem = destination
                .file_name()
                .unwrap_or_default()
                .to_string_lossy();
            let name = format!("{stem}_0.mcap");
            let path = temp.path().join(&name);
            let file = File::create_new(&path).map_err(|source| Error::Write {
                path: path.clone(),
                source,
            })?;
            (temp, file, Some(name), options.profile("ros2"))
        } else {
            let (temp, file) = PartialFile::create(destination, force)?;
            (temp, file, None, options)
        };
        let writer = options
            .create(BufWriter::new(file))
            .map_err(|source| Error::McapWrite {
                path: temp.path().to_path_buf(),
                source,
            })?;
        Ok(Self {
            writer,
            temp,
            bag_file,
        })
    }

    /// The writer's error `source`, naming the partial file.
    fn error(&self, source: mcap::McapError) -> Error {
        Error::McapWrite {
            path: self.temp.path().to_path_buf(),
            source,
        }
    }

    /// A schema `name` of `encoding` ("ros2msg", "jsonschema", …) with its text `data`; its id.
    pub fn schema(&mut self, name: &str, encoding: &str, data: &[u8]) -> Result<u16, Error> {
        let id = self.writer.add_schema(name, encoding, data);
        id.map_err(|e| self.error(e))
    }

    /// A channel of `schema` (0: schemaless) on `topic`.
    pub fn channel(
        &mut self,
        schema: u16,
        topic: &str,
        encoding: &str,
        metadata: &BTreeMap<String, String>,
    ) -> Result<u16, Error> {
        let id = self.writer.add_channel(schema, topic, encoding, metadata);
        id.map_err(|e| self.error(e))
    }

    /// One message on `channel`, logged and published at `time` [ns].
    pub fn write(
        &mut self,
        channel: u16,
        sequence: u32,
        time: u64,
        data: &[u8],
    ) -> Result<(), Error> {
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence,
            log_time: time,
            publish_time: time,
        };
        self.write_with_header(&header, data)
    }

    /// One message with its header as given (a copied message keeps its sequence and times).
    pub fn write_with_header(
        &mut self,
        header: &mcap::records::MessageHeader,
        data: &[u8],
    ) -> Result<(), Error> {
        let written = self.writer.write_to_known_channel(header, data);
        written.map_err(|e| self.error(e))
    }

    /// An attachment, as read from an input.
    pub fn attach(&mut self, attachment: &mcap::Attachment<'_>) -> Result<(), Error> {
        let written = self.writer.attach(attachment);
        written.map_err(|e| self.error(e))
    }

    /// A metadata record, as read from an input.
    pub fn metadata(&mut self, metadata: &mcap::records::Metadata) -> Result<(), Error> {
        let written = self.writer.write_metadata(metadata);
        written.map_err(|e| self.error(e))
    }

    /// Writes the summary and footer, flushes, and renames the file onto its destination.
    pub fn finish(mut self) -> Result<(), Error> {
        let summary = self.writer.finish().map_err(|e| self.error(e))?;
        let Self {
            writer,
            temp,
            bag_file,
        } = self;
        writer.into_inner().flush().map_err(|source| Error::Write {
            path: temp.path().to_path_buf(),
            source,
        })?;
        if let Some(name) = bag_file {
            let path = temp.path().join("metadata.yaml");
            std::fs::write(&path, rosbag2::metadata_yaml(&name, &summary))
                .map_err(|source| Error::Write { path, source })?;
        }
        temp.commit()
    }
}
