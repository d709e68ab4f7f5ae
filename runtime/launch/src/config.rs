//! The set file: one TOML document describing the robot, its model, the transports, each
//! process's rates and gains, the bridge's bus, an optional task and the restart policy.
//! `configs/sim.toml` is the embedded default (`tellegen up --sim`) and documents every key.
//!
//! Unknown keys, wrong types and out-of-range values are refused with the file, the key and the
//! value ([`ConfigError`]).

use std::path::{Path, PathBuf};
use std::time::Duration;

use serde::Deserialize;
use tellegen_drive::JointServo;
use tellegen_dynamics::{Model, Validation, load_model};
use tellegen_msgs::{ControlMode, RobotId};
use tellegen_planner::ik::{Planar3R, resolve_point_to_point};
use tellegen_planner::process::PlannerConfig;
use tellegen_planner::profile::JointLimits;
use tellegen_servo_bridge::actuators::{SafeState, ServoSettings};
use tellegen_servo_bridge::{BridgeConfig, Bus, Mode};
use tellegen_torque::{Gains, TorqueConfig};
use tellegen_transport::{Local, TransportConfig, ZenohConfig};

/// The embedded default set: the paper's arm on the simulated bus running the case study.
pub const SIM_TOML: &str = include_str!("../../../configs/sim.toml");
/// Where the embedded default says it comes from, in messages.
pub const SIM_NAME: &str = "configs/sim.toml (built in)";
/// The paper's arm, for `model = "builtin:paper-arm"`.
const PAPER_ARM_TOML: &str = include_str!("../../../models/paper-arm.toml");

