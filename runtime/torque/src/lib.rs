//! # tellegen-torque
//!
//! The torque process. Every control period it takes the newest measured joint state and the
//! newest setpoint and publishes a torque command and the joint reactions:
//!
//! * computed torque: `T = A(q)(q''_d + Kp e + Kd e') + h(q, q')`, `e = q_d - q`, evaluated as one
//!   inverse-dynamics call at the commanded acceleration `q''_d + Kp e + Kd e'`;
//! * feedforward: `T = A(q_d) q''_d + h(q_d, q'_d)`.
//!
//! Without a setpoint it holds the first measured pose; when setpoints stop for `stale_after`
//! (the planner is lost) it holds the pose measured then, and follows them again when they
//! return. Without a joint state newer than `stale_after` it publishes nothing (the bridge's own
//! command timeout then puts the servos in their safe state) and says why, once per episode.

mod control;
mod process;
mod settings;

pub use control::{Controller, Gains};
pub use process::{LoopStats, TorqueConfig, run};
pub use settings::{ControlLaw, TorqueSettings};

/// Errors of the torque process.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Dynamics(#[from] tellegen_dynamics::Error),
    #[error(transparent)]
    Transport(#[from] tellegen_transport::Error),
    #[error(transparent)]
    Setting(#[from] tellegen_transport::setting::Invalid),
    #[error("gains: {0}")]
    Gains(String),
    /// The loop's thread could not start or panicked.
    #[error(transparent)]
    Loop(Box<tellegen_transport::LoopError<Error>>),
}

pub type Result<T, E = Error> = std::result::Result<T, E>;
