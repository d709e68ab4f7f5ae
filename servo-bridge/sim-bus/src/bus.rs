//! The simulated bus: emulated servos on one wire, in simulated time, driving the arm.
//!
//! Time is the bus's own (`now`, seconds from power-up). The host's bytes take 10 bit times each
//! at the baud rate and reach every servo; a servo handles a request when its last byte arrives
//! and its ACK starts `reply_delay` (+ `extra_latency`) later, after any reply still on the wire.
//! The servos' drives act on the arm, whose motion the dynamics core integrates (RK4 on forward
//! dynamics) on a fixed grid of `1 / physics_hz`; a request is handled with the shaft state of the
//! latest grid point, while wire timing is exact. Who advances the time is the port's business
//! ([`crate::SimPort`]): in lockstep as fast as the host goes, or paced by the wall clock.
//!
//! Bad-bus knobs: each byte (both directions) is corrupted with probability `corrupt`, each ACK
//! is dropped with probability `drop`; faults appear at set times (`faults`) or are injected per
//! servo ([`SimBus::servo_mut`]).
//!
//! The bus is also the instrument for safety timing: every time a servo's torque goes off (brake
//! or free: written by the host, or released by its torque policy) the bus records and logs it in
//! its own time ([`Release`]), and, paced by the wall clock, as a Unix time, so that a test can
//! measure how long after a fault elsewhere (a process killed) the arm was safe.

use std::collections::VecDeque;

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use tellegen_dynamics::Model;
use tellegen_herkulex::packet::MAX_ID;
use tellegen_herkulex::registers::torque;
use tellegen_herkulex::{BROADCAST, Decoder, FrameError, Request, StatusDetail};

use tellegen_drive::{ArmSim, JointServo, Motor};

use tellegen_port::{ModemLine, USB_FRAME_S};

use crate::servo::{Drive, Fault, SimServo};
use crate::{Error, Result};

/// Settings of the simulated bus.
#[derive(Debug, Clone, PartialEq)]
pub struct SimBusConfig {
    /// Baud rate of the wire (8N1: 10 bit times per byte).
    pub baud: u32,
    /// Delay from a request's last byte to the first byte of its ACK \[s\]. The HerkuleX manual
    /// gives none; the default, 25 us, is what was measured on a servo of the same class (ROBOTIS
    /// AX-12 with return delay 0: 18-24 us, Xevelabs' USB2AX protocol notes).
    pub reply_delay: f64,
    /// Additional delay before every ACK \[s\] (a bad-bus knob).
    pub extra_latency: f64,
    /// Physics rate \[Hz\], at least 1000.
    pub physics_hz: f64,
    /// Probability that a byte is corrupted on the wire, either direction.
    pub corrupt: f64,
    /// Probability that an ACK is lost.
    pub drop: f64,
    /// Seed of the bad-bus randomness.
    pub seed: u64,
    /// The servos' drive (stall torque, no-load speed) that turns PWM into joint torque.
    pub motor: Motor,
    /// Faults that appear on their own: `(servo id, fault, bus time [s])`.
    pub faults: Vec<(u8, Fault, f64)>,
    /// The ids the servos answer at, in joint order, if named (`ids=`); without it, the ids the
    /// joints are mapped to. A bus being brought up differs: new servos answer at 253, and
    /// several at one id answer one request together, their replies colliding on the wire. The
    /// bridge drives only a bus whose ids are its mapping ([`SimBusConfig::check_ids`]).
    pub ids: Option<Vec<u8>>,
    /// The servos' supply through a watchdog relay (`watchdog=dtr@10`): held by a retriggerable
    /// monostable on the adapter's modem line, it drops when the line has not changed for the
    /// time given \[s\], and closes again at the next change (docs/hardware.md). Stands in for
    /// the relay where the bridge's port is the simulated bus itself: a pseudo-terminal has no
    /// modem lines.
    pub watchdog: Option<(ModemLine, f64)>,
    /// The servos' supply \[V\] (`supply_v=`): the drive's voltage is the duty times it.
    pub supply_v: f64,
    /// The host's adapter, an FTDI USB-serial chip with this latency timer \[s\]
    /// (`ftdi_latency_ms=`; none: the host's UART sees each byte as it arrives). See [`Ftdi`].
    pub ftdi_latency: Option<f64>,
}

