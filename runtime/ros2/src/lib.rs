#![doc = include_str!("../README.md")]
// a `pub` item is part of the crate's API, reachable from its root
#![warn(unreachable_pub, missing_docs)]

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
    /// A CDR body that does not encode or decode as its type.
    #[error("CDR: {0}")]
    Cdr(#[source] cdr_encoding::Error),
    /// A payload that is not little-endian plain CDR.
    #[error("CDR payload: encapsulation header {found:02x?}, expected CDR_LE 00 01 00 00")]
    Encapsulation {
        /// The payload's first four bytes.
        found: [u8; 4],
    },
    /// A payload shorter than its encapsulation header.
    #[error("CDR payload of {len} bytes, shorter than its 4-byte encapsulation header")]
    Short {
        /// Its length.
        len: usize,
    },
    /// A service request without rmw_zenoh's attachment.
    #[error("a request on `{key}` without rmw_zenoh's attachment (sequence number, time, GID)")]
    Attachment {
        /// The service's key.
        key: String,
    },
    /// A session on the ROS domain failed.
    #[error("zenoh: {0}")]
    Zenoh(#[source] zenoh::Error),
    /// The session on the set failed.
    #[error(transparent)]
    Transport(tellegen_transport::Error),
    /// The task that takes commands panicked or was cancelled.
    #[error("the commands' task ended: {0}")]
    Commands(#[source] tokio::task::JoinError),
}

/// The ROS 2 role's results.
pub type Result<T, E = Error> = std::result::Result<T, E>;
