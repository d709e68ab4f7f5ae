//! The host side of the protocol over a [`Port`]: transactions with a bounded wait, retries and
//! counters. A wrong or missing reply is counted and retried, never a panic.

use std::time::Duration;

use tellegen_herkulex::registers::{Memory, Register};
use tellegen_herkulex::{Ack, Command, Decoder, ReadReply, Request, Status};

use crate::Port;

/// Errors of bus transactions.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The port failed (it closed, the device went away).
    #[error("bus IO: {0}")]
    Io(#[from] std::io::Error),
    /// A request that does not encode (too long for a packet).
    #[error(transparent)]
    Encode(#[from] tellegen_herkulex::EncodeError),
    /// No valid answer after every attempt.
    #[error("servo {id}: no valid {command:?} ACK after {attempts} attempt(s)")]
    NoReply {
        /// The servo asked.
        id: u8,
        /// The request's command.
        command: Command,
        /// Attempts made (the first and its retries).
        attempts: u32,
    },
    /// A request the servos' ACK policy leaves unanswered, where the caller needs its ACK.
    #[error("servo {id}: {command:?} gets no ACK under ACK policy {ack_policy}")]
    NotAnswered {
        /// The servo asked.
        id: u8,
        /// The request's command.
        command: Command,
        /// The client's ACK policy (0 never, 1 reads only, 2 everything).
        ack_policy: u8,
    },
    /// A reply with fewer data bytes than the register has.
    #[error("servo {id}: {register} is {len} byte(s) in the reply, expected {expected}")]
    ShortRead {
        /// The servo asked.
        id: u8,
        /// The register read.
        register: &'static str,
        /// Data bytes in the reply.
        len: usize,
        /// The register's length.
        expected: u8,
    },
    /// A register that has no address in the memory asked for (a RAM-only register in EEP).
    #[error("{register} has no {memory:?} address")]
    NoAddress {
        /// The register.
        register: &'static str,
        /// The memory asked for.
        memory: Memory,
    },
}

/// Whether `ack` is the answer to `request` sent to `id`: same servo, same command, and for a
/// read the same address and length (HerkuleX has no sequence numbers).
fn answers(ack: &Ack, id: u8, request: &Request) -> bool {
    ack.id == id
        && ack.command == request.command()
        && match (request, &ack.read) {
            (Request::Read { addr, len, .. }, Some(r)) => {
                r.addr == *addr && (r.bytes.len() == usize::from(*len) || r.bytes.is_empty())
            }
            (Request::Read { .. }, None) => false,
            _ => true,
        }
}

/// How the client waits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClientConfig {
    /// Time allowed beyond the request's and ACK's own wire time, per attempt.
    pub margin: Duration,
    /// Further attempts after the first.
    pub retries: u32,
    /// The servos' ACK policy (RAM 1), which decides which requests get an ACK.
    pub ack_policy: u8,
}

/// A full-speed USB frame \[s\]: a USB adapter hands bytes over at frame boundaries.
pub const USB_FRAME_S: f64 = 1e-3;

impl ClientConfig {
    /// The default waits for a bus at `baud`: beyond the wire time, two byte times and a
    /// reply delay (200 us, a servo's turnaround with room), at least 1 ms per attempt.
    pub fn at_baud(baud: u32) -> ClientConfig {
        ClientConfig {
            margin: Duration::from_secs_f64((20.0 / f64::from(baud) + 200e-6).max(1e-3)),
            ..ClientConfig::default()
        }
    }

    /// [`ClientConfig::at_baud`] for a port whose adapter holds received bytes up to `latency`
    /// \[s\] ([`crate::Port::adapter_latency`]): each reply may come that much, and a USB frame,
    /// later.
    pub fn through_adapter(baud: u32, latency: f64) -> ClientConfig {
        let mut c = ClientConfig::at_baud(baud);
        if latency > 0.0 {
            c.margin += Duration::from_secs_f64(latency + USB_FRAME_S);
        }
        c
    }
}

impl Default for ClientConfig {
    fn default() -> ClientConfig {
        ClientConfig {
            margin: Duration::from_millis(2),
            retries: 2,
            ack_policy: 1,
        }
    }
}

/// What the client saw.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ClientStats {
    /// Transactions begun.
    pub requests: u64,
    /// Valid ACKs received.
    pub acks: u64,
    /// Attempts that timed out.
    pub timeouts: u64,
    /// Resent requests.
    pub retries: u64,
    /// Stream defects (garbage, size, checksum, unknown command).
    pub frame_errors: u64,
    /// Well-framed packets that were not the awaited ACK (other id, other command, malformed).
    pub unexpected: u64,
    /// Transactions that failed after every attempt.
    pub failures: u64,
    /// Bytes discarded before a request or after a timeout (late or partial replies).
    pub stale_bytes: u64,
}

