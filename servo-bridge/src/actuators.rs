//! What the bridge drives, behind one trait: the ideal-actuator arm, or servos on a HerkuleX bus
//! (real or simulated: the [`Port`] decides). Each cycle applies one [`Actuation`] and writes one
//! [`Reading`], in place: a cycle does not allocate.

use std::time::Duration;

use tellegen_dynamics::{Data, Model, forward_dynamics};
use tellegen_herkulex::packet::OVERHEAD;
use tellegen_herkulex::registers::{self as reg, Memory};
use tellegen_herkulex::units::{
    RAD_PER_COUNT, TICK_S, counts_from_rad, duty_from_pwm, rad_from_counts,
    rad_per_s_from_differential,
};
use tellegen_herkulex::{BROADCAST, Jog, Jogs, Request, Set, Status, StatusError};

use tellegen_drive::{ArmSim, Brake, JointServo, Motor};
use tellegen_port::{BusError, Client, ModemLine, Port, register_value};

use crate::firmware::{ServoEnvelope, gravity_free};
use crate::{BridgeSettings, Error, Mode, Result};

/// What to do this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Actuation<'a> {
    /// Drive joint torques `tau` [N m or N], tracking the setpoint `q` [rad or m], `qd` [rad/s
    /// or m/s]: a joint in position mode ([`ServoSettings::modes`]) is driven to the setpoint by
    /// its servo instead, `tau` only the torque it is expected to take.
    Torque {
        /// Drive torques.
        tau: &'a [f64],
        /// Setpoint positions.
        q: &'a [f64],
        /// Setpoint velocities.
        qd: &'a [f64],
    },
    /// Follow joint positions `q` \[rad\] moving at `qd` [rad/s] (position mode).
    Position {
        /// Goal positions.
        q: &'a [f64],
        /// Their rates.
        qd: &'a [f64],
    },
    /// The safe state.
    Safe,
}

impl<'a> Actuation<'a> {
    /// Drive joint torques `tau`, with no setpoint: for actuators with no joint in position
    /// mode (a servo in position mode refuses it).
    pub fn torque(tau: &'a [f64]) -> Actuation<'a> {
        Actuation::Torque {
            tau,
            q: &[],
            qd: &[],
        }
    }
}

/// The safe state of the servos (`bridge.safe_state`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SafeState {
    /// Windings shorted: the joints are damped to rest.
    #[default]
    Brake,
    /// Torque off: the joints are free.
    Free,
}

impl SafeState {
    /// Its value of the Torque Control register.
    pub fn torque_control(self) -> u8 {
        match self {
            SafeState::Brake => reg::torque::BRAKE,
            SafeState::Free => reg::torque::FREE,
        }
    }
}

/// One servo's condition as last read.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ServoReading {
    /// The servo.
    pub id: u8,
    /// Its status bytes, from its last ACK.
    pub status: Status,
    /// Its Voltage register, raw.
    pub voltage_raw: u8,
    /// Its Temperature register, raw.
    pub temperature_raw: u8,
    /// Transactions with this servo that failed after every retry.
    pub failures: u32,
    /// Defects in the byte stream (bad checksum, garbage, wrong size) while awaiting this
    /// servo's replies.
    pub frame_errors: u32,
    /// The servo's Torque Control register as read back at its last condition read (`None`:
    /// not read yet): [`reg::torque::ON`], `BRAKE` or `FREE`. What the servo does, not what it
    /// was told.
    pub torque_control: Option<u8>,
    /// Its torque is on, as read back (`torque_control`).
    pub torque_on: bool,
}

/// Why servos cannot follow commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fault {
    /// A servo's torque policy released its torque on these status errors.
    Released {
        /// The servo.
        id: u8,
        /// The status errors.
        error: StatusError,
    },
    /// A servo did not answer this many position reads in a row with a reading the joint's
    /// motion explains (no reply, or a refuted one: [`Tracker`]).
    Lost {
        /// The servo.
        id: u8,
        /// Reads missed in a row.
        misses: u32,
    },
    /// A servo no longer holds what the bridge set it to keep: it was reset (its supply cut,
    /// as by the watchdog relay, and back). Held until the bridge restarts and sets it again.
    Reset {
        /// The servo.
        id: u8,
    },
}

impl ServoReading {
    /// Its supply as last read \[V\] (`otherwise` before any reading: a servo reads 0 V only
    /// without power, and then drives nothing).
    pub fn supply_volts(&self, otherwise: f64) -> f64 {
        match self.voltage_raw {
            0 => otherwise,
            raw => tellegen_herkulex::units::volts_from_raw(raw),
        }
    }
}

impl std::fmt::Display for Fault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Fault::Released { id, error } => {
                write!(
                    f,
                    "servo {id}: {error}: torque released by its torque policy"
                )
            }
            Fault::Lost { id, misses } => {
                write!(
                    f,
                    "servo {id}: no usable reply to {misses} position reads in a row"
                )
            }
            Fault::Reset { id } => write!(
                f,
                "servo {id}: reset (its supply cut?): it keeps the factory's position limits, Max PWM \
                 and torque policy again, not the bridge's"
            ),
        }
    }
}

/// What one cycle measured.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Reading {
    /// Joint positions [rad or m].
    pub q: Vec<f64>,
    /// Joint velocities [rad/s or m/s] (estimated on a real bus).
    pub qd: Vec<f64>,
    /// Per joint, whether this cycle's reading of it was lost or refuted: `q`, `qd` are then
    /// the tracker's prediction (always `false` for the ideal arm).
    pub stale: Vec<bool>,
    /// Per-servo condition (empty for the ideal arm).
    pub servos: Vec<ServoReading>,
    /// Why the actuators cannot follow commands, if they cannot.
    pub fault: Option<Fault>,
    /// The servo (an index into `servos`) whose condition was read in this cycle, if one was.
    pub condition_read: Option<usize>,
}

impl Reading {
    /// Room for `n` joints and `servos` servos, so that cycles write into it without allocating.
    pub fn with_capacity(n: usize, servos: usize) -> Reading {
        Reading {
            q: Vec::with_capacity(n),
            qd: Vec::with_capacity(n),
            stale: Vec::with_capacity(n),
            servos: Vec::with_capacity(servos),
            fault: None,
            condition_read: None,
        }
    }

