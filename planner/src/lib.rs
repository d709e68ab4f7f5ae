#![doc = include_str!("../README.md")]
// a `pub` item is part of the crate's API, reachable from its root
#![warn(unreachable_pub)]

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
    #[error("target ({x:.4}, {y:.4}) m is out of reach (reach {reach:.4} m)")]
    Unreachable { x: f64, y: f64, reach: f64 },
    #[error("no inverse-kinematics solution of ({x:.4}, {y:.4}) m lies within the joint limits")]
    OutsideLimits { x: f64, y: f64 },
    #[error("joint {joint}: position {value:.6} outside its limits [{lower:.6}, {upper:.6}]")]
    PositionLimit {
        joint: usize,
        value: f64,
        lower: f64,
        upper: f64,
    },
    #[error(
        "task time {requested:.4} s is too short for the velocity/acceleration limits ({binding}); minimum feasible time {minimum:.4} s"
    )]
    TooShort {
        requested: f64,
        minimum: f64,
        binding: crate::profile::Binding,
    },
    #[error(
        "joint {joint} has no {what} limit; a trapezoid needs positive finite velocity and acceleration limits"
    )]
    MissingLimit { joint: usize, what: &'static str },
    #[error(
        "inverse kinematics did not reach ({x:.4}, {y:.4}, {z:.4}) m within the joint limits (closest {residual:.6} m away)"
    )]
    NotReached {
        x: f64,
        y: f64,
        z: f64,
        residual: f64,
    },
    #[error("invalid argument: {0}")]
    Invalid(String),
    #[error("model is not a planar 3R arm: {0}")]
    NotPlanar3R(String),
}
