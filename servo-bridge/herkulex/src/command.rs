//! Typed requests and ACKs, both directions: the host encodes requests and decodes ACKs, a
//! device (the simulator) decodes requests and encodes ACKs.

use arrayvec::ArrayVec;
use bitflags::bitflags;

use crate::error::{EncodeError, ParseError};
use crate::packet::{Command, Data, Kind, MAX_DATA, MAX_ID, OVERHEAD, Packet};
use crate::registers::{Memory, Register};
use crate::status::Status;
use crate::units::{MAX_COUNTS, MAX_PWM};

bitflags! {
    /// The SET byte of a JOG entry.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
    pub struct Set: u8 {
        /// Stop (hold the present position).
        const STOP = 0x01;
        /// Continuous-rotation mode (the JOG value is a PWM duty); clear = position mode.
        const CONTINUOUS = 0x02;
        /// The green LED on.
        const GREEN = 0x04;
        /// The blue LED on.
        const BLUE = 0x08;
        /// The red LED on.
        const RED = 0x10;
        /// Ignore this entry.
        const INVALID = 0x20;
    }
}

impl Set {
    /// The LED bits of the SET byte as LED Control (RAM 53) bits: green 0x01, blue 0x02, red 0x04.
    pub fn led_control(self) -> u8 {
        (self.bits() >> 2) & 0x07
    }
}

/// Sign bit of a continuous-rotation JOG value.
pub const JOG_NEGATIVE: u16 = 0x4000;

/// What a JOG entry asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Goal {
    /// Goal position, calibrated counts 0..=1023.
    Position(u16),
    /// PWM duty -1023..=1023.
    Pwm(i16),
}

/// One servo's entry in an I_JOG or S_JOG.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Jog {
    /// The servo it is for.
    pub id: u8,
    /// The 15-bit JOG field as sent.
    pub value: u16,
    /// Its SET byte: the mode, the LEDs, stop.
    pub set: Set,
}

impl Jog {
    /// Position mode: go to `counts` (0..=1023), with the LED bits of `leds`.
    pub fn position(id: u8, counts: u16, leds: Set) -> Result<Jog, EncodeError> {
        check_id(id)?;
        if counts > MAX_COUNTS {
            return Err(EncodeError::Range {
                what: "goal position [counts]",
                value: f64::from(counts),
                range: "0..=1023",
            });
        }
        Ok(Jog {
            id,
            value: counts,
            set: leds & (Set::GREEN | Set::BLUE | Set::RED),
        })
    }

    /// Continuous-rotation mode: apply PWM duty `pwm` (-1023..=1023).
    pub fn pwm(id: u8, pwm: i16, leds: Set) -> Result<Jog, EncodeError> {
        check_id(id)?;
        let magnitude = pwm.unsigned_abs();
        if magnitude > MAX_PWM {
            return Err(EncodeError::Range {
                what: "PWM",
                value: f64::from(pwm),
                range: "-1023..=1023",
            });
        }
        Ok(Jog {
            id,
            value: if pwm < 0 {
                magnitude | JOG_NEGATIVE
            } else {
                magnitude
            },
            set: (leds & (Set::GREEN | Set::BLUE | Set::RED)) | Set::CONTINUOUS,
        })
    }

    /// The goal this entry carries, by its mode bit.
    pub fn goal(&self) -> Goal {
        if self.set.contains(Set::CONTINUOUS) {
            let magnitude = (self.value & (JOG_NEGATIVE - 1)) as i16;
            Goal::Pwm(if self.value & JOG_NEGATIVE != 0 {
                -magnitude
            } else {
                magnitude
            })
        } else {
            Goal::Position(self.value & 0x7FFF)
        }
    }
}

/// One entry of an I_JOG: a JOG with its own playtime.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TimedJog {
    /// The entry.
    pub jog: Jog,
    /// Playtime [ticks of 11.2 ms].
    pub playtime: u8,
}

fn check_id(id: u8) -> Result<(), EncodeError> {
    if id <= MAX_ID {
        Ok(())
    } else {
        Err(EncodeError::Id { id })
    }
}

