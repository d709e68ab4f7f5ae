//! ROS 2 message types as rosidl describes them (REP-2011's `TypeDescription`, the fields
//! only: constants and default values are not part of it) and their type hashes (REP-2016's
//! `RIHS01`), which rmw_zenoh puts in every key expression and liveliness token: a subscriber
//! whose definition of a type differs from the publisher's does not match it.
//!
//! Each [`Interface`] is written here once, field by field as the `.msg` file of its ROS 2
//! distribution (Jazzy) declares it; the tests hold the hashes against rmw_zenoh's documented
//! keys and against an independent implementation (the Python `rosbags` package).

use serde::Serialize;
use sha2::{Digest, Sha256};

/// An element type of a field, with its `type_description_interfaces/msg/FieldType` id.
#[derive(Debug, Clone, Copy)]
pub enum Element {
    /// `int8`.
    Int8,
    /// `uint8`.
    UInt8,
    /// `int16`.
    Int16,
    /// `uint16`.
    UInt16,
    /// `int32`.
    Int32,
    /// `uint32`.
    UInt32,
    /// `int64`.
    Int64,
    /// `uint64`.
    UInt64,
    /// `float32`.
    Float32,
    /// `float64`.
    Float64,
    /// `char` (in `service_msgs/msg/ServiceEventInfo`'s `char[16] client_gid`).
    Char,
    /// `bool`.
    Bool,
    /// `byte` (an octet, not a number).
    Byte,
    /// An unbounded `string`.
    String,
    /// Another message type.
    Nested(&'static Interface),
}

impl Element {
    /// Its `FieldType` id as a single value (`FIELD_TYPE_NESTED_TYPE` = 1, `FIELD_TYPE_INT8` =
    /// 2, ... `FIELD_TYPE_STRING` = 17).
    const fn type_id(self) -> u8 {
        match self {
            Element::Nested(_) => 1,
            Element::Int8 => 2,
            Element::UInt8 => 3,
            Element::Int16 => 4,
            Element::UInt16 => 5,
            Element::Int32 => 6,
            Element::UInt32 => 7,
            Element::Int64 => 8,
            Element::UInt64 => 9,
            Element::Float32 => 10,
            Element::Float64 => 11,
            // rosidl reads a `.msg` `char` as `uint8` (its IDL alias), and hashes it so:
            // with FIELD_TYPE_CHAR (13) service_msgs/msg/ServiceEventInfo, and with it every
            // service's hash, comes out differently from ROS's (rmw_zenoh's documented
            // AddTwoInts key, in the tests); rosbags 0.11.9 writes 13
            Element::Char => 3,
            Element::Bool => 15,
            Element::Byte => 16,
            Element::String => 17,
        }
    }

    /// Its name in a `.msg` file (a nested type is written by its package and name).
    const fn msg_name(self) -> &'static str {
        match self {
            Element::Int8 => "int8",
            Element::UInt8 => "uint8",
            Element::Int16 => "int16",
            Element::UInt16 => "uint16",
            Element::Int32 => "int32",
            Element::UInt32 => "uint32",
            Element::Int64 => "int64",
            Element::UInt64 => "uint64",
            Element::Float32 => "float32",
            Element::Float64 => "float64",
            Element::Char => "char",
            Element::Bool => "bool",
            Element::Byte => "byte",
            Element::String => "string",
            Element::Nested(nested) => nested.name,
        }
    }
}

/// `std_msgs/msg/Header` as a `.msg` file refers to it: `std_msgs/Header`.
fn short_name(name: &str) -> String {
    name.replacen("/msg/", "/", 1)
}

const fn array(name: &'static str, element: Element, n: u64) -> Field {
    Field {
        name,
        element,
        shape: Shape::Array(n),
    }
}

const fn at_most(name: &'static str, element: Element, n: u64) -> Field {
    Field {
        name,
        element,
        shape: Shape::BoundedSequence(n),
    }
}

/// How many elements a field holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    /// `T`: one element.
    One,
    /// `T[N]`.
    Array(u64),
    /// `T[<=N]`.
    BoundedSequence(u64),
    /// `T[]`.
    Sequence,
}

/// A field of a message type.
#[derive(Debug, Clone, Copy)]
pub struct Field {
    /// Its name in the `.msg` file.
    pub name: &'static str,
    /// Its element type.
    pub element: Element,
    /// How many elements.
    pub shape: Shape,
}

