#![doc = include_str!("../README.md")]
// a `pub` item is part of the crate's API, reachable from its root
#![warn(unreachable_pub)]

pub mod config;
pub mod launcher;
pub mod lockstep;
pub mod outcome;

pub use config::{ConfigError, Ros2Section, SetConfig};
pub use launcher::{Launch, Role};
pub use outcome::{Outcome, Tracking, Verdict};

/// Errors of the launcher.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Transport(#[from] tellegen_transport::Error),
    #[error("launcher: {0}")]
    Launch(String),
}

pub type Result<T, E = Error> = std::result::Result<T, E>;
