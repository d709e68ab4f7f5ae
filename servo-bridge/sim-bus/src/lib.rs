#![doc = include_str!("../README.md")]
// a `pub` item is part of the crate's API, reachable from its root
#![warn(unreachable_pub, missing_docs)]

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
    /// A setting of the bus that is out of range or does not fit the arm (its message names
    /// the setting and the value).
    #[error("simulated bus: {0}")]
    Config(String),
    /// The arm's simulation failed (a pose it cannot take, its dynamics).
    #[error(transparent)]
    Drive(#[from] tellegen_drive::Error),
}

/// The simulated bus's results.
pub type Result<T, E = Error> = std::result::Result<T, E>;
