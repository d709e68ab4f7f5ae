//! # tellegen-drive
//!
//! What a servo's drive does to the joint it moves, and the arm those joints make up, as both
//! sides of the bus model them: the simulated servos apply it, the bridge inverts it.
//!
//! - [`motor`]: the DC motor behind its gearbox at the output shaft ([`Motor`]) and how joint i
//!   of the model is driven by a servo ([`JointServo`]: id, sense, zero, gear).
//! - [`ArmSim`]: the arm's forward dynamics (the dynamics core) integrated by classical
//!   Runge-Kutta, without allocation per step.
//!
//! Below the bridge and the simulated bus alike; no IO, no clock.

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