    fn set_state(
        &mut self,
        q: impl Iterator<Item = f64>,
        qd: impl Iterator<Item = f64>,
        stale: impl Iterator<Item = bool>,
    ) {
        self.q.clear();
        self.q.extend(q);
        self.qd.clear();
        self.qd.extend(qd);
        self.stale.clear();
        self.stale.extend(stale);
    }
}

/// The actuators behind the bridge.
pub trait Actuators: Send + std::fmt::Debug {
    /// Apply `actuation` for the next `dt` seconds and measure into `reading`.
    fn cycle(&mut self, actuation: Actuation, dt: f64, reading: &mut Reading) -> Result<()>;

    /// How many servos a [`Reading`] reports (none for the ideal arm).
    fn servos(&self) -> usize;

    /// Recover without a restart (`tellegen recover`): clear what the actuators hold against
    /// being driven, and let the joints `outside` their limits be driven back at a reduced
    /// torque (until [`Actuators::restore`]); what was done, in words.
    fn recover(&mut self, outside: &[bool]) -> Result<String>;

    /// End a recovery: the actuators keep their envelope again.
    fn restore(&mut self) -> Result<()>;
}

/// The simulated arm driven by ideal torque actuators; the brake is `T = -b q'` (stable for any
/// `b`, see [`Brake`]).
#[derive(Debug)]
pub struct IdealArm {
    arm: ArmSim,
    max_step: f64,
    brake: Brake,
}

impl IdealArm {
    /// The arm of `model` at rest at `q0`, integrated at `physics_hz`, its safe state a brake of
    /// damping `brake_damping` [N m s/rad or N s/m].
    pub fn new(model: Model, q0: &[f64], physics_hz: f64, brake_damping: f64) -> Result<IdealArm> {
        let max_step = 1.0 / physics_hz;
        Ok(IdealArm {
            brake: Brake::new(&model, brake_damping, max_step)?,
            arm: ArmSim::new(model, q0)?,
            max_step,
        })
    }
}

impl Actuators for IdealArm {
    fn cycle(&mut self, actuation: Actuation, dt: f64, reading: &mut Reading) -> Result<()> {
        match actuation {
            Actuation::Torque { tau, .. } => {
                self.arm.advance(dt.min(0.1), self.max_step, |_, _, out| {
                    out.copy_from_slice(tau)
                })?
            }
            Actuation::Safe => self.brake.advance(&mut self.arm, dt.min(0.1))?,
            Actuation::Position { .. } => {
                return Err(Error::NeedsServos);
            }
        }
        let n = self.arm.q().len();
        reading.set_state(
            self.arm.q().iter().copied(),
            self.arm.qd().iter().copied(),
            std::iter::repeat_n(false, n),
        );
        reading.servos.clear();
        reading.fault = None;
        Ok(())
    }

    fn servos(&self) -> usize {
        0
    }

    fn recover(&mut self, _outside: &[bool]) -> Result<String> {
        Ok("ideal actuators: nothing to clear".into())
    }

    fn restore(&mut self) -> Result<()> {
        Ok(())
    }
}

/// Position and velocity from quantised position readings: an alpha-beta tracker with
/// critically damped fading-memory gains `alpha = 1 - theta^2`, `beta = (1 - theta)^2` (Brown's
/// discount `theta` per cycle), whose prediction uses the known acceleration (the forward
/// dynamics of the torques the drives applied), so that it does not lag while the arm
/// accelerates.
///
/// A reading is gated first: a joint whose drive turns at most `max_speed` moves at most
/// `max_speed dt` between two readings `dt` apart, so a reading further than that (plus the
/// quantisation, `floor`) from the last one believed is refuted, not folded in: a frame the bus
/// corrupted where its checksum cannot see (HerkuleX's checksums skip bit 0 of every byte, so a
/// position can pass jumped by 256 counts), which would otherwise become a velocity of hundreds
/// of rad/s and a false envelope breach or a diverging control loop. The gate holds the
/// readings against each other, not against the tracker's prediction, so that it does not
/// depend on the model's acceleration being right.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tracker {
    /// The position estimate \[rad or m\].
    pub q: f64,
    /// The velocity estimate \[rad/s or m/s\].
    pub qd: f64,
    alpha: f64,
    beta: f64,
    max_speed: f64,
    floor: f64,
    /// The last reading believed.
    last: f64,
}

/// The gate's floor in position counts: the readings' quantisation and jitter.
pub const GATE_FLOOR_COUNTS: f64 = 4.0;

impl Tracker {
    /// At rest at `q` (a reading), the joint's drive turning at most `max_speed`, readings
    /// believed within `floor` beyond the motion it allows.
    pub fn new(q: f64, theta: f64, max_speed: f64, floor: f64) -> Tracker {
        Tracker {
            q,
            qd: 0.0,
            alpha: 1.0 - theta * theta,
            beta: (1.0 - theta) * (1.0 - theta),
            max_speed,
            floor,
            last: q,
        }
    }

    /// Fold in a measurement `z` taken `dt` after the last one believed (`None`: predict only),
    /// the joint having accelerated at `qdd` meanwhile. Returns `false`, changing nothing, when
    /// `z` is refuted (see the type's docs): the next reading then comes from further back.
    pub fn update(&mut self, z: Option<f64>, dt: f64, qdd: f64) -> bool {
        // a NaN reading or gap is refuted too
        if z.is_some_and(|z| !self.believable(z, dt)) {
            return false;
        }
        let predicted = self.q + self.qd * dt + 0.5 * qdd * dt * dt;
        self.qd += qdd * dt;
        match z {
            Some(z) if dt > 0.0 => {
                let r = z - predicted;
                self.q = predicted + self.alpha * r;
                self.qd += self.beta / dt * r;
                self.last = z;
            }
            Some(z) => {
                self.q = z;
                self.last = z;
            }
            None => self.q = predicted,
        }
        true
    }

    /// Reading `z`, `dt` after the last one believed, is within what the drive can have moved
    /// (a NaN never is).
    fn believable(&self, z: f64, dt: f64) -> bool {
        (z - self.last).abs() <= self.max_speed * dt + self.floor
    }