/// A message type: its fully qualified name (`sensor_msgs/msg/JointState`) and fields.
#[derive(Debug)]
pub struct Interface {
    /// The fully qualified name.
    pub name: &'static str,
    /// The fields, in order.
    pub fields: &'static [Field],
}

const fn one(name: &'static str, element: Element) -> Field {
    Field {
        name,
        element,
        shape: Shape::One,
    }
}

const fn sequence(name: &'static str, element: Element) -> Field {
    Field {
        name,
        element,
        shape: Shape::Sequence,
    }
}

/// `builtin_interfaces/msg/Time`.
pub const TIME: Interface = Interface {
    name: "builtin_interfaces/msg/Time",
    fields: &[one("sec", Element::Int32), one("nanosec", Element::UInt32)],
};

/// `builtin_interfaces/msg/Duration`.
pub const DURATION: Interface = Interface {
    name: "builtin_interfaces/msg/Duration",
    fields: &[one("sec", Element::Int32), one("nanosec", Element::UInt32)],
};

/// `std_msgs/msg/Header`.
pub const HEADER: Interface = Interface {
    name: "std_msgs/msg/Header",
    fields: &[
        one("stamp", Element::Nested(&TIME)),
        one("frame_id", Element::String),
    ],
};

/// `std_msgs/msg/String`.
pub const STRING: Interface = Interface {
    name: "std_msgs/msg/String",
    fields: &[one("data", Element::String)],
};

/// `sensor_msgs/msg/JointState`.
pub const JOINT_STATE: Interface = Interface {
    name: "sensor_msgs/msg/JointState",
    fields: &[
        one("header", Element::Nested(&HEADER)),
        sequence("name", Element::String),
        sequence("position", Element::Float64),
        sequence("velocity", Element::Float64),
        sequence("effort", Element::Float64),
    ],
};

/// `trajectory_msgs/msg/JointTrajectoryPoint`.
pub const JOINT_TRAJECTORY_POINT: Interface = Interface {
    name: "trajectory_msgs/msg/JointTrajectoryPoint",
    fields: &[
        sequence("positions", Element::Float64),
        sequence("velocities", Element::Float64),
        sequence("accelerations", Element::Float64),
        sequence("effort", Element::Float64),
        one("time_from_start", Element::Nested(&DURATION)),
    ],
};

/// `trajectory_msgs/msg/JointTrajectory`.
pub const JOINT_TRAJECTORY: Interface = Interface {
    name: "trajectory_msgs/msg/JointTrajectory",
    fields: &[
        one("header", Element::Nested(&HEADER)),
        sequence("joint_names", Element::String),
        sequence("points", Element::Nested(&JOINT_TRAJECTORY_POINT)),
    ],
};

/// `geometry_msgs/msg/Vector3`.
pub const VECTOR3: Interface = Interface {
    name: "geometry_msgs/msg/Vector3",
    fields: &[
        one("x", Element::Float64),
        one("y", Element::Float64),
        one("z", Element::Float64),
    ],
};

/// `geometry_msgs/msg/Quaternion`.
pub const QUATERNION: Interface = Interface {
    name: "geometry_msgs/msg/Quaternion",
    fields: &[
        one("x", Element::Float64),
        one("y", Element::Float64),
        one("z", Element::Float64),
        one("w", Element::Float64),
    ],
};

/// `geometry_msgs/msg/Transform`.
pub const TRANSFORM: Interface = Interface {
    name: "geometry_msgs/msg/Transform",
    fields: &[
        one("translation", Element::Nested(&VECTOR3)),
        one("rotation", Element::Nested(&QUATERNION)),
    ],
};

/// `geometry_msgs/msg/TransformStamped`.
pub const TRANSFORM_STAMPED: Interface = Interface {
    name: "geometry_msgs/msg/TransformStamped",
    fields: &[
        one("header", Element::Nested(&HEADER)),
        one("child_frame_id", Element::String),
        one("transform", Element::Nested(&TRANSFORM)),
    ],
};

/// `tf2_msgs/msg/TFMessage`.
pub const TF_MESSAGE: Interface = Interface {
    name: "tf2_msgs/msg/TFMessage",
    fields: &[sequence("transforms", Element::Nested(&TRANSFORM_STAMPED))],
};

