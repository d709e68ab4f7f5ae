//! The ROS 2 messages and services the role publishes, takes and serves, as Rust types whose fields follow their
//! [`Interface`]s in order, so that serde's field order is CDR's.
//!
//! Their fields and constants are the interfaces' own, named as the `.msg` files of Jazzy name
//! them, and documented there: they are not documented a second time here.
#![allow(missing_docs)]

use serde::{Deserialize, Serialize};

use crate::interface::{self, Interface, Service};

/// A message type with its ROS 2 interface.
pub trait RosMessage: Serialize {
    /// Its ROS 2 interface (name, fields, type hash).
    const INTERFACE: &'static Interface;
}

/// A service type: its description, and the Rust types of its request and response.
pub trait RosService {
    /// Its ROS 2 description.
    const SERVICE: &'static Service;
    /// What a client sends.
    type Request: serde::de::DeserializeOwned;
    /// What the server answers.
    type Response: Serialize;
}

/// `builtin_interfaces/msg/Time`: seconds and nanoseconds since the Unix epoch (ordered as
/// times are).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    /// The time `ns` nanoseconds after the Unix epoch (seconds saturate at `i32::MAX`, in 2038).
    pub fn from_unix_ns(ns: u64) -> Time {
        Time {
            sec: i32::try_from(ns / 1_000_000_000).unwrap_or(i32::MAX),
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// `builtin_interfaces/msg/Duration`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Duration {
    pub sec: i32,
    pub nanosec: u32,
}

impl Duration {
    /// In seconds (a negative duration is negative).
    pub fn as_secs_f64(&self) -> f64 {
        f64::from(self.sec) + f64::from(self.nanosec) * 1e-9
    }
}

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    /// The frame the data is expressed in (empty for joint states).
    pub frame_id: String,
}

/// `std_msgs/msg/String`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StringMsg {
    pub data: String,
}

/// `sensor_msgs/msg/JointState`: per joint, in the order of `name`, position [rad or m],
/// velocity [rad/s or m/s] and effort [N m or N].
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    pub header: Header,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub effort: Vec<f64>,
}

/// `geometry_msgs/msg/Vector3`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion` (`w` last).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Quaternion {
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

/// `geometry_msgs/msg/Transform`: the child frame's origin and orientation in the parent's.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    pub translation: Vector3,
    pub rotation: Quaternion,
}

/// `geometry_msgs/msg/TransformStamped`: `header.frame_id` is the parent frame.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    pub header: Header,
    pub child_frame_id: String,
    pub transform: Transform,
}

/// `tf2_msgs/msg/TFMessage`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TfMessage {
    pub transforms: Vec<TransformStamped>,
}

/// `geometry_msgs/msg/Wrench`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Wrench {
    pub force: Vector3,
    pub torque: Vector3,
}

/// `geometry_msgs/msg/WrenchStamped`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct WrenchStamped {
    pub header: Header,
    pub wrench: Wrench,
}

/// `diagnostic_msgs/msg/KeyValue`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct KeyValue {
    pub key: String,
    pub value: String,
}

/// `diagnostic_msgs/msg/DiagnosticStatus`: `level` is one of [`DiagnosticStatus::OK`],
/// `WARN`, `ERROR`, `STALE`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    pub level: u8,
    pub name: String,
    pub message: String,
    pub hardware_id: String,
    pub values: Vec<KeyValue>,
}

impl DiagnosticStatus {
    pub const OK: u8 = 0;
    pub const WARN: u8 = 1;
    pub const ERROR: u8 = 2;
    pub const STALE: u8 = 3;
}

/// `diagnostic_msgs/msg/DiagnosticArray`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticArray {
    pub header: Header,
    pub status: Vec<DiagnosticStatus>,
}

/// `trajectory_msgs/msg/JointTrajectoryPoint`: per joint of the trajectory's `joint_names`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JointTrajectoryPoint {
    pub positions: Vec<f64>,
    pub velocities: Vec<f64>,
    pub accelerations: Vec<f64>,
    pub effort: Vec<f64>,
    /// When the point is to be reached, from the trajectory's start.
    pub time_from_start: Duration,
}

