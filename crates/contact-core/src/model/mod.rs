//! The immutable robot model: built once (it may allocate), then shared by every estimator.

mod face_adjacency;
mod face_clusters;
mod inertia;
mod io;
mod normal_bins;
mod robot;
mod seed_faces;
pub mod surface;
mod surface_patches;

pub use inertia::{Inertia, InertiaError};
pub use io::MeshSource;
pub use robot::{Joint, MAX_JOINTS, ModelOptions, RobotModel};
pub(crate) use seed_faces::SEED_FACES;
pub use surface::{LineHit, LinkSurface, SurfaceError, SurfaceOptions};

use std::path::PathBuf;

/// Why a robot model could not be built.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The URDF file could not be read.
    #[error("cannot read URDF '{path}': {source}")]
    Io {
        /// The URDF file's path.
        path: PathBuf,
        /// The reading error.
        source: std::io::Error,
    },
    /// The URDF does not parse, or does not describe a usable chain (the message says why).
    #[error("malformed URDF: {0}")]
    Urdf(String),
    /// An inertia fragment (`RobotModel::override_inertias`) that does not fit the model.
    #[error("inertia fragment: {0}")]
    InertiaFragment(String),
    /// A `package://` mesh URI names a package found nowhere.
    #[error(
        "mesh URI '{uri}' uses package '{package}', which is neither in the package paths nor found at {}; \
         give the folder holding '{package}' as a package path",
        tried.iter().map(|p| format!("'{}'", p.display())).collect::<Vec<_>>().join(", ")
    )]
    UnknownPackage {
        /// The package name in the URI.
        package: String,
        /// The mesh URI, as the URDF gives it.
        uri: String,
        /// The paths tried, in order.
        tried: Vec<PathBuf>,
    },
    /// No tip was given and the URDF has several chains of moving joints.
    #[error(
        "link '{link}' branches into several chains of moving joints, ending at {}; give the tip link",
        tips.iter().map(|t| format!("'{t}'")).collect::<Vec<_>>().join(", ")
    )]
    AmbiguousTip {
        /// The link where the chains branch.
        link: String,
        /// The end link of each chain.
        tips: Vec<String>,
    },
    /// The chain has more moving joints than [`MAX_JOINTS`].
    #[error("the chain has {found} moving joints; at most {max} are supported")]
    TooManyJoints {
        /// The chain's number of moving joints.
        found: usize,
        /// [`MAX_JOINTS`].
        max: usize,
    },
    /// A link's mesh could not become its surface.
    #[error("surface of link '{link}': {source}")]
    Surface {
        /// The URDF name of the link.
        link: String,
        /// Why its mesh was rejected.
        source: SurfaceError,
    },
    /// A link's inertia, from the URDF or given later, is not physical.
    #[error("inertia of link '{link}': {source}")]
    Inertia {
        /// The URDF name of the link.
        link: String,
        /// Why the inertia is not physical.
        source: InertiaError,
    },
}
