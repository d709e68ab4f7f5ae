#![doc = include_str!("../README.md")]
// a `pub` item is part of the crate's API, reachable from its root
#![warn(unreachable_pub)]

pub mod actuators;
pub mod bringup;
pub mod bus;
pub mod calibrate;
pub mod envelope;
pub mod firmware;
pub mod identify;
pub mod model_check;
pub mod moves;
mod process;
mod settings;

pub use bus::{Bus, BusArm, OpenBus, OpenClient, TakenOver, open_bus, open_client, take_over};
pub use process::{BridgeConfig, BridgeStats, run};
pub use settings::{BridgeSettings, Mode, MotorTable, ServoTable, StaleHold};

/// Errors of the bridge.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Setting(#[from] tellegen_transport::setting::Invalid),
    #[error("invalid configuration: {0}")]
    Config(String),
    #[error(transparent)]
    Dynamics(#[from] tellegen_dynamics::Error),
    #[error(transparent)]
    Drive(#[from] tellegen_drive::Error),
    #[error(transparent)]
    Transport(#[from] tellegen_transport::Error),
    #[error(transparent)]
    Bus(#[from] tellegen_port::BusError),
    #[error(transparent)]
    SimBus(#[from] tellegen_sim_bus::Error),
    #[error(transparent)]
    Encode(#[from] tellegen_herkulex::EncodeError),
    #[error("{0}")]
    Servo(String),
    #[error(transparent)]
    BusUrl(#[from] bus::BusUrlError),
    /// The actuator loop's thread could not start or panicked.
    #[error(transparent)]
    Loop(Box<tellegen_transport::LoopError<Error>>),
}

pub type Result<T, E = Error> = std::result::Result<T, E>;