/// Register bytes a write carries: the packet's data less address and length.
pub type WriteBytes = ArrayVec<u8, { MAX_DATA - 2 }>;
/// The entries of an S_JOG: 4 bytes each after the playtime.
pub type Jogs = ArrayVec<Jog, { (MAX_DATA - 1) / 4 }>;
/// The entries of an I_JOG: 5 bytes each.
pub type TimedJogs = ArrayVec<TimedJog, { MAX_DATA / 5 }>;
/// Register bytes a read ACK carries: the packet's data less address, length and status.
pub type RegisterBytes = ArrayVec<u8, { MAX_DATA - 4 }>;

/// A request, as the host sends it and a servo receives it. Every variant holds its data in
/// place, within what one packet carries: a request is built, encoded and decoded without
/// allocating.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Request {
    /// EEP_WRITE or RAM_WRITE: `bytes` from `addr` on.
    Write {
        /// EEP or RAM.
        memory: Memory,
        /// The first address written.
        addr: u8,
        /// The bytes.
        bytes: WriteBytes,
    },
    /// EEP_READ or RAM_READ: `len` bytes from `addr` on.
    Read {
        /// EEP or RAM.
        memory: Memory,
        /// The first address read.
        addr: u8,
        /// Bytes to read.
        len: u8,
    },
    /// I_JOG: each servo's goal with its own playtime.
    IJog(TimedJogs),
    /// S_JOG: each servo's goal, one playtime for all.
    SJog {
        /// Playtime \[ticks of 11.2 ms\].
        playtime: u8,
        /// The entries.
        jogs: Jogs,
    },
    /// STAT: the status error and detail bytes.
    Stat,
    /// ROLLBACK: EEP back to the factory defaults.
    Rollback {
        /// Keep the ID.
        keep_id: bool,
        /// Keep the baud rate.
        keep_baud: bool,
    },
    /// REBOOT: restart, EEP copied into RAM.
    Reboot,
}

fn too_long(len: usize) -> EncodeError {
    EncodeError::TooLong {
        len: OVERHEAD + len,
    }
}

impl Request {
    /// Write `bytes` at `addr` of `memory` (at most what one packet carries).
    pub fn write(memory: Memory, addr: u8, bytes: &[u8]) -> Result<Request, EncodeError> {
        Ok(Request::Write {
            memory,
            addr,
            bytes: WriteBytes::try_from(bytes).map_err(|_| too_long(2 + bytes.len()))?,
        })
    }

    /// An S_JOG of `jogs` sharing `playtime` (at most what one packet carries).
    pub fn s_jog(playtime: u8, jogs: &[Jog]) -> Result<Request, EncodeError> {
        Ok(Request::SJog {
            playtime,
            jogs: Jogs::try_from(jogs).map_err(|_| too_long(1 + 4 * jogs.len()))?,
        })
    }

    /// An I_JOG of `jogs`, each with its own playtime (at most what one packet carries).
    pub fn i_jog(jogs: &[TimedJog]) -> Result<Request, EncodeError> {
        Ok(Request::IJog(
            TimedJogs::try_from(jogs).map_err(|_| too_long(5 * jogs.len()))?,
        ))
    }

    /// The command byte it is sent with.
    pub fn command(&self) -> Command {
        match self {
            Request::Write {
                memory: Memory::Eep,
                ..
            } => Command::EepWrite,
            Request::Write {
                memory: Memory::Ram,
                ..
            } => Command::RamWrite,
            Request::Read {
                memory: Memory::Eep,
                ..
            } => Command::EepRead,
            Request::Read {
                memory: Memory::Ram,
                ..
            } => Command::RamRead,
            Request::IJog(_) => Command::IJog,
            Request::SJog { .. } => Command::SJog,
            Request::Stat => Command::Stat,
            Request::Rollback { .. } => Command::Rollback,
            Request::Reboot => Command::Reboot,
        }
    }

    /// Whether the servo answers this request under `ack_policy` (0 never, 1 reads only,
    /// 2 everything; STAT always), addressed to `id` (broadcasts: STAT only).
    pub fn answered(&self, id: u8, ack_policy: u8) -> bool {
        match self {
            Request::Stat => true,
            _ if id == crate::packet::BROADCAST => false,
            Request::Read { .. } => ack_policy >= 1,
            _ => ack_policy >= 2,
        }
    }

