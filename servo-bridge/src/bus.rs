//! The bus behind the bridge, chosen by a URL alone ([`Bus`]), and opened for an arm by one
//! function ([`open_bus`]) for the bridge, `tellegen sim-bus --pty`, the lockstep run and the
//! tests alike:
//!
//! - `ideal`: the simulated arm with ideal torque actuators (no motor, gearbox or protocol);
//! - `sim://?baud=115200&corrupt=0.01&...`: the byte-level simulated HerkuleX bus
//!   ([`tellegen_sim_bus`], its query keys: [`SimBusConfig::from_query`]);
//! - `serial:///dev/ttyUSB0?baud=115200`: a real HerkuleX bus on a serial port
//!   (`&ftdi_latency_ms=16`: the adapter's latency timer where the port does not tell, as a
//!   `sim-bus --pty` standing for an FTDI adapter; an FTDI adapter's own, read from sysfs, wins).

use std::str::FromStr;

use tellegen_drive::JointServo;
use tellegen_dynamics::Model;
use tellegen_port::{Client, ClientConfig, Port, SerialPort};
use tellegen_sim_bus::{Pacing, SimBus, SimBusConfig, SimPort};

use crate::actuators::{IdealArm, ServoSettings, Servos};
use crate::{BridgeSettings, Result};

/// Which bus, with its settings.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Bus {
    /// `ideal`: the arm's dynamics driven by the torques as they are, no servos.
    #[default]
    Ideal,
    /// `sim://`: the byte-level simulated bus in this process.
    Sim(SimBusConfig),
    /// `serial://`: a real bus behind a serial port (or a `sim-bus --pty`).
    Serial {
        /// The serial device.
        path: String,
        /// Its baud rate.
        baud: u32,
        /// The adapter's latency timer \[s\] where the port does not tell (`ftdi_latency_ms=`).
        ftdi_latency: Option<f64>,
    },
}

impl Bus {
    /// The baud rate of a servo bus (none for the ideal arm).
    pub fn baud(&self) -> Option<u32> {
        match self {
            Bus::Ideal => None,
            Bus::Sim(config) => Some(config.baud),
            Bus::Serial { baud, .. } => Some(*baud),
        }
    }

    /// The host adapter's latency a simulated bus models \[s\] (`ftdi_latency_ms=`); 0 otherwise
    /// (a real port's is read when it opens).
    pub fn adapter_latency(&self) -> f64 {
        match self {
            Bus::Sim(config) => config.ftdi_latency.unwrap_or(0.0),
            Bus::Ideal | Bus::Serial { .. } => 0.0,
        }
    }
}

impl std::fmt::Display for Bus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Bus::Ideal => f.write_str("ideal"),
            Bus::Sim(config) => write!(f, "sim://?baud={}", config.baud),
            Bus::Serial {
                path,
                baud,
                ftdi_latency,
            } => {
                write!(f, "serial://{path}?baud={baud}")?;
                match ftdi_latency {
                    Some(l) => write!(f, "&ftdi_latency_ms={:.0}", l * 1e3),
                    None => Ok(()),
                }
            }
        }
    }
}

impl<'de> serde::Deserialize<'de> for Bus {
    /// From its URL (a set file's `bridge.bus`).
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Bus, D::Error> {
        let url = String::deserialize(d)?;
        url.parse().map_err(serde::de::Error::custom)
    }
}

/// A bus URL that cannot be used, with the part that is wrong.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("bus {url:?}: {message}")]
pub struct BusUrlError {
    /// The URL.
    pub url: String,
    /// What is wrong in it.
    pub message: String,
}

impl FromStr for Bus {
    type Err = BusUrlError;

    fn from_str(s: &str) -> Result<Bus, BusUrlError> {
        let fail = |message: String| BusUrlError {
            url: s.to_string(),
            message,
        };
        if s == "ideal" {
            return Ok(Bus::Ideal);
        }
        let url = url::Url::parse(s).map_err(|e| fail(format!("not a URL: {e}")))?;
        match url.scheme() {
            "sim" => SimBusConfig::from_query(url.query_pairs())
                .map(Bus::Sim)
                .map_err(fail),
            "serial" => {
                let path = url.path().to_string();
                if path.is_empty() || path == "/" {
                    return Err(fail("no device path (serial:///dev/ttyUSB0)".into()));
                }
                let mut rate = 115_200;
                let mut ftdi_latency = None;
                for (k, v) in url.query_pairs() {
                    match &*k {
                        "baud" => {
                            rate = v
                                .parse::<u32>()
                                .map_err(|_| fail(format!("baud={v:?} is not a baud rate")))?
                        }
                        "ftdi_latency_ms" => {
                            let ms =
                                v.parse::<u8>().ok().filter(|ms| *ms >= 1).ok_or_else(|| {
                                    fail(format!("ftdi_latency_ms={v:?}: expected 1..=255 [ms]"))
                                })?;
                            ftdi_latency = Some(f64::from(ms) * 1e-3);
                        }
                        _ => {
                            return Err(fail(format!(
                                "unknown parameter {k:?} (baud, ftdi_latency_ms)"
                            )));
                        }
                    }
                }
                if tellegen_herkulex::units::code_from_baud(rate).is_none() {
                    return Err(fail(format!(
                        "baud={rate}: no HerkuleX baud code within 3 % (57600, 115200, 200000, 250000, 400000, 500000, 666666)"
                    )));
                }
                Ok(Bus::Serial {
                    path,
                    baud: rate,
                    ftdi_latency,
                })
            }
            other => Err(fail(format!(
                "unknown scheme {other:?} (ideal, sim://, serial://)"
            ))),
        }
    }
}