/// A set file that cannot be used: which file, which key, what is wrong.
#[derive(Debug, thiserror::Error)]
#[error("{file}: `{key}`: {message}")]
pub struct ConfigError {
    pub file: String,
    pub key: String,
    pub message: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControlSetting {
    ComputedTorque,
    Feedforward,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TorqueSection {
    pub rate_hz: f64,
    pub mode: ControlSetting,
    /// Closed-loop natural frequency [rad/s] of the critically damped error dynamics.
    pub omega: f64,
    pub stale_after_ms: f64,
    /// Run the control loop's thread under `SCHED_FIFO` where permitted.
    pub realtime: bool,
}

impl Default for TorqueSection {
    fn default() -> Self {
        TorqueSection {
            rate_hz: 500.0,
            mode: ControlSetting::ComputedTorque,
            omega: 15.0,
            stale_after_ms: 20.0,
            realtime: true,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerSection {
    pub rate_hz: f64,
    pub settle_tolerance: f64,
    pub settle_timeout_s: f64,
}

impl Default for PlannerSection {
    fn default() -> Self {
        PlannerSection {
            rate_hz: 500.0,
            settle_tolerance: 0.01,
            settle_timeout_s: 2.0,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ModeSetting {
    #[default]
    Torque,
    Position,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SafeSetting {
    #[default]
    Brake,
    Free,
}

/// How one joint is driven (`[[bridge.servo]]`, one per joint in joint order).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoEntry {
    pub id: u8,
    #[serde(default = "one")]
    pub direction: f64,
    #[serde(default = "centre")]
    pub zero_counts: f64,
    #[serde(default = "one")]
    pub gear: f64,
}

fn one() -> f64 {
    1.0
}

fn centre() -> f64 {
    f64::from(tellegen_herkulex::units::CENTRE_COUNTS)
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BridgeSection {
    /// Bus URL: `ideal`, `sim://?...`, `serial:///dev/...?baud=...`.
    pub bus: String,
    pub mode: ModeSetting,
    pub rate_hz: f64,
    pub physics_hz: f64,
    pub command_timeout_ms: f64,
    pub brake_damping: f64,
    pub safe_state: SafeSetting,
    pub clear_errors: bool,
    pub velocity_filter: f64,
    pub servo: Option<Vec<ServoEntry>>,
    pub q0: Option<Vec<f64>>,
    /// Run the actuator thread under `SCHED_FIFO` where permitted.
    pub realtime: bool,
}

impl Default for BridgeSection {
    fn default() -> Self {
        BridgeSection {
            bus: "sim://?baud=666666".into(),
            mode: ModeSetting::Torque,
            rate_hz: 500.0,
            physics_hz: 1000.0,
            command_timeout_ms: 3.0,
            brake_damping: 0.5,
            safe_state: SafeSetting::Brake,
            clear_errors: false,
            velocity_filter: 0.9,
            servo: None,
            q0: None,
            realtime: true,
        }
    }
}

/// Move the gripper from `start` (the bridge's initial pose) to `to` in `time_s`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSection {
    /// [mm]
    pub start: Option<[f64; 2]>,
    /// [mm]
    pub to: [f64; 2],
    pub time_s: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum RestartPolicy {
    Never,
    #[default]
    OnFailure,
    Always,
}

/// What the launcher does with the set's task when the planner was restarted in its middle (the
/// new planner knows no task; the torque process holds the pose meanwhile).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum TaskAfterRestart {
    /// Send the task again: the planner plans from the measured pose to the same goal.
    #[default]
    Continue,
    /// Report the task aborted (`up --once` then fails).
    Abort,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RestartSection {
    pub policy: RestartPolicy,
    pub max_restarts: u32,
    pub task: TaskAfterRestart,
}

impl Default for RestartSection {
    fn default() -> Self {
        RestartSection {
            policy: RestartPolicy::OnFailure,
            max_restarts: 3,
            task: TaskAfterRestart::Continue,
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    robot: String,
    #[serde(default = "builtin")]
    model: String,
    #[serde(default)]
    transport: Local,
    #[serde(default)]
    zenoh: ZenohConfig,
    #[serde(default)]
    torque: TorqueSection,
    #[serde(default)]
    planner: PlannerSection,
    #[serde(default)]
    bridge: BridgeSection,
    task: Option<TaskSection>,
    #[serde(default)]
    restart: RestartSection,
}

fn builtin() -> String {
    "builtin:paper-arm".into()
}

/// A checked set file.
#[derive(Debug, Clone)]
pub struct SetConfig {
    /// Where it came from (a path, or [`SIM_NAME`]).
    pub source: String,
    pub robot: RobotId,
    pub model: Model,
    pub transport: TransportConfig,
    pub torque: TorqueSection,
    pub planner: PlannerSection,
    pub bridge: BridgeSection,
    /// The bridge's bus, from `bridge.bus`.
    pub bus: Bus,
    /// Joint i is driven by `joints[i]` (from `[[bridge.servo]]`, or ids 1..n direct).
    pub joints: Vec<JointServo>,
    /// The bridge's initial pose, from `bridge.q0` or resolved from `task.start`.
    pub q0: Vec<f64>,
    pub task: Option<TaskSection>,
    pub restart: RestartSection,
}

impl SetConfig {
    /// The embedded default.
    pub fn sim() -> Result<Self, ConfigError> {
        Self::parse(SIM_TOML, SIM_NAME, None)
    }

    /// Read and check a set file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError {
            file: name.clone(),
            key: "(file)".into(),
            message: format!("cannot read: {e}"),
        })?;
        Self::parse(&text, &name, path.parent())
    }

    /// `--config FILE`, or the embedded default without one.
    pub fn load_or_sim(path: Option<&Path>) -> Result<Self, ConfigError> {
        match path {
            Some(p) => Self::load(p),
            None => Self::sim(),
        }
    }

    /// Parse `text`; model paths are relative to `dir`.
    pub fn parse(text: &str, source: &str, dir: Option<&Path>) -> Result<Self, ConfigError> {
        let err = |key: &str, message: String| ConfigError {
            file: source.to_owned(),
            key: key.to_owned(),
            message,
        };
        let de = toml::Deserializer::parse(text).map_err(|e| err("(syntax)", e.to_string()))?;
        let f: File = serde_path_to_error::deserialize(de)
            .map_err(|e| err(&e.path().to_string(), e.inner().message().to_owned()))?;
        let robot = RobotId::new(&f.robot).map_err(|e| err("robot", e.to_string()))?;
        let model = match f.model.strip_prefix("builtin:") {
            Some("paper-arm") => tellegen_dynamics::load::dh::from_str(
                PAPER_ARM_TOML,
                "models/paper-arm.toml (built in)",
                Validation::default(),
            ),
            Some(other) => {
                return Err(err(
                    "model",
                    format!("unknown built-in model `{other}` (built in: paper-arm)"),
                ));
            }
            None => {
                let p = dir.map_or_else(|| PathBuf::from(&f.model), |d| d.join(&f.model));
                load_model(&p, Validation::default())
            }
        }
        .map_err(|e| err("model", e.to_string()))?;
        let range = |key: &str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(err(key, format!("{v} is out of range {lo}..={hi}")))
            }
        };
        range("torque.rate_hz", f.torque.rate_hz, 1.0, 10_000.0)?;
        range("torque.omega", f.torque.omega, 0.0, 1000.0)?;
        range(
            "torque.stale_after_ms",
            f.torque.stale_after_ms,
            0.1,
            10_000.0,
        )?;
        range("planner.rate_hz", f.planner.rate_hz, 1.0, 10_000.0)?;
        range(
            "planner.settle_tolerance",
            f.planner.settle_tolerance,
            1e-9,
            1.0,
        )?;
        range(
            "planner.settle_timeout_s",
            f.planner.settle_timeout_s,
            0.0,
            3600.0,
        )?;
        range("bridge.rate_hz", f.bridge.rate_hz, 1.0, 10_000.0)?;
        range("bridge.physics_hz", f.bridge.physics_hz, 1000.0, 100_000.0)?;
        range(
            "bridge.command_timeout_ms",
            f.bridge.command_timeout_ms,
            0.1,
            10_000.0,
        )?;
        range("bridge.brake_damping", f.bridge.brake_damping, 0.0, 1e6)?;
        range(
            "bridge.velocity_filter",
            f.bridge.velocity_filter,
            0.0,
            0.999,
        )?;
        let bus: Bus = f
            .bridge
            .bus
            .parse()
            .map_err(|e: tellegen_servo_bridge::bus::BusUrlError| err("bridge.bus", e.message))?;
        if let Some(t) = &f.task {
            range("task.time_s", t.time_s, 1e-3, 3600.0)?;
        }
        let mut zenoh = f.zenoh;
        if let Some(d) = dir {
            zenoh.resolve_paths(d);
        }
        zenoh.check().map_err(|e| err("zenoh", e.to_string()))?;
        let transport = TransportConfig {
            local: f.transport,
            zenoh,
        };
        let n = model.nv();
        let joints = match &f.bridge.servo {
            None => ServoSettings::direct(n).joints,
            Some(v) => {
                if v.len() != n {
                    return Err(err(
                        "bridge.servo",
                        format!("{} servos for the model's {n} joints", v.len()),
                    ));
                }
                for (i, e) in v.iter().enumerate() {
                    let key = |k: &str| format!("bridge.servo[{i}].{k}");
                    if e.id > tellegen_herkulex::packet::MAX_ID {
                        return Err(err(
                            &key("id"),
                            format!("{} is not a servo id 0..=253", e.id),
                        ));
                    }
                    if v[..i].iter().any(|o| o.id == e.id) {
                        return Err(err(&key("id"), format!("{} is used twice", e.id)));
                    }
                    if e.direction != 1.0 && e.direction != -1.0 {
                        return Err(err(
                            &key("direction"),
                            format!("{} is not 1 or -1", e.direction),
                        ));
                    }
                    range(&key("zero_counts"), e.zero_counts, 0.0, 1023.0)?;
                    if !(e.gear.is_finite() && e.gear.abs() >= 1e-3) {
                        return Err(err(&key("gear"), format!("{} is not a gear ratio", e.gear)));
                    }
                }
                v.iter()
                    .map(|e| JointServo {
                        id: e.id,
                        direction: e.direction,
                        zero_counts: e.zero_counts,
                        gear: e.gear,
                    })
                    .collect()
            }
        };
        let mapped: Vec<u8> = joints.iter().map(|j| j.id).collect();
        if let Bus::Sim(sim) = &bus {
            sim.check_ids(&mapped)
                .map_err(|e| err("bridge.bus", e.to_string()))?;
        }
        if bus == Bus::Ideal && f.bridge.mode == ModeSetting::Position {
            return Err(err(
                "bridge.mode",
                "position mode needs servos (a sim:// or serial:// bus)".into(),
            ));
        }
        let q0 = match (
            &f.bridge.q0,
            f.task.as_ref().and_then(|t| t.start.map(|s| (s, t.to))),
        ) {
            (Some(q0), _) => {
                if q0.len() != n {
                    return Err(err(
                        "bridge.q0",
                        format!("{} values for the model's {n} joints", q0.len()),
                    ));
                }
                q0.clone()
            }
            (None, Some((start, to))) => {
                let arm = Planar3R::from_model(&model)
                    .map_err(|e| err("task.start", format!("needs the planar 3R arm: {e}")))?;
                let limits =
                    JointLimits::of_model(&model).map_err(|e| err("task.start", e.to_string()))?;
                let l = [limits[0], limits[1], limits[2]];
                let mm = |p: [f64; 2]| [p[0] * 1e-3, p[1] * 1e-3];
                resolve_point_to_point(&arm, mm(start), mm(to), &l)
                    .map_err(|e| err("task.start", e.to_string()))?
                    .start
                    .to_vec()
            }
            (None, None) => vec![0.0; n],
        };
        Ok(SetConfig {
            source: source.to_owned(),
            robot,
            model,
            transport,
            torque: f.torque,
            planner: f.planner,
            bridge: f.bridge,
            bus,
            joints,
            q0,
            task: f.task,
            restart: f.restart,
        })
    }

    /// The ids of the bridge's servos (none on the ideal bus).
    pub fn servo_ids(&self) -> Vec<u8> {
        match self.bus {
            Bus::Ideal => Vec::new(),
            _ => self.joints.iter().map(|j| j.id).collect(),
        }
    }

    /// The torque process's configuration on `transport`.
    pub fn torque_config(&self, transport: TransportConfig) -> TorqueConfig {
        let t = &self.torque;
        TorqueConfig {
            robot: self.robot.clone(),
            instance: 0,
            model: self.model.clone(),
            rate_hz: t.rate_hz,
            mode: match t.mode {
                ControlSetting::ComputedTorque => ControlMode::ComputedTorque,
                ControlSetting::Feedforward => ControlMode::Feedforward,
            },
            gains: Gains::critically_damped(self.model.nv(), t.omega),
            stale_after: Duration::from_secs_f64(t.stale_after_ms * 1e-3),
            realtime: t.realtime,
            transport,
        }
    }

    pub fn planner_config(&self, transport: TransportConfig) -> PlannerConfig {
        let p = &self.planner;
        PlannerConfig {
            robot: self.robot.clone(),
            instance: 0,
            model: self.model.clone(),
            rate_hz: p.rate_hz,
            settle_tolerance: p.settle_tolerance,
            settle_timeout: Duration::from_secs_f64(p.settle_timeout_s),
            transport,
        }
    }

    pub fn bridge_config(&self, transport: TransportConfig) -> BridgeConfig {
        let b = &self.bridge;
        BridgeConfig {
            robot: self.robot.clone(),
            instance: 0,
            model: self.model.clone(),
            bus: self.bus.clone(),
            mode: match b.mode {
                ModeSetting::Torque => Mode::Torque,
                ModeSetting::Position => Mode::Position,
            },
            servos: ServoSettings {
                joints: self.joints.clone(),
                safe_state: match b.safe_state {
                    SafeSetting::Brake => SafeState::Brake,
                    SafeSetting::Free => SafeState::Free,
                },
                clear_errors: b.clear_errors,
                tracker_theta: b.velocity_filter,
                ..ServoSettings::direct(self.model.nv())
            },
            q0: self.q0.clone(),
            rate_hz: b.rate_hz,
            physics_hz: b.physics_hz,
            command_timeout: Duration::from_secs_f64(b.command_timeout_ms * 1e-3),
            brake_damping: b.brake_damping,
            realtime: b.realtime,
            transport,
        }
    }
}
