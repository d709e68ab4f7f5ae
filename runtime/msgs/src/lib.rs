#![doc = include_str!("../README.md")]
// a `pub` item is part of the crate's API, reachable from its root
#![warn(unreachable_pub, missing_docs)]

pub mod keys;
pub mod types;

pub use keys::{Key, Plane, RobotId};
pub use types::*;

/// Version of the wire format. 2: `ServoStatus::temperature_raw` (was `temperature_c`, a
/// conversion the servo's manual does not give). 3: `TorqueCommand::lease` and the lease's
/// messages ([`LeaseRequest`], [`LeaseReply`]). 4: `Setpoint::lease` (one planner per robot), [`RecoverRequest`] and
/// [`RecoverReply`]. 5: `TorqueCommand::q_d` and `qd_d` (the goals of joints in position mode
/// in a torque-mode set), `JointState::stale`. 6: `Task::Reach` carries the frame. 7:
/// `LeaseRequest::release` (a holder that stops gives its lease back).
pub const WIRE_VERSION: u16 = 7;

/// Length of the fixed prefix (version + kind).
pub const PREFIX_LEN: usize = 3;

/// A type that travels on the wire, with its kind byte.
pub trait Message: serde::Serialize + serde::de::DeserializeOwned {
    /// Kind byte, unique per message type.
    const KIND: u8;
    /// Name for logs and errors.
    const NAME: &'static str;
    /// The message header.
    fn header(&self) -> &Header;
    /// The same, to stamp.
    fn header_mut(&mut self) -> &mut Header;
}

/// Why a payload could not be decoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// A payload shorter than the prefix.
    #[error("payload of {len} bytes is shorter than the {PREFIX_LEN}-byte prefix")]
    Truncated {
        /// The payload's length.
        len: usize,
    },
    /// Another wire version than this build's.
    #[error("wire version {got}, this build speaks {WIRE_VERSION}")]
    Version {
        /// The payload's version.
        got: u16,
    },
    /// Another message type than the key's.
    #[error("message kind {got}, expected {expected} ({name})")]
    Kind {
        /// The payload's kind byte.
        got: u8,
        /// The expected type's.
        expected: u8,
        /// The expected type.
        name: &'static str,
    },
    /// A body that postcard cannot decode as the type.
    #[error("malformed {name} body: {reason}")]
    Body {
        /// The type.
        name: &'static str,
        /// postcard's reason.
        reason: String,
    },
    /// Bytes left after a complete message.
    #[error("{count} trailing bytes after a complete {name}")]
    Trailing {
        /// How many.
        count: usize,
        /// The type.
        name: &'static str,
    },
}

/// Encode a message: prefix then postcard body.
pub fn encode<T: Message>(msg: &T) -> Vec<u8> {
    let mut out = Vec::with_capacity(64);
    encode_into(msg, &mut out);
    out
}

/// [`encode`] into `out`, replacing what it held: no allocation once `out` has the room (a
/// control loop reuses one buffer).
pub fn encode_into<T: Message>(msg: &T, out: &mut Vec<u8>) {
    out.clear();
    out.extend_from_slice(&WIRE_VERSION.to_le_bytes());
    out.push(T::KIND);
    postcard::to_io(msg, &mut *out).expect("writing to a Vec cannot fail");
}

/// The kind byte of a payload, after checking the version (for dispatch before [`decode`]).
pub fn peek_kind(bytes: &[u8]) -> Result<u8, DecodeError> {
    if bytes.len() < PREFIX_LEN {
        return Err(DecodeError::Truncated { len: bytes.len() });
    }
    let version = u16::from_le_bytes([bytes[0], bytes[1]]);
    if version != WIRE_VERSION {
        return Err(DecodeError::Version { got: version });
    }
    Ok(bytes[2])
}

/// Decode a message of type `T`; the whole payload must be consumed.
pub fn decode<T: Message>(bytes: &[u8]) -> Result<T, DecodeError> {
    let (msg, rest) =
        postcard::take_from_bytes::<T>(body::<T>(bytes)?).map_err(|e| malformed::<T>(&e))?;
    finished::<T>(rest)?;
    Ok(msg)
}

/// [`decode`] into `msg`, reusing its vectors' and strings' capacity: no allocation when they
/// have the room (a control loop decodes into one preallocated message). On an error `msg` holds
/// a partly decoded message: decode into a scratch message and keep it only on success.
pub fn decode_into<T: Message>(bytes: &[u8], msg: &mut T) -> Result<(), DecodeError> {
    let mut de = postcard::Deserializer::from_bytes(body::<T>(bytes)?);
    T::deserialize_in_place(&mut de, msg).map_err(|e| malformed::<T>(&e))?;
    finished::<T>(de.finalize().map_err(|e| malformed::<T>(&e))?)
}

/// The body of a payload of kind `T`, after its prefix.
fn body<T: Message>(bytes: &[u8]) -> Result<&[u8], DecodeError> {
    let kind = peek_kind(bytes)?;
    if kind != T::KIND {
        return Err(DecodeError::Kind {
            got: kind,
            expected: T::KIND,
            name: T::NAME,
        });
    }
    Ok(&bytes[PREFIX_LEN..])
}

fn malformed<T: Message>(e: &postcard::Error) -> DecodeError {
    DecodeError::Body {
        name: T::NAME,
        reason: e.to_string(),
    }
}

fn finished<T: Message>(rest: &[u8]) -> Result<(), DecodeError> {
    if rest.is_empty() {
        Ok(())
    } else {
        Err(DecodeError::Trailing {
            count: rest.len(),
            name: T::NAME,
        })
    }
}
