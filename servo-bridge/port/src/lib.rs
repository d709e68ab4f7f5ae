#![doc = include_str!("../README.md")]
// a `pub` item is part of the crate's API, reachable from its root
#![warn(unreachable_pub, missing_docs)]

use std::io;
use std::path::Path;
use std::time::{Duration, Instant};

pub mod client;

pub use client::{BusError, Client, ClientConfig, ClientStats, USB_FRAME_S, register_value};

/// The most bytes one [`Port::read`] appends.
pub const READ_CHUNK: usize = 256;

/// A modem-control output of the bus adapter (USB-serial adapters bring out DTR and RTS): what
/// a watchdog relay hangs on (docs/hardware.md). Written `dtr` or `rts` (`bridge.watchdog`, a
/// `sim://` URL's `watchdog=`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ModemLine {
    /// Data Terminal Ready.
    Dtr,
    /// Request To Send.
    Rts,
}

impl std::str::FromStr for ModemLine {
    type Err = String;

    fn from_str(s: &str) -> Result<ModemLine, String> {
        match s {
            "dtr" => Ok(ModemLine::Dtr),
            "rts" => Ok(ModemLine::Rts),
            other => Err(format!("{other:?} is not a modem line (dtr, rts)")),
        }
    }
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
    /// The port's clock \[s\]: the wall clock for a real port, bus time for a lockstep simulation.
    fn now(&self) -> f64;
    /// Let the port's clock reach `t` without traffic: a real port sleeps until then, a
    /// lockstep simulation advances its bus time.
    fn idle_until(&mut self, t: f64) -> io::Result<()> {
        let ahead = t - self.now();
        if ahead > 0.0 {
            std::thread::sleep(Duration::from_secs_f64(ahead));
        }
        Ok(())
    }
    /// Drive modem-control output `line` to `level` (asserted: `true`).
    fn set_line(&mut self, line: ModemLine, level: bool) -> io::Result<()>;
    /// How long the host's adapter may hold a byte it received before the host can read it
    /// \[s\]: an FTDI chip's latency timer; 0 for a UART that passes each byte on as it comes.
    fn adapter_latency(&self) -> f64 {
        0.0
    }
}

/// Where the kernel lists USB-serial adapters, each with its driver's attributes.
const USB_SERIAL_DEVICES: &str = "/sys/bus/usb-serial/devices";

/// `<root>/<tty>/latency_timer` of the device `path` names (after its symbolic links).
fn latency_timer_in(root: &Path, path: &Path) -> Option<u32> {
    let tty = std::fs::canonicalize(path).ok()?;
    let name = tty.file_name()?;
    let text = std::fs::read_to_string(root.join(name).join("latency_timer")).ok()?;
    text.trim().parse().ok()
}

/// A real serial port, 8N1.
#[derive(Debug)]
pub struct SerialPort {
    port: Box<dyn serialport::SerialPort>,
    baud: u32,
    epoch: Instant,
    /// The FTDI adapter's latency timer [s] (0: not an FTDI adapter).
    adapter_latency: f64,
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
        let latency_ms = SerialPort::ftdi_latency_timer(path);
        if let Some(ms) = latency_ms.filter(|ms| *ms > 1) {
            tracing::warn!(
                "serial port {path}: its FTDI adapter's latency timer is {ms} ms: each reply waits \
                 up to {ms} ms, so a bridge cycle of 3 reads takes {} ms at least; set it to 1 ms \
                 (docs/hardware.md: the udev rule)",
                3 * ms
            );
        }
        let mut port = SerialPort::from_port(port, baud);
        port.adapter_latency = latency_ms.map_or(0.0, |ms| f64::from(ms) * 1e-3);
        Ok(port)
    }

    /// The latency timer of the FTDI adapter behind `path` \[ms\], if it is one (the `ftdi_sio`
    /// driver's `latency_timer` in sysfs; `path` may be a symbolic link such as
    /// `/dev/serial/by-id/...`). Such an adapter hands received bytes to the host when its timer
    /// expires (16 ms by default) or its 62-byte packet fills, so each reply of the bus can wait
    /// that long.
    pub fn ftdi_latency_timer(path: &str) -> Option<u32> {
        latency_timer_in(Path::new(USB_SERIAL_DEVICES), Path::new(path))
    }

    /// Take the adapter's latency to be `latency` \[s\] where it did not tell its own (a pty
    /// standing for an FTDI adapter); an FTDI adapter's own, read at open, stays.
    pub fn assume_adapter_latency(&mut self, latency: f64) {
        if self.adapter_latency == 0.0 {
            self.adapter_latency = latency;
        }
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
            adapter_latency: 0.0,
        }
    }
}

impl Port for SerialPort {
    /// Handed to the driver, not drained: the client knows when the bytes will have left the
    /// transmitter ([`Port::byte_time`]), and a `tcdrain` would hold the cycle for the request's
    /// wire time (and on a pseudo-terminal until its other end has read it).
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        io::Write::write_all(&mut self.port, bytes)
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

    fn adapter_latency(&self) -> f64 {
        self.adapter_latency
    }

    fn set_line(&mut self, line: ModemLine, level: bool) -> io::Result<()> {
        match line {
            ModemLine::Dtr => self.port.write_data_terminal_ready(level),
            ModemLine::Rts => self.port.write_request_to_send(level),
        }
        .map_err(|e| io::Error::other(format!("cannot set {line}: {e}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_ftdi_adapters_latency_timer_is_found_behind_its_links() {
        let dir = std::env::temp_dir().join(format!("tellegen-ftdi-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        // a sysfs of one FTDI adapter, its tty, and a by-id link to the tty
        let (sys, dev) = (dir.join("sys"), dir.join("dev"));
        std::fs::create_dir_all(sys.join("ttyUSB0")).unwrap();
        std::fs::write(sys.join("ttyUSB0/latency_timer"), "16\n").unwrap();
        std::fs::create_dir_all(&dev).unwrap();
        std::fs::write(dev.join("ttyUSB0"), b"").unwrap();
        std::os::unix::fs::symlink(dev.join("ttyUSB0"), dev.join("usb-FTDI_FT232R-if00")).unwrap();
        assert_eq!(latency_timer_in(&sys, &dev.join("ttyUSB0")), Some(16));
        assert_eq!(
            latency_timer_in(&sys, &dev.join("usb-FTDI_FT232R-if00")),
            Some(16)
        );
        // another adapter (a CH340's driver has no such attribute), a pty, a missing device: none
        std::fs::create_dir_all(sys.join("ttyUSB1")).unwrap();
        std::fs::write(dev.join("ttyUSB1"), b"").unwrap();
        assert_eq!(latency_timer_in(&sys, &dev.join("ttyUSB1")), None);
        assert_eq!(latency_timer_in(&sys, Path::new("/dev/pts/0")), None);
        assert_eq!(latency_timer_in(&sys, &dev.join("nothing")), None);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