impl Default for SimBusConfig {
    fn default() -> SimBusConfig {
        SimBusConfig {
            baud: 115_200,
            reply_delay: 25e-6,
            extra_latency: 0.0,
            physics_hz: 2000.0,
            corrupt: 0.0,
            drop: 0.0,
            seed: 1,
            motor: Motor::DRS_0101,
            faults: Vec::new(),
            ids: None,
            watchdog: None,
            supply_v: 7.4,
            ftdi_latency: None,
        }
    }
}

/// The keys of a `sim://` URL's query, for messages.
const QUERY_KEYS: &str = "baud, corrupt, drop, latency_us, reply_delay_us, seed, ids, fault, watchdog, supply_v, ftdi_latency_ms, stall_torque, no_load_speed";

impl SimBusConfig {
    /// The settings a `sim://` URL's query gives, e.g. `baud=115200&corrupt=0.01&drop=0.01&
    /// latency_us=0&reply_delay_us=25&seed=1&ids=1,2,3&fault=2:overload@1.5` (every key optional,
    /// `fault` repeatable: servo 2 overloads 1.5 s after power-up); the rest are the defaults.
    /// The error names the key and the value that is wrong.
    pub fn from_query<K: AsRef<str>, V: AsRef<str>>(
        pairs: impl IntoIterator<Item = (K, V)>,
    ) -> std::result::Result<SimBusConfig, String> {
        let mut config = SimBusConfig::default();
        let number = |key: &str, v: &str| -> std::result::Result<f64, String> {
            v.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("{key}={v:?} is not a number"))
        };
        let servo_id = |v: &str| v.trim().parse::<u8>().ok().filter(|id| *id <= MAX_ID);
        for (k, v) in pairs {
            let (k, v) = (k.as_ref(), v.as_ref());
            match k {
                "baud" => {
                    config.baud = v
                        .parse()
                        .map_err(|_| format!("baud={v:?} is not a baud rate"))?
                }
                "corrupt" => config.corrupt = number(k, v)?,
                "drop" => config.drop = number(k, v)?,
                "latency_us" => config.extra_latency = number(k, v)? * 1e-6,
                "reply_delay_us" => config.reply_delay = number(k, v)? * 1e-6,
                "seed" => {
                    config.seed = v
                        .parse()
                        .map_err(|_| format!("seed={v:?} is not an integer"))?
                }
                "fault" => {
                    // ID:KIND@SECONDS, e.g. 2:overload@1.5
                    let bad = || {
                        format!(
                            "fault={v:?}: expected ID:KIND@SECONDS, e.g. 2:overload@1.5 (kinds: overload, overheat, voltage, driver, runaway)"
                        )
                    };
                    let (id, rest) = v.split_once(':').ok_or_else(bad)?;
                    let (kind, at) = rest.split_once('@').ok_or_else(bad)?;
                    let id = servo_id(id).ok_or_else(bad)?;
                    let kind = kind.parse()?;
                    let at = at
                        .trim()
                        .parse::<f64>()
                        .ok()
                        .filter(|t| t.is_finite() && *t >= 0.0)
                        .ok_or_else(bad)?;
                    config.faults.push((id, kind, at));
                }
                "supply_v" => config.supply_v = number(k, v)?,
                // the drives as they are, whatever the bridge takes them to be
                "stall_torque" => config.motor.stall_torque = number(k, v)?,
                "no_load_speed" => config.motor.no_load_speed = number(k, v)?,
                "ftdi_latency_ms" => {
                    // the chip's register holds 1..=255 ms
                    let ms =
                        v.parse::<u8>().ok().filter(|ms| *ms >= 1).ok_or_else(|| {
                            format!("ftdi_latency_ms={v:?}: expected 1..=255 [ms]")
                        })?;
                    config.ftdi_latency = Some(f64::from(ms) * 1e-3);
                }
                "watchdog" => {
                    // LINE@MS, e.g. dtr@10
                    let bad = || format!("watchdog={v:?}: expected dtr@MS or rts@MS, e.g. dtr@10");
                    let (line, ms) = v.split_once('@').ok_or_else(bad)?;
                    let line: ModemLine = line.trim().parse().map_err(|_| bad())?;
                    let ms = ms
                        .trim()
                        .parse::<f64>()
                        .ok()
                        .filter(|t| t.is_finite() && *t > 0.0 && *t <= 10_000.0)
                        .ok_or_else(bad)?;
                    config.watchdog = Some((line, ms * 1e-3));
                }
                "ids" => {
                    config.ids = Some(
                        v.split(',')
                            .map(|x| {
                                servo_id(x)
                                    .ok_or_else(|| format!("ids: {x:?} is not a servo id 0..=253"))
                            })
                            .collect::<std::result::Result<_, _>>()?,
                    )
                }
                _ => {
                    return Err(format!(
                        "unknown parameter {k:?} ({QUERY_KEYS}; the physics rate is bridge.physics_hz)"
                    ));
                }
            }
        }
        config.check().map_err(|e| match e {
            Error::Config(m) => m,
            other => other.to_string(),
        })?;
        Ok(config)
    }

    /// A bus that names its servos (`ids`) must name `mapped`, the joints' servos in joint order.
    pub fn check_ids(&self, mapped: &[u8]) -> Result<()> {
        match &self.ids {
            Some(ids) if ids.as_slice() != mapped => Err(Error::Config(format!(
                "the bus URL names servos {ids:?}, the joints are mapped to {mapped:?}"
            ))),
            _ => Ok(()),
        }
    }

    /// Every setting within its range (the baud rate, the rates, the probabilities).
    pub fn check(&self) -> Result<()> {
        let bad = |what: &str, v: f64, range: &str| {
            Err(Error::Config(format!("{what} = {v}: must be {range}")))
        };
        if !(1200..=4_000_000).contains(&self.baud) {
            return bad("baud", f64::from(self.baud), "within 1200..=4000000");
        }
        for (what, v) in [
            ("reply_delay", self.reply_delay),
            ("extra_latency", self.extra_latency),
        ] {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return bad(what, v, "within 0..=1 s");
            }
        }
        if !(self.physics_hz.is_finite() && (1000.0..=100_000.0).contains(&self.physics_hz)) {
            return bad("physics_hz", self.physics_hz, "within 1000..=100000");
        }
        let m = &self.motor;
        if !(0.01..=100.0).contains(&m.stall_torque) {
            return bad("stall_torque", m.stall_torque, "within 0.01..=100 N m");
        }
        if !(0.1..=1000.0).contains(&m.no_load_speed) {
            return bad("no_load_speed", m.no_load_speed, "within 0.1..=1000 rad/s");
        }
        if !(self.supply_v.is_finite() && (5.0..=12.6).contains(&self.supply_v)) {
            return bad("supply_v", self.supply_v, "within 5..=12.6 V");
        }
        for (what, v) in [("corrupt", self.corrupt), ("drop", self.drop)] {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return bad(what, v, "a probability within 0..=1");
            }
        }
        Ok(())
    }
}

