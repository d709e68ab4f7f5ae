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
    /// Its id.
    pub id: u8,
    /// EEP Model No1, No2 (0x01 0x01: DRS-0101; 0x02 0x01: DRS-0201).
    pub model: (u8, u8),
    /// EEP Version1, Version2 (the firmware).
    pub version: (u8, u8),
    /// Its status bytes.
    pub status: Status,
    /// Its supply \[V\].
    pub volts: f64,
    /// Its Temperature register [raw: the manual gives no conversion].
    pub temperature_raw: u8,
    /// Several servos answer at this id: their replies collide ([`one_servo_at`]), and what
    /// was read of "it" is theirs together.
    pub collided: bool,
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
        )?;
        if self.collided {
            write!(
                f,
                "; REPLIES COLLIDE: several servos answer at id {} (connect one at a time)",
                self.id
            )?;
        }
        Ok(())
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
            let collided = matches!(one_servo_at(&mut c, id), Err(Alone::Several { .. }));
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
                collided,
            });
        }
    }
    Ok(found)
}

/// Position reads [`one_servo_at`] makes.
pub const COLLISION_PROBES: u32 = 8;

/// Why an id is not one servo's.
#[derive(Debug, thiserror::Error)]
pub enum Alone {
    /// Replies that collide, as those of several servos at one id do.
    #[error(
        "several servos answer at id {id}: {defective} of {COLLISION_PROBES} replies to a \
         position read were garbled ({frame_errors} defects in the byte stream), as replies \
         that collide on the wire are: connect one servo at a time"
    )]
    Several {
        /// The id.
        id: u8,
        /// Replies garbled.
        defective: u32,
        /// Defects in the byte stream.
        frame_errors: u64,
    },
    /// The bus failed.
    #[error(transparent)]
    Bus(#[from] BusError),
}