/// `geometry_msgs/msg/Wrench`.
pub const WRENCH: Interface = Interface {
    name: "geometry_msgs/msg/Wrench",
    fields: &[
        one("force", Element::Nested(&VECTOR3)),
        one("torque", Element::Nested(&VECTOR3)),
    ],
};

/// `geometry_msgs/msg/WrenchStamped`.
pub const WRENCH_STAMPED: Interface = Interface {
    name: "geometry_msgs/msg/WrenchStamped",
    fields: &[
        one("header", Element::Nested(&HEADER)),
        one("wrench", Element::Nested(&WRENCH)),
    ],
};

/// `diagnostic_msgs/msg/KeyValue`.
pub const KEY_VALUE: Interface = Interface {
    name: "diagnostic_msgs/msg/KeyValue",
    fields: &[one("key", Element::String), one("value", Element::String)],
};

/// `diagnostic_msgs/msg/DiagnosticStatus`.
pub const DIAGNOSTIC_STATUS: Interface = Interface {
    name: "diagnostic_msgs/msg/DiagnosticStatus",
    fields: &[
        one("level", Element::Byte),
        one("name", Element::String),
        one("message", Element::String),
        one("hardware_id", Element::String),
        sequence("values", Element::Nested(&KEY_VALUE)),
    ],
};

/// `diagnostic_msgs/msg/DiagnosticArray`.
pub const DIAGNOSTIC_ARRAY: Interface = Interface {
    name: "diagnostic_msgs/msg/DiagnosticArray",
    fields: &[
        one("header", Element::Nested(&HEADER)),
        sequence("status", Element::Nested(&DIAGNOSTIC_STATUS)),
    ],
};

/// `geometry_msgs/msg/Twist`.
pub const TWIST: Interface = Interface {
    name: "geometry_msgs/msg/Twist",
    fields: &[
        one("linear", Element::Nested(&VECTOR3)),
        one("angular", Element::Nested(&VECTOR3)),
    ],
};

/// `trajectory_msgs/msg/MultiDOFJointTrajectoryPoint`.
pub const MULTI_DOF_JOINT_TRAJECTORY_POINT: Interface = Interface {
    name: "trajectory_msgs/msg/MultiDOFJointTrajectoryPoint",
    fields: &[
        sequence("transforms", Element::Nested(&TRANSFORM)),
        sequence("velocities", Element::Nested(&TWIST)),
        sequence("accelerations", Element::Nested(&TWIST)),
        one("time_from_start", Element::Nested(&DURATION)),
    ],
};

/// `trajectory_msgs/msg/MultiDOFJointTrajectory`.
pub const MULTI_DOF_JOINT_TRAJECTORY: Interface = Interface {
    name: "trajectory_msgs/msg/MultiDOFJointTrajectory",
    fields: &[
        one("header", Element::Nested(&HEADER)),
        sequence("joint_names", Element::String),
        sequence("points", Element::Nested(&MULTI_DOF_JOINT_TRAJECTORY_POINT)),
    ],
};

/// `unique_identifier_msgs/msg/UUID`.
pub const UUID: Interface = Interface {
    name: "unique_identifier_msgs/msg/UUID",
    fields: &[array("uuid", Element::UInt8, 16)],
};

/// `action_msgs/msg/GoalInfo`.
pub const GOAL_INFO: Interface = Interface {
    name: "action_msgs/msg/GoalInfo",
    fields: &[
        one("goal_id", Element::Nested(&UUID)),
        one("stamp", Element::Nested(&TIME)),
    ],
};

/// `action_msgs/msg/GoalStatus`.
pub const GOAL_STATUS: Interface = Interface {
    name: "action_msgs/msg/GoalStatus",
    fields: &[
        one("goal_info", Element::Nested(&GOAL_INFO)),
        one("status", Element::Int8),
    ],
};

/// `action_msgs/msg/GoalStatusArray`.
pub const GOAL_STATUS_ARRAY: Interface = Interface {
    name: "action_msgs/msg/GoalStatusArray",
    fields: &[sequence("status_list", Element::Nested(&GOAL_STATUS))],
};