/// The arm a bus drives.
#[derive(Debug, Clone, Copy)]
pub struct BusArm<'a> {
    /// The arm's model.
    pub model: &'a Model,
    /// Joint i is driven by `joints[i]` (servo buses).
    pub joints: &'a [JointServo],
    /// Initial pose of a simulated arm [rad or m].
    pub q0: &'a [f64],
    /// Integration rate of a simulated arm \[Hz\].
    pub physics_hz: f64,
    /// Brake damping of the ideal arm's safe state [N m s/rad or N s/m].
    pub brake_damping: f64,
}

/// An opened bus, before anyone drives it.
#[derive(Debug)]
pub enum OpenBus {
    /// The ideal arm.
    Ideal(Box<IdealArm>),
    /// The simulated bus, powered up with the arm at rest at its initial pose; the caller picks
    /// its clock ([`tellegen_sim_bus::SimPort`]) or serves it on a pseudo-terminal.
    Sim(Box<SimBus>),
    /// The serial port, open at the bus's baud rate.
    Serial(SerialPort),
}

/// Open `bus` for `arm`: the simulated arm, the simulated servos on their wire (physics at
/// `arm.physics_hz`), or the serial port.
pub fn open_bus(bus: &Bus, arm: &BusArm) -> Result<OpenBus> {
    Ok(match bus {
        Bus::Ideal => OpenBus::Ideal(Box::new(IdealArm::new(
            arm.model.clone(),
            arm.q0,
            arm.physics_hz,
            arm.brake_damping,
        )?)),
        Bus::Sim(config) => {
            let config = SimBusConfig {
                physics_hz: arm.physics_hz,
                ..config.clone()
            };
            OpenBus::Sim(Box::new(SimBus::new(
                arm.model.clone(),
                arm.joints.to_vec(),
                arm.q0,
                config,
            )?))
        }
        Bus::Serial {
            path,
            baud,
            ftdi_latency,
        } => {
            let mut port = SerialPort::open(path, *baud).map_err(tellegen_port::BusError::Io)?;
            if let Some(latency) = ftdi_latency {
                port.assume_adapter_latency(*latency);
            }
            OpenBus::Serial(port)
        }
    })
}

/// The bus of a set, open, with a client on it where it has servos: the ideal arm, or the
/// servos on a simulated (in this process, on the wall clock) or a real bus, not yet taken over.
#[derive(Debug)]
pub enum OpenClient {
    /// The ideal arm.
    Ideal(Box<IdealArm>),
    /// A client of the simulated bus.
    Sim(Box<Client<SimPort>>),
    /// A client of the serial bus.
    Serial(Box<Client<SerialPort>>),
}

/// Open the bus of `settings` for `model` (a simulated arm starting at rest at `q0`), a client
/// on it through its adapter; a serial port's rate checked again against the adapter's latency,
/// known only now.
pub fn open_client(settings: &BridgeSettings, model: &Model, q0: &[f64]) -> Result<OpenClient> {
    let n = model.nv();
    let joints = settings.joints(n);
    let arm = BusArm {
        model,
        joints: &joints,
        q0,
        physics_hz: settings.physics_hz,
        brake_damping: settings.brake_damping,
    };
    let config = |p: &dyn Port, baud| ClientConfig::through_adapter(baud, p.adapter_latency());
    Ok(match open_bus(&settings.bus, &arm)? {
        OpenBus::Ideal(arm) => OpenClient::Ideal(arm),
        OpenBus::Sim(bus) => {
            let port = SimPort::new(*bus, Pacing::WallClock);
            let config = config(&port, port.bus().config().baud);
            OpenClient::Sim(Box::new(Client::new(port, config)))
        }
        OpenBus::Serial(port) => {
            settings.check_rate(n, port.baud(), port.adapter_latency())?;
            let config = config(&port, port.baud());
            OpenClient::Serial(Box::new(Client::new(port, config)))
        }
    })
}

/// The actuators of a set, taken over: the ideal arm, or the servos on a simulated (in this
/// process, on the wall clock) or a real bus.
#[derive(Debug)]
pub enum TakenOver {
    /// The ideal arm.
    Ideal(Box<IdealArm>),
    /// The servos of the simulated bus.
    Sim(Box<Servos<SimPort>>),
    /// The servos of the serial bus.
    Serial(Box<Servos<SerialPort>>),
}

/// Open the bus of `settings` for `model` ([`open_client`]) and take over its servos
/// ([`Servos::start`]): what the bridge drives, and what the bring-up verbs move the arm with.
pub fn take_over(settings: &BridgeSettings, model: &Model, q0: &[f64]) -> Result<TakenOver> {
    let servos = ServoSettings::new(settings, model.nv());
    let model = model.clone();
    Ok(match open_client(settings, &model, q0)? {
        OpenClient::Ideal(arm) => TakenOver::Ideal(arm),
        OpenClient::Sim(c) => TakenOver::Sim(Box::new(Servos::start(*c, servos, model)?)),
        OpenClient::Serial(c) => TakenOver::Serial(Box::new(Servos::start(*c, servos, model)?)),
    })
}
