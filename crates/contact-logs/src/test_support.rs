//! Fixtures shared by the command tests.

use std::collections::BTreeMap;
use std::path::PathBuf;

use contact_core::{RobotModel, assets};
use mcap::records::Record;

/// The bundled iiwa 14 with its 2k-triangle meshes.
pub fn iiwa_2k() -> RobotModel {
    crate::robot_files::load_robot(
        Some(&assets::iiwa14_2k_urdf()),
        &contact_core::ModelOptions::default(),
    )
    .expect("bundled model")
}

/// A fresh scratch folder for one test, named after it and this process.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("contactid-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp folder");
    dir
}

/// The messages of each topic of an MCAP file, in file order.
pub fn messages(buf: &[u8]) -> BTreeMap<String, Vec<Vec<u8>>> {
    let mut topics = BTreeMap::new();
    let mut out: BTreeMap<String, Vec<Vec<u8>>> = BTreeMap::new();
    crate::mcap_file::for_each_record(buf, |record| match record {
        Record::Channel(c) => {
            topics.insert(c.id, c.topic.clone());
        }
        Record::Message { header, data } => {
            out.entry(topics[&header.channel_id].clone())
                .or_default()
                .push(data.to_vec());
        }
        _ => {}
    })
    .expect("a readable MCAP file");
    out
}
