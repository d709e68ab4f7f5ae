//! # tellegen-planner
//!
//! Inverse kinematics and joint trajectories that enforce the joint limits. The computation
//! ([`dls`], [`ik`], [`profile`]) is pure, without IO; [`process`] is the planner process around it.
//!
//! * [`dls`]: damped-least-squares inverse kinematics of the tool point for any chain, within the
//!   joint limits;
//! * [`ik`]: closed-form inverse kinematics of the paper's planar 3R arm with the redundancy
//!   resolved by a stated criterion (minimum feasible task time under the trapezoid limits);
//! * [`process`]: the planner process, `run(config, shutdown)`: tasks over a Zenoh queryable,
//!   setpoints at the control rate, task status;
//! * [`profile`]: synchronised trapezoidal velocity profiles (all joints share the acceleration
//!   phase, so the motion is a straight line in joint space) that enforce velocity, acceleration
//!   and position limits, or refuse the task with the reason and the minimum feasible time.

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