/// Whether `id` is one servo's. Several servos at one id (new ones all at 253) answer each
/// request together, and on the wire their replies lie on each other: where they differ (the
/// positions of shafts that stand apart) the bytes are garbled and fail their checksum, where
/// they agree (a status) they pass. So Calibrated Position is read [`COLLISION_PROBES`] times,
/// one attempt each: two or more garbled replies is several servos (a bus losing one reply in
/// ten loses two of eight once in 30 tries); no reply at all is no servo (the bus's error).
pub fn one_servo_at<P: Port>(c: &mut Client<P>, id: u8) -> Result<(), Alone> {
    let before = c.stats().frame_errors;
    let (mut defective, mut answered, mut last) = (0, 0, None);
    for _ in 0..COLLISION_PROBES {
        let errors = c.stats().frame_errors;
        match c.without_retries(|c| c.read(id, Memory::Ram, &reg::CALIBRATED_POSITION)) {
            Ok(_) => answered += 1,
            Err(e @ BusError::NoReply { .. }) => {
                defective += u32::from(c.stats().frame_errors > errors);
                last = Some(e);
            }
            Err(e) => return Err(e.into()),
        }
    }
    let frame_errors = c.stats().frame_errors - before;
    match (defective, answered, last) {
        (2.., ..) => Err(Alone::Several {
            id,
            defective,
            frame_errors,
        }),
        (0, 0, Some(e)) => Err(e.into()),
        _ => Ok(()),
    }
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
    /// The register.
    pub register: &'static reg::Register,
    /// Its EEP value.
    pub eep: Option<u16>,
    /// Its RAM value.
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

/// How long a servo may take to answer again after a REBOOT.
pub const REBOOT_TIME: std::time::Duration = std::time::Duration::from_secs(2);

/// Ask servo `id` for its status until it answers or [`REBOOT_TIME`] has passed.
fn answers_after_reboot<P: Port>(c: &mut Client<P>, id: u8) -> bool {
    let until = std::time::Instant::now() + REBOOT_TIME;
    while std::time::Instant::now() < until {
        if c.without_retries(|c| c.stat(id)).is_ok() {
            return true;
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    false
}

/// Write `value` into servo `id`'s EEP register `r` and read it back; then REBOOT it, for EEP to
/// take effect.
fn write_eep_and_reboot<P: Port>(
    c: &mut Client<P>,
    id: u8,
    r: &reg::Register,
    value: u16,
) -> Result<(), BusError> {
    c.write(id, Memory::Eep, r, value)?;
    let (back, _) = c.read(id, Memory::Eep, r)?;
    if back != value {
        return Err(BusError::Io(std::io::Error::other(format!(
            "servo {id}: EEP {} reads {back:#06x} after writing {value:#06x}",
            r.name
        ))));
    }
    c.transact(id, &tellegen_herkulex::Request::Reboot)?;
    // the request out of the adapter before anything reconfigures the port (a new baud rate
    // set while it is still in the driver's buffer would send it at that rate)
    std::thread::sleep(OUT_OF_THE_ADAPTER);
    Ok(())
}

/// Time for a request written to leave the host's adapter (a USB adapter's buffers included).
const OUT_OF_THE_ADAPTER: std::time::Duration = std::time::Duration::from_millis(50);

/// Give servo `from` the id `to` (EEP ID, read back, REBOOT): afterwards `to` answers and `from`
/// does not. Refused when `from` does not answer or `to` already does.
pub fn set_id<P: Port>(c: &mut Client<P>, from: u8, to: u8) -> Result<(), BusError> {
    let fail = |m: String| Err(BusError::Io(std::io::Error::other(m)));
    if to >= BROADCAST || from >= BROADCAST {
        return fail(format!("servo ids are 0..=253, not {from} -> {to}"));
    }
    c.without_retries(|c| c.stat(from))?;
    if let Err(e) = one_servo_at(c, from) {
        return fail(e.to_string());
    }
    if from != to && c.without_retries(|c| c.stat(to)).is_ok() {
        return fail(format!("id {to} is taken: a servo answers at it"));
    }
    write_eep_and_reboot(c, from, &reg::ID, u16::from(to))?;
    if !answers_after_reboot(c, to) {
        return fail(format!(
            "servo {from}: no answer at id {to} within {REBOOT_TIME:?} of its reboot"
        ));
    }
    if from != to && c.without_retries(|c| c.stat(from)).is_ok() {
        return fail(format!("id {from} still answers after the reboot"));
    }
    Ok(())
}

/// Set servo `id` from `from` baud to `to` (EEP Baud Rate, read back, REBOOT): afterwards it
/// answers at `to` and not at `from`. `open(baud)` gives the port at a rate.
pub fn set_baud<P: Port>(
    mut open: impl FnMut(u32) -> std::io::Result<P>,
    id: u8,
    from: u32,
    to: u32,
) -> Result<(), BusError> {
    let fail = |m: String| Err(BusError::Io(std::io::Error::other(m)));
    let code = tellegen_herkulex::units::code_from_baud(to);
    let Some(code) = code.filter(|_| SERVO_BAUDS.contains(&to)) else {
        return fail(format!(
            "{to} baud: not a rate a DRS-0101 can be set to ({SERVO_BAUDS:?})"
        ));
    };
    {
        let mut c = Client::new(open(from)?, ClientConfig::at_baud(from));
        c.without_retries(|c| c.stat(id))?;
        if let Err(e) = one_servo_at(&mut c, id) {
            return fail(e.to_string());
        }
        write_eep_and_reboot(&mut c, id, &reg::BAUD_RATE, u16::from(code))?;
    }
    let mut c = Client::new(open(to)?, ClientConfig::at_baud(to));
    if !answers_after_reboot(&mut c, id) {
        return fail(format!(
            "servo {id}: no answer at {to} baud within {REBOOT_TIME:?} of its reboot"
        ));
    }
    drop(c);
    let mut c = Client::new(open(from)?, ClientConfig::at_baud(from));
    if from != to && c.without_retries(|c| c.stat(id)).is_ok() {
        return fail(format!(
            "servo {id} still answers at {from} baud after the reboot"
        ));
    }
    Ok(())
}