    /// A velocity reading `v` (the servo's Differential Position) is within what the drive can
    /// turn, plus the gate's floor over one of the servo's ticks (a NaN never is): the high
    /// byte's bit 0, which the checksum does not see, is 256 counts per tick (128 rad/s).
    pub fn believable_speed(&self, v: f64) -> bool {
        v.abs() <= self.max_speed + self.floor / TICK_S
    }

    /// Resume at reading `z`, taken `dt` after the last one believed, a gap too long for the
    /// prediction (the joint may have been driven, or have fallen, or been braked meanwhile):
    /// at `z`, moving at `measured` (the servo's own velocity reading) or, without one, at the
    /// mean speed over the gap. Refuted (`false`, nothing changed) as [`Tracker::update`]
    /// refutes.
    pub fn resume(&mut self, z: f64, dt: f64, measured: Option<f64>) -> bool {
        if !self.believable(z, dt) {
            return false;
        }
        self.qd = measured.unwrap_or((z - self.last) / dt);
        self.q = z;
        self.last = z;
        true
    }

    /// Start again at reading `z`, moving at `measured` (at rest without one): the readings
    /// have disagreed with the last one believed for so long that it, not they, is taken to be
    /// wrong.
    pub fn restart(&mut self, z: f64, measured: Option<f64>) {
        self.q = z;
        self.qd = measured.unwrap_or(0.0);
        self.last = z;
    }
}

/// How servos on a HerkuleX bus are driven: the set file's keys ([`BridgeSettings`], whose docs
/// they carry) and what the bridge fixes itself.
#[derive(Debug, Clone, PartialEq)]
pub struct ServoSettings {
    /// Per joint, its servo (`[[bridge.servo]]`).
    pub joints: Vec<JointServo>,
    /// Per joint, how its servo is driven under [`Actuation::Torque`] (`[[bridge.servo]]
    /// mode`): by PWM from the motor model, or to the setpoint by its own position controller.
    pub modes: Vec<Mode>,
    /// [`BridgeSettings::motor`], resolved.
    pub motor: Motor,
    /// [`BridgeSettings::safe_state`].
    pub safe_state: SafeState,
    /// [`BridgeSettings::clear_errors`].
    pub clear_errors: bool,
    /// [`BridgeSettings::velocity_filter`].
    pub velocity_filter: f64,
    /// [`BridgeSettings::position_gain_scale`].
    pub position_gain_scale: f64,
    /// [`BridgeSettings::position_feedforward`].
    pub position_feedforward: bool,
    /// Cycles between two voltage/temperature reads, one servo at a time (round robin).
    pub status_every: u32,
    /// Consecutive failed position reads (one attempt each, one per cycle) after which a servo
    /// counts as lost.
    pub lost_after: u32,
    /// [`BridgeSettings::servo_margin`].
    pub servo_margin: f64,
    /// [`BridgeSettings::release_at_position_limit`].
    pub release_at_position_limit: Option<Vec<bool>>,
    /// [`BridgeSettings::watchdog`].
    pub watchdog: Option<ModemLine>,
}

/// [`ServoSettings::status_every`] of the bridge.
pub const STATUS_EVERY: u32 = 50;
/// [`ServoSettings::lost_after`] of the bridge: 20 ms at 500 Hz; on a bus losing one reply in
/// five, ten in a row happen once in 10^7 reads.
pub const LOST_AFTER: u32 = 10;

impl ServoSettings {
    /// The servos of `settings` for a model of `n` joints.
    pub fn new(settings: &BridgeSettings, n: usize) -> ServoSettings {
        ServoSettings {
            joints: settings.joints(n),
            modes: settings.modes(n),
            motor: settings.motor(),
            safe_state: settings.safe_state,
            clear_errors: settings.clear_errors,
            velocity_filter: settings.velocity_filter,
            position_gain_scale: settings.position_gain_scale,
            position_feedforward: settings.position_feedforward,
            status_every: STATUS_EVERY,
            lost_after: LOST_AFTER,
            servo_margin: settings.servo_margin,
            release_at_position_limit: settings.release_at_position_limit.clone(),
            watchdog: settings.watchdog,
        }
    }

    /// Servos 1..=n driving joints 1..=n directly, with the set file's defaults.
    pub fn direct(n: usize) -> ServoSettings {
        ServoSettings::new(&BridgeSettings::default(), n)
    }
}

/// The bytes of a condition read: Torque Control, LED Control, Voltage, Temperature (RAM
/// 52..=55).
const CONDITION_LEN: u8 = 4;

/// The time of the bridge's longest cycle with `n` servos at `baud` (8N1, 10 bit times per
/// byte) through an adapter that holds received bytes up to `adapter_latency` \[s\]
/// ([`tellegen_port::Port::adapter_latency`]; 0: the wire time alone): a position read of each
/// servo (request and ACK), the S_JOG, and the round-robin condition read. Behind an FTDI
/// adapter each reply is handed over when its latency timer next expires, so each read takes
/// the timer's period, or a whole number of them. The servos' reply delays come on top (the
/// manual gives none).
pub fn worst_cycle_time(baud: u32, n: usize, adapter_latency: f64) -> Duration {
    let byte = 10.0 / f64::from(baud);
    let read = |len: u8| {
        let request = Request::Read {
            memory: Memory::Ram,
            addr: 0,
            len,
        };
        let wire = (OVERHEAD + 2 + request.ack_len()) as f64 * byte;
        match adapter_latency > 0.0 {
            true => (wire / adapter_latency).ceil() * adapter_latency,
            false => wire,
        }
    };
    let jog = (OVERHEAD + 1 + 4 * n) as f64 * byte;
    Duration::from_secs_f64(
        n as f64 * read(reg::CALIBRATED_POSITION.size) + jog + read(CONDITION_LEN),
    )
}

/// Rounds of the client's retries a start-up transaction gets.
pub const START_ATTEMPTS: u32 = 5;