/// `service_msgs/msg/ServiceEventInfo`.
pub const SERVICE_EVENT_INFO: Interface = Interface {
    name: "service_msgs/msg/ServiceEventInfo",
    fields: &[
        one("event_type", Element::UInt8),
        one("stamp", Element::Nested(&TIME)),
        array("client_gid", Element::Char, 16),
        one("sequence_number", Element::Int64),
    ],
};

/// A service type as REP-2016 describes it (and rmw_zenoh keys it): a type of the service's
/// name whose fields are its request, its response, and its event
/// (`service_msgs/msg/ServiceEventInfo`, then at most one request and one response).
#[derive(Debug)]
pub struct Service {
    /// The service type (`action_msgs/srv/CancelGoal`), by whose name and hash a server's key
    /// and token go.
    pub service: Interface,
    /// The request's type.
    pub request: &'static Interface,
    /// The response's type.
    pub response: &'static Interface,
}

/// A service's description: the service `$name`, with its event type.
macro_rules! service {
    ($name:literal, $request:ident, $response:ident) => {{
        const EVENT: Interface = Interface {
            name: concat!($name, "_Event"),
            fields: &[
                one("info", Element::Nested(&SERVICE_EVENT_INFO)),
                at_most("request", Element::Nested(&$request), 1),
                at_most("response", Element::Nested(&$response), 1),
            ],
        };
        Service {
            service: Interface {
                name: $name,
                fields: &[
                    one("request_message", Element::Nested(&$request)),
                    one("response_message", Element::Nested(&$response)),
                    one("event_message", Element::Nested(&EVENT)),
                ],
            },
            request: &$request,
            response: &$response,
        }
    }};
}

/// `action_msgs/srv/CancelGoal_Request`.
pub const CANCEL_GOAL_REQUEST: Interface = Interface {
    name: "action_msgs/srv/CancelGoal_Request",
    fields: &[one("goal_info", Element::Nested(&GOAL_INFO))],
};

/// `action_msgs/srv/CancelGoal_Response`.
pub const CANCEL_GOAL_RESPONSE: Interface = Interface {
    name: "action_msgs/srv/CancelGoal_Response",
    fields: &[
        one("return_code", Element::Int8),
        sequence("goals_canceling", Element::Nested(&GOAL_INFO)),
    ],
};

/// `action_msgs/srv/CancelGoal`.
pub const CANCEL_GOAL: Service = service!(
    "action_msgs/srv/CancelGoal",
    CANCEL_GOAL_REQUEST,
    CANCEL_GOAL_RESPONSE
);

/// `control_msgs/msg/JointTolerance` (control_msgs 5.8.0, Jazzy's).
pub const JOINT_TOLERANCE: Interface = Interface {
    name: "control_msgs/msg/JointTolerance",
    fields: &[
        one("name", Element::String),
        one("position", Element::Float64),
        one("velocity", Element::Float64),
        one("acceleration", Element::Float64),
    ],
};

/// `control_msgs/msg/JointComponentTolerance` (control_msgs 5.8.0).
pub const JOINT_COMPONENT_TOLERANCE: Interface = Interface {
    name: "control_msgs/msg/JointComponentTolerance",
    fields: &[
        one("joint_name", Element::String),
        one("component", Element::UInt16),
        one("position", Element::Float64),
        one("velocity", Element::Float64),
        one("acceleration", Element::Float64),
    ],
};

/// The goal of `control_msgs/action/FollowJointTrajectory` as control_msgs 5.8.0 (Jazzy)
/// declares it. (Kilted's 6.x adds `index` and `multi_dof_index` to the feedback, which
/// changes its hashes: a Kilted client does not match this server.)
pub const FJT_GOAL: Interface = Interface {
    name: "control_msgs/action/FollowJointTrajectory_Goal",
    fields: &[
        one("trajectory", Element::Nested(&JOINT_TRAJECTORY)),
        one(
            "multi_dof_trajectory",
            Element::Nested(&MULTI_DOF_JOINT_TRAJECTORY),
        ),
        sequence("path_tolerance", Element::Nested(&JOINT_TOLERANCE)),
        sequence(
            "component_path_tolerance",
            Element::Nested(&JOINT_COMPONENT_TOLERANCE),
        ),
        sequence("goal_tolerance", Element::Nested(&JOINT_TOLERANCE)),
        sequence(
            "component_goal_tolerance",
            Element::Nested(&JOINT_COMPONENT_TOLERANCE),
        ),
        one("goal_time_tolerance", Element::Nested(&DURATION)),
    ],
};

