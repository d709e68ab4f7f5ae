#![doc = include_str!("../README.md")]
// a `pub` item is part of the crate's API, reachable from its root
#![warn(unreachable_pub, missing_docs)]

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

/// Errors of the transport. Each variant's message names what was wrong (the file, the key, the
/// value); a variant that wraps another library's error prints it in its own message.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// `mode = "client"` with endpoints to listen on.
    #[error(
        "zenoh configuration: mode = \"client\" does not listen (it reaches routers only): \
         remove listen = {listen:?}"
    )]
    ClientListens {
        /// The endpoints it was to listen on.
        listen: Vec<String>,
    },
    /// `mode = "client"` with no router to connect to.
    #[error("zenoh configuration: mode = \"client\" needs a router to connect to (`connect`)")]
    ClientAlone,
    /// A router with no endpoint to listen on.
    #[error(
        "zenoh configuration: a router needs an endpoint to listen on (`--listen`, or `listen` in \
         [zenoh])"
    )]
    RouterDeaf,
    /// A file of `[zenoh.tls]` that cannot be opened.
    #[error(
        "zenoh configuration: zenoh.tls: {what} `{}`: {error} (`tellegen certs --out {}` makes a \
         cell's certificates)",
        file.display(),
        dir.display()
    )]
    TlsFile {
        /// Which file it is (the certificate authority, an identity's certificate or key).
        what: String,
        /// The file.
        file: std::path::PathBuf,
        /// The cell's certificate directory (`[zenoh.tls] dir`).
        dir: std::path::PathBuf,
        /// Why it cannot be opened.
        error: std::io::Error,
    },
    /// A secured process with no identity to present.
    #[error("zenoh configuration: zenoh.tls: no identity given for this process")]
    NoIdentity,
    /// An identity that is not a file stem and a common name.
    #[error("zenoh configuration: identity `{0}`: expected 1-64 of a-z, 0-9, _ and -")]
    Identity(String),
    /// A value Zenoh's configuration refused at `key`.
    #[error("zenoh configuration: {key}: {error}")]
    ZenohKey {
        /// The key of Zenoh's configuration (`transport/link/tls/...`).
        key: String,
        /// Zenoh's reason.
        error: zenoh::Error,
    },
    /// An access-control file that cannot be read or is not one.
    #[error("zenoh configuration: access control file `{}`: {why}", file.display())]
    AccessControl {
        /// The file.
        file: std::path::PathBuf,
        /// What is wrong (it cannot be read, its JSON5, its keys).
        why: String,
    },
    /// An endpoint this build cannot use.
    #[error("zenoh configuration: endpoint `{endpoint}`: {why}")]
    Endpoint {
        /// The endpoint as written.
        endpoint: String,
        /// What is wrong with it.
        why: String,
    },
    /// `tellegen certs` with nothing to issue.
    #[error("certificates: no identity to issue")]
    NothingToIssue,
    /// `tellegen certs` with no host to name in the certificates.
    #[error("certificates: no host: a certificate names the hosts it is reached at")]
    NoHost,
    /// A host that is not a host name or an address.
    #[error("certificates: host `{0}`: not a host name or address")]
    Host(String),
    /// A certificate or key file that exists, cannot be read or written, or does not parse.
    #[error("certificates: {}: {why}", file.display())]
    CertificateFile {
        /// The file.
        file: std::path::PathBuf,
        /// What is wrong with it.
        why: String,
    },
    /// An error of a Zenoh session (opening, declaring, putting, closing).
    #[error("zenoh: {0}")]
    Zenoh(zenoh::Error),
    /// A publisher's sender thread that could not be started.
    #[error("zenoh: starting a sender thread: {0}")]
    SenderThread(std::io::Error),
    /// A reply to a request that does not decode as the key's reply type.
    #[error("zenoh: reply on `{key}`: {error}")]
    Reply {
        /// The key asked.
        key: String,
        /// Why the reply does not decode.
        error: tellegen_msgs::DecodeError,
    },
    /// A request answered with an error.
    #[error("zenoh: `{key}` answered with an error: {message}")]
    Refused {
        /// The key asked.
        key: String,
        /// The answer's text.
        message: String,
    },
    /// An iceoryx2 call that failed: what was done, and iceoryx2's error (its `Debug` text, as
    /// its error types have no other).
    #[error("iceoryx2: {what}: {error}")]
    Iceoryx {
        /// What was being done (a node, a service, a port, a sample).
        what: String,
        /// iceoryx2's error.
        error: String,
    },
    /// A shared-memory directory whose event sockets would exceed the socket path limit.
    #[error(
        "iceoryx2: the shared-memory directory `{root}` is too long for iceoryx2's event sockets \
         (at most {max} characters): set TELLEGEN_RUNTIME_DIR to a shorter directory"
    )]
    ShmDirTooLong {
        /// The directory.
        root: String,
        /// The longest it may be.
        max: usize,
    },
    /// A message larger than a shared-memory slot.
    #[error(
        "iceoryx2: `{topic}`: a {len}-byte message exceeds the {max}-byte shared-memory slot",
        max = MAX_LOCAL_PAYLOAD
    )]
    TooLarge {
        /// The topic (its iceoryx2 service).
        topic: String,
        /// The message's encoded length.
        len: usize,
    },
    /// The operating system gave no random numbers (for a set's shared-memory prefix).
    #[error("iceoryx2: no random numbers: {0}")]
    Random(getrandom::Error),
    /// A request that no process answered in time.
    #[error("no reply on `{key}` within {timeout:?}")]
    NoReply {
        /// The key asked.
        key: String,
        /// How long the request waited.
        timeout: std::time::Duration,
    },
    /// A process that did not become alive in time.
    #[error("no process `{suffix}` became alive within {timeout:?}")]
    NotAlive {
        /// The end of its liveliness key (`torque/0`).
        suffix: String,
        /// How long it was waited for.
        timeout: std::time::Duration,
    },
    /// A publication that no subscriber matched in time.
    #[error("no subscriber on `{key}` within {timeout:?}")]
    NoSubscriber {
        /// The key published.
        key: String,
        /// How long it was waited for.
        timeout: std::time::Duration,
    },
    /// A subscription whose session has closed.
    #[error("the subscription on `{key}` is closed")]
    Closed {
        /// The key subscribed to.
        key: String,
    },
    /// A role of the robot that another process on this host holds.
    #[error(
        "a {role} of robot `{robot}` is already running on this host ({holder}): stop it first, \
         or give this one another robot id (--robot)"
    )]
    Claimed {
        /// The role (`bridge`, `torque`, `planner`).
        role: String,
        /// The robot.
        robot: String,
        /// Who holds it, as its lock file says (its process id).
        holder: String,
    },
    /// A lease (the right to command) that another process holds.
    #[error(
        "the lease on `{key}` is held by {holder}: another process commands this robot; stop it \
         first, or give this one another robot id (--robot)"
    )]
    LeaseHeld {
        /// The lease's key.
        key: String,
        /// Its holder, as the grantor named it.
        holder: String,
    },
    /// The set's runtime directory, or a file in it, that cannot be used.
    #[error("runtime directory {}: {message}", path.display())]
    RunDir {
        /// The directory or file.
        path: std::path::PathBuf,
        /// What is wrong (it cannot be made, locked, read; it is not private).
        message: String,
    },
}

/// The transport's results.
pub type Result<T, E = Error> = std::result::Result<T, E>;
