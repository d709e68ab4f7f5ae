//! The message types. SI units; times are monotonic nanoseconds of the sender's clock unless a
//! field says otherwise; joint vectors are indexed like the model's joints.

use serde::{Deserialize, Serialize};

use crate::Message;

/// Which process sent a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, schemars::JsonSchema)]
pub enum Source {
    Planner,
    Torque,
    Bridge,
    Monitor,
    Cli,
    Launcher,
}

/// Header of every message.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Header {
    /// Robot id (the `<robot>` of the key expressions).
    pub robot: String,
    pub source: Source,
    /// Instance of the source (several bridges, monitors, ...).
    pub instance: u16,
    /// Per-sender, per-key sequence number, starting at 0.
    pub seq: u64,
    /// Monotonic send time \[ns\].
    pub stamp_ns: u64,
}

/// Measured joint state (bridge -> torque process, monitors).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct JointState {
    pub header: Header,
    /// Time of the measurement \[ns\] (bus clock of the bridge).
    pub measured_ns: u64,
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    /// Per joint, whether this cycle's reading of it was lost or refuted (a value its drive
    /// cannot have reached): its `q`, `qd` are then the bridge's prediction. Empty: none
    /// marked (the ideal arm).
    pub stale: Vec<bool>,
}

/// Desired motion at time `t_ns` (planner -> torque process / bridge in position mode).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Setpoint {
    pub header: Header,
    /// Task the setpoint belongs to.
    pub task: u64,
    /// Time the setpoint is for \[ns\].
    pub t_ns: u64,
    /// The setpoint lease the planner holds ([`crate::keys::setpoint_lease`]; 0: none): its
    /// consumer follows only setpoints that carry the current one.
    pub lease: u64,
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub qdd: Vec<f64>,
}

/// How a torque command was formed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
pub enum ControlMode {
    /// `T = A(q)(q''_d + Kp e + Kd e') + h(q, q')`.
    ComputedTorque,
    /// `T = A(q_d) q''_d + h(q_d, q'_d)`.
    Feedforward,
    /// Hold the last pose.
    Hold,
}

/// Drive torques / forces (torque process -> bridge).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct TorqueCommand {
    pub header: Header,
    pub mode: ControlMode,
    /// Sequence number of the joint state the command was computed from: the bridge applies a
    /// command only if it answers one of its recent joint states.
    pub state_seq: u64,
    /// The lease the bridge granted its one commander ([`LeaseReply::token`]); a command
    /// without the bridge's current lease is refused.
    pub lease: u64,
    pub tau: Vec<f64>,
    /// The setpoint the torques track, positions [rad or m] and rates [rad/s or m/s] (the held
    /// pose and zero in [`ControlMode::Hold`]): the goal of every joint the bridge runs in
    /// position mode (`[[bridge.servo]] mode = "position"` in a torque-mode set), whose torque
    /// the servo's own controller then decides.
    pub q_d: Vec<f64>,
    pub qd_d: Vec<f64>,
}

/// A request for the lease that makes its holder the one process commanding a robot (torque
/// process -> bridge, on [`crate::keys::torque_lease`]). `token` 0 asks for a new lease; the
/// holder's own token renews it, which the holder does several times per lease term. With
/// `release`, the holder gives the lease back as it stops (an orderly end, not a lost commander).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct LeaseRequest {
    pub header: Header,
    pub token: u64,
    pub release: bool,
}

/// The grantor's answer: the lease the requester now holds (a random token, never 0), or 0 and
/// why it was refused (the holder it belongs to).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct LeaseReply {
    pub header: Header,
    pub token: u64,
    pub refused: Option<String>,
}

/// Asks the bridge to recover without a restart (`tellegen recover`, on
/// [`crate::keys::recover`]): clear the servos' status errors and the envelope's hold, and let a
/// joint outside its limits be driven back inside (see the bridge's docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct RecoverRequest {
    pub header: Header,
}

/// The bridge's answer: what it did, or why it refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct RecoverReply {
    pub header: Header,
    pub report: String,
    pub refused: Option<String>,
}

/// Joint reactions: per joint `[fx, fy, fz, nx, ny, nz]`, the wrench from link i-1 onto link i in
/// joint frame i, moment about its origin (`tellegen_dynamics::joint_reactions`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct JointReactions {
    pub header: Header,
    pub state_seq: u64,
    pub wrenches: Vec<[f64; 6]>,
}