/// `control_msgs/action/FollowJointTrajectory_Result`.
pub const FJT_RESULT: Interface = Interface {
    name: "control_msgs/action/FollowJointTrajectory_Result",
    fields: &[
        one("error_code", Element::Int32),
        one("error_string", Element::String),
    ],
};

/// `control_msgs/action/FollowJointTrajectory_Feedback`.
pub const FJT_FEEDBACK: Interface = Interface {
    name: "control_msgs/action/FollowJointTrajectory_Feedback",
    fields: &[
        one("header", Element::Nested(&HEADER)),
        sequence("joint_names", Element::String),
        one("desired", Element::Nested(&JOINT_TRAJECTORY_POINT)),
        one("actual", Element::Nested(&JOINT_TRAJECTORY_POINT)),
        one("error", Element::Nested(&JOINT_TRAJECTORY_POINT)),
        sequence("multi_dof_joint_names", Element::String),
        one(
            "multi_dof_desired",
            Element::Nested(&MULTI_DOF_JOINT_TRAJECTORY_POINT),
        ),
        one(
            "multi_dof_actual",
            Element::Nested(&MULTI_DOF_JOINT_TRAJECTORY_POINT),
        ),
        one(
            "multi_dof_error",
            Element::Nested(&MULTI_DOF_JOINT_TRAJECTORY_POINT),
        ),
    ],
};

/// What the action's `feedback` topic carries: the goal's id and its feedback.
pub const FJT_FEEDBACK_MESSAGE: Interface = Interface {
    name: "control_msgs/action/FollowJointTrajectory_FeedbackMessage",
    fields: &[
        one("goal_id", Element::Nested(&UUID)),
        one("feedback", Element::Nested(&FJT_FEEDBACK)),
    ],
};

/// `control_msgs/action/FollowJointTrajectory_SendGoal_Request`.
pub const FJT_SEND_GOAL_REQUEST: Interface = Interface {
    name: "control_msgs/action/FollowJointTrajectory_SendGoal_Request",
    fields: &[
        one("goal_id", Element::Nested(&UUID)),
        one("goal", Element::Nested(&FJT_GOAL)),
    ],
};

/// `control_msgs/action/FollowJointTrajectory_SendGoal_Response`.
pub const FJT_SEND_GOAL_RESPONSE: Interface = Interface {
    name: "control_msgs/action/FollowJointTrajectory_SendGoal_Response",
    fields: &[
        one("accepted", Element::Bool),
        one("stamp", Element::Nested(&TIME)),
    ],
};

/// `control_msgs/action/FollowJointTrajectory_SendGoal`.
pub const FJT_SEND_GOAL: Service = service!(
    "control_msgs/action/FollowJointTrajectory_SendGoal",
    FJT_SEND_GOAL_REQUEST,
    FJT_SEND_GOAL_RESPONSE
);

/// `control_msgs/action/FollowJointTrajectory_GetResult_Request`.
pub const FJT_GET_RESULT_REQUEST: Interface = Interface {
    name: "control_msgs/action/FollowJointTrajectory_GetResult_Request",
    fields: &[one("goal_id", Element::Nested(&UUID))],
};

/// `control_msgs/action/FollowJointTrajectory_GetResult_Response`.
pub const FJT_GET_RESULT_RESPONSE: Interface = Interface {
    name: "control_msgs/action/FollowJointTrajectory_GetResult_Response",
    fields: &[
        one("status", Element::Int8),
        one("result", Element::Nested(&FJT_RESULT)),
    ],
};

/// `control_msgs/action/FollowJointTrajectory_GetResult`.
pub const FJT_GET_RESULT: Service = service!(
    "control_msgs/action/FollowJointTrajectory_GetResult",
    FJT_GET_RESULT_REQUEST,
    FJT_GET_RESULT_RESPONSE
);

impl Interface {
    /// The name the DDS type carries, which rmw_zenoh puts in its keys:
    /// `sensor_msgs::msg::dds_::JointState_`.
    pub fn dds_name(&self) -> String {
        let (namespace, name) = self.name.rsplit_once('/').unwrap_or(("", self.name));
        match namespace.is_empty() {
            true => format!("dds_::{name}_"),
            false => format!("{}::dds_::{name}_", namespace.replace('/', "::")),
        }
    }

