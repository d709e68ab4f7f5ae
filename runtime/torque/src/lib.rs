#![doc = include_str!("../README.md")]
// a `pub` item is part of the crate's API, reachable from its root
#![warn(unreachable_pub)]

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
    #[error(transparent)]
    Dynamics(#[from] tellegen_dynamics::Error),
    #[error(transparent)]
    Transport(#[from] tellegen_transport::Error),
    #[error(transparent)]
    Setting(#[from] tellegen_transport::setting::Invalid),
    #[error("gains: gains for {kp} / {kd} joints, the model has {joints}")]
    GainCount { kp: usize, kd: usize, joints: usize },
    #[error("gains: gain {0} must be finite and non-negative")]
    Gain(f64),
    /// The loop's thread could not start or panicked.
    #[error(transparent)]
    Loop(Box<tellegen_transport::LoopError<Error>>),
}

pub type Result<T, E = Error> = std::result::Result<T, E>;
