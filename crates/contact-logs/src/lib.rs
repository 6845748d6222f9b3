//! contactid's log pipeline: robot logs in, contact estimates out, the same code for the `contactid`
//! command line and for Python (`contactid.logs`).
//!
//! A log is an MCAP file ([`mcap_source`], [`mcap_file`]: read front to back, a damaged file up to the
//! byte where it breaks) holding `sensor_msgs/msg/JointState` messages ([`ros_messages`], CDR or JSON).
//! [`estimate::run`] pairs its joint states with its external torques τ_ext by log time and joint name (or
//! computes τ_ext from the raw joint measurements with the momentum observer), estimates every pair with
//! history — the log cut into pieces where no contact is felt, estimated in parallel with the results of
//! one pass — and writes the estimates into a new MCAP file or rosbag2 bag ([`mcap_output`],
//! [`contact_messages`]) under a partial name renamed when complete ([`output_files`]). It returns an
//! [`estimate::Report`]: what was read, paired, estimated and skipped, the contact episodes
//! ([`episodes`], also stored in the output), and the accuracy against the log's truth when it has one.
//!
//! [`estimate::EstimateArgs`] are the options of `contactid estimate`, parsed by clap for the command line
//! and for Python alike, so that there is one list of them.
//!
//! Every failure is an [`Error`]: its message names the file, option or joint as the user gave it, its
//! source keeps what went wrong underneath (the `io::Error`, the MCAP reader's or writer's error, the
//! core's).

#![warn(missing_docs)]

mod contact_messages;
pub mod episodes;
mod error;
pub mod error_distribution;
pub mod estimate;
mod mcap_chunk;
pub mod mcap_file;
#[cfg(test)]
mod mcap_mutation_tests;
pub mod mcap_output;
pub mod mcap_source;
pub mod output_files;
mod paired_samples;
pub mod progress;
pub mod robot_files;
pub mod ros_messages;
mod rosbag2;
#[cfg(any(test, feature = "test-support"))]
pub mod test_support;

pub use error::Error;