    /// REP-2016's type hash, `RIHS01_` and 64 hex digits: SHA-256 of the JSON of the type's
    /// description and of every type it refers to, sorted by name, in the layout Python's
    /// `json.dumps` gives (`", "` and `": "` separators, fields in declaration order).
    pub fn rihs01(&self) -> String {
        let mut referenced = Vec::new();
        self.collect_referenced(&mut referenced);
        referenced.sort_by_key(|i| i.name);
        referenced.dedup_by_key(|i| i.name);
        let hashed = Hashed {
            type_description: self.description(),
            referenced_type_descriptions: referenced
                .iter()
                .filter(|i| i.name != self.name)
                .map(|i| i.description())
                .collect(),
        };
        let mut json = Vec::new();
        let mut serializer = serde_json::Serializer::with_formatter(&mut json, PythonJson);
        hashed
            .serialize(&mut serializer)
            .expect("a type description always serializes");
        let digest = Sha256::digest(&json);
        let mut hash = String::from("RIHS01_");
        for byte in digest {
            hash.push_str(&format!("{byte:02x}"));
        }
        hash
    }

    /// The type's message definition as MCAP's `ros2msg` schema encoding and rosbag2 write
    /// it: the fields as a `.msg` file declares them (`float64[] position`,
    /// `std_msgs/Header header`), then each type it refers to, once, after a line of 80 `=`
    /// and `MSG: std_msgs/Header`. Comments, constants and defaults are left out: they do not
    /// change the CDR.
    pub fn definition(&self) -> String {
        let mut referenced = Vec::new();
        self.collect_referenced(&mut referenced);
        let mut text = self.fields_as_msg();
        let mut written = vec![self.name];
        for nested in referenced {
            if written.contains(&nested.name) {
                continue;
            }
            written.push(nested.name);
            text.push_str(&"=".repeat(80));
            text.push_str("\nMSG: ");
            text.push_str(&short_name(nested.name));
            text.push('\n');
            text.push_str(&nested.fields_as_msg());
        }
        text
    }

    /// One line per field, as in a `.msg` file.
    fn fields_as_msg(&self) -> String {
        let mut text = String::new();
        for field in self.fields {
            let element = match field.element {
                Element::Nested(nested) => short_name(nested.name),
                e => e.msg_name().to_owned(),
            };
            let shape = match field.shape {
                Shape::One => String::new(),
                Shape::Array(n) => format!("[{n}]"),
                Shape::BoundedSequence(n) => format!("[<={n}]"),
                Shape::Sequence => "[]".to_owned(),
            };
            text.push_str(&format!("{element}{shape} {}\n", field.name));
        }
        text
    }

    fn collect_referenced(&self, into: &mut Vec<&'static Interface>) {
        for field in self.fields {
            if let Element::Nested(nested) = field.element {
                into.push(nested);
                nested.collect_referenced(into);
            }
        }
    }

    fn description(&self) -> Description {
        // rosidl gives an empty structure one placeholder member
        const PLACEHOLDER: &[Field] = &[one("structure_needs_at_least_one_member", Element::UInt8)];
        let fields = match self.fields.is_empty() {
            true => PLACEHOLDER,
            false => self.fields,
        };
        Description {
            type_name: self.name,
            fields: fields.iter().map(FieldDescription::of).collect(),
        }
    }
}

#[derive(Serialize)]
struct Hashed {
    type_description: Description,
    referenced_type_descriptions: Vec<Description>,
}

#[derive(Serialize)]
struct Description {
    type_name: &'static str,
    fields: Vec<FieldDescription>,
}

#[derive(Serialize)]
struct FieldDescription {
    name: &'static str,
    #[serde(rename = "type")]
    ty: FieldType,
}

#[derive(Serialize)]
struct FieldType {
    type_id: u8,
    capacity: u64,
    string_capacity: u64,
    nested_type_name: &'static str,
}