/// Servos on a HerkuleX bus.
///
/// Each cycle: one RAM_READ of Calibrated Position (2 bytes) per servo, the fewest bytes the
/// protocol allows for a state (it has no multi-servo read; after a lost or refuted stretch the
/// read spans Differential Position too, see `read_states`), then one S_JOG for all: PWM from
/// the motor model in torque mode, goal positions with a playtime of one cycle in position
/// mode. The safe state is a broadcast RAM_WRITE of Torque Control, repeated every cycle while
/// it lasts (broadcasts are not acknowledged). Every `status_every` cycles one servo's Torque
/// Control (what it does, read back), voltage and temperature are read, round robin.
#[derive(Debug)]
pub struct Servos<P: Port> {
    client: Client<P>,
    settings: ServoSettings,
    trackers: Vec<Tracker>,
    servos: Vec<ServoReading>,
    /// Consecutive failed position reads per servo.
    misses: Vec<u32>,
    /// What each servo was set to keep and read back ([`crate::firmware`]): its Torque Policy
    /// (the errors that release its torque) and Max PWM among it.
    firmware: Vec<ServoEnvelope>,
    torque_on: bool,
    /// The watchdog line's level, toggled every cycle.
    line_level: bool,
    /// A servo found reset ([`Fault::Reset`]), held.
    reset: Option<u8>,
    /// Per servo, whether its torque policy frees it beyond its position limits, and whether a
    /// recovery widened its limits ([`Actuators::recover`]) until [`Actuators::restore`].
    release: Vec<bool>,
    widened: Vec<bool>,
    cycles: u64,
    /// The forward dynamics had no finite answer at the last tracked state (warned once per
    /// such stretch, not every cycle).
    unpredictable: bool,
    /// When each joint's last reading believed was taken, on the port's clock [s]: the gate's
    /// and the prediction's interval runs from there (a start-up, or a stalled cycle, between
    /// two readings is counted, not only the cycles' periods).
    read_at: Vec<f64>,
    /// The model, for the tracker's acceleration.
    model: Model,
    data: Data,
    /// Joint torques the drives apply until the next jog [N m or N] (as the motor model has it).
    applied: Vec<f64>,
    /// Whether `applied` is known. After a jog that positions every joint it is not (the
    /// servos' own controllers decide), and the tracker predicts no acceleration: a zero torque
    /// would predict a gravity-loaded arm falling, and bias every reading it folds in (0.044 rad
    /// on a joint held at rest against 0.54 N m).
    torques_known: bool,
    /// The PWM of each joint's last jog (0 for a joint positioned).
    jogged: Vec<i16>,
    /// The tracked state, for the forward dynamics.
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
}

impl<P: Port> Servos<P> {
    /// Take over the bus: first put every servo on it in the safe state with one broadcast (it
    /// reaches servos that are not mapped or do not answer too, and a servo left running by a
    /// bridge that died stops before anything else is asked), then check every servo (model
    /// number, ACK policy, status), clear errors only if told, set it to keep its envelope
    /// ([`crate::firmware`]: position limits, Max PWM, torque policy, each read back), and leave
    /// them in the safe state.
    pub fn start(client: Client<P>, settings: ServoSettings, model: Model) -> Result<Servos<P>> {
        let n = model.nv();
        let mut s = Servos {
            data: Data::new(&model),
            model,
            applied: vec![0.0; n],
            torques_known: true,
            jogged: vec![0; n],
            q: vec![0.0; n],
            qd: vec![0.0; n],
            qdd: vec![0.0; n],
            trackers: Vec::new(),
            servos: Vec::new(),
            misses: vec![0; settings.joints.len()],
            read_at: Vec::with_capacity(settings.joints.len()),
            widened: vec![false; settings.joints.len()],
            firmware: Vec::new(),
            client,
            settings,
            torque_on: false,
            line_level: true,
            reset: None,
            release: Vec::new(),
            cycles: 0,
            unpredictable: false,
        };
        s.broadcast_torque(s.settings.safe_state.torque_control())?;
        s.toggle_watchdog()?;
        s.release = match &s.settings.release_at_position_limit {
            Some(r) => r.clone(),
            None => gravity_free(&s.model)?,
        };
        for j in s.settings.joints.clone() {
            let id = j.id;
            let (model, _) = s.patiently(|c| c.read(id, Memory::Eep, &reg::MODEL_NO1))?;
            if model != 0x01 && model != 0x02 {
                return Err(Error::ServoModel { id, model });
            }
            let (policy, _) = s.patiently(|c| c.read(id, Memory::Ram, &reg::ACK_POLICY))?;
            if policy != u16::from(s.client.config().ack_policy) {
                return Err(Error::AckPolicy {
                    id,
                    policy,
                    configured: s.client.config().ack_policy,
                });
            }
            let mut status = s.patiently(|c| c.stat(id))?;
            // a packet defect is the bus's, not the servo's: cleared; any other standing error
            // only when told
            let faults = status.error - StatusError::INVALID_PACKET;
            if !faults.is_empty() && !s.settings.clear_errors {
                return Err(Error::StandingError { id, error: faults });
            }
            if !status.error.is_empty() {
                tracing::warn!(id, error = %status.error, "clearing the servo's status error");
                status = s.clear_status_error(id)?;
            }
            let k = s.trackers.len();
            let firmware = s.keep(k, &j)?;
            s.firmware.push(firmware);
            // the supply the torque-to-PWM conversion takes, read again with each condition
            let (voltage_raw, _) = s.patiently(|c| c.read(id, Memory::Ram, &reg::VOLTAGE))?;
            let (counts, _) =
                s.patiently(|c| c.read(id, Memory::Ram, &reg::CALIBRATED_POSITION))?;
            let q = j.joint_angle(rad_from_counts(counts));
            s.read_at.push(s.client.port().now());
            let max_speed = j.joint_speed(s.settings.motor.no_load_speed).abs();
            let floor = j.joint_speed(GATE_FLOOR_COUNTS * RAD_PER_COUNT).abs();
            s.trackers.push(Tracker::new(
                q,
                s.settings.velocity_filter,
                max_speed,
                floor,
            ));
            s.servos.push(ServoReading {
                id,
                status,
                voltage_raw: voltage_raw as u8,
                ..ServoReading::default()
            });
        }
        s.safe()?;
        Ok(s)
    }

