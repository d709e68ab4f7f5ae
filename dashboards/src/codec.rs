//! The runtime's wire payloads as JSON with a JSON schema per message type: how recordings
//! store them (MCAP `json` messages, `jsonschema` schemas, readable by any MCAP tool) and how a
//! client without the Rust types can read them. One table, [`KINDS`], lists every message type.

use serde_json::Value;
use tellegen_msgs::{DecodeError, Message, decode, encode, peek_kind};

/// One message type of the wire format.
#[derive(Debug)]
pub struct Kind {
    /// The kind byte of the wire prefix.
    pub kind: u8,
    /// The type name (`JointState`); MCAP schema names are `tellegen.<name>`.
    pub name: &'static str,
    schema: fn() -> Value,
    to_json: fn(&[u8]) -> Result<Value, DecodeError>,
    from_json: fn(Value) -> serde_json::Result<Vec<u8>>,
}

impl Kind {
    /// The JSON schema of the message type (draft 2020-12, from the Rust type).
    pub fn schema(&self) -> Value {
        (self.schema)()
    }

    /// A wire payload of this type as JSON.
    pub fn to_json(&self, payload: &[u8]) -> Result<Value, DecodeError> {
        (self.to_json)(payload)
    }

    /// JSON of this type as a wire payload.
    pub fn from_json(&self, value: Value) -> serde_json::Result<Vec<u8>> {
        (self.from_json)(value)
    }

    /// Its schema's name in recordings: `tellegen.<Type>`.
    pub fn schema_name(&self) -> String {
        format!("tellegen.{}", self.name)
    }
}

macro_rules! kinds {
    ($($name:ident = $kind:literal),* $(,)?) => {
        /// Every message type of the wire format (`tellegen_msgs::message_table`).
        pub const KINDS: &[Kind] = &[$(Kind {
            kind: <tellegen_msgs::$name as Message>::KIND,
            name: <tellegen_msgs::$name as Message>::NAME,
            schema: || {
                serde_json::to_value(schemars::schema_for!(tellegen_msgs::$name))
                    .expect("a schema is JSON")
            },
            to_json: |b| {
                decode::<tellegen_msgs::$name>(b)
                    .map(|m| serde_json::to_value(m).expect("a message is JSON"))
            },
            from_json: |v| serde_json::from_value::<tellegen_msgs::$name>(v).map(|m| encode(&m)),
        }),*];
    };
}

tellegen_msgs::message_table!(kinds);

/// The message type of a wire payload (its version checked).
pub fn kind_of(payload: &[u8]) -> Result<&'static Kind, DecodeError> {
    let k = peek_kind(payload)?;
    KINDS.iter().find(|x| x.kind == k).ok_or(DecodeError::Kind {
        got: k,
        expected: 0,
        name: "any known message",
    })
}

/// The type of a schema name (`tellegen.JointState`).
pub fn kind_named(schema_name: &str) -> Option<&'static Kind> {
    let name = schema_name.strip_prefix("tellegen.")?;
    KINDS.iter().find(|k| k.name == name)
}
