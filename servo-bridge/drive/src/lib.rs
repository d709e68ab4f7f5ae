#![doc = include_str!("../README.md")]
// a `pub` item is part of the crate's API, reachable from its root
#![warn(unreachable_pub, missing_docs)]

mod arm;
pub mod motor;

pub use arm::{ArmSim, Brake};
pub use motor::{JointServo, Motor};

/// Errors of the drive model.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An initial pose the arm cannot take (its length, a value that is not finite).
    #[error("initial pose: {0}")]
    Pose(String),
    /// The arm's dynamics failed (a singular mass matrix, a value that is not finite).
    #[error(transparent)]
    Dynamics(#[from] tellegen_dynamics::Error),
}

/// The drive model's results.
pub type Result<T, E = Error> = std::result::Result<T, E>;