/// What the bus saw.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SimBusStats {
    /// Bytes the host wrote.
    pub bytes_from_host: u64,
    /// Bytes the host received.
    pub bytes_to_host: u64,
    /// Requests the servos decoded.
    pub requests: u64,
    /// ACKs sent.
    pub acks: u64,
    /// Bytes corrupted (both directions).
    pub corrupted: u64,
    /// ACKs dropped.
    pub dropped: u64,
    /// Requests that several servos answered at once (at one id): their ACKs went out on top
    /// of each other, each bit low where either servo's was (the UART line's idle level is
    /// high).
    pub collisions: u64,
    /// Defects the servos' decoder reported (garbage, size, checksum, command, data).
    pub frame_errors: u64,
}

/// A servo's torque went off.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Release {
    /// The servo's id.
    pub id: u8,
    /// Bus time \[s\].
    pub at_s: f64,
    /// The same as ns since the Unix epoch, when the bus is paced by the wall clock.
    pub unix_ns: Option<u64>,
    /// What torque control went to: [`torque::BRAKE`] or [`torque::FREE`].
    pub to: u8,
}

/// Releases kept ([`SimBus::releases`]); older ones are dropped (they stay in the log).
pub const RELEASES_KEPT: usize = 256;

/// Bytes each direction of the wire holds in flight before its queue grows: a host writing more
/// than this without the bus time passing (many cycles' requests at once) makes it grow once;
/// the bridge's cycles stay far below (one cycle of 3 servos is 110 bytes, `configs/sim.toml`).
const WIRE_ROOM: usize = 4096;