/// Health of one servo (bridge -> monitors).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct ServoStatus {
    pub header: Header,
    pub servo_id: u8,
    /// Temperature register, raw (the manual does not document its conversion to deg C).
    pub temperature_raw: u8,
    pub voltage_v: f64,
    /// HerkuleX status error and status detail bytes.
    pub status_error: u8,
    pub status_detail: u8,
    /// Byte-stream defects (checksum, garbage, size) while awaiting this servo's replies.
    pub checksum_errors: u32,
    /// Transactions with this servo that got no valid reply after every retry.
    pub timeouts: u32,
    /// The servo's torque is on, as read back from its Torque Control register at the last
    /// status read (not as the bridge commanded it).
    pub torque_on: bool,
}

/// A task for the planner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub enum Task {
    /// Move the gripper to `(x, y)` \[m\] in the plane of motion in `duration_s`.
    MoveTo { x: f64, y: f64, duration_s: f64 },
    /// Move the joints to `q` in `duration_s`.
    Joints { q: Vec<f64>, duration_s: f64 },
    /// Stop at the current pose.
    Stop,
    /// Move the origin of frame `frame` (a name of the model's frames; `None`: the tool frame) to
    /// `position` \[m\] (world frame) in `duration_s`, any chain (damped least squares from the
    /// measured pose).
    Reach {
        position: [f64; 3],
        duration_s: f64,
        frame: Option<String>,
    },
}

/// A task request (CLI / monitor -> planner queryable).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct TaskRequest {
    pub header: Header,
    pub id: u64,
    pub task: Task,
}

/// State of a task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub enum TaskState {
    Accepted {
        duration_s: f64,
    },
    Rejected {
        reason: String,
        minimum_time_s: Option<f64>,
    },
    Running {
        progress: f64,
    },
    Completed,
    Aborted {
        reason: String,
    },
}

/// Task status (planner -> requester, monitors).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct TaskStatus {
    pub header: Header,
    pub id: u64,
    pub state: TaskState,
}

/// Liveness and loop statistics of a process.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Heartbeat {
    pub header: Header,
    pub rate_hz: f64,
    pub overruns: u64,
    /// 99th percentile of the loop's work per cycle over the last second \[us\] (0: not measured).
    pub loop_p99_us: f64,
}

/// Emergency stop: every actuating process goes to its safe state while `engaged`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct EStop {
    pub header: Header,
    pub engaged: bool,
    pub reason: String,
}

/// What the bridge's actuators do: follow commands, or hold the safe state (brake or torque off)
/// and why. Published on every change and every 100 ms, so that an operator's tool can confirm
/// that its e-stop took effect.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct ActuatorState {
    pub header: Header,
    /// `None` while following commands; else why the actuators are held safe.
    pub safe: Option<String>,
    /// The e-stop's reason while it is engaged.
    pub estop: Option<String>,
}

macro_rules! messages {
    ($($ty:ident = $kind:literal),* $(,)?) => {
        $(impl Message for $ty {
            const KIND: u8 = $kind;
            const NAME: &'static str = stringify!($ty);
            fn header(&self) -> &Header {
                &self.header
            }
            fn header_mut(&mut self) -> &mut Header {
                &mut self.header
            }
        })*
    };
}

/// The one list of the wire format's message types with their kind bytes: `message_table!(m)`
/// calls the macro `m!` with it (`Type = kind, ...`). Here it implements [`Message`]; the
/// dashboards build their JSON table from it (`tellegen_dashboards::codec::KINDS`). A new
/// message type is added here, and only here.
#[macro_export]
macro_rules! message_table {
    ($m:ident) => {
        $m! {
            JointState = 1,
            Setpoint = 2,
            TorqueCommand = 3,
            JointReactions = 4,
            ServoStatus = 5,
            TaskRequest = 6,
            TaskStatus = 7,
            Heartbeat = 8,
            EStop = 9,
            ActuatorState = 10,
            LeaseRequest = 11,
            LeaseReply = 12,
            RecoverRequest = 13,
            RecoverReply = 14,
        }
    };
}

message_table!(messages);
