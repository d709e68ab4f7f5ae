#![doc = include_str!("../README.md")]
// a `pub` item is part of the crate's API, reachable from its root
#![warn(unreachable_pub, missing_docs)]

mod control;
mod process;
mod settings;

pub use control::{Controller, Gains};
pub use process::{LoopStats, TorqueConfig, run};
pub use settings::{ControlLaw, TorqueSettings};

/// Errors of the torque process.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The model's dynamics failed (a value that is not finite, a singular mass matrix).
    #[error(transparent)]
    Dynamics(#[from] tellegen_dynamics::Error),
    /// The transport failed (a session, a claim of the role, the lease).
    #[error(transparent)]
    Transport(#[from] tellegen_transport::Error),
    /// A setting of `[torque]` out of its range.
    #[error(transparent)]
    Setting(#[from] tellegen_transport::setting::Invalid),
    /// Gains for another number of joints than the model's.
    #[error("gains: gains for {kp} / {kd} joints, the model has {joints}")]
    GainCount {
        /// Proportional gains given.
        kp: usize,
        /// Derivative gains given.
        kd: usize,
        /// The model's joints.
        joints: usize,
    },
    /// A gain that is negative or not finite.
    #[error("gains: gain {0} must be finite and non-negative")]
    Gain(f64),
    /// The loop's thread could not start or panicked.
    #[error(transparent)]
    Loop(Box<tellegen_transport::LoopError<Error>>),
}

/// The torque process's results.
pub type Result<T, E = Error> = std::result::Result<T, E>;
