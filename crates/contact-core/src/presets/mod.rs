//! The settings of the robots contactid knows by name, so that no robot hides in a `Default`.

pub mod iiwa;
