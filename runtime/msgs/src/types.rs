//! The message types. SI units; times are monotonic nanoseconds of the sender's clock unless a
//! field says otherwise; joint vectors are indexed like the model's joints.

use serde::{Deserialize, Serialize};

use crate::Message;

/// Which process sent a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, schemars::JsonSchema)]
pub enum Source {
    /// The planner.
    Planner,
    /// The torque process.
    Torque,
    /// The servo bridge.
    Bridge,
    /// A monitor (dashboard, terminal view, recorder, ROS 2 or Foxglove role).
    Monitor,
    /// A command-line client (`tellegen move`, `estop`, Python).
    Cli,
    /// The launcher (`tellegen up`).
    Launcher,
}

/// Header of every message.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Header {
    /// Robot id (the `<robot>` of the key expressions).
    pub robot: String,
    /// The kind of process that sent it.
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
    /// The sender and its stamp.
    pub header: Header,
    /// Time of the measurement \[ns\] (bus clock of the bridge).
    pub measured_ns: u64,
    /// Joint positions \[rad or m\].
    pub q: Vec<f64>,
    /// Joint velocities \[rad/s or m/s\].
    pub qd: Vec<f64>,
    /// Per joint, whether this cycle's reading of it was lost or refuted (a value its drive
    /// cannot have reached): its `q`, `qd` are then the bridge's prediction. Empty: none
    /// marked (the ideal arm).
    pub stale: Vec<bool>,
}

/// Desired motion at time `t_ns` (planner -> torque process / bridge in position mode).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Setpoint {
    /// The sender and its stamp.
    pub header: Header,
    /// Task the setpoint belongs to.
    pub task: u64,
    /// Time the setpoint is for \[ns\].
    pub t_ns: u64,
    /// The setpoint lease the planner holds ([`crate::keys::setpoint_lease`]; 0: none): its
    /// consumer follows only setpoints that carry the current one.
    pub lease: u64,
    /// Desired positions \[rad or m\].
    pub q: Vec<f64>,
    /// Desired velocities \[rad/s or m/s\].
    pub qd: Vec<f64>,
    /// Desired accelerations \[rad/s^2 or m/s^2\].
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
    /// The sender and its stamp.
    pub header: Header,
    /// How the torques were formed.
    pub mode: ControlMode,
    /// Sequence number of the joint state the command was computed from: the bridge applies a
    /// command only if it answers one of its recent joint states.
    pub state_seq: u64,
    /// The lease the bridge granted its one commander ([`LeaseReply::token`]); a command
    /// without the bridge's current lease is refused.
    pub lease: u64,
    /// Drive torques \[N m\] (forces \[N\] at prismatic joints).
    pub tau: Vec<f64>,
    /// The setpoint the torques track, positions [rad or m] and rates [rad/s or m/s] (the held
    /// pose and zero in [`ControlMode::Hold`]): the goal of every joint the bridge runs in
    /// position mode (`[[bridge.servo]] mode = "position"` in a torque-mode set), whose torque
    /// the servo's own controller then decides.
    pub q_d: Vec<f64>,
    /// The setpoint's rates (see `q_d`).
    pub qd_d: Vec<f64>,
}

/// A request for the lease that makes its holder the one process commanding a robot (torque
/// process -> bridge, on [`crate::keys::torque_lease`]). `token` 0 asks for a new lease; the
/// holder's own token renews it, which the holder does several times per lease term. With
/// `release`, the holder gives the lease back as it stops (an orderly end, not a lost commander).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct LeaseRequest {
    /// The sender and its stamp.
    pub header: Header,
    /// 0 to ask for a lease; the holder's token to renew or release it.
    pub token: u64,
    /// Give the lease back.
    pub release: bool,
}

/// The grantor's answer: the lease the requester now holds (a random token, never 0), or 0 and
/// why it was refused (the holder it belongs to).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct LeaseReply {
    /// The sender and its stamp.
    pub header: Header,
    /// The lease now held (0: refused).
    pub token: u64,
    /// Why it was refused: whose the lease is.
    pub refused: Option<String>,
}

/// Asks the bridge to recover without a restart (`tellegen recover`, on
/// [`crate::keys::recover`]): clear the servos' status errors and the envelope's hold, and let a
/// joint outside its limits be driven back inside (see the bridge's docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct RecoverRequest {
    /// The sender and its stamp.
    pub header: Header,
}