/// The host's FTDI USB-serial adapter (FT232R and kin, `ftdi_sio` on Linux), on the way to the
/// host: the chip buffers the bytes it receives from the wire and returns them in one USB packet
/// when its latency timer expires (16 ms unless set lower: `/sys/bus/usb-serial/devices/*/
/// latency_timer`) or when a packet's 62 data bytes have filled, at the next 1 ms USB frame
/// (FTDI AN232B-04, "Data Throughput, Latency and Handshaking"). The timer runs on a grid here,
/// its phase the bus's start. Bytes from the host go out at once (bulk OUT within the frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ftdi {
    /// Latency timer \[s\].
    pub latency: f64,
    /// When the bytes in the chip's buffer go to the host [s], and how many there are.
    flush_at: f64,
    buffered: usize,
}

/// Data bytes of one FTDI USB packet (64 bytes, 2 of them modem status).
pub const FTDI_PACKET_DATA: usize = 62;

impl Ftdi {
    /// An adapter whose latency timer is `latency` \[s\].
    pub fn new(latency: f64) -> Ftdi {
        Ftdi {
            latency,
            flush_at: f64::NEG_INFINITY,
            buffered: 0,
        }
    }

    /// A byte off the wire at `t` into the buffer: when the host gets it, and how many of the
    /// bytes queued just before it (the buffer's) go with it, at that time too (a packet that
    /// filled).
    fn receive(&mut self, t: f64) -> (f64, usize) {
        if t > self.flush_at {
            self.flush_at = (t / self.latency).ceil() * self.latency;
            self.buffered = 0;
        }
        self.buffered += 1;
        if self.buffered == FTDI_PACKET_DATA {
            let at = ((t / USB_FRAME_S).ceil() * USB_FRAME_S).min(self.flush_at);
            let with = self.buffered - 1;
            self.flush_at = f64::NEG_INFINITY;
            self.buffered = 0;
            return (at, with);
        }
        (self.flush_at, 0)
    }
}

/// The simulated bus.
#[derive(Debug)]
pub struct SimBus {
    config: SimBusConfig,
    servos: Vec<SimServo>,
    joints: Vec<JointServo>,
    arm: ArmSim,
    /// Bus time [s].
    now: f64,
    /// Host bytes on their way to the servos, with their arrival times.
    to_servos: VecDeque<(f64, u8)>,
    /// ACK bytes on their way to the host, with their arrival times.
    to_host: VecDeque<(f64, u8)>,
    host_tx_free: f64,
    servo_tx_free: f64,
    decoder: Decoder,
    /// Arrival time of the first byte of the partial packet in the decoder.
    partial_since: Option<f64>,
    drives: Vec<Drive>,
    tau: Vec<f64>,
    rng: StdRng,
    stats: SimBusStats,
    /// Per servo: torque was on at the last look.
    torque_on: Vec<bool>,
    releases: VecDeque<Release>,
    /// Unix time of bus time 0 [ns], when paced by the wall clock.
    epoch_unix_ns: Option<u64>,
    /// The ACK being sent (reused: handling a request does not allocate).
    ack: Vec<u8>,
    /// Another servo's ACK to the same request, laid on `ack`.
    other_ack: Vec<u8>,
    /// The watchdog relay's input: the modem line's level and when it last changed; whether the
    /// relay holds the servos' supply.
    line_level: bool,
    line_changed: f64,
    powered: bool,
    ftdi: Option<Ftdi>,
    /// The host's UART's baud rate: the bus's, unless a serial client set another.
    host_baud: u32,
}

/// Two UARTs at `a` and `b` baud understand each other: within 3 %, what 8N1 framing tolerates.
fn bauds_agree(a: u32, b: u32) -> bool {
    (f64::from(a) - f64::from(b)).abs() <= 0.03 * f64::from(a.max(b))
}

