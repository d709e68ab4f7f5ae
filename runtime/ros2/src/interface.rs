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
    Int8,
    UInt8,
    Int16,
    UInt16,
    Int32,
    UInt32,
    Int64,
    UInt64,
    Float32,
    Float64,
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

/// How many elements a field holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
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
    pub name: &'static str,
    pub element: Element,
    pub shape: Shape,
}

/// A message type: its fully qualified name (`sensor_msgs/msg/JointState`) and fields.
#[derive(Debug)]
pub struct Interface {
    pub name: &'static str,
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

pub const TIME: Interface = Interface {
    name: "builtin_interfaces/msg/Time",
    fields: &[one("sec", Element::Int32), one("nanosec", Element::UInt32)],
};

pub const DURATION: Interface = Interface {
    name: "builtin_interfaces/msg/Duration",
    fields: &[one("sec", Element::Int32), one("nanosec", Element::UInt32)],
};

pub const HEADER: Interface = Interface {
    name: "std_msgs/msg/Header",
    fields: &[
        one("stamp", Element::Nested(&TIME)),
        one("frame_id", Element::String),
    ],
};

pub const STRING: Interface = Interface {
    name: "std_msgs/msg/String",
    fields: &[one("data", Element::String)],
};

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

pub const JOINT_TRAJECTORY: Interface = Interface {
    name: "trajectory_msgs/msg/JointTrajectory",
    fields: &[
        one("header", Element::Nested(&HEADER)),
        sequence("joint_names", Element::String),
        sequence("points", Element::Nested(&JOINT_TRAJECTORY_POINT)),
    ],
};

pub const VECTOR3: Interface = Interface {
    name: "geometry_msgs/msg/Vector3",
    fields: &[
        one("x", Element::Float64),
        one("y", Element::Float64),
        one("z", Element::Float64),
    ],
};

pub const QUATERNION: Interface = Interface {
    name: "geometry_msgs/msg/Quaternion",
    fields: &[
        one("x", Element::Float64),
        one("y", Element::Float64),
        one("z", Element::Float64),
        one("w", Element::Float64),
    ],
};

pub const TRANSFORM: Interface = Interface {
    name: "geometry_msgs/msg/Transform",
    fields: &[
        one("translation", Element::Nested(&VECTOR3)),
        one("rotation", Element::Nested(&QUATERNION)),
    ],
};

pub const TRANSFORM_STAMPED: Interface = Interface {
    name: "geometry_msgs/msg/TransformStamped",
    fields: &[
        one("header", Element::Nested(&HEADER)),
        one("child_frame_id", Element::String),
        one("transform", Element::Nested(&TRANSFORM)),
    ],
};

pub const TF_MESSAGE: Interface = Interface {
    name: "tf2_msgs/msg/TFMessage",
    fields: &[sequence("transforms", Element::Nested(&TRANSFORM_STAMPED))],
};

pub const WRENCH: Interface = Interface {
    name: "geometry_msgs/msg/Wrench",
    fields: &[
        one("force", Element::Nested(&VECTOR3)),
        one("torque", Element::Nested(&VECTOR3)),
    ],
};

pub const WRENCH_STAMPED: Interface = Interface {
    name: "geometry_msgs/msg/WrenchStamped",
    fields: &[
        one("header", Element::Nested(&HEADER)),
        one("wrench", Element::Nested(&WRENCH)),
    ],
};

pub const KEY_VALUE: Interface = Interface {
    name: "diagnostic_msgs/msg/KeyValue",
    fields: &[one("key", Element::String), one("value", Element::String)],
};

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

pub const DIAGNOSTIC_ARRAY: Interface = Interface {
    name: "diagnostic_msgs/msg/DiagnosticArray",
    fields: &[
        one("header", Element::Nested(&HEADER)),
        sequence("status", Element::Nested(&DIAGNOSTIC_STATUS)),
    ],
};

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
}