    /// A start-up transaction, retried while it gets no reply (up to [`START_ATTEMPTS`] times
    /// the client's own attempts): taking over a noisy bus must not fail on one lost reply.
    /// Between two rounds the bridge stays off the bus for the servos' Packet Garbage Check
    /// Period: a request whose size byte the bus corrupted leaves a servo awaiting bytes that
    /// never come, deaf to every request until it drops them. Each round toggles the watchdog
    /// line, as each cycle does.
    fn patiently<T>(
        &mut self,
        mut f: impl FnMut(&mut Client<P>) -> std::result::Result<T, BusError>,
    ) -> Result<T> {
        let garbage_check =
            Duration::from_secs_f64(f64::from(reg::PACKET_GARBAGE_CHECK_PERIOD.default) * TICK_S);
        let mut tries = 1;
        loop {
            // the watchdog relay sees the start-up as it sees the cycles
            self.toggle_watchdog()?;
            match f(&mut self.client) {
                Err(BusError::NoReply { .. }) if tries < START_ATTEMPTS => {
                    tries += 1;
                    self.client.settle(garbage_check)?;
                }
                r => return Ok(r?),
            }
        }
    }

    /// Set servo `j` of joint `k` to keep its envelope ([`crate::firmware`]): Min / Max
    /// Position, Max PWM and Torque Policy written into RAM, each read back.
    fn keep(&mut self, k: usize, j: &JointServo) -> Result<ServoEnvelope> {
        let e = self.envelope_of(k, j)?;
        self.write_envelope(j.id, &e)?;
        Ok(e)
    }

    /// The envelope servo `j` of joint `k` is to keep, from its Torque Policy as it reads.
    fn envelope_of(&mut self, k: usize, j: &JointServo) -> Result<ServoEnvelope> {
        let id = j.id;
        let (policy, _) = self.patiently(|c| c.read(id, Memory::Ram, &reg::TORQUE_POLICY))?;
        let joint = self.model.joints[k].clone();
        ServoEnvelope::new(
            &joint,
            j,
            &self.settings.motor,
            self.settings.servo_margin,
            policy as u8,
            self.release[k],
        )
        .map_err(|reason| Error::ServoEnvelope {
            id,
            joint: k,
            reason,
        })
    }

    /// Clear servo `id`'s status error; its status then (a standing condition sets it again).
    fn clear_status_error(&mut self, id: u8) -> Result<Status> {
        self.patiently(|c| c.write(id, Memory::Ram, &reg::STATUS_ERROR, 0))?;
        self.patiently(|c| c.stat(id))
    }

    /// Write `e` into servo `id`'s RAM, each register read back.
    fn write_envelope(&mut self, id: u8, e: &ServoEnvelope) -> Result<()> {
        for (r, value) in [
            (&reg::MIN_POSITION, e.min_position),
            (&reg::MAX_POSITION, e.max_position),
            (&reg::MAX_PWM, e.max_pwm),
            (&reg::TORQUE_POLICY, u16::from(e.torque_policy)),
        ] {
            // the write is not acknowledged: one the bus corrupted is written again
            let mut tries = 1;
            loop {
                self.client.write(id, Memory::Ram, r, value)?;
                let (read, _) = self.patiently(|c| c.read(id, Memory::Ram, r))?;
                if read == value {
                    break;
                }
                if tries == START_ATTEMPTS {
                    return Err(Error::ReadBack {
                        id,
                        register: r.name,
                        read,
                        wrote: value,
                        tries,
                    });
                }
                tries += 1;
            }
        }
        Ok(())
    }

    /// The bus's client.
    pub fn client(&self) -> &Client<P> {
        &self.client
    }

    /// How they are driven.
    pub fn settings(&self) -> &ServoSettings {
        &self.settings
    }

    /// The PWM joint `k`'s servo was last jogged with (0 when positioned): what it applies
    /// until the next cycle's jog.
    pub fn jogged_pwm(&self, k: usize) -> i16 {
        self.jogged[k]
    }

    /// Drive joint `k` in `mode` under [`Actuation::Torque`] from the next cycle on (the
    /// bring-up's identification: one joint by PWM, the others held by their servos).
    pub fn set_mode(&mut self, k: usize, mode: Mode) {
        self.settings.modes[k] = mode;
    }

    /// The same, to transact with the servos directly (a bring-up step).
    pub fn client_mut(&mut self) -> &mut Client<P> {
        &mut self.client
    }

    /// Change the watchdog line's level (`bridge.watchdog`): the relay it retriggers holds the
    /// servos' supply while the bridge cycles.
    fn toggle_watchdog(&mut self) -> Result<()> {
        let Some(line) = self.settings.watchdog else {
            return Ok(());
        };
        self.line_level = !self.line_level;
        self.client
            .port_mut()
            .set_line(line, self.line_level)
            .map_err(Error::Watchdog)
    }

    fn broadcast_torque(&mut self, value: u8) -> Result<()> {
        let r = Request::write(Memory::Ram, reg::TORQUE_CONTROL.ram.unwrap_or(52), &[value])?;
        self.client.transact(BROADCAST, &r)?;
        Ok(())
    }

    fn safe(&mut self) -> Result<()> {
        self.torque_on = false;
        self.torques_known = true;
        let motor = self.settings.motor;
        for ((a, j), t) in self
            .applied
            .iter_mut()
            .zip(&self.settings.joints)
            .zip(&self.trackers)
        {
            *a = match self.settings.safe_state {
                SafeState::Brake => j.joint_torque(motor.brake_torque(j.servo_speed(t.qd))),
                SafeState::Free => 0.0,
            };
        }
        self.broadcast_torque(self.settings.safe_state.torque_control())
    }

    /// The joint accelerations the applied torques give at the tracked state; none (zero)
    /// where the forward dynamics has no finite answer there: the prediction is an aid to the
    /// tracker, and a reading it cannot use must not end the bridge.
    fn predicted_acceleration(&mut self) {
        if !self.torques_known {
            self.qdd.fill(0.0);
            return;
        }
        for ((q, qd), t) in self.q.iter_mut().zip(&mut self.qd).zip(&self.trackers) {
            (*q, *qd) = (t.q, t.qd);
        }
        let (q, qd) = (&self.q, &self.qd);
        match forward_dynamics(&self.model, &mut self.data, q, qd, &self.applied, None) {
            Ok(qdd) if qdd.iter().all(|a| a.is_finite()) => {
                self.qdd.copy_from_slice(qdd.as_slice());
                self.unpredictable = false;
            }
            other => {
                if !self.unpredictable {
                    tracing::warn!(
                        ?q,
                        ?qd,
                        "no acceleration at the tracked state ({:?}): tracking without it",
                        other.err()
                    );
                }
                self.unpredictable = true;
                self.qdd.fill(0.0);
            }
        }
    }