impl SimBus {
    /// Servos `joints[i]` driving joint i of `model`, the arm at rest at `q0`, powered up (torque
    /// free, factory defaults, the ids of `joints`).
    pub fn new(
        model: Model,
        joints: Vec<JointServo>,
        q0: &[f64],
        config: SimBusConfig,
    ) -> Result<SimBus> {
        config.check()?;
        let ids: Vec<u8> = match &config.ids {
            Some(ids) => ids.clone(),
            None => joints.iter().map(|j| j.id).collect(),
        };
        if ids.len() != joints.len() {
            return Err(Error::Config(format!(
                "ids: {} servos named for {} joints",
                ids.len(),
                joints.len()
            )));
        }
        if joints.len() != model.nv() {
            return Err(Error::Config(format!(
                "{} servos for a model of {} joints",
                joints.len(),
                model.nv()
            )));
        }
        // (two servos at one id is a bus as it can be wired: their replies collide)
        if let Some((i, id)) = ids.iter().enumerate().find(|(_, id)| **id > MAX_ID) {
            return Err(Error::Config(format!(
                "joint {i}: servo id {id} is not 0..=253"
            )));
        }
        if let Some((id, fault, _)) = config.faults.iter().find(|(id, ..)| !ids.contains(id)) {
            return Err(Error::Config(format!(
                "fault {fault:?} for servo {id}, which is not on the bus"
            )));
        }
        let arm = ArmSim::new(model, q0)?;
        let servos = joints
            .iter()
            .zip(q0)
            .zip(&ids)
            .map(|((j, q), id)| {
                let theta = j.servo_angle(*q);
                let mut s = SimServo::new(*id, theta).with_baud(config.baud, theta);
                s.set_supply(config.supply_v);
                s
            })
            .collect();
        let n = joints.len();
        let ftdi = config.ftdi_latency.map(Ftdi::new);
        let host_baud = config.baud;
        Ok(SimBus {
            rng: StdRng::seed_from_u64(config.seed),
            config,
            servos,
            joints,
            arm,
            now: 0.0,
            to_servos: VecDeque::with_capacity(WIRE_ROOM),
            to_host: VecDeque::with_capacity(WIRE_ROOM),
            host_tx_free: 0.0,
            servo_tx_free: 0.0,
            // the servos' decoder takes the bytes one by one as they arrive
            decoder: Decoder::with_room(1),
            partial_since: None,
            drives: vec![Drive::Free; n],
            tau: vec![0.0; n],
            stats: SimBusStats::default(),
            torque_on: vec![false; n],
            releases: VecDeque::with_capacity(RELEASES_KEPT),
            epoch_unix_ns: None,
            ack: Vec::with_capacity(tellegen_herkulex::packet::MAX_PACKET),
            other_ack: Vec::with_capacity(tellegen_herkulex::packet::MAX_PACKET),
            // opening a serial port raises its modem lines: the relay starts triggered
            line_level: true,
            line_changed: 0.0,
            powered: true,
            ftdi,
            host_baud,
        })
    }

    /// Bus time 0 is now, on the wall clock (the caller paces the bus by it from the returned
    /// instant): its events are logged with their Unix time too.
    pub fn start_wall_clock(&mut self) -> std::time::Instant {
        let epoch = std::time::Instant::now();
        let unix = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        self.epoch_unix_ns = Some(unix);
        epoch
    }

    /// The latest times a servo's torque went off, oldest first (at most [`RELEASES_KEPT`]).
    pub fn releases(&self) -> impl Iterator<Item = &Release> {
        self.releases.iter()
    }

    /// Records the servos whose torque went off by time `t`.
    fn note_torque(&mut self, t: f64) {
        for (k, servo) in self.servos.iter().enumerate() {
            let control = servo.ram_value(&tellegen_herkulex::registers::TORQUE_CONTROL) as u8;
            let on = control == torque::ON;
            if self.torque_on[k] && !on {
                let r = Release {
                    id: servo.id(),
                    at_s: t,
                    unix_ns: self.epoch_unix_ns.map(|e| e + (t * 1e9) as u64),
                    to: control,
                };
                let what = if control == torque::BRAKE {
                    "brake"
                } else {
                    "free"
                };
                let at = match r.unix_ns {
                    Some(ns) => format!("at bus time {t:.6} s (unix_ns {ns})"),
                    None => format!("at bus time {t:.6} s"),
                };
                // with a status error, the servo's own torque policy (a fault); else the host
                if servo.status().error.is_empty() {
                    tracing::info!("sim bus: servo {} torque {what} {at}", r.id);
                } else {
                    tracing::warn!("sim bus: servo {} torque {what} {at}", r.id);
                }
                if self.releases.len() == RELEASES_KEPT {
                    self.releases.pop_front();
                }
                self.releases.push_back(r);
            }
            self.torque_on[k] = on;
        }
    }

    /// Bus time \[s\].
    pub fn now(&self) -> f64 {
        self.now
    }

