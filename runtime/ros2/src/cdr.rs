//! CDR payloads as rmw_zenoh sends them: the 4-byte encapsulation header (`CDR_LE`: `00 01`,
//! options `00 00`), then the message in plain little-endian CDR (XCDR1), aligned from the
//! byte after the header.

use byteorder::LittleEndian;
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::{Error, Result};

/// The encapsulation header of a little-endian plain CDR payload.
pub const CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Write `message` into `out` (cleared first; its capacity is reused).
pub fn encode<M: Serialize>(message: &M, out: &mut Vec<u8>) -> Result<()> {
    out.clear();
    out.extend_from_slice(&CDR_LE);
    let mut serializer = cdr_encoding::CdrSerializer::<_, LittleEndian>::new(&mut *out);
    message.serialize(&mut serializer).map_err(Error::Cdr)
}

/// Read a message from a payload with its encapsulation header (little-endian plain CDR
/// only: what rmw_zenoh sends on a little-endian host).
pub fn decode<M: DeserializeOwned>(payload: &[u8]) -> Result<M> {
    match payload.split_first_chunk::<4>() {
        Some((&CDR_LE, body)) => cdr_encoding::from_bytes::<M, LittleEndian>(body)
            .map(|(m, _)| m)
            .map_err(Error::Cdr),
        Some((header, _)) => Err(Error::Encapsulation { found: *header }),
        None => Err(Error::Short { len: payload.len() }),
    }
}