    /// Size of the ACK this request gets, in bytes on the wire.
    pub fn ack_len(&self) -> usize {
        crate::packet::OVERHEAD
            + 2
            + match self {
                Request::Read { len, .. } => 2 + usize::from(*len),
                _ => 0,
            }
    }

    /// The packet addressed to `id` (a servo or broadcast).
    pub fn to_packet(&self, id: u8) -> Result<Packet, EncodeError> {
        if id > MAX_ID && id != crate::packet::BROADCAST {
            return Err(EncodeError::Id { id });
        }
        // every variant's capacity fits one packet's data
        let mut d = Data::new();
        let mut put = |bytes: &[u8]| {
            d.try_extend_from_slice(bytes)
                .map_err(|_| too_long(MAX_DATA + bytes.len()))
        };
        match self {
            Request::Write { addr, bytes, .. } => {
                put(&[*addr, bytes.len() as u8])?;
                put(bytes)?;
            }
            Request::Read { addr, len, .. } => put(&[*addr, *len])?,
            Request::IJog(jogs) => {
                for j in jogs {
                    check_id(j.jog.id)?;
                    let [lo, hi] = j.jog.value.to_le_bytes();
                    put(&[lo, hi, j.jog.set.bits(), j.jog.id, j.playtime])?;
                }
            }
            Request::SJog { playtime, jogs } => {
                put(&[*playtime])?;
                for j in jogs {
                    check_id(j.id)?;
                    let [lo, hi] = j.value.to_le_bytes();
                    put(&[lo, hi, j.set.bits(), j.id])?;
                }
            }
            Request::Stat | Request::Reboot => {}
            Request::Rollback { keep_id, keep_baud } => {
                put(&[u8::from(*keep_id), u8::from(*keep_baud)])?
            }
        }
        Ok(Packet {
            id,
            kind: Kind::Request(self.command()),
            data: d,
        })
    }

    /// Device side: the request a packet carries.
    pub fn from_packet(p: &Packet) -> Result<Request, ParseError> {
        let Kind::Request(command) = p.kind else {
            return Err(ParseError::Direction {
                expected: "request",
                got: p.kind,
            });
        };
        let d = &p.data;
        let length = |expected: &'static str| ParseError::Length {
            command,
            len: d.len(),
            expected,
        };
        let memory = match command {
            Command::EepWrite | Command::EepRead => Memory::Eep,
            _ => Memory::Ram,
        };
        match command {
            Command::EepWrite | Command::RamWrite => {
                let [addr, len, bytes @ ..] = d.as_slice() else {
                    return Err(length("at least 2 (address, length)"));
                };
                if usize::from(*len) != bytes.len() {
                    return Err(ParseError::LengthField {
                        command,
                        field: *len,
                        actual: bytes.len(),
                    });
                }
                Ok(Request::Write {
                    memory,
                    addr: *addr,
                    bytes: WriteBytes::try_from(bytes)
                        .map_err(|_| length("at most one packet of registers"))?,
                })
            }
            Command::EepRead | Command::RamRead => match d.as_slice() {
                [addr, len] => Ok(Request::Read {
                    memory,
                    addr: *addr,
                    len: *len,
                }),
                _ => Err(length("exactly 2 (address, length)")),
            },
            Command::IJog => {
                if d.is_empty() || !d.len().is_multiple_of(5) {
                    return Err(length("a positive multiple of 5"));
                }
                let mut jogs = TimedJogs::new();
                for (index, c) in d.chunks_exact(5).enumerate() {
                    jogs.try_push(TimedJog {
                        jog: parse_jog(command, index, c[0], c[1], c[2], c[3])?,
                        playtime: c[4],
                    })
                    .map_err(|_| length("at most one packet of entries"))?;
                }
                Ok(Request::IJog(jogs))
            }
            Command::SJog => {
                let [playtime, entries @ ..] = d.as_slice() else {
                    return Err(length("1 + a positive multiple of 4"));
                };
                if entries.is_empty() || !entries.len().is_multiple_of(4) {
                    return Err(length("1 + a positive multiple of 4"));
                }
                let mut jogs = Jogs::new();
                for (index, c) in entries.chunks_exact(4).enumerate() {
                    jogs.try_push(parse_jog(command, index, c[0], c[1], c[2], c[3])?)
                        .map_err(|_| length("at most one packet of entries"))?;
                }
                Ok(Request::SJog {
                    playtime: *playtime,
                    jogs,
                })
            }
            Command::Stat | Command::Reboot => {
                if !d.is_empty() {
                    return Err(length("none"));
                }
                Ok(if command == Command::Stat {
                    Request::Stat
                } else {
                    Request::Reboot
                })
            }
            Command::Rollback => match d.as_slice() {
                [keep_id, keep_baud] => Ok(Request::Rollback {
                    keep_id: *keep_id == 1,
                    keep_baud: *keep_baud == 1,
                }),
                _ => Err(length("exactly 2 (ID skip, baud skip)")),
            },
        }
    }
}