    /// The host drives modem line `line` to `level` now: a change retriggers the watchdog relay
    /// (if the bus has one on that line), and closes it again if it had dropped.
    pub fn set_line(&mut self, line: ModemLine, level: bool) {
        if self.config.watchdog.is_some_and(|(l, _)| l == line) && level != self.line_level {
            self.line_level = level;
            self.line_changed = self.now;
            if !self.powered {
                self.powered = true;
                tracing::warn!(
                    "sim bus: watchdog relay closed at bus time {:.6} s: servos powered up",
                    self.now
                );
            }
        }
    }

    /// Whether the servos have power (the watchdog relay, if any, is closed).
    pub fn powered(&self) -> bool {
        self.powered
    }

    /// The relay drops at `t` if its line has not changed for its time: the servos lose power
    /// (they come back as from a power-up: RAM from EEP, torque free).
    fn watch(&mut self, t: f64) {
        let Some((_, hold)) = self.config.watchdog else {
            return;
        };
        if self.powered && t - self.line_changed > hold {
            self.powered = false;
            match self.epoch_unix_ns {
                Some(e) => tracing::warn!(
                    "sim bus: watchdog relay dropped at bus time {t:.6} s (unix_ns {}): servos unpowered",
                    e + (t * 1e9) as u64
                ),
                None => tracing::warn!(
                    "sim bus: watchdog relay dropped at bus time {t:.6} s: servos unpowered"
                ),
            }
            for (k, servo) in self.servos.iter_mut().enumerate() {
                let theta = self.joints[k].servo_angle(self.arm.q()[k]);
                servo.reboot(theta);
            }
            self.note_torque(t);
        }
    }

    /// Seconds a byte takes on the wire: at the host's rate (the servos that understand it run
    /// at it too).
    pub fn byte_time(&self) -> f64 {
        10.0 / f64::from(self.host_baud)
    }

    /// The bus's configuration.
    pub fn config(&self) -> &SimBusConfig {
        &self.config
    }

    /// What the bus saw so far.
    pub fn stats(&self) -> SimBusStats {
        self.stats
    }

    /// The simulated arm (its state, its time).
    pub fn arm(&self) -> &ArmSim {
        &self.arm
    }

    /// A hand places the arm's joints at `q`, at rest (servos with torque on pull them back).
    pub fn place(&mut self, q: &[f64]) -> Result<()> {
        Ok(self.arm.place(q)?)
    }

    /// Which servo drives each joint, and through what gear.
    pub fn joints(&self) -> &[JointServo] {
        &self.joints
    }

    /// Joint torques the drives applied over the last physics step [N m or N].
    pub fn joint_torques(&self) -> &[f64] {
        &self.tau
    }

    /// The servo with id `id` (to inject faults, read registers).
    pub fn servo_mut(&mut self, id: u8) -> Option<&mut SimServo> {
        self.servos.iter_mut().find(|s| s.id() == id)
    }

    /// The emulated servos, in the order of their ids as given.
    pub fn servos(&self) -> &[SimServo] {
        &self.servos
    }

    fn garble(&mut self, b: u8) -> u8 {
        if self.config.corrupt > 0.0 && self.rng.random_bool(self.config.corrupt) {
            self.stats.corrupted += 1;
            b ^ self.rng.random_range(1..=255u8)
        } else {
            b
        }
    }

    /// The host's UART runs at `baud` from now (a serial client reconfigured its port): servos
    /// at another rate hear nothing they can decode.
    pub fn set_host_baud(&mut self, baud: u32) {
        self.host_baud = baud;
    }

    /// The host writes `bytes` now (after whatever it wrote before has left).
    pub fn send(&mut self, bytes: &[u8]) {
        let bt = self.byte_time();
        let mut t = self.host_tx_free.max(self.now);
        for &b in bytes {
            t += bt;
            let b = self.garble(b);
            self.to_servos.push_back((t, b));
        }
        self.host_tx_free = t;
        self.stats.bytes_from_host += bytes.len() as u64;
    }

    /// When the host's last written byte has left its transmitter.
    pub fn host_idle_at(&self) -> f64 {
        self.host_tx_free.max(self.now)
    }

    /// Arrival time of the next ACK byte at the host, if one is on its way.
    pub fn next_arrival(&self) -> Option<f64> {
        self.to_host.front().map(|(t, _)| *t)
    }