/// A HerkuleX host on a port. Its buffers are made at their full size: a transaction does not
/// allocate.
#[derive(Debug)]
pub struct Client<P: Port> {
    port: P,
    config: ClientConfig,
    decoder: Decoder,
    /// Bytes read from the port, on their way to the decoder.
    buf: Vec<u8>,
    /// The request being sent.
    tx: Vec<u8>,
    stats: ClientStats,
    /// When the bytes written so far will have left the host's transmitter (port clock) [s].
    tx_done: f64,
}

impl<P: Port> Client<P> {
    /// A host on `port` with `config`.
    pub fn new(port: P, config: ClientConfig) -> Client<P> {
        Client {
            port,
            config,
            decoder: Decoder::with_room(crate::READ_CHUNK),
            buf: Vec::with_capacity(crate::READ_CHUNK),
            tx: Vec::with_capacity(tellegen_herkulex::packet::MAX_PACKET),
            stats: ClientStats::default(),
            tx_done: 0.0,
        }
    }

    /// The port it talks through.
    pub fn port(&self) -> &P {
        &self.port
    }

    /// The same, to change (its modem lines, its clock).
    pub fn port_mut(&mut self) -> &mut P {
        &mut self.port
    }

    /// Give the port back.
    pub fn into_port(self) -> P {
        self.port
    }

    /// What it saw so far.
    pub fn stats(&self) -> ClientStats {
        self.stats
    }

    /// Its configuration (timeouts, retries, ACK policy).
    pub fn config(&self) -> &ClientConfig {
        &self.config
    }

    /// `f` with one attempt per transaction (no retries): for the cyclic reads, where a lost
    /// reply costs one reading and a retry would cost the cycle.
    pub fn without_retries<T>(&mut self, f: impl FnOnce(&mut Self) -> T) -> T {
        let retries = std::mem::replace(&mut self.config.retries, 0);
        let r = f(self);
        self.config.retries = retries;
        r
    }

    /// Send `request` to `id`; wait for its ACK if the ACK policy gives one, resending on
    /// timeout up to `retries` times.
    pub fn transact(&mut self, id: u8, request: &Request) -> Result<Option<Ack>, BusError> {
        let mut bytes = std::mem::take(&mut self.tx);
        bytes.clear();
        let r = match request.to_packet(id).and_then(|p| p.encode(&mut bytes)) {
            Ok(()) => self.transact_bytes(id, request, &bytes),
            Err(e) => Err(e.into()),
        };
        self.tx = bytes;
        r
    }

    fn transact_bytes(
        &mut self,
        id: u8,
        request: &Request,
        bytes: &[u8],
    ) -> Result<Option<Ack>, BusError> {
        self.stats.requests += 1;
        // HerkuleX ACKs carry no sequence number: a late reply to an earlier request must not
        // pass for the answer to this one
        self.discard_input()?;
        if !request.answered(id, self.config.ack_policy) {
            self.send(bytes)?;
            return Ok(None);
        }
        let attempts = self.config.retries + 1;
        for attempt in 0..attempts {
            if attempt > 0 {
                self.stats.retries += 1;
            }
            // the wait starts when the request has left, behind what was written before it
            let sent = self.send(bytes)?;
            let timeout = sent - self.port.now()
                + request.ack_len() as f64 * self.port.byte_time()
                + self.config.margin.as_secs_f64();
            if let Some(ack) = self.await_ack(id, request, timeout)? {
                self.stats.acks += 1;
                return Ok(Some(ack));
            }
            self.stats.timeouts += 1;
            // a partial reply must not swallow the next one
            self.discard_input()?;
        }
        self.stats.failures += 1;
        Err(BusError::NoReply {
            id,
            command: request.command(),
            attempts,
        })
    }

    fn await_ack(
        &mut self,
        id: u8,
        request: &Request,
        timeout: f64,
    ) -> Result<Option<Ack>, BusError> {
        let deadline = self.port.now() + timeout;
        loop {
            while let Some(p) = self.decode_next() {
                match Ack::from_packet(&p) {
                    Ok(ack) if answers(&ack, id, request) => return Ok(Some(ack)),
                    _ => self.stats.unexpected += 1,
                }
            }
            let left = deadline - self.port.now();
            // (below a microsecond a Duration may round to nothing)
            if left < 1e-6 {
                return Ok(None);
            }
            self.buf.clear();
            if self
                .port
                .read(&mut self.buf, Duration::from_secs_f64(left))?
                > 0
            {
                self.decoder.push(&self.buf);
            }
        }
    }

