//! The `[planner]` section of a set file: the planner process's settings, their defaults (stated
//! once, here; `configs/sim.toml` documents them and a test holds the two equal) and their checks.

use std::time::Duration;

use serde::Deserialize;
use tellegen_dynamics::Model;
use tellegen_transport::setting::{Invalid, in_range};

/// `[planner]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerSettings {
    /// Setpoint rate \[Hz\].
    pub rate_hz: f64,
    /// Largest joint error at which a task counts as completed [rad or m].
    pub settle_tolerance: f64,
    /// How long every joint must stay within the settle tolerance before a task counts as
    /// completed \[s\]: the arm settled at its goal, not passing through the tolerance.
    pub settle_time_s: f64,
    /// How long after the planned end the joints may take to settle \[s\].
    pub settle_timeout_s: f64,
    /// How old the newest joint state may be \[ms\]: a task is planned and called completed only
    /// on a fresher one, and a running task whose joint states stopped arriving for longer is
    /// aborted.
    pub state_timeout_ms: f64,
}

impl Default for PlannerSettings {
    fn default() -> Self {
        PlannerSettings {
            rate_hz: 500.0,
            settle_tolerance: 0.01,
            settle_time_s: 0.2,
            settle_timeout_s: 2.0,
            state_timeout_ms: 100.0,
        }
    }
}

impl PlannerSettings {
    /// Every key within its range.
    pub fn validate(&self, _model: &Model) -> Result<(), Invalid> {
        in_range("planner.rate_hz", self.rate_hz, 1.0, 10_000.0)?;
        in_range("planner.settle_tolerance", self.settle_tolerance, 1e-9, 1.0)?;
        in_range("planner.settle_time_s", self.settle_time_s, 0.0, 60.0)?;
        in_range(
            "planner.settle_timeout_s",
            self.settle_timeout_s,
            0.0,
            3600.0,
        )?;
        in_range(
            "planner.state_timeout_ms",
            self.state_timeout_ms,
            1.0,
            60_000.0,
        )
    }

    /// One setpoint period.
    pub fn period(&self) -> Duration {
        Duration::from_secs_f64(1.0 / self.rate_hz)
    }

    /// `state_timeout_ms` as a duration.
    pub fn state_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.state_timeout_ms * 1e-3)
    }

    /// `settle_timeout_s` as a duration.
    pub fn settle_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.settle_timeout_s)
    }
}