/// The bridge's answer: what it did, or why it refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct RecoverReply {
    /// The sender and its stamp.
    pub header: Header,
    /// What it did, servo by servo.
    pub report: String,
    /// Why it refused (the protective stop holds), if it did.
    pub refused: Option<String>,
}

/// Joint reactions: per joint `[fx, fy, fz, nx, ny, nz]`, the wrench from link i-1 onto link i in
/// joint frame i, moment about its origin (`tellegen_dynamics::joint_reactions`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct JointReactions {
    /// The sender and its stamp.
    pub header: Header,
    /// Sequence number of the joint state they were computed from.
    pub state_seq: u64,
    /// Per joint `[fx, fy, fz, nx, ny, nz]` \[N, N m\].
    pub wrenches: Vec<[f64; 6]>,
}

/// Health of one servo (bridge -> monitors).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct ServoStatus {
    /// The sender and its stamp.
    pub header: Header,
    /// The servo's bus id.
    pub servo_id: u8,
    /// Temperature register, raw (the manual does not document its conversion to deg C).
    pub temperature_raw: u8,
    /// Supply voltage \[V\], from its register.
    pub voltage_v: f64,
    /// HerkuleX status error byte (RAM 48).
    pub status_error: u8,
    /// HerkuleX status detail byte (RAM 49).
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
    MoveTo {
        /// \[m\]
        x: f64,
        /// \[m\]
        y: f64,
        /// \[s\]
        duration_s: f64,
    },
    /// Move the joints to `q` in `duration_s`.
    Joints {
        /// Goal positions \[rad or m\].
        q: Vec<f64>,
        /// \[s\]
        duration_s: f64,
    },
    /// Stop at the current pose.
    Stop,
    /// Move the origin of frame `frame` (a name of the model's frames; `None`: the tool frame) to
    /// `position` \[m\] (world frame) in `duration_s`, any chain (damped least squares from the
    /// measured pose).
    Reach {
        /// \[m\], world frame.
        position: [f64; 3],
        /// \[s\]
        duration_s: f64,
        /// The frame to move (`None`: the tool frame).
        frame: Option<String>,
    },
}

/// A task request (CLI / monitor -> planner queryable).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct TaskRequest {
    /// The sender and its stamp.
    pub header: Header,
    /// The requester's id of the task (its status carries it).
    pub id: u64,
    /// What to do.
    pub task: Task,
}

/// State of a task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub enum TaskState {
    /// Planned; it runs for `duration_s` \[s\].
    Accepted {
        /// \[s\]
        duration_s: f64,
    },
    /// Refused before it started.
    Rejected {
        /// Why (the planner's words).
        reason: String,
        /// The shortest time that would be feasible, where the time was the reason \[s\].
        minimum_time_s: Option<f64>,
    },
    /// Under way.
    Running {
        /// Elapsed over planned time (0 to 1).
        progress: f64,
    },
    /// Every joint settled at its goal.
    Completed,
    /// Started and stopped before it completed.
    Aborted {
        /// Why (a stop, lost joint states, the arm not settling).
        reason: String,
    },
}

/// Task status (planner -> requester, monitors).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct TaskStatus {
    /// The sender and its stamp.
    pub header: Header,
    /// The task's id, as its request gave it.
    pub id: u64,
    /// Where it is.
    pub state: TaskState,
}

/// Liveness and loop statistics of a process.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Heartbeat {
    /// The sender and its stamp.
    pub header: Header,
    /// The loop's configured rate \[Hz\].
    pub rate_hz: f64,
    /// Cycles that overran their period, since the process started.
    pub overruns: u64,
    /// 99th percentile of the loop's work per cycle over the last second \[us\] (0: not measured).
    pub loop_p99_us: f64,
}

/// Emergency stop: every actuating process goes to its safe state while `engaged`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct EStop {
    /// The sender and its stamp.
    pub header: Header,
    /// Engaged (true) or released (false).
    pub engaged: bool,
    /// Who stopped the robot and why, as the operator said it.
    pub reason: String,
}

/// What the bridge's actuators do: follow commands, or hold the safe state (brake or torque off)
/// and why. Published on every change and every 100 ms, so that an operator's tool can confirm
/// that its e-stop took effect.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct ActuatorState {
    /// The sender and its stamp.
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
