#![doc = include_str!("../README.md")]
// a `pub` item is part of the crate's API, reachable from its root
#![warn(unreachable_pub)]

pub mod access_log;
mod config;
pub mod control_loop;
pub mod lease;
mod local;
mod node;
pub mod pki;
mod publisher;
mod query;
pub mod realtime;
pub mod router;
pub mod rundir;
pub mod setting;
mod subscriber;
mod tally;
mod ticker;
mod watchdog;

pub use config::{
    Local, Mode, TlsConfig, TransportConfig, ZenohConfig, free_endpoint_like, free_tcp_endpoint,
};
pub use control_loop::{Cycle, LoopError, LoopHandle, LoopSpec, LoopTiming, Tick, Wake};
pub use lease::{Grantor, Holder, LeaseView};
pub use local::{MAX_LOCAL_PAYLOAD, ScopeHeld, ShmScope, remove_stale_resources};
pub use node::{Node, Stamp, closing_noise, unix_now_ns};
pub use publisher::{LoopPublisher, Publisher};
pub use query::{Queryable, Request};
pub use realtime::Deadlines;
pub use rundir::{ClaimWatch, RunDir};
pub use subscriber::{Subscriber, SubscriberStats};
pub use tally::Tally;
pub use tellegen_msgs::{Key, Message, RobotId, Source};
pub use ticker::Ticker;
pub use watchdog::{PeerEvent, Watchdog};

/// Errors of the transport.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("zenoh configuration: {0}")]
    Config(String),
    #[error("certificates: {0}")]
    Certificates(String),
    #[error("zenoh: {0}")]
    Zenoh(String),
    #[error("iceoryx2: {0}")]
    Local(String),
    #[error("no reply on `{key}` within {timeout:?}")]
    NoReply {
        key: String,
        timeout: std::time::Duration,
    },
    #[error("no process `{suffix}` became alive within {timeout:?}")]
    NotAlive {
        suffix: String,
        timeout: std::time::Duration,
    },
    #[error("no subscriber on `{key}` within {timeout:?}")]
    NoSubscriber {
        key: String,
        timeout: std::time::Duration,
    },
    #[error("the subscription on `{key}` is closed")]
    Closed { key: String },
    #[error(
        "a {role} of robot `{robot}` is already running on this host ({holder}): stop it first, \
         or give this one another robot id (--robot)"
    )]
    Claimed {
        role: String,
        robot: String,
        holder: String,
    },
    #[error(
        "the lease on `{key}` is held by {holder}: another process commands this robot; stop it \
         first, or give this one another robot id (--robot)"
    )]
    LeaseHeld { key: String, holder: String },
    #[error("runtime directory {}: {message}", path.display())]
    RunDir {
        path: std::path::PathBuf,
        message: String,
    },
}

impl Error {
    pub(crate) fn zenoh(e: impl std::fmt::Display) -> Self {
        Error::Zenoh(e.to_string())
    }
}

pub type Result<T, E = Error> = std::result::Result<T, E>;