impl FieldDescription {
    fn of(field: &Field) -> FieldDescription {
        // FieldType: a single value, then the same ids offset for arrays, bounded sequences and
        // unbounded sequences
        let (offset, capacity) = match field.shape {
            Shape::One => (0, 0),
            Shape::Array(n) => (48, n),
            Shape::BoundedSequence(n) => (96, n),
            Shape::Sequence => (144, 0),
        };
        FieldDescription {
            name: field.name,
            ty: FieldType {
                type_id: offset + field.element.type_id(),
                capacity,
                string_capacity: 0,
                nested_type_name: match field.element {
                    Element::Nested(nested) => nested.name,
                    _ => "",
                },
            },
        }
    }
}

/// JSON as Python's `json.dumps` writes it by default, which the hash is defined over: a space
/// after each `,` and `:`.
struct PythonJson;

impl serde_json::ser::Formatter for PythonJson {
    fn begin_array_value<W: ?Sized + std::io::Write>(
        &mut self,
        writer: &mut W,
        first: bool,
    ) -> std::io::Result<()> {
        match first {
            true => Ok(()),
            false => writer.write_all(b", "),
        }
    }

    fn begin_object_key<W: ?Sized + std::io::Write>(
        &mut self,
        writer: &mut W,
        first: bool,
    ) -> std::io::Result<()> {
        match first {
            true => Ok(()),
            false => writer.write_all(b", "),
        }
    }

    fn begin_object_value<W: ?Sized + std::io::Write>(
        &mut self,
        writer: &mut W,
    ) -> std::io::Result<()> {
        writer.write_all(b": ")
    }
}

/// Every type the role publishes or takes, with the types they refer to.
pub const ALL: &[&Interface] = &[
    &TIME,
    &DURATION,
    &HEADER,
    &STRING,
    &JOINT_STATE,
    &VECTOR3,
    &QUATERNION,
    &TRANSFORM,
    &TRANSFORM_STAMPED,
    &TF_MESSAGE,
    &WRENCH,
    &WRENCH_STAMPED,
    &KEY_VALUE,
    &DIAGNOSTIC_STATUS,
    &DIAGNOSTIC_ARRAY,
    &JOINT_TRAJECTORY_POINT,
    &JOINT_TRAJECTORY,
    &TWIST,
    &MULTI_DOF_JOINT_TRAJECTORY_POINT,
    &MULTI_DOF_JOINT_TRAJECTORY,
    &UUID,
    &GOAL_INFO,
    &GOAL_STATUS,
    &GOAL_STATUS_ARRAY,
];

