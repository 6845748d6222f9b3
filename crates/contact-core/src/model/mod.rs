//! The immutable robot model: built once (it may allocate), then shared by every estimator.

mod face_adjacency;
mod face_clusters;
mod inertia;
mod normal_bins;
mod robot;
mod seed_faces;
pub mod surface;
mod urdf;

pub use inertia::{Inertia, InertiaError};
pub use robot::{Joint, MAX_JOINTS, ModelOptions, RobotModel};
pub(crate) use seed_faces::SEED_FACES;
pub use surface::{LineHit, LinkSurface, SurfaceError, SurfaceOptions};
pub use urdf::MeshSource;

use std::path::PathBuf;

/// Why a robot model could not be built.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("cannot read URDF '{path}': {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("malformed URDF: {0}")]
    Urdf(String),
    /// An inertia fragment (`RobotModel::override_inertias`) that does not fit the model.
    #[error("inertia fragment: {0}")]
    InertiaFragment(String),
    #[error(
        "mesh URI '{uri}' uses package '{package}', which is neither in the package paths nor found at {}; \
         give the folder holding '{package}' as a package path",
        tried.iter().map(|p| format!("'{}'", p.display())).collect::<Vec<_>>().join(", ")
    )]
    UnknownPackage {
        package: String,
        uri: String,
        /// The paths tried, in order.
        tried: Vec<PathBuf>,
    },
    /// No tip was given and the URDF has several chains of moving joints.
    #[error(
        "link '{link}' branches into several chains of moving joints, ending at {}; give the tip link",
        tips.iter().map(|t| format!("'{t}'")).collect::<Vec<_>>().join(", ")
    )]
    AmbiguousTip { link: String, tips: Vec<String> },
    #[error("the chain has {found} moving joints; at most {max} are supported")]
    TooManyJoints { found: usize, max: usize },
    #[error("surface of link '{link}': {source}")]
    Surface { link: String, source: SurfaceError },
    #[error("inertia of link '{link}': {source}")]
    Inertia { link: String, source: InertiaError },
}
