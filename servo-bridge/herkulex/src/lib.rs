#![doc = include_str!("../README.md")]
// a `pub` item is part of the crate's API, reachable from its root
#![warn(unreachable_pub, missing_docs)]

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
