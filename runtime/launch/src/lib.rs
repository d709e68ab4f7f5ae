#![doc = include_str!("../README.md")]
// a `pub` item is part of the crate's API, reachable from its root
#![warn(unreachable_pub)]

pub mod config;
pub mod launcher;
pub mod lockstep;
mod monitor;
pub mod outcome;
mod supervisor;

pub use config::{ConfigError, Ros2Section, SetConfig};
pub use launcher::{Launch, Role};
pub use outcome::{Outcome, Tracking, Verdict};

/// Errors of the launcher.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Transport(#[from] tellegen_transport::Error),
    #[error("launcher: prctl(PR_SET_PDEATHSIG): {0}")]
    Bind(#[source] nix::Error),
    #[error("launcher: the launcher (pid {pid}) is gone")]
    LauncherGone { pid: String },
    #[error("launcher: no free endpoint like `{like}`: {source}")]
    NoEndpoint {
        like: String,
        #[source]
        source: std::io::Error,
    },
    #[error("launcher: starting `{command}`: {source}")]
    Start {
        command: String,
        #[source]
        source: std::io::Error,
    },
    #[error("launcher: {} exited at once", .0.name())]
    ExitedAtOnce(Role),
    #[error("launcher: {} exited before it was live: {status}", role.name())]
    NotLive { role: Role, status: String },
    #[error("launcher: {} exited ({status}) and the restart policy is {policy:?}", role.name())]
    NoRestart {
        role: Role,
        status: String,
        policy: config::RestartPolicy,
    },
    #[error("launcher: {} exited ({status}) after {restarts} restarts (max_restarts)", role.name())]
    RestartsSpent {
        role: Role,
        status: String,
        restarts: u32,
    },
    /// A lockstep run ([`lockstep`]) could not be set up or run: what and why.
    #[error("launcher: lockstep run{}: {why}", .of.as_deref().map(|s| format!(" of {s}")).unwrap_or_default())]
    Lockstep { of: Option<String>, why: String },
}

pub type Result<T, E = Error> = std::result::Result<T, E>;
