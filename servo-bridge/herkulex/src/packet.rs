//! The packet layer: framing, checksums and the streaming decoder.
//!
//! ```text
//! byte 0, 1  header 0xFF 0xFF
//! byte 2     packet size: every byte from the header to the end of the data (7 ..= 223)
//! byte 3     pID: 0..=253 one servo, 0xFE broadcast
//! byte 4     CMD: request 0x01..=0x09, its ACK CMD + 0x40
//! byte 5     checksum1 = (size ^ pID ^ CMD ^ data[0] ^ ... ^ data[n-1]) & 0xFE
//! byte 6     checksum2 = !checksum1 & 0xFE
//! byte 7..   data
//! ```

use arrayvec::ArrayVec;

use crate::error::{EncodeError, FrameError};

/// The two header bytes of every packet.
pub const HEADER: [u8; 2] = [0xFF, 0xFF];
/// Header, size, pID, CMD and the two checksums.
pub const OVERHEAD: usize = 7;
/// Largest packet size accepted. The manual gives 233 as the maximum and warns above 223; this
/// implementation neither sends nor accepts more than 223, so what it sends every servo takes.
pub const MAX_PACKET: usize = 223;
/// Most data bytes in one packet.
pub const MAX_DATA: usize = MAX_PACKET - OVERHEAD;
/// pID of a broadcast request (answered by nobody except for STAT).
pub const BROADCAST: u8 = 0xFE;
/// Largest servo id (253 is also the factory default).
pub const MAX_ID: u8 = 0xFD;

/// The nine commands. On the wire a request carries the code, its ACK the code + 0x40.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Command {
    /// EEP_WRITE: write non-volatile registers.
    EepWrite = 0x01,
    /// EEP_READ: read non-volatile registers.
    EepRead = 0x02,
    /// RAM_WRITE: write working registers.
    RamWrite = 0x03,
    /// RAM_READ: read working registers.
    RamRead = 0x04,
    /// I_JOG: goals of several servos, each with its own playtime.
    IJog = 0x05,
    /// S_JOG: goals of several servos, one playtime.
    SJog = 0x06,
    /// STAT: the status bytes.
    Stat = 0x07,
    /// ROLLBACK: factory defaults.
    Rollback = 0x08,
    /// REBOOT: restart.
    Reboot = 0x09,
}

/// Offset of an ACK's CMD byte from its request's.
pub const ACK_OFFSET: u8 = 0x40;

impl Command {
    /// Every command, by code.
    pub const ALL: [Command; 9] = [
        Command::EepWrite,
        Command::EepRead,
        Command::RamWrite,
        Command::RamRead,
        Command::IJog,
        Command::SJog,
        Command::Stat,
        Command::Rollback,
        Command::Reboot,
    ];

    /// The request code (0x01..=0x09).
    pub fn code(self) -> u8 {
        self as u8
    }

    /// The ACK code (0x41..=0x49).
    pub fn ack_code(self) -> u8 {
        self as u8 + ACK_OFFSET
    }

    /// The command of a request code.
    pub fn from_code(code: u8) -> Option<Command> {
        Command::ALL.into_iter().find(|c| c.code() == code)
    }
}

/// What a CMD byte says: a request or the ACK of one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Kind {
    /// A request of the command (host to servo).
    Request(Command),
    /// The ACK of the command (servo to host).
    Ack(Command),
}

impl Kind {
    /// What CMD byte `cmd` says, if it is one of the commands' or their ACKs'.
    pub fn from_byte(cmd: u8) -> Option<Kind> {
        match cmd {
            0x01..=0x09 => Command::from_code(cmd).map(Kind::Request),
            0x41..=0x49 => Command::from_code(cmd - ACK_OFFSET).map(Kind::Ack),
            _ => None,
        }
    }

    /// Its CMD byte.
    pub fn to_byte(self) -> u8 {
        match self {
            Kind::Request(c) => c.code(),
            Kind::Ack(c) => c.ack_code(),
        }
    }
}

/// A packet's data bytes: at most [`MAX_DATA`], held in place (no allocation).
pub type Data = ArrayVec<u8, MAX_DATA>;

/// One framed packet: request or ACK, id, data (the checksums are implied).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Packet {
    /// pID: the addressed servo, [`BROADCAST`], or in an ACK the answering servo.
    pub id: u8,
    /// Request or ACK, and of which command.
    pub kind: Kind,
    /// The data bytes.
    pub data: Data,
}

/// `(checksum1, checksum2)` of a packet.
pub fn checksums(size: u8, id: u8, cmd: u8, data: &[u8]) -> (u8, u8) {
    let x = data.iter().fold(size ^ id ^ cmd, |x, b| x ^ b);
    let c1 = x & 0xFE;
    (c1, !c1 & 0xFE)
}

impl Packet {
    /// A packet of `data`, which must fit ([`MAX_DATA`] bytes).
    pub fn new(id: u8, kind: Kind, data: &[u8]) -> Result<Packet, EncodeError> {
        let data = Data::try_from(data).map_err(|_| EncodeError::TooLong {
            len: OVERHEAD + data.len(),
        })?;
        Ok(Packet { id, kind, data })
    }

    /// Bytes on the wire.
    pub fn wire_len(&self) -> usize {
        OVERHEAD + self.data.len()
    }

    /// Append the packet's bytes to `out` (no allocation once `out` has the room).
    pub fn encode(&self, out: &mut Vec<u8>) -> Result<(), EncodeError> {
        if self.id == 0xFF {
            return Err(EncodeError::Id { id: self.id });
        }
        let size = self.wire_len() as u8;
        let cmd = self.kind.to_byte();
        let (c1, c2) = checksums(size, self.id, cmd, &self.data);
        out.extend_from_slice(&HEADER);
        out.extend_from_slice(&[size, self.id, cmd, c1, c2]);
        out.extend_from_slice(&self.data);
        Ok(())
    }

