#![doc = include_str!("../README.md")]
// a `pub` item is part of the crate's API, reachable from its root
#![warn(unreachable_pub)]

pub mod action;
pub mod cdr;
pub mod commands;
pub mod domain;
pub mod frames;
pub mod interface;
pub mod msg;
pub mod role;
pub mod translate;
pub mod wire;

/// What can go wrong between the set and the ROS domain.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    #[error("CDR: {0}")]
    Cdr(#[source] cdr_encoding::Error),
    #[error("CDR payload: encapsulation header {found:02x?}, expected CDR_LE 00 01 00 00")]
    Encapsulation { found: [u8; 4] },
    #[error("CDR payload of {len} bytes, shorter than its 4-byte encapsulation header")]
    Short { len: usize },
    #[error("a request on `{key}` without rmw_zenoh's attachment (sequence number, time, GID)")]
    Attachment { key: String },
    #[error("zenoh: {0}")]
    Zenoh(#[source] zenoh::Error),
    #[error(transparent)]
    Transport(tellegen_transport::Error),
    #[error("the commands' task ended: {0}")]
    Commands(#[source] tokio::task::JoinError),
}

pub type Result<T, E = Error> = std::result::Result<T, E>;
