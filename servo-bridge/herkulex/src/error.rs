//! Errors as values: what the decoder found in a byte stream, what a packet's data did not
//! satisfy, what cannot be encoded.

/// A defect in the byte stream, reported by [`crate::Decoder::decode`] after it consumed the
/// offending bytes.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// Bytes before a packet header, skipped.
    #[error("{skipped} byte(s) of garbage before a packet header")]
    Garbage {
        /// How many.
        skipped: usize,
    },
    /// A size byte no packet has.
    #[error("packet size {size} outside 7..=223")]
    Size {
        /// The size byte.
        size: u8,
    },
    /// A packet whose checksums do not match its bytes.
    #[error(
        "checksum mismatch in packet id {id:#04x} cmd {cmd:#04x}: expected {:#04x} {:#04x}, got {:#04x} {:#04x}",
        expected.0, expected.1, got.0, got.1
    )]
    Checksum {
        /// The packet's id byte.
        id: u8,
        /// Its command byte.
        cmd: u8,
        /// `(checksum 1, checksum 2)` of its bytes.
        expected: (u8, u8),
        /// The checksum bytes it carried.
        got: (u8, u8),
    },
    /// A command byte no request or ACK has.
    #[error("unknown command byte {cmd:#04x} in packet id {id:#04x}")]
    Command {
        /// The packet's id byte.
        id: u8,
        /// Its command byte.
        cmd: u8,
    },
}

/// A well-framed packet whose data does not fit its command.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ParseError {
    /// An ACK where a request was expected, or the other way round.
    #[error("expected a {expected} packet, got a {got:?}")]
    Direction {
        /// `request` or `ACK`.
        expected: &'static str,
        /// What the packet is.
        got: crate::Kind,
    },
    /// Data of a length its command does not have.
    #[error("{command:?} packet: {len} data byte(s), {expected}")]
    Length {
        /// The command.
        command: crate::Command,
        /// Data bytes in the packet.
        len: usize,
        /// What the command takes.
        expected: &'static str,
    },
    /// A read's length field that disagrees with the bytes that follow it.
    #[error("{command:?} packet: length field {field} for {actual} register byte(s)")]
    LengthField {
        /// The command.
        command: crate::Command,
        /// The length field.
        field: u8,
        /// Register bytes that follow.
        actual: usize,
    },
    /// A JOG entry for an id that is no servo's.
    #[error("{command:?} entry {index}: servo id {id:#04x} is not 0..=253")]
    JogId {
        /// I_JOG or S_JOG.
        command: crate::Command,
        /// The entry (0-based).
        index: usize,
        /// Its id.
        id: u8,
    },
}

/// A value that has no encoding.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EncodeError {
    /// More than one packet carries.
    #[error("packet of {len} bytes exceeds the 223-byte maximum")]
    TooLong {
        /// The packet's length.
        len: usize,
    },
    /// An id that is neither a servo's nor broadcast.
    #[error("id {id:#04x} is not a servo id (0..=253) or broadcast (0xFE)")]
    Id {
        /// The id.
        id: u8,
    },
    /// A value outside what its field encodes.
    #[error("{what} {value} outside {range}")]
    Range {
        /// The field (`position`, `PWM`, ...).
        what: &'static str,
        /// The value.
        value: f64,
        /// What it may be.
        range: &'static str,
    },
}
