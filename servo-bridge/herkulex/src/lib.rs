//! # tellegen-herkulex
//!
//! The HerkuleX DRS-0101 serial protocol without IO (no serial port, no async, no clock): bytes
//! in, packets out, and typed values both ways. The protocol facts and checked byte vectors are
//! in `PROTOCOL.md` beside this crate; every vector is a test.
//!
//! - [`packet`]: framing, checksums, the streaming [`Decoder`] (any chunking, resynchronises after
//!   garbage, reports defects as values).
//! - [`command`]: [`Request`] and [`Ack`], encoded by the host and decoded by a device, and the
//!   other way round (the simulated servos use the device side). Packets, requests and ACKs hold
//!   their bytes in place ([`ArrayVec`], within the 223 bytes of a packet): nothing allocates.
//! - [`registers`]: the EEP and RAM map with addresses, sizes, access and defaults.
//! - [`status`]: the status error and detail flags.
//! - [`units`]: counts <-> rad, differential position <-> rad/s, PWM duty, playtime, voltage, baud.
//!
//! ```
//! use tellegen_herkulex::{Decoder, Request, registers::Memory};
//! let bytes = Request::Read { memory: Memory::Ram, addr: 58, len: 2 }.to_packet(0xFD)?.to_bytes()?;
//! assert_eq!(bytes, [0xFF, 0xFF, 0x09, 0xFD, 0x04, 0xC8, 0x36, 0x3A, 0x02]);
//! let mut d = Decoder::new();
//! d.push(&bytes[..4]);
//! assert_eq!(d.decode()?, None); // need more
//! d.push(&bytes[4..]);
//! let p = d.decode()?.expect("a packet");
//! assert_eq!(Request::from_packet(&p)?, Request::Read { memory: Memory::Ram, addr: 58, len: 2 });
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod command;
mod error;
pub mod packet;
pub mod registers;
pub mod status;
pub mod units;

pub use arrayvec::ArrayVec;
pub use command::{
    Ack, Goal, Jog, Jogs, ReadReply, RegisterBytes, Request, Set, TimedJog, TimedJogs, WriteBytes,
};
pub use error::{EncodeError, FrameError, ParseError};
pub use packet::{BROADCAST, Command, Decoder, Kind, Packet};
pub use status::{Status, StatusDetail, StatusError};
