use std::path::PathBuf;

/// Errors of the monitoring tools.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: writing MCAP: {source}")]
    Write {
        path: PathBuf,
        source: mcap::McapError,
    },
    #[error("{path}: not an MCAP file (no MCAP magic at byte 0)")]
    NotMcap { path: PathBuf },
    #[error("{path}: no message to replay{}", damage.as_ref().map(|d| format!(" (damaged: {d})")).unwrap_or_default())]
    NothingToReplay {
        path: PathBuf,
        damage: Option<String>,
    },
    #[error("zenoh: {0}")]
    Zenoh(String),
    #[error(transparent)]
    Transport(#[from] tellegen_transport::Error),
    #[error("http://{addr}: {source}")]
    Http {
        addr: std::net::SocketAddr,
        source: std::io::Error,
    },
    #[error("plot: {0}")]
    Plot(String),
    #[error("Foxglove: {what}: {source}")]
    Foxglove {
        what: String,
        source: foxglove::FoxgloveError,
    },
    #[error("ROS 2: {0}")]
    Ros2(#[from] tellegen_ros2::Error),
}

pub type Result<T> = std::result::Result<T, Error>;
