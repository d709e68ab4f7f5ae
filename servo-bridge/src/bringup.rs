//! Bringing up a real bus (`tellegen servos ...`): finding the servos on it. Each verb is a
//! library call over any [`Port`], so that the simulated bus (in process or behind a pty) runs
//! the same code the serial port does.

use tellegen_herkulex::registers::{self as reg, Memory};
use tellegen_herkulex::units::volts_from_raw;
use tellegen_herkulex::{BROADCAST, Status};
use tellegen_port::{BusError, Client, ClientConfig, Port};

/// The baud rates a DRS-0101 can be set to that a host UART makes within 3 % (PROTOCOL.md: the
/// Baud Rate register's codes), fastest first.
pub const SERVO_BAUDS: [u32; 7] = [666_666, 500_000, 400_000, 250_000, 200_000, 115_200, 57_600];

/// A servo that answered.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Found {
    /// The baud rate it answered at.
    pub baud: u32,
    pub id: u8,
    /// EEP Model No1, No2 (0x01 0x01: DRS-0101; 0x02 0x01: DRS-0201).
    pub model: (u8, u8),
    /// EEP Version1, Version2 (the firmware).
    pub version: (u8, u8),
    pub status: Status,
    /// Its supply [V].
    pub volts: f64,
    /// Its Temperature register [raw: the manual gives no conversion].
    pub temperature_raw: u8,
}

impl std::fmt::Display for Found {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let model = match self.model.0 {
            0x01 => "DRS-0101".to_owned(),
            0x02 => "DRS-0201".to_owned(),
            other => format!("model {other:#04x}"),
        };
        write!(
            f,
            "id {:3} at {} baud: {model} (model {:#04x} {:#04x}), firmware {}.{}, {:.2} V, \
             temperature {} raw, {}",
            self.id,
            self.baud,
            self.model.0,
            self.model.1,
            self.version.0,
            self.version.1,
            self.volts,
            self.temperature_raw,
            describe(self.status)
        )
    }
}

/// Every servo on the bus at each of `bauds` whose id is in `ids`: `open(baud)` gives the port
/// at that rate. Each id is asked once for its status (one attempt: a servo at another rate, or
/// none, does not answer), then an answering one for its model, firmware, supply and
/// temperature.
pub fn scan<P: Port>(
    mut open: impl FnMut(u32) -> std::io::Result<P>,
    bauds: &[u32],
    ids: impl Iterator<Item = u8> + Clone,
) -> Result<Vec<Found>, BusError> {
    let mut found = Vec::new();
    for &baud in bauds {
        let mut c = Client::new(open(baud)?, ClientConfig::at_baud(baud));
        for id in ids.clone().filter(|id| *id < BROADCAST) {
            let Ok(status) = c.without_retries(|c| c.stat(id)) else {
                continue;
            };
            let mut eep = |r: &reg::Register| -> Result<u8, BusError> {
                Ok(c.read(id, Memory::Eep, r)?.0 as u8)
            };
            let model = (eep(&reg::MODEL_NO1)?, eep(&reg::MODEL_NO2)?);
            let version = (eep(&reg::VERSION1)?, eep(&reg::VERSION2)?);
            let (voltage, _) = c.read(id, Memory::Ram, &reg::VOLTAGE)?;
            let (temperature, _) = c.read(id, Memory::Ram, &reg::TEMPERATURE)?;
            found.push(Found {
                baud,
                id,
                model,
                version,
                status,
                volts: volts_from_raw(voltage as u8),
                temperature_raw: temperature as u8,
            });
        }
    }
    Ok(found)
}

/// A status in words: `status error OVERLOAD, detail MOTOR_ON` (`none` for no flag).
pub fn describe(s: Status) -> String {
    let or_none = |x: String| if x.is_empty() { "none".to_owned() } else { x };
    format!(
        "status error {}, detail {}",
        or_none(s.error.to_string()),
        or_none(s.detail.to_string())
    )
}

/// One register of a servo as read: its EEP and RAM values (none where it has no address there).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegisterValue {
    pub register: &'static reg::Register,
    pub eep: Option<u16>,
    pub ram: Option<u16>,
}

/// Every register of servo `id` the manual names ([`reg::ALL`]), from EEP and from RAM.
pub fn register_map<P: Port>(c: &mut Client<P>, id: u8) -> Result<Vec<RegisterValue>, BusError> {
    reg::ALL
        .iter()
        .map(|r| {
            let mut read = |m: Memory| match r.addr(m) {
                Some(_) => c.read(id, m, r).map(|(v, _)| Some(v)),
                None => Ok(None),
            };
            Ok(RegisterValue {
                register: r,
                eep: read(Memory::Eep)?,
                ram: read(Memory::Ram)?,
            })
        })
        .collect()
}

/// Write `value` into servo `id`'s RAM register `r` and read it back (a write gets no ACK under
/// ACK policy 1): the servo's status after it. An error when the servo holds another value.
pub fn write_checked<P: Port>(
    c: &mut Client<P>,
    id: u8,
    r: &reg::Register,
    value: u16,
) -> Result<Status, BusError> {
    c.write(id, Memory::Ram, r, value)?;
    let (back, status) = c.read(id, Memory::Ram, r)?;
    match back == value {
        true => Ok(status),
        false => Err(BusError::Io(std::io::Error::other(format!(
            "servo {id}: {} reads {back:#06x} after writing {value:#06x}",
            r.name
        )))),
    }
}