/// `trajectory_msgs/msg/JointTrajectory`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JointTrajectory {
    pub header: Header,
    pub joint_names: Vec<String>,
    pub points: Vec<JointTrajectoryPoint>,
}

/// `geometry_msgs/msg/Twist`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Twist {
    pub linear: Vector3,
    pub angular: Vector3,
}

/// `trajectory_msgs/msg/MultiDOFJointTrajectoryPoint`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiDofJointTrajectoryPoint {
    pub transforms: Vec<Transform>,
    pub velocities: Vec<Twist>,
    pub accelerations: Vec<Twist>,
    pub time_from_start: Duration,
}

/// `trajectory_msgs/msg/MultiDOFJointTrajectory`: for planar and floating joints, which an
/// arm of this runtime does not have.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiDofJointTrajectory {
    pub header: Header,
    pub joint_names: Vec<String>,
    pub points: Vec<MultiDofJointTrajectoryPoint>,
}

/// `unique_identifier_msgs/msg/UUID`: a goal's id.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Uuid {
    pub uuid: [u8; 16],
}

/// `action_msgs/msg/GoalInfo`: a goal's id and when the server accepted it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct GoalInfo {
    pub goal_id: Uuid,
    pub stamp: Time,
}

/// `action_msgs/msg/GoalStatus`: `status` is one of the `STATUS_*` constants.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct GoalStatus {
    pub goal_info: GoalInfo,
    pub status: i8,
}

impl GoalStatus {
    pub const STATUS_UNKNOWN: i8 = 0;
    pub const STATUS_ACCEPTED: i8 = 1;
    pub const STATUS_EXECUTING: i8 = 2;
    pub const STATUS_CANCELING: i8 = 3;
    pub const STATUS_SUCCEEDED: i8 = 4;
    pub const STATUS_CANCELED: i8 = 5;
    pub const STATUS_ABORTED: i8 = 6;
}

/// `action_msgs/msg/GoalStatusArray`: what an action's `status` topic carries.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct GoalStatusArray {
    pub status_list: Vec<GoalStatus>,
}

/// `action_msgs/srv/CancelGoal`'s request: a goal's id, or the zero id with a stamp (every
/// goal accepted at or before it), or both zero (every goal).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CancelGoalRequest {
    pub goal_info: GoalInfo,
}

/// `action_msgs/srv/CancelGoal`'s response: `return_code` is one of the `ERROR_*` constants.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CancelGoalResponse {
    pub return_code: i8,
    pub goals_canceling: Vec<GoalInfo>,
}

impl CancelGoalResponse {
    pub const ERROR_NONE: i8 = 0;
    pub const ERROR_REJECTED: i8 = 1;
    pub const ERROR_UNKNOWN_GOAL_ID: i8 = 2;
    pub const ERROR_GOAL_TERMINATED: i8 = 3;
}

/// `control_msgs/msg/JointTolerance`: 0 leaves a tolerance at the server's default, -1 erases
/// it (no check).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JointTolerance {
    pub name: String,
    pub position: f64,
    pub velocity: f64,
    pub acceleration: f64,
}

/// `control_msgs/msg/JointComponentTolerance`: for joints of several degrees of freedom.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JointComponentTolerance {
    pub joint_name: String,
    pub component: u16,
    pub position: f64,
    pub velocity: f64,
    pub acceleration: f64,
}

/// `control_msgs/action/FollowJointTrajectory`'s goal.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FollowJointTrajectoryGoal {
    pub trajectory: JointTrajectory,
    pub multi_dof_trajectory: MultiDofJointTrajectory,
    pub path_tolerance: Vec<JointTolerance>,
    pub component_path_tolerance: Vec<JointComponentTolerance>,
    pub goal_tolerance: Vec<JointTolerance>,
    pub component_goal_tolerance: Vec<JointComponentTolerance>,
    pub goal_time_tolerance: Duration,
}

/// `control_msgs/action/FollowJointTrajectory`'s result: `error_code` is one of the constants.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct FollowJointTrajectoryResult {
    pub error_code: i32,
    pub error_string: String,
}