/// The types of the `FollowJointTrajectory` action that are not in the Jazzy store of
/// `rosbags` (services and control_msgs): the hiroz peer's action client, which computes them
/// from control_msgs' own `.action` file, is their check.
pub const ACTION: &[&Interface] = &[
    &SERVICE_EVENT_INFO,
    &CANCEL_GOAL.service,
    &JOINT_TOLERANCE,
    &JOINT_COMPONENT_TOLERANCE,
    &FJT_GOAL,
    &FJT_RESULT,
    &FJT_FEEDBACK,
    &FJT_FEEDBACK_MESSAGE,
    &FJT_SEND_GOAL.service,
    &FJT_GET_RESULT.service,
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_string_hash_and_dds_name_are_those_of_rmw_zenohs_documented_keys() {
        // rmw_zenoh's docs/design.md (0.12.0, 2026-07): the `chatter` topic of demo_nodes_cpp is
        // `0/chatter/std_msgs::msg::dds_::String_/RIHS01_df668c74...`
        assert_eq!(STRING.dds_name(), "std_msgs::msg::dds_::String_");
        assert_eq!(
            STRING.rihs01(),
            "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
        );
        assert_eq!(
            JOINT_STATE.dds_name(),
            "sensor_msgs::msg::dds_::JointState_"
        );
    }

    #[test]
    fn service_hashes_are_those_of_ros_2() {
        // rmw_zenoh's docs/design.md (0.12.0): `2/add_two_ints/example_interfaces::srv::dds_::
        // AddTwoInts_/RIHS01_e118de6b...`
        const REQUEST: Interface = Interface {
            name: "example_interfaces/srv/AddTwoInts_Request",
            fields: &[one("a", Element::Int64), one("b", Element::Int64)],
        };
        const RESPONSE: Interface = Interface {
            name: "example_interfaces/srv/AddTwoInts_Response",
            fields: &[one("sum", Element::Int64)],
        };
        const ADD_TWO_INTS: Service =
            service!("example_interfaces/srv/AddTwoInts", REQUEST, RESPONSE);
        assert_eq!(
            ADD_TWO_INTS.service.dds_name(),
            "example_interfaces::srv::dds_::AddTwoInts_"
        );
        assert_eq!(
            ADD_TWO_INTS.service.rihs01(),
            "RIHS01_e118de6bf5eeb66a2491b5bda11202e7b68f198d6f67922cf30364858239c81a"
        );
        // an action's keys: example_interfaces/action/Fibonacci on Jazzy, as an independent
        // rmw_zenoh client for Swift holds them in its key tests (hiroz 0.2.1's generator gives
        // the same SendGoal, GetResult and FeedbackMessage hashes; its CancelGoal differs, as it
        // names that type action_msgs/action/CancelGoal)
        const GOAL: Interface = Interface {
            name: "example_interfaces/action/Fibonacci_Goal",
            fields: &[one("order", Element::Int32)],
        };
        const RESULT: Interface = Interface {
            name: "example_interfaces/action/Fibonacci_Result",
            fields: &[sequence("sequence", Element::Int32)],
        };
        const FEEDBACK: Interface = Interface {
            name: "example_interfaces/action/Fibonacci_Feedback",
            fields: &[sequence("sequence", Element::Int32)],
        };
        const SEND_GOAL_REQUEST: Interface = Interface {
            name: "example_interfaces/action/Fibonacci_SendGoal_Request",
            fields: &[
                one("goal_id", Element::Nested(&UUID)),
                one("goal", Element::Nested(&GOAL)),
            ],
        };
        const SEND_GOAL_RESPONSE: Interface = Interface {
            name: "example_interfaces/action/Fibonacci_SendGoal_Response",
            fields: FJT_SEND_GOAL_RESPONSE.fields,
        };
        const GET_RESULT_REQUEST: Interface = Interface {
            name: "example_interfaces/action/Fibonacci_GetResult_Request",
            fields: FJT_GET_RESULT_REQUEST.fields,
        };
        const GET_RESULT_RESPONSE: Interface = Interface {
            name: "example_interfaces/action/Fibonacci_GetResult_Response",
            fields: &[
                one("status", Element::Int8),
                one("result", Element::Nested(&RESULT)),
            ],
        };
        const FEEDBACK_MESSAGE: Interface = Interface {
            name: "example_interfaces/action/Fibonacci_FeedbackMessage",
            fields: &[
                one("goal_id", Element::Nested(&UUID)),
                one("feedback", Element::Nested(&FEEDBACK)),
            ],
        };
        const SEND_GOAL: Service = service!(
            "example_interfaces/action/Fibonacci_SendGoal",
            SEND_GOAL_REQUEST,
            SEND_GOAL_RESPONSE
        );
        const GET_RESULT: Service = service!(
            "example_interfaces/action/Fibonacci_GetResult",
            GET_RESULT_REQUEST,
            GET_RESULT_RESPONSE
        );
        let hashes = [
            (
                &SEND_GOAL.service,
                "d1a57fb2a4afe8c21e34fb10db206f16ce6729b28531141472df92277c55b557",
            ),
            (
                &GET_RESULT.service,
                "1b0de0d5d29dc955d92f546706568428632771db13ec84c15ec1c1a59f424a57",
            ),
            (
                &FEEDBACK_MESSAGE,
                "c1de71afd52e49a89c53d8262366884185bc0a02f78ce051c4e46b0a7fe59bb2",
            ),
            (
                &CANCEL_GOAL.service,
                "573d8b0a534451d7bc2ac8c5ffde8ac14b8593b7001175d0cd6516dcbeb8689a",
            ),
            (
                &GOAL_STATUS_ARRAY,
                "6c1684b00f177d37438febe6e709fc4e2b0d4248dca4854946f9ed8b30cda83e",
            ),
        ];
        for (interface, hash) in hashes {
            assert_eq!(
                interface.rihs01(),
                format!("RIHS01_{hash}"),
                "{}",
                interface.name
            );
        }
        assert_eq!(
            FJT_SEND_GOAL.service.dds_name(),
            "control_msgs::action::dds_::FollowJointTrajectory_SendGoal_"
        );
    }
}
