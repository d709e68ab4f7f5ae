#![doc = include_str!("../README.md")]
// a `pub` item is part of the crate's API, reachable from its root
#![warn(unreachable_pub)]

mod bus;
mod port;
mod pty;
mod servo;

pub use bus::{FTDI_PACKET_DATA, Ftdi, RELEASES_KEPT, Release, SimBus, SimBusConfig, SimBusStats};
pub use port::{Pacing, SimPort};
pub use pty::{Hand, PtyBus, describe};
pub use servo::{AMBIENT_TEMPERATURE_RAW, Drive, Fault, GAIN_SCALE, SUPPLY_RAW, SimServo};

/// Errors of the simulated bus.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("simulated bus: {0}")]
    Config(String),
    #[error(transparent)]
    Drive(#[from] tellegen_drive::Error),
}

pub type Result<T, E = Error> = std::result::Result<T, E>;