impl FollowJointTrajectoryResult {
    pub const SUCCESSFUL: i32 = 0;
    pub const INVALID_GOAL: i32 = -1;
    pub const INVALID_JOINTS: i32 = -2;
    pub const OLD_HEADER_TIMESTAMP: i32 = -3;
    pub const PATH_TOLERANCE_VIOLATED: i32 = -4;
    pub const GOAL_TOLERANCE_VIOLATED: i32 = -5;
}

/// `control_msgs/action/FollowJointTrajectory`'s feedback: per joint of `joint_names`, where
/// the arm should be, where it is, and the difference (desired - actual).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FollowJointTrajectoryFeedback {
    pub header: Header,
    pub joint_names: Vec<String>,
    pub desired: JointTrajectoryPoint,
    pub actual: JointTrajectoryPoint,
    pub error: JointTrajectoryPoint,
    pub multi_dof_joint_names: Vec<String>,
    pub multi_dof_desired: MultiDofJointTrajectoryPoint,
    pub multi_dof_actual: MultiDofJointTrajectoryPoint,
    pub multi_dof_error: MultiDofJointTrajectoryPoint,
}

/// The action's `feedback` topic: a goal's id and its feedback.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FollowJointTrajectoryFeedbackMessage {
    pub goal_id: Uuid,
    pub feedback: FollowJointTrajectoryFeedback,
}

/// The action's `send_goal` request: the id the client chose and the goal.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SendGoalRequest {
    pub goal_id: Uuid,
    pub goal: FollowJointTrajectoryGoal,
}

/// The action's `send_goal` response.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SendGoalResponse {
    pub accepted: bool,
    pub stamp: Time,
}

/// The action's `get_result` request.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct GetResultRequest {
    pub goal_id: Uuid,
}

/// The action's `get_result` response: the goal's terminal status and its result.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct GetResultResponse {
    pub status: i8,
    pub result: FollowJointTrajectoryResult,
}

/// `action_msgs/srv/CancelGoal`.
#[derive(Debug)]
pub struct CancelGoal;

/// `control_msgs/action/FollowJointTrajectory_SendGoal`.
#[derive(Debug)]
pub struct SendGoal;

/// `control_msgs/action/FollowJointTrajectory_GetResult`.
#[derive(Debug)]
pub struct GetResult;

impl RosService for CancelGoal {
    const SERVICE: &'static Service = &interface::CANCEL_GOAL;
    type Request = CancelGoalRequest;
    type Response = CancelGoalResponse;
}

impl RosService for SendGoal {
    const SERVICE: &'static Service = &interface::FJT_SEND_GOAL;
    type Request = SendGoalRequest;
    type Response = SendGoalResponse;
}

impl RosService for GetResult {
    const SERVICE: &'static Service = &interface::FJT_GET_RESULT;
    type Request = GetResultRequest;
    type Response = GetResultResponse;
}

macro_rules! ros_message {
    ($($ty:ty => $interface:ident),* $(,)?) => {
        $(impl RosMessage for $ty {
            const INTERFACE: &'static Interface = &interface::$interface;
        })*
    };
}

ros_message! {
    StringMsg => STRING,
    JointState => JOINT_STATE,
    TfMessage => TF_MESSAGE,
    WrenchStamped => WRENCH_STAMPED,
    DiagnosticArray => DIAGNOSTIC_ARRAY,
    JointTrajectory => JOINT_TRAJECTORY,
    GoalStatusArray => GOAL_STATUS_ARRAY,
    FollowJointTrajectoryFeedbackMessage => FJT_FEEDBACK_MESSAGE,
    CancelGoalRequest => CANCEL_GOAL_REQUEST,
    CancelGoalResponse => CANCEL_GOAL_RESPONSE,
    SendGoalRequest => FJT_SEND_GOAL_REQUEST,
    SendGoalResponse => FJT_SEND_GOAL_RESPONSE,
    GetResultRequest => FJT_GET_RESULT_REQUEST,
    GetResultResponse => FJT_GET_RESULT_RESPONSE,
}
