#![doc = include_str!("../README.md")]
// a `pub` item is part of the crate's API, reachable from its root
#![warn(unreachable_pub, missing_docs)]

pub mod codec;
/// The monitoring tools' errors.
pub mod error;
pub mod figure;
pub mod foxglove;
pub mod frame;
pub mod listen;
pub mod mirror;
pub mod plots;
pub mod record;
pub mod recording;
pub mod replay;
pub mod ros2_recording;
pub mod top;
pub mod view;
pub mod web;

pub use error::{Error, Result};