    /// Arrival time of the last byte of the burst arriving next at the host (bytes back to back,
    /// at most 1.5 byte times apart): when a UART that hands over whole bursts (the line gone
    /// idle) would deliver them.
    pub fn burst_end(&self) -> Option<f64> {
        let gap = 1.5 * self.byte_time();
        let mut it = self.to_host.iter().map(|(t, _)| *t);
        let mut end = it.next()?;
        for t in it {
            if t - end > gap {
                break;
            }
            end = t;
        }
        Some(end)
    }

    /// Arrival time at the servos of the last byte the host has written, if any is on its way.
    pub fn host_bytes_arrived_at(&self) -> Option<f64> {
        self.to_servos.back().map(|(t, _)| *t)
    }

    /// Move the ACK bytes that have arrived by now into `out`, at most `max` of them (the rest
    /// stay queued, as in a UART's FIFO); returns how many.
    pub fn receive(&mut self, out: &mut Vec<u8>, max: usize) -> usize {
        self.take_arrived(max, |b| out.push(b))
    }

    /// Drop the ACK bytes that have arrived by now, unread (a host clearing its input); returns
    /// how many.
    pub fn discard_arrived(&mut self) -> usize {
        self.take_arrived(usize::MAX, |_| {})
    }

    /// Take up to `max` of the ACK bytes that have arrived by now, each to `each`; returns how
    /// many.
    fn take_arrived(&mut self, max: usize, mut each: impl FnMut(u8)) -> usize {
        let mut n = 0;
        while let Some(&(t, b)) = self.to_host.front() {
            if t > self.now || n == max {
                break;
            }
            self.to_host.pop_front();
            each(b);
            n += 1;
        }
        self.stats.bytes_to_host += n as u64;
        n
    }

    /// Advance bus time to `t` (no-op if `t` is not later): physics on its grid, host bytes
    /// delivered to the servos at their arrival times, ACKs scheduled.
    pub fn advance_to(&mut self, t: f64) -> Result<()> {
        let h = 1.0 / self.config.physics_hz;
        let mut grid = self.arm.t();
        loop {
            let step_end = grid + h;
            // bytes that arrived up to the next grid point act on this step's state
            while let Some(&(ta, b)) = self.to_servos.front() {
                if ta > t.min(step_end) {
                    break;
                }
                self.to_servos.pop_front();
                self.deliver(ta, b);
            }
            if step_end > t {
                break;
            }
            self.watch(step_end);
            self.physics_step(grid, h)?;
            // a torque policy releases torque in the step
            self.note_torque(step_end);
            grid = step_end;
        }
        self.now = self.now.max(t);
        Ok(())
    }

    fn physics_step(&mut self, t: f64, h: f64) -> Result<()> {
        for (id, fault, at) in &self.config.faults {
            if (t..t + h).contains(at)
                && let Some(s) = self.servos.iter_mut().find(|s| s.id() == *id)
            {
                tracing::info!(id, ?fault, t = at, "simulated fault");
                s.inject(*fault);
            }
        }
        let motor = self.config.motor;
        for (k, (servo, joint)) in self.servos.iter_mut().zip(&self.joints).enumerate() {
            let theta = joint.servo_angle(self.arm.q()[k]);
            let omega = joint.servo_speed(self.arm.qd()[k]);
            // without power a drive is open: no torque, no brake
            let drive = match self.powered {
                true => servo.step(t, h, theta, omega),
                false => Drive::Free,
            };
            self.drives[k] = drive;
            self.tau[k] = joint.joint_torque(drive.torque(&motor, omega, servo.supply_volts()));
        }
        let tau = std::mem::take(&mut self.tau);
        let r = self.arm.step(&tau, h);
        self.tau = tau;
        Ok(r?)
    }

    /// One host byte reaches the servos at time `t` (unpowered servos hear nothing).
    fn deliver(&mut self, t: f64, b: u8) {
        if !self.powered {
            return;
        }
        // an incomplete packet older than the Packet Garbage Check Period (ticks) is dropped
        let period = self
            .servos
            .iter()
            .map(|s| s.ram_value(&tellegen_herkulex::registers::PACKET_GARBAGE_CHECK_PERIOD))
            .min()
            .unwrap_or(0);
        if let Some(since) = self.partial_since
            && t - since > f64::from(period) * tellegen_herkulex::units::TICK_S
        {
            self.decoder.discard();
            self.stats.frame_errors += 1;
            self.flag(None, StatusDetail::GARBAGE);
        }
        let before = self.decoder.pending();
        self.decoder.push(&[b]);
        self.decode_at(t);
        // (after a packet or a defect consumed bytes, the rest counts as new)
        self.partial_since = match self.decoder.pending() {
            0 => None,
            n if n <= before => Some(t),
            _ => self.partial_since.or(Some(t)),
        };
    }

