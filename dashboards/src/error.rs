use std::path::PathBuf;

/// Errors of the monitoring tools.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file that cannot be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A recording that cannot be written.
    #[error("{path}: writing MCAP: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The MCAP writer's reason.
        source: mcap::McapError,
    },
    /// A file that is not MCAP.
    #[error("{path}: not an MCAP file (no MCAP magic at byte 0)")]
    NotMcap {
        /// The file.
        path: PathBuf,
    },
    /// A recording with no message that can be replayed.
    #[error("{path}: no message to replay{}", damage.as_ref().map(|d| format!(" (damaged: {d})")).unwrap_or_default())]
    NothingToReplay {
        /// The file.
        path: PathBuf,
        /// Where it is damaged, if it is.
        damage: Option<String>,
    },
    /// A Zenoh call that failed: what was done, and Zenoh's reason.
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// The transport failed (the session, a liveliness wait).
    #[error(transparent)]
    Transport(#[from] tellegen_transport::Error),
    /// The HTTP server could not listen.
    #[error("http://{addr}: {source}")]
    Http {
        /// The address.
        addr: std::net::SocketAddr,
        /// Why.
        source: std::io::Error,
    },
    /// A figure that could not be drawn.
    #[error("plot: {0}")]
    Plot(String),
    /// The Foxglove server failed.
    #[error("Foxglove: {what}: {source}")]
    Foxglove {
        /// What it was doing.
        what: String,
        /// The Foxglove SDK's reason.
        source: foxglove::FoxgloveError,
    },
    /// The ROS 2 translation failed.
    #[error("ROS 2: {0}")]
    Ros2(#[from] tellegen_ros2::Error),
}

/// The monitoring tools' results.
pub type Result<T> = std::result::Result<T, Error>;
