//! # tellegen-port
//!
//! IO at the edge of a HerkuleX bus: the byte pipe with its own clock ([`Port`]), the real serial
//! port behind it ([`SerialPort`]), and the host's transactions over any port ([`Client`]: a
//! bounded wait, retries, counters). The simulated bus (`tellegen-sim-bus`) implements the same
//! trait, so the client and the bridge above it are one code path, tested against both.

use std::io;
use std::time::{Duration, Instant};

pub mod client;

pub use client::{BusError, Client, ClientConfig, ClientStats};

/// The most bytes one [`Port::read`] appends.
pub const READ_CHUNK: usize = 256;

/// A modem-control output of the bus adapter (USB-serial adapters bring out DTR and RTS): what
/// a watchdog relay hangs on (docs/hardware.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModemLine {
    Dtr,
    Rts,
}

impl std::fmt::Display for ModemLine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ModemLine::Dtr => "DTR",
            ModemLine::Rts => "RTS",
        })
    }
}

/// A byte pipe to a bus.
pub trait Port: Send + std::fmt::Debug {
    /// Write every byte (returns once the driver has taken them).
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()>;
    /// Append the bytes that arrive within `timeout` (at least one, if any arrives, and at most
    /// [`READ_CHUNK`]: a reader's buffer of that capacity never grows) to `buf`; returns how
    /// many, 0 when none arrived in time.
    fn read(&mut self, buf: &mut Vec<u8>, timeout: Duration) -> io::Result<usize>;
    /// Drop received bytes not yet read; returns how many.
    fn clear_input(&mut self) -> io::Result<usize>;
    /// Seconds one byte occupies the wire.
    fn byte_time(&self) -> f64;
    /// The port's clock [s]: the wall clock for a real port, bus time for a lockstep simulation.
    fn now(&self) -> f64;
    /// Drive modem-control output `line` to `level` (asserted: `true`).
    fn set_line(&mut self, line: ModemLine, level: bool) -> io::Result<()>;
}

/// A real serial port, 8N1.
#[derive(Debug)]
pub struct SerialPort {
    port: Box<dyn serialport::SerialPort>,
    baud: u32,
    epoch: Instant,
}

impl SerialPort {
    /// Open `path` at `baud`, 8 data bits, no parity, 1 stop bit, no flow control.
    pub fn open(path: &str, baud: u32) -> io::Result<SerialPort> {
        let port = serialport::new(path, baud)
            .data_bits(serialport::DataBits::Eight)
            .parity(serialport::Parity::None)
            .stop_bits(serialport::StopBits::One)
            .flow_control(serialport::FlowControl::None)
            .timeout(Duration::from_millis(10))
            .open()
            .map_err(|e| io::Error::other(format!("serial port {path}: {e}")))?;
        Ok(SerialPort::from_port(port, baud))
    }

    /// The line's baud rate.
    pub fn baud(&self) -> u32 {
        self.baud
    }

    /// Wrap an open port (a pseudo-terminal in tests).
    pub fn from_port(port: Box<dyn serialport::SerialPort>, baud: u32) -> SerialPort {
        SerialPort {
            port,
            baud,
            epoch: Instant::now(),
        }
    }
}

impl Port for SerialPort {
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        io::Write::write_all(&mut self.port, bytes)?;
        io::Write::flush(&mut self.port)
    }

    fn read(&mut self, buf: &mut Vec<u8>, timeout: Duration) -> io::Result<usize> {
        self.port
            .set_timeout(timeout.max(Duration::from_micros(1)))
            .map_err(io::Error::other)?;
        let mut chunk = [0u8; READ_CHUNK];
        match io::Read::read(&mut self.port, &mut chunk) {
            Ok(0) => Err(io::Error::new(
                io::ErrorKind::UnexpectedEof,
                "serial port closed",
            )),
            Ok(n) => {
                buf.extend_from_slice(&chunk[..n]);
                Ok(n)
            }
            Err(e) if e.kind() == io::ErrorKind::TimedOut => Ok(0),
            Err(e) => Err(e),
        }
    }

    fn clear_input(&mut self) -> io::Result<usize> {
        let n = self.port.bytes_to_read().map_err(io::Error::other)?;
        self.port
            .clear(serialport::ClearBuffer::Input)
            .map_err(io::Error::other)?;
        Ok(n as usize)
    }

    fn byte_time(&self) -> f64 {
        10.0 / f64::from(self.baud)
    }

    fn now(&self) -> f64 {
        self.epoch.elapsed().as_secs_f64()
    }

    fn set_line(&mut self, line: ModemLine, level: bool) -> io::Result<()> {
        match line {
            ModemLine::Dtr => self.port.write_data_terminal_ready(level),
            ModemLine::Rts => self.port.write_request_to_send(level),
        }
        .map_err(|e| io::Error::other(format!("cannot set {line}: {e}")))
    }
}