    fn decode_at(&mut self, t: f64) {
        loop {
            match self.decoder.decode() {
                Ok(None) => return,
                Ok(Some(packet)) => {
                    let request = match Request::from_packet(&packet) {
                        Ok(r) => r,
                        Err(_) => {
                            self.stats.frame_errors += 1;
                            self.flag(Some(packet.id), StatusDetail::GARBAGE);
                            continue;
                        }
                    };
                    self.stats.requests += 1;
                    self.dispatch(t, packet.id, &request);
                    self.note_torque(t);
                }
                Err(e) => {
                    self.stats.frame_errors += 1;
                    match e {
                        FrameError::Checksum { id, .. } => {
                            self.flag(Some(id), StatusDetail::CHECKSUM_ERROR)
                        }
                        FrameError::Command { id, .. } => {
                            self.flag(Some(id), StatusDetail::UNKNOWN_COMMAND)
                        }
                        FrameError::Garbage { .. } | FrameError::Size { .. } => {
                            self.flag(None, StatusDetail::GARBAGE)
                        }
                    }
                }
            }
        }
    }

    /// Record a packet defect at servo `id` (all servos if `None`).
    fn flag(&mut self, id: Option<u8>, detail: StatusDetail) {
        for s in &mut self.servos {
            if id.is_none_or(|id| id == s.id() || id == BROADCAST) {
                s.bus_error(detail);
            }
        }
    }

    fn dispatch(&mut self, t: f64, pid: u8, request: &Request) {
        let jog = matches!(request, Request::IJog(_) | Request::SJog { .. });
        let mut answers = 0;
        for k in 0..self.servos.len() {
            let servo = &mut self.servos[k];
            if !(jog || pid == BROADCAST || pid == servo.id()) {
                continue;
            }
            // a UART at another baud rate than the host's (beyond the 3 % a UART tolerates)
            // sees framing errors, not this request
            if !bauds_agree(servo.baud(), self.host_baud) {
                continue;
            }
            let theta = self.joints[k].servo_angle(self.arm.q()[k]);
            let Some(ack) = servo.handle(pid, request, t, theta) else {
                continue;
            };
            if self.config.drop > 0.0 && self.rng.random_bool(self.config.drop) {
                self.stats.dropped += 1;
                continue;
            }
            // a servo reads at most its 74-byte RAM, so every ACK fits a packet
            let into = match answers {
                0 => &mut self.ack,
                _ => &mut self.other_ack,
            };
            into.clear();
            if let Err(e) = ack.to_packet().and_then(|p| p.encode(into)) {
                tracing::error!(id = ack.id, "simulated servo cannot encode its ACK: {e}");
                continue;
            }
            self.stats.acks += 1;
            if pid == BROADCAST {
                // (a broadcast STAT: each servo answers once the line is free, as modelled)
                self.send_ack(t);
                continue;
            }
            if answers > 0 {
                // servos at one id answer together: on the line a bit is low where either
                // drives it low
                for (i, b) in self.other_ack.iter().enumerate() {
                    match self.ack.get_mut(i) {
                        Some(a) => *a &= b,
                        None => self.ack.push(*b),
                    }
                }
            }
            answers += 1;
        }
        if answers > 1 {
            self.stats.collisions += 1;
        }
        if answers > 0 && pid != BROADCAST {
            self.send_ack(t);
        }
    }

    /// Put the ACK in `ack` on the wire to the host, the request having ended at `t`.
    fn send_ack(&mut self, t: f64) {
        let bt = self.byte_time();
        let mut ta =
            (t + self.config.reply_delay + self.config.extra_latency).max(self.servo_tx_free);
        for i in 0..self.ack.len() {
            ta += bt;
            let b = self.garble(self.ack[i]);
            match &mut self.ftdi {
                None => self.to_host.push_back((ta, b)),
                Some(ftdi) => {
                    let (at, with) = ftdi.receive(ta);
                    let n = self.to_host.len();
                    for queued in self.to_host.range_mut(n.saturating_sub(with)..) {
                        queued.0 = at;
                    }
                    self.to_host.push_back((at, b));
                }
            }
        }
        self.servo_tx_free = ta;
    }
}
