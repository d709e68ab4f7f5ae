#![doc = include_str!("../README.md")]
// a `pub` item is part of the crate's API, reachable from its root
#![warn(unreachable_pub, missing_docs)]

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
    /// A set file that cannot be used.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The transport failed (the launcher's session, a claim, the runtime directory).
    #[error(transparent)]
    Transport(#[from] tellegen_transport::Error),
    /// A child could not tie its life to the launcher's.
    #[error("launcher: prctl(PR_SET_PDEATHSIG): {0}")]
    Bind(#[source] nix::Error),
    /// A child whose launcher ended before it was bound to it.
    #[error("launcher: the launcher (pid {pid}) is gone")]
    LauncherGone {
        /// The launcher's pid, as the child was given it.
        pid: String,
    },
    /// No free endpoint for a child to listen on.
    #[error("launcher: no free endpoint like `{like}`: {source}")]
    NoEndpoint {
        /// The endpoint it was to be like (its protocol and host).
        like: String,
        /// Why none could be had.
        #[source]
        source: std::io::Error,
    },
    /// A child that could not be started.
    #[error("launcher: starting `{command}`: {source}")]
    Start {
        /// The command line.
        command: String,
        /// Why it did not start.
        #[source]
        source: std::io::Error,
    },
    /// A child that had ended before its process id could be read.
    #[error("launcher: {} exited at once", .0.name())]
    ExitedAtOnce(Role),
    /// A process that ended before it was live.
    #[error("launcher: {} exited before it was live: {status}", role.name())]
    NotLive {
        /// The process.
        role: Role,
        /// Its exit status.
        status: String,
    },
    /// A process that ended, which the restart policy does not start again.
    #[error("launcher: {} exited ({status}) and the restart policy is {policy:?}", role.name())]
    NoRestart {
        /// The process.
        role: Role,
        /// Its exit status.
        status: String,
        /// `[restart] policy`.
        policy: config::RestartPolicy,
    },
    /// A process that ended once more than `max_restarts` allows.
    #[error("launcher: {} exited ({status}) after {restarts} restarts (max_restarts)", role.name())]
    RestartsSpent {
        /// The process.
        role: Role,
        /// Its last exit status.
        status: String,
        /// Restarts spent.
        restarts: u32,
    },
    /// A lockstep run ([`lockstep`]) could not be set up or run: what and why.
    #[error("launcher: lockstep run{}: {why}", .of.as_deref().map(|s| format!(" of {s}")).unwrap_or_default())]
    Lockstep {
        /// The model or set file it was of, where it had one.
        of: Option<String>,
        /// What went wrong.
        why: Box<lockstep::LockstepFault>,
    },
}

/// The launcher's results.
pub type Result<T, E = Error> = std::result::Result<T, E>;