    /// The packet's bytes.
    pub fn to_bytes(&self) -> Result<Vec<u8>, EncodeError> {
        let mut out = Vec::with_capacity(self.wire_len());
        self.encode(&mut out)?;
        Ok(out)
    }
}

/// The streaming decoder: bytes in, in any chunking; packets out.
///
/// [`Decoder::decode`] returns `Ok(Some(packet))` for each complete valid packet, `Ok(None)` when
/// it needs more bytes, and `Err(FrameError)` for each defect, after consuming the offending bytes
/// so that the next call goes on with the rest of the stream:
/// - bytes before a header are dropped and reported once as [`FrameError::Garbage`];
/// - a size outside 7..=223, a bad checksum or an unknown CMD drops the first header byte (the
///   next header is searched from the byte after it) and is reported with what was read.
///
/// A truncated packet at the end of a stream waits for more bytes; a transport that gives up on
/// a transaction calls [`Decoder::discard`] so the partial packet cannot swallow the next reply.
///
/// The buffer is reused: it grows only when more bytes are pending than ever before, and one made
/// by [`Decoder::with_room`] for a reader's chunks never grows.
#[derive(Debug, Default, Clone)]
pub struct Decoder {
    buf: Vec<u8>,
    start: usize,
}

impl Decoder {
    /// An empty decoder (its buffer grows to what is pushed).
    pub fn new() -> Decoder {
        Decoder::default()
    }

    /// A decoder whose buffer never grows for a reader that pushes at most `chunk` bytes at a
    /// time and decodes until `Ok(None)` before each push: what is pending then is shorter than
    /// a packet, and [`Decoder::push`] moves it to the front once the consumed bytes before it
    /// are at least as many, so the buffer holds under two packets and a chunk.
    pub fn with_room(chunk: usize) -> Decoder {
        Decoder {
            buf: Vec::with_capacity(2 * MAX_PACKET + chunk),
            start: 0,
        }
    }

    /// Append received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        if self.start > 0 && self.start * 2 >= self.buf.len() {
            self.buf.drain(..self.start);
            self.start = 0;
        }
        self.buf.extend_from_slice(bytes);
    }

    /// Bytes received but not yet consumed.
    pub fn pending(&self) -> usize {
        self.buf.len() - self.start
    }

    /// Drop everything buffered; returns how many bytes were dropped.
    pub fn discard(&mut self) -> usize {
        let n = self.pending();
        self.buf.clear();
        self.start = 0;
        n
    }

    /// The next packet, `Ok(None)` if more bytes are needed, or the next defect.
    pub fn decode(&mut self) -> Result<Option<Packet>, FrameError> {
        let bytes = &self.buf[self.start..];
        // find a header: 0xFF 0xFF (a lone 0xFF at the end may be the first half of one)
        let at = match bytes.windows(2).position(|w| w == HEADER) {
            Some(at) => at,
            None => {
                let keep = usize::from(bytes.last() == Some(&0xFF));
                let skipped = bytes.len() - keep;
                self.start += skipped;
                return if skipped > 0 {
                    Err(FrameError::Garbage { skipped })
                } else {
                    Ok(None)
                };
            }
        };
        if at > 0 {
            self.start += at;
            return Err(FrameError::Garbage { skipped: at });
        }
        if bytes.len() < 3 {
            return Ok(None);
        }
        let size = bytes[2];
        if !(OVERHEAD..=MAX_PACKET).contains(&usize::from(size)) {
            self.start += 1;
            return Err(FrameError::Size { size });
        }
        let size = usize::from(size);
        if bytes.len() < size {
            return Ok(None);
        }
        let (id, cmd, c1, c2) = (bytes[3], bytes[4], bytes[5], bytes[6]);
        let data = &bytes[OVERHEAD..size];
        let expected = checksums(size as u8, id, cmd, data);
        if (c1, c2) != expected {
            self.start += 1;
            return Err(FrameError::Checksum {
                id,
                cmd,
                expected,
                got: (c1, c2),
            });
        }
        let Some(kind) = Kind::from_byte(cmd) else {
            self.start += 1;
            return Err(FrameError::Command { id, cmd });
        };
        // size <= MAX_PACKET: the data fits
        let Ok(data) = Data::try_from(data) else {
            self.start += 1;
            return Err(FrameError::Size { size: size as u8 });
        };
        let packet = Packet { id, kind, data };
        self.start += size;
        Ok(Some(packet))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Long packets, headers cut short and garbage, read in chunks of up to `chunk` bytes
        /// and decoded until `Ok(None)` after each: the buffer of `with_room(chunk)` never
        /// grows.
        #[test]
        fn with_room_never_grows(
            parts in prop::collection::vec(
                prop_oneof![
                    (0..=MAX_DATA).prop_map(|n| {
                        Packet::new(3, Kind::Ack(Command::RamRead), &vec![0x5A; n])
                            .unwrap()
                            .to_bytes()
                            .unwrap()
                    }),
                    // a header and a size with the packet cut off
                    (OVERHEAD as u8..=MAX_PACKET as u8).prop_map(|n| vec![0xFF, 0xFF, n, 3]),
                    prop::collection::vec(any::<u8>(), 0..300),
                ],
                1..40,
            ),
            chunk in 1usize..=256,
        ) {
            let wire: Vec<u8> = parts.concat();
            let mut d = Decoder::with_room(chunk);
            let room = d.buf.capacity();
            for bytes in wire.chunks(chunk) {
                d.push(bytes);
                while !matches!(d.decode(), Ok(None)) {}
                prop_assert_eq!(d.buf.capacity(), room);
            }
        }
    }
}