    /// `dt`: the cycle's period [s]; a reading that comes more than `lost_after` periods after
    /// the last one believed resumes the tracker there ([`Tracker::resume`]).
    ///
    /// Where the tracker is to start again from a reading (a resume, or a restart after
    /// `lost_after` refuted readings) the read spans the servo's Differential Position as well
    /// (RAM 58..=63 in one read, 4 bytes more): the velocity it starts with is then the servo's
    /// own, not the mean over the gap (a joint braked at the end of the gap would otherwise be
    /// taken to move on) or zero. A velocity reading beyond what the drive can turn refutes the
    /// whole frame. Steady cycles read Calibrated Position alone: the tracker's velocity is
    /// finer there than the register's 0.51 rad/s per count.
    fn read_states(&mut self, dt: f64) -> Result<Option<Fault>> {
        let gap = f64::from(self.settings.lost_after) * dt;
        self.predicted_acceleration();
        let mut fault = None;
        for k in 0..self.settings.joints.len() {
            let j = self.settings.joints[k];
            let before = self.client.stats().frame_errors;
            let starting_again = self.client.port().now() - self.read_at[k] > gap
                || self.misses[k] + 1 >= self.settings.lost_after;
            let last = match starting_again {
                true => &reg::DIFFERENTIAL_POSITION,
                false => &reg::CALIBRATED_POSITION,
            };
            // one attempt: a lost reading is made up by the tracker's prediction
            let read = self.client.without_retries(|c| {
                c.read_span(j.id, Memory::Ram, &reg::CALIBRATED_POSITION, last)
            });
            self.servos[k].frame_errors += (self.client.stats().frame_errors - before) as u32;
            let read = read.and_then(|(reply, status)| {
                let value = |r: &reg::Register| register_value(&reply, j.id, Memory::Ram, r);
                let counts = value(&reg::CALIBRATED_POSITION)?;
                let velocity = match starting_again {
                    true => Some(value(&reg::DIFFERENTIAL_POSITION)? as i16),
                    false => None,
                };
                Ok((counts, velocity, status))
            });
            match read {
                Ok((counts, velocity, status)) => {
                    let z = j.joint_angle(rad_from_counts(counts & 0x03FF));
                    let v = velocity.map(|d| j.joint_speed(rad_per_s_from_differential(d)));
                    let at = self.client.port().now();
                    let since = at - self.read_at[k];
                    let plausible = v.is_none_or(|v| self.trackers[k].believable_speed(v));
                    let believed = plausible
                        && match since > gap {
                            true => self.trackers[k].resume(z, since, v),
                            false => self.trackers[k].update(Some(z), since, self.qdd[k]),
                        };
                    if believed {
                        self.misses[k] = 0;
                        self.read_at[k] = at;
                    } else {
                        // a corrupted frame the checksum passed: counted with the frame
                        // errors, made up like a lost reading; readings that keep disagreeing
                        // are believed in the end (the servo counts as lost meanwhile)
                        tracing::debug!(
                            id = j.id,
                            reading = z,
                            velocity = v,
                            believed = self.trackers[k].q,
                            after_s = since,
                            "position reading refuted"
                        );
                        self.servos[k].frame_errors += 1;
                        self.misses[k] += 1;
                        if self.misses[k] >= self.settings.lost_after && plausible {
                            self.trackers[k].restart(z, v);
                            self.read_at[k] = at;
                        }
                    }
                    self.servos[k].status = status;
                    let released = status.error.bits() & self.firmware[k].torque_policy;
                    if released != 0 && fault.is_none() {
                        fault = Some(Fault::Released {
                            id: j.id,
                            error: StatusError::from_bits_truncate(released),
                        });
                    }
                }
                Err(BusError::NoReply { .. }) => {
                    self.misses[k] += 1;
                    self.servos[k].failures += 1;
                }
                Err(e) => return Err(e.into()),
            }
            if self.misses[k] >= self.settings.lost_after && fault.is_none() {
                fault = Some(Fault::Lost {
                    id: j.id,
                    misses: self.misses[k],
                });
            }
        }
        Ok(fault)
    }

    /// Read the condition of the next servo in turn: which one, if it answered.
    fn read_condition(&mut self) -> Result<Option<usize>> {
        let n = self.settings.joints.len();
        let k = (self.cycles / u64::from(self.settings.status_every.max(1))) as usize % n;
        let id = self.settings.joints[k].id;
        // Torque Control, LED Control, Voltage, Temperature: RAM 52..=55 in one read
        let request = Request::Read {
            memory: Memory::Ram,
            addr: reg::TORQUE_CONTROL.ram.unwrap_or(52),
            len: CONDITION_LEN,
        };
        match self.client.without_retries(|c| c.transact(id, &request)) {
            Ok(Some(ack)) => {
                self.servos[k].status = ack.status;
                let Some([tc, _led, v, t]) = ack.read.as_ref().map(|r| r.bytes.as_slice()) else {
                    return Ok(None);
                };
                self.servos[k].torque_control = Some(*tc);
                self.servos[k].torque_on = *tc == reg::torque::ON;
                // torque on is one broadcast, unacknowledged: one the bus corrupted left this
                // servo braked under its commands, so it is sent again (unless the servo's own
                // torque policy released it: a fault, handled as one)
                let released = ack.status.error.bits() & self.firmware[k].torque_policy != 0;
                if self.torque_on && *tc != reg::torque::ON && !released {
                    // or its supply was cut and came back: its RAM is the factory's again,
                    // and torque on would drive it without the envelope it was set to keep
                    if self.reset.is_none() && self.lost_its_envelope(k)? {
                        tracing::error!(id, "the servo no longer keeps its envelope: it was reset");
                        self.reset = Some(id);
                    }
                    tracing::warn!(
                        id,
                        "the servo reads Torque Control {tc:#04x} while commanded on: torque on again"
                    );
                    self.torque_on = false;
                }
                self.servos[k].voltage_raw = *v;
                self.servos[k].temperature_raw = *t;
                Ok(Some(k))
            }
            Ok(None) => Ok(None),
            Err(BusError::NoReply { .. }) => {
                self.servos[k].failures += 1;
                Ok(None)
            }
            Err(e) => Err(e.into()),
        }
    }

