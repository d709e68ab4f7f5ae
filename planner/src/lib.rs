#![doc = include_str!("../README.md")]
// a `pub` item is part of the crate's API, reachable from its root
#![warn(unreachable_pub, missing_docs)]

pub mod case_study;
pub mod dls;
pub mod ik;
pub mod process;
pub mod profile;
mod settings;

pub use settings::PlannerSettings;

/// Errors of planning: every variant says why and, where it exists, what would work.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// A target beyond the arm's reach.
    #[error("target ({x:.4}, {y:.4}) m is out of reach (reach {reach:.4} m)")]
    Unreachable {
        /// The target's x \[m\].
        x: f64,
        /// Its y \[m\].
        y: f64,
        /// The arm's reach \[m\].
        reach: f64,
    },
    /// A target whose every inverse-kinematics solution breaks a joint limit.
    #[error("no inverse-kinematics solution of ({x:.4}, {y:.4}) m lies within the joint limits")]
    OutsideLimits {
        /// The target's x \[m\].
        x: f64,
        /// Its y \[m\].
        y: f64,
    },
    /// A start or goal position outside a joint's limits.
    #[error("joint {joint}: position {value:.6} outside its limits [{lower:.6}, {upper:.6}]")]
    PositionLimit {
        /// The joint (0-based).
        joint: usize,
        /// The position \[rad or m\].
        value: f64,
        /// Its lower limit.
        lower: f64,
        /// Its upper limit.
        upper: f64,
    },
    /// A task time shorter than the velocity and acceleration limits allow.
    #[error(
        "task time {requested:.4} s is too short for the velocity/acceleration limits ({binding}); minimum feasible time {minimum:.4} s"
    )]
    TooShort {
        /// The time asked for \[s\].
        requested: f64,
        /// The shortest feasible \[s\].
        minimum: f64,
        /// The limit that sets it.
        binding: crate::profile::Binding,
    },
    /// A joint with no velocity or acceleration limit.
    #[error(
        "joint {joint} has no {what} limit; a trapezoid needs positive finite velocity and acceleration limits"
    )]
    MissingLimit {
        /// The joint (0-based).
        joint: usize,
        /// `velocity` or `acceleration`.
        what: &'static str,
    },
    /// Inverse kinematics that did not converge within the limits.
    #[error(
        "inverse kinematics did not reach ({x:.4}, {y:.4}, {z:.4}) m within the joint limits (closest {residual:.6} m away)"
    )]
    NotReached {
        /// The target's x \[m\].
        x: f64,
        /// Its y \[m\].
        y: f64,
        /// Its z \[m\].
        z: f64,
        /// How far the closest solution found is from it \[m\].
        residual: f64,
    },
    /// An argument out of its domain (its message names it).
    #[error("invalid argument: {0}")]
    Invalid(String),
    /// A model the planar 3R solver does not apply to (its message says why).
    #[error("model is not a planar 3R arm: {0}")]
    NotPlanar3R(String),
}