fn parse_jog(
    command: Command,
    index: usize,
    lo: u8,
    hi: u8,
    set: u8,
    id: u8,
) -> Result<Jog, ParseError> {
    if id > MAX_ID {
        return Err(ParseError::JogId { command, index, id });
    }
    Ok(Jog {
        id,
        value: u16::from_le_bytes([lo, hi]) & 0x7FFF,
        set: Set::from_bits_truncate(set),
    })
}

/// Register bytes in a read ACK.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReadReply {
    /// The first address read.
    pub addr: u8,
    /// The bytes from it on.
    pub bytes: RegisterBytes,
}

impl ReadReply {
    /// The value of register `r` of `memory` in these bytes, if the read spanned it.
    pub fn value(&self, memory: Memory, r: &Register) -> Option<u16> {
        let at = usize::from(r.addr(memory)?.checked_sub(self.addr)?);
        r.value(self.bytes.get(at..at + usize::from(r.size))?)
    }
}

/// An ACK, as a servo sends it and the host receives it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ack {
    /// The answering servo.
    pub id: u8,
    /// The command answered.
    pub command: Command,
    /// The registers read (EEP_READ and RAM_READ only).
    pub read: Option<ReadReply>,
    /// The servo's status error and detail bytes, which end every ACK.
    pub status: Status,
}

impl Ack {
    /// The ACK as a packet, to encode (a simulated servo's answer).
    pub fn to_packet(&self) -> Result<Packet, EncodeError> {
        check_id(self.id)?;
        // a read's capacity leaves room for its address, length and the two status bytes
        let mut data = Data::new();
        let mut put = |bytes: &[u8]| {
            data.try_extend_from_slice(bytes)
                .map_err(|_| too_long(MAX_DATA + bytes.len()))
        };
        if let Some(r) = &self.read {
            put(&[r.addr, r.bytes.len() as u8])?;
            put(&r.bytes)?;
        }
        put(&self.status.to_bytes())?;
        Ok(Packet {
            id: self.id,
            kind: Kind::Ack(self.command),
            data,
        })
    }

    /// Host side: the ACK a packet carries.
    pub fn from_packet(p: &Packet) -> Result<Ack, ParseError> {
        let Kind::Ack(command) = p.kind else {
            return Err(ParseError::Direction {
                expected: "ACK",
                got: p.kind,
            });
        };
        let d = &p.data;
        let (read, status) = match command {
            Command::EepRead | Command::RamRead => {
                let [addr, len, rest @ ..] = d.as_slice() else {
                    return Err(ParseError::Length {
                        command,
                        len: d.len(),
                        expected: "address, length, registers, 2 status bytes",
                    });
                };
                if rest.len() != usize::from(*len) + 2 {
                    return Err(ParseError::LengthField {
                        command,
                        field: *len,
                        actual: rest.len().saturating_sub(2),
                    });
                }
                let (bytes, status) = rest.split_at(rest.len() - 2);
                let bytes = RegisterBytes::try_from(bytes).map_err(|_| ParseError::Length {
                    command,
                    len: d.len(),
                    expected: "at most one packet of registers",
                })?;
                (Some(ReadReply { addr: *addr, bytes }), status)
            }
            _ => {
                if d.len() != 2 {
                    return Err(ParseError::Length {
                        command,
                        len: d.len(),
                        expected: "exactly 2 (status error, status detail)",
                    });
                }
                (None, d.as_slice())
            }
        };
        Ok(Ack {
            id: p.id,
            command,
            read,
            status: Status::from_bytes(status[0], status[1]),
        })
    }
}
