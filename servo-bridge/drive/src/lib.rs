#![doc = include_str!("../README.md")]
// a `pub` item is part of the crate's API, reachable from its root
#![warn(unreachable_pub)]

mod arm;
pub mod motor;

pub use arm::{ArmSim, Brake};
pub use motor::{JointServo, Motor};

/// Errors of the drive model.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("initial pose: {0}")]
    Pose(String),
    #[error(transparent)]
    Dynamics(#[from] tellegen_dynamics::Error),
}

pub type Result<T, E = Error> = std::result::Result<T, E>;