    /// Whether servo `k` reads anything but what [`Servos::keep`] set it to keep (one read of
    /// RAM 3..=23, Torque Policy to Max Position; no reply: not known, `false`).
    fn lost_its_envelope(&mut self, k: usize) -> Result<bool> {
        let id = self.settings.joints[k].id;
        let read = self.client.without_retries(|c| {
            c.read_span(id, Memory::Ram, &reg::TORQUE_POLICY, &reg::MAX_POSITION)
        });
        let reply = match read {
            Ok((reply, _)) => reply,
            Err(BusError::NoReply { .. } | BusError::NotAnswered { .. }) => return Ok(false),
            Err(e) => return Err(e.into()),
        };
        let at = |r: &reg::Register| reply.value(Memory::Ram, r);
        let e = &self.firmware[k];
        Ok([
            (&reg::TORQUE_POLICY, u16::from(e.torque_policy)),
            (&reg::MAX_PWM, e.max_pwm),
            (&reg::MIN_POSITION, e.min_position),
            (&reg::MAX_POSITION, e.max_position),
        ]
        .iter()
        .any(|(r, v)| at(r).is_some_and(|x| x != *v)))
    }

    /// Position mode: linear playtime profiles (Acceleration Ratio 0) and, unless told not to
    /// ([`ServoSettings::position_feedforward`]), the servos' velocity feedforward (Position
    /// Feedforward 1st Gain, RAM) set from the motor model, so that a profile moving at `v`
    /// counts per tick gets the duty the back-EMF of that speed takes (`PWM = FF1 v / scale`,
    /// [`ServoSettings::position_gain_scale`]). For the servos of the joints `target` positions.
    fn position_feedforward(&mut self, target: Target) -> Result<()> {
        let speed_per_count_tick = tellegen_herkulex::units::RAD_PER_COUNT / TICK_S;
        let ff1 = (self.settings.position_gain_scale
            * f64::from(tellegen_herkulex::units::MAX_PWM)
            * speed_per_count_tick
            / self.settings.motor.no_load_speed)
            .round()
            .min(f64::from(u16::MAX)) as u16;
        for (k, j) in self.settings.joints.clone().into_iter().enumerate() {
            if !self.positions(target, k) {
                continue;
            }
            if self.settings.position_feedforward {
                self.client
                    .write(j.id, Memory::Ram, &reg::POSITION_FF1, ff1)?;
            }
            // streamed goals: a linear profile per goal (a ramp restarted every cycle would
            // never reach the setpoint's speed)
            self.client
                .write(j.id, Memory::Ram, &reg::ACCELERATION_RATIO, 0)?;
        }
        Ok(())
    }

    /// Whether `target` drives joint `k` to a position (else by PWM).
    fn positions(&self, target: Target, k: usize) -> bool {
        match target {
            Target::Torque { .. } => self.settings.modes[k] == Mode::Position,
            Target::Position { .. } => true,
        }
    }

    /// One S_JOG for all servos: PWM for torques, goal positions reached in `dt` for the joints
    /// in position mode.
    fn jog(&mut self, target: Target, dt: f64) -> Result<()> {
        if !self.torque_on {
            self.position_feedforward(target)?;
            self.broadcast_torque(reg::torque::ON)?;
            self.torque_on = true;
        }
        self.torques_known = matches!(target, Target::Torque { .. });
        let mut jogs = Jogs::new();
        let mut playtime = 0;
        for (k, j) in self.settings.joints.iter().enumerate() {
            let (q, qd) = match target {
                Target::Torque { q, qd, .. } | Target::Position { q, qd } => (q, qd),
            };
            let jog = match target {
                Target::Torque { tau, .. } if !self.positions(target, k) => {
                    let omega = j.servo_speed(self.trackers[k].qd);
                    let motor = self.settings.motor;
                    let max_pwm = self.firmware[k].max_pwm;
                    let volts = self.servos[k].supply_volts(motor.nominal_voltage);
                    let pwm = motor.pwm_for(j.servo_torque(tau[k]), omega, max_pwm, volts);
                    let applied = motor.torque_at(duty_from_pwm(pwm), omega, volts);
                    self.applied[k] = j.joint_torque(applied);
                    self.jogged[k] = pwm;
                    Jog::pwm(j.id, pwm, Set::BLUE)?
                }
                _ => {
                    // the servo's own controller acts: its torque is not known here, beyond
                    // what the torque process expects it to take
                    if let Target::Torque { tau, .. } = target {
                        self.applied[k] = tau[k];
                    }
                    self.jogged[k] = 0;
                    playtime = ((dt / TICK_S).round() as u8).max(1);
                    let (Some(q), Some(qd)) = (q.get(k), qd.get(k)) else {
                        return Err(Error::NoSetpoint { id: j.id, joint: k });
                    };
                    // the goal where the setpoint will be when the playtime ends, so that the
                    // servo's profile moves at the setpoint's speed
                    let ahead = q + qd * f64::from(playtime) * TICK_S;
                    Jog::position(j.id, counts_from_rad(j.servo_angle(ahead))?, Set::GREEN)?
                }
            };
            jogs.try_push(jog).map_err(|_| Error::JogFull {
                servos: self.settings.joints.len(),
            })?;
        }
        self.client
            .transact(BROADCAST, &Request::SJog { playtime, jogs })?;
        Ok(())
    }
}

#[derive(Debug, Clone, Copy)]
enum Target<'a> {
    Torque {
        tau: &'a [f64],
        q: &'a [f64],
        qd: &'a [f64],
    },
    Position {
        q: &'a [f64],
        qd: &'a [f64],
    },
}

impl<P: Port> Actuators for Servos<P> {
    fn cycle(&mut self, actuation: Actuation, dt: f64, reading: &mut Reading) -> Result<()> {
        // the safe state first: its write does not wait behind the reads
        if actuation == Actuation::Safe {
            self.safe()?;
        }
        self.toggle_watchdog()?;
        let fault = self.read_states(dt)?;
        reading.condition_read = None;
        if self
            .cycles
            .is_multiple_of(u64::from(self.settings.status_every.max(1)))
        {
            reading.condition_read = self.read_condition()?;
        }
        self.cycles += 1;
        let fault = fault.or(self.reset.map(|id| Fault::Reset { id }));
        match (&fault, actuation) {
            (Some(_), _) => self.safe()?,
            (None, Actuation::Safe) => {}
            (None, Actuation::Torque { tau, q, qd }) => {
                self.jog(Target::Torque { tau, q, qd }, dt)?
            }
            (None, Actuation::Position { q, qd }) => self.jog(Target::Position { q, qd }, dt)?,
        }
        reading.set_state(
            self.trackers.iter().map(|t| t.q),
            self.trackers.iter().map(|t| t.qd),
            self.misses.iter().map(|m| *m > 0),
        );
        reading.servos.clear();
        reading.servos.extend_from_slice(&self.servos);
        reading.fault = fault;
        Ok(())
    }

