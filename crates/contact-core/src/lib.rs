//! # contact-core
//!
//! Where a robot is touched and how hard, from its joint torques alone — D. Popov, *Modeling of physical
//! interactions between a human and a robot with adaptive compliance* (2023), chapter 4.
//!
//! Given joint positions q and external joint torques τ_ext of an n-dof revolute serial arm whose link
//! surfaces are triangle meshes, find the force F and its application point p on link k such that
//! J_k(q, p)ᵀ F = τ (1.11), p ∈ Ω_k (1.14) and F inside the friction cone (1.17).
//!
//! ```no_run
//! use contact_core::{Estimator, RobotModel, presets};
//! let model = RobotModel::iiwa14_2k()?;
//! let mut estimator = Estimator::new(&model, presets::iiwa::config())?;
//! let estimate = estimator.estimate(&[0.1, 0.5, 0.0, -1.2, 0.3, 0.8, 0.0], &[0.0; 7])?;
//! println!("{:?}", estimate.kind());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! [`RobotModel`] is built once and immutable; [`Estimator`] preallocates its workspace and performs no heap
//! allocation per call.
//!
//! ## Feature `sim`
//!
//! Off by default, so that the real-time build (model, kinematics, dynamics, observer, estimator, handling,
//! the planar estimator) has no `rand`. It gives the simulation: the contact simulator (`sim`), the
//! closed-loop arm simulator (`arm_simulation`), the simulated Soft/Hard episodes (`interaction_episodes`),
//! the evaluation protocols (`evaluation`, `tracking_evaluation`) and the planar study
//! (`planar::evaluate_planar`). The CLI, the Python binding, the benches and this crate's tests enable it:
//! `contact-core = { version = "0.1", features = ["sim"] }`.

#![warn(missing_docs)]

mod approach1;
#[cfg(feature = "sim")]
pub mod arm_simulation;
pub mod assets;
mod batch;
pub mod dynamics;
mod error;
mod estimate;
mod estimator;
#[cfg(feature = "sim")]
pub mod evaluation;
pub mod friction;
pub mod handling;
mod history;
#[cfg(feature = "sim")]
pub mod interaction_episodes;
pub mod kinematics;
mod linearised;
pub mod model;
mod numerics;
pub mod observer;
pub mod planar;
pub mod presets;
mod refine;
pub mod series;
#[cfg(feature = "sim")]
mod shoulder_information;
#[cfg(feature = "sim")]
pub mod sim;
mod solution_set;
#[cfg(feature = "sim")]
pub mod tracking_evaluation;
mod wrench;

pub use batch::{BatchError, estimate_batch, estimate_batch_map};
pub use dynamics::{Dynamics, DynamicsError, JointMatrix};
pub use error::{Error, EstimateError, UnknownMethod};
pub use estimate::{
    Candidate, Estimate, FaceMember, Hypothesis, Kind, MAX_CANDIDATES, MAX_FACES, MAX_HYPOTHESES,
    MAX_SEGMENTS, MAX_SET_MEMBERS, Origin, PLAUSIBLE, Reported, Segment, SetMember,
};
pub use estimator::{Config, ConfigError, Estimator, Method};
pub use history::MAX_HISTORY;
pub use kinematics::Kinematics;
pub use model::{Inertia, ModelError, ModelOptions, RobotModel};
pub use observer::{
    DirectEstimate, ExternalTorqueSource, JointFriction, MomentumObserver, ObserverError,
};
pub use presets::iiwa::TORQUE_SIGMA as IIWA_TORQUE_SIGMA;
