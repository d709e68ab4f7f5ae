//! # tellegen-sim-bus
//!
//! The simulated HerkuleX bus: byte-level emulated DRS-0101 servos ([`SimServo`]) on one wire
//! with its timing ([`SimBus`]), their drives moving the arm through the dynamics core
//! ([`tellegen_drive`]). A host reaches it through the same [`tellegen_port::Port`] as a real
//! serial port: in this process ([`SimPort`], in lockstep or paced by the wall clock), or from
//! any serial client through a pseudo-terminal ([`PtyBus`], `tellegen sim-bus --pty`).
//!
//! The bus is configured by the query of a `sim://` URL ([`SimBusConfig::from_query`]).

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