    fn servos(&self) -> usize {
        self.servos.len()
    }

    /// Every servo set to keep its envelope again (a reset one too: the fault ends) and its
    /// status error cleared; the servo of a joint `outside` its limits gets the factory position
    /// range and [`RECOVERY_DUTY`] of its Max PWM instead, so that it can be driven back.
    fn recover(&mut self, outside: &[bool]) -> Result<String> {
        self.safe()?;
        let mut report = Vec::new();
        for (k, j) in self.settings.joints.clone().iter().enumerate() {
            let mut e = self.envelope_of(k, j)?;
            self.widened[k] = outside.get(k).copied().unwrap_or(false);
            if self.widened[k] {
                (e.min_position, e.max_position) = crate::firmware::FACTORY_RANGE;
                e.max_pwm = ((f64::from(e.max_pwm) * RECOVERY_DUTY).ceil() as u16).max(1);
                report.push(format!(
                    "servo {}: position limits {}..={} and Max PWM {} until joint {k} is back inside",
                    j.id, e.min_position, e.max_position, e.max_pwm
                ));
            }
            self.write_envelope(j.id, &e)?;
            self.firmware[k] = e;
            let id = j.id;
            let before = self.patiently(|c| c.stat(id))?;
            let after = self.clear_status_error(id)?;
            self.servos[k].status = after;
            self.misses[k] = 0;
            if !before.error.is_empty() {
                report.push(format!(
                    "servo {id}: status error {} cleared{}",
                    before.error,
                    match after.error.is_empty() {
                        true => String::new(),
                        false => format!(", {} again at once", after.error),
                    }
                ));
            }
        }
        self.reset = None;
        if report.is_empty() {
            report.push("nothing to clear".into());
        }
        Ok(report.join("; "))
    }

    fn restore(&mut self) -> Result<()> {
        self.safe()?;
        for (k, j) in self.settings.joints.clone().iter().enumerate() {
            if std::mem::take(&mut self.widened[k]) {
                self.firmware[k] = self.keep(k, j)?;
            }
        }
        Ok(())
    }
}

/// The share of its Max PWM a servo driving a joint back inside its limits gets
/// ([`Actuators::recover`]).
pub const RECOVERY_DUTY: f64 = 0.25;

impl<P: Port> Drop for Servos<P> {
    /// Leaving the bus leaves the servos in the safe state.
    fn drop(&mut self) {
        if let Err(e) = self.safe() {
            tracing::error!("could not put the servos in the safe state on exit: {e}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The DRS-0101 at the joint: its no-load speed, and the gate's floor.
    fn tracker(q: f64) -> Tracker {
        let max_speed = Motor::DRS_0101.no_load_speed;
        Tracker::new(q, 0.5, max_speed, GATE_FLOOR_COUNTS * RAD_PER_COUNT)
    }

    #[test]
    fn the_tracker_follows_any_motion_the_drive_makes_and_refutes_a_jump_it_cannot() {
        let (dt, v) = (0.002, Motor::DRS_0101.no_load_speed);
        // full speed one way, then at once the other: every reading is believed
        let mut t = tracker(0.0);
        let mut q = 0.0;
        for k in 0..400 {
            q += if k < 200 { v * dt } else { -v * dt };
            let z = (q / RAD_PER_COUNT).round() * RAD_PER_COUNT;
            assert!(
                t.update(Some(z), dt, 0.0),
                "reading {k} at {z} refuted: {t:?}"
            );
        }
        assert!((t.q - q).abs() < 0.05, "{t:?} at {q}");
        // at rest, a reading jumped by 256 counts (bit 0 of the high byte, which the checksum
        // skips) is refuted and leaves the state as it was, whatever the model's acceleration
        // says; the next good one is believed
        let mut t = tracker(0.3);
        for _ in 0..50 {
            assert!(t.update(Some(0.3), dt, 0.0));
        }
        let before = t;
        assert!(!t.update(Some(0.3 + 256.0 * RAD_PER_COUNT), dt, 50.0));
        assert_eq!(t, before);
        assert!(t.update(Some(0.3), 2.0 * dt, 0.0));
        assert!((t.q - 0.3).abs() < 1e-9, "{t:?}");
        // a reading that far off is believed once enough time has passed for the drive to get
        // there (a servo not read for a while)
        assert!(t.update(Some(0.3 + 256.0 * RAD_PER_COUNT), 0.3, 0.0));
        // a non-finite reading never is believed
        assert!(!t.update(Some(f64::NAN), dt, 0.0));
        // after a gap, resumed at the reading, moving at the mean speed over it; a jump the
        // drive cannot make in the gap is refuted as ever
        let mut t = tracker(0.0);
        assert!(!t.resume(5.0, 0.1, None));
        assert!(t.resume(-0.3, 0.1, None));
        assert_eq!(t.q, -0.3);
        assert!((t.qd + 3.0).abs() < 1e-12, "{t:?}");
        // with the servo's velocity reading, moving at that (braked at the end of the gap: at
        // rest), and the same on a restart
        assert!(t.resume(-0.5, 0.1, Some(0.0)));
        assert_eq!((t.q, t.qd), (-0.5, 0.0));
        t.restart(0.2, Some(1.5));
        assert_eq!((t.q, t.qd), (0.2, 1.5));
        t.restart(0.1, None);
        assert_eq!((t.q, t.qd), (0.1, 0.0));
        // a velocity reading beyond the drive's reach (the high byte's bit 0 flipped: 256
        // counts per tick) is not believable; the drive's own top speed is
        let top = t.max_speed;
        assert!(t.believable_speed(-top));
        assert!(!t.believable_speed(rad_per_s_from_differential(256)));
        assert!(!t.believable_speed(f64::NAN));
    }
}