    /// Write `bytes`; returns when (port clock) they will have left the transmitter.
    fn send(&mut self, bytes: &[u8]) -> Result<f64, BusError> {
        let now = self.port.now();
        self.port.write_all(bytes)?;
        self.tx_done = self.tx_done.max(now) + bytes.len() as f64 * self.port.byte_time();
        Ok(self.tx_done)
    }

    /// Stay off the bus for `d` (port clock), dropping what arrives (counted as stale): long
    /// enough, and a servo whose decoder a corrupted size byte left waiting for the rest of a
    /// packet that never comes drops it (the servo's Packet Garbage Check Period).
    pub fn settle(&mut self, d: Duration) -> Result<(), BusError> {
        let until = self.port.now() + d.as_secs_f64();
        loop {
            let left = until - self.port.now();
            if left < 1e-6 {
                return self.discard_input();
            }
            self.buf.clear();
            let n = self
                .port
                .read(&mut self.buf, Duration::from_secs_f64(left))?;
            self.stats.stale_bytes += n as u64;
        }
    }

    /// Drop what was received and not yet taken (decoded or not), counted as stale.
    fn discard_input(&mut self) -> Result<(), BusError> {
        let n = self.decoder.discard() + self.port.clear_input()?;
        self.stats.stale_bytes += n as u64;
        Ok(())
    }

    fn decode_next(&mut self) -> Option<tellegen_herkulex::Packet> {
        loop {
            match self.decoder.decode() {
                Ok(p) => return p,
                Err(_) => self.stats.frame_errors += 1,
            }
        }
    }

    /// Read register `r` of `memory` from servo `id`: its value and the servo's status.
    pub fn read(
        &mut self,
        id: u8,
        memory: Memory,
        r: &Register,
    ) -> Result<(u16, Status), BusError> {
        let (reply, status) = self.read_span(id, memory, r, r)?;
        Ok((register_value(&reply, id, memory, r)?, status))
    }

    /// Read registers `first` to `last` of `memory` (and what lies between) from servo `id` in
    /// one request: the bytes read ([`ReadReply::value`] picks a register out) and the servo's
    /// status. The reply may be shorter than asked (a servo's answer is not checked here).
    pub fn read_span(
        &mut self,
        id: u8,
        memory: Memory,
        first: &Register,
        last: &Register,
    ) -> Result<(ReadReply, Status), BusError> {
        let address = |r: &Register| {
            r.addr(memory).ok_or(BusError::NoAddress {
                register: r.name,
                memory,
            })
        };
        let (addr, end) = (address(first)?, address(last)? + last.size);
        let request = Request::Read {
            memory,
            addr,
            len: end.saturating_sub(addr),
        };
        let ack = self.reply(id, &request)?;
        let reply = ack.read.unwrap_or(ReadReply {
            addr,
            bytes: Default::default(),
        });
        Ok((reply, ack.status))
    }

    /// Write register `r` of `memory` of servo `id` (the ACK, if the policy gives one, is awaited
    /// and its status returned).
    pub fn write(
        &mut self,
        id: u8,
        memory: Memory,
        r: &Register,
        value: u16,
    ) -> Result<Option<Status>, BusError> {
        let addr = r.addr(memory).ok_or(BusError::NoAddress {
            register: r.name,
            memory,
        })?;
        let request = Request::write(memory, addr, &value.to_le_bytes()[..usize::from(r.size)])?;
        let ack = self.transact(id, &request)?;
        Ok(ack.map(|a| a.status))
    }

    /// The status of servo `id` (STAT is always answered).
    pub fn stat(&mut self, id: u8) -> Result<Status, BusError> {
        Ok(self.reply(id, &Request::Stat)?.status)
    }

    fn reply(&mut self, id: u8, request: &Request) -> Result<Ack, BusError> {
        self.transact(id, request)?.ok_or(BusError::NotAnswered {
            id,
            command: request.command(),
            ack_policy: self.config.ack_policy,
        })
    }
}

/// Register `r` of `memory` out of `reply`, a read that servo `id` answered
/// ([`Client::read_span`]): a reply too short to hold it is [`BusError::ShortRead`].
pub fn register_value(
    reply: &ReadReply,
    id: u8,
    memory: Memory,
    r: &Register,
) -> Result<u16, BusError> {
    reply.value(memory, r).ok_or(BusError::ShortRead {
        id,
        register: r.name,
        len: reply.bytes.len(),
        expected: r.size,
    })
}
