//! The `[torque]` section of a set file: the torque process's settings, their defaults (stated
//! once, here; `configs/sim.toml` documents them and a test holds the two equal) and their checks.

use std::time::Duration;

use serde::Deserialize;
use tellegen_dynamics::Model;
use tellegen_msgs::ControlMode;
use tellegen_transport::setting::{Invalid, in_range};

use crate::Gains;

/// The control law (`torque.mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControlLaw {
    /// `T = A(q)(q''_d + Kp e + Kd e') + h(q, q')`, `e = q_d - q`.
    ComputedTorque,
    /// `T = A(q_d) q''_d + h(q_d, q'_d)`: no feedback.
    Feedforward,
}

impl From<ControlLaw> for ControlMode {
    /// How a command following the law says it was formed (holding a pose is [`ControlMode::Hold`]).
    fn from(law: ControlLaw) -> ControlMode {
        match law {
            ControlLaw::ComputedTorque => ControlMode::ComputedTorque,
            ControlLaw::Feedforward => ControlMode::Feedforward,
        }
    }
}

/// `[torque]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TorqueSettings {
    /// Control rate \[Hz\].
    pub rate_hz: f64,
    /// The control law (`mode = ...`).
    pub mode: ControlLaw,
    /// Closed-loop natural frequency [rad/s] of the critically damped error dynamics.
    pub omega: f64,
    /// No joint state newer than this \[ms\]: stop commanding. No setpoint newer than this: hold
    /// the pose measured then.
    pub stale_after_ms: f64,
    /// Run the loop thread under `SCHED_FIFO` where permitted (else a warning).
    pub realtime: bool,
}

impl Default for TorqueSettings {
    fn default() -> Self {
        TorqueSettings {
            rate_hz: 500.0,
            mode: ControlLaw::ComputedTorque,
            omega: 15.0,
            stale_after_ms: 20.0,
            realtime: true,
        }
    }
}

impl TorqueSettings {
    /// Every key within its range.
    pub fn validate(&self, _model: &Model) -> Result<(), Invalid> {
        in_range("torque.rate_hz", self.rate_hz, 1.0, 10_000.0)?;
        in_range("torque.omega", self.omega, 0.0, 1000.0)?;
        in_range("torque.stale_after_ms", self.stale_after_ms, 0.1, 10_000.0)
    }

    /// One control period.
    /// The control period (`1 / rate_hz`).
    pub fn period(&self) -> Duration {
        Duration::from_secs_f64(1.0 / self.rate_hz)
    }

    /// How old the newest joint state may be before the process stops commanding.
    pub fn stale_after(&self) -> Duration {
        Duration::from_secs_f64(self.stale_after_ms * 1e-3)
    }

    /// The critically damped gains of `omega` for `n` joints.
    pub fn gains(&self, n: usize) -> Gains {
        Gains::critically_damped(n, self.omega)
    }
}
