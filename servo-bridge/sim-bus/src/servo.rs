//! One emulated DRS-0101: its EEP and RAM, what it does with each request, and what its drive
//! does each physics step.
//!
//! Semantics (PROTOCOL.md): EEP is copied into RAM at reboot, so EEP writes act after REBOOT; the
//! ACK policy (RAM 1) decides which requests are answered; a status error masked by the Torque
//! Policy (RAM 3) releases torque until the host clears the error (writes 0 to RAM 48) and turns
//! torque on again; one masked by the Alarm LED Policy (RAM 2) lights the red LED; positions
//! outside Min/Max Position set the position error and goals are clamped into them. Writes to
//! read-only or unassigned bytes and reads beyond a memory are refused with "register range
//! exceeded" + "invalid packet".
//!
//! The position controller is not documented by the manual; modelled as
//! `PWM = (Kp e + Kd e' + FF1 v_d) / 16` with `e` the trajectory error in counts, `e'` its rate in
//! counts per tick and `v_d` the trajectory speed in counts per tick, the dead zone applied to `e`,
//! the result limited by Max PWM and raised to Min PWM (the step response with the default gains
//! is measured in `tests/bus.rs`). The playtime profile is trapezoidal: accelerate over the
//! Acceleration Ratio (%) of the playtime, at most Max Acceleration Time.

use tellegen_herkulex::registers::{self as reg, Access, EEP_TO_RAM, Memory, Register, torque};
use tellegen_herkulex::units::{MAX_COUNTS, RAD_PER_COUNT, TICK_S, differential_from_rad_per_s};
use tellegen_herkulex::{
    Ack, Goal, Jog, ReadReply, RegisterBytes, Request, Set, Status, StatusDetail, StatusError,
};

use tellegen_drive::Motor;

/// Divisor of the simulated position controller's gains (see the module docs): this model's
/// guess at the firmware, which the manual does not give. The bridge has its own setting for it
/// (`bridge.position_gain_scale`), to calibrate on a real servo.
pub const GAIN_SCALE: f64 = 16.0;

/// A fault the simulator can force on a servo, as if the condition were physically present.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Fault {
    /// An overload (status error Overload).
    Overload,
    /// The temperature above its limit (status error Temperature).
    Overheat,
    /// The supply voltage below its limit (status error Input Voltage).
    Voltage,
    /// A fault of the drive's electronics (status error Driver Fault).
    DriverFault,
    /// The drive sticks at full duty forward while torque is on, whatever it is commanded, and
    /// reports nothing: a runaway only the measured motion shows. Torque Control still works
    /// (brake and free stop it), and so do the position limits (Min / Max Position).
    Runaway,
}

impl Fault {
    /// The status error it raises (none for a runaway).
    fn error(self) -> StatusError {
        match self {
            Fault::Overload => StatusError::OVERLOAD,
            Fault::Overheat => StatusError::TEMPERATURE,
            Fault::Voltage => StatusError::INPUT_VOLTAGE,
            Fault::DriverFault => StatusError::DRIVER_FAULT,
            Fault::Runaway => StatusError::empty(),
        }
    }
}

impl std::str::FromStr for Fault {
    type Err = String;
    fn from_str(s: &str) -> Result<Fault, String> {
        match s {
            "overload" => Ok(Fault::Overload),
            "overheat" => Ok(Fault::Overheat),
            "voltage" => Ok(Fault::Voltage),
            "driver" => Ok(Fault::DriverFault),
            "runaway" => Ok(Fault::Runaway),
            _ => Err(format!(
                "unknown fault {s:?} (overload, overheat, voltage, driver, runaway)"
            )),
        }
    }
}

/// A position-mode move: from `from` to `to` counts over `duration` seconds from `start`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Profile {
    start: f64,
    duration: f64,
    from: f64,
    to: f64,
    /// Fraction of the duration spent accelerating (and decelerating), 0..=0.5.
    ramp: f64,
}

impl Profile {
    fn hold(at: f64) -> Profile {
        Profile {
            start: 0.0,
            duration: 0.0,
            from: at,
            to: at,
            ramp: 0.0,
        }
    }

    /// Desired position [counts] and speed [counts/s] at time `t`.
    fn at(&self, t: f64) -> (f64, f64) {
        if self.duration <= 0.0 || t >= self.start + self.duration {
            return (self.to, 0.0);
        }
        let tau = ((t - self.start) / self.duration).max(0.0);
        let r = self.ramp;
        let (s, ds) = if r <= 0.0 {
            (tau, 1.0)
        } else {
            let v = 1.0 / (1.0 - r);
            if tau < r {
                (0.5 * v / r * tau * tau, v / r * tau)
            } else if tau <= 1.0 - r {
                (0.5 * v * r + v * (tau - r), v)
            } else {
                let u = 1.0 - tau;
                (1.0 - 0.5 * v / r * u * u, v / r * u)
            }
        };
        let d = self.to - self.from;
        (self.from + d * s, d * ds / self.duration)
    }
}

/// What the servo's drive does to its shaft this step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Drive {
    /// Windings open: no torque.
    Free,
    /// Windings shorted.
    Brake,
    /// Duty -1..=1.
    Duty(f64),
}

impl Drive {
    /// Output torque of `motor` at shaft speed `omega`, supplied at `volts` [N m].
    pub fn torque(self, motor: &Motor, omega: f64, volts: f64) -> f64 {
        match self {
            Drive::Free => 0.0,
            Drive::Brake => motor.brake_torque(omega),
            Drive::Duty(u) => motor.torque_at(u, omega, volts),
        }
    }
}

/// One emulated servo.
#[derive(Debug, Clone)]
pub struct SimServo {
    eep: [u8; reg::EEP_SIZE],
    ram: [u8; reg::RAM_SIZE],
    profile: Profile,
    /// Continuous-rotation duty command [PWM].
    pwm_goal: i16,
    /// Conditions forced by the simulator.
    faults: StatusError,
    /// The drive is stuck at full duty ([`Fault::Runaway`]).
    runaway: bool,
    /// Seconds the PWM has stayed beyond the overload threshold.
    overload_s: f64,
    /// Supply voltage [raw] and temperature [raw] the sensors read; the supply without a
    /// voltage fault.
    supply_raw: u8,
    temperature_raw: u8,
    supply_normal: u8,
    /// The baud rate its UART runs at [baud]: its EEP Baud Rate as it was at its last reboot.
    baud: u32,
}

/// Supply voltage of a simulated servo unless the bus says otherwise (`supply_v=`): 7.4 V.
pub const SUPPLY_RAW: u8 = 100;
/// Temperature reading of a cool servo [raw; the conversion to deg C is not documented].
pub const AMBIENT_TEMPERATURE_RAW: u8 = 80;

impl SimServo {
    /// A servo with factory defaults and id `id`, powered up at rest at shaft angle `theta` \[rad\].
    pub fn new(id: u8, theta: f64) -> SimServo {
        let mut eep = [0u8; reg::EEP_SIZE];
        for r in reg::ALL {
            if let Some(a) = r.eep {
                put(&mut eep, a, r.size, r.default);
            }
        }
        eep[usize::from(reg::ID.eep.unwrap_or(6))] = id;
        let mut s = SimServo {
            eep,
            ram: [0u8; reg::RAM_SIZE],
            profile: Profile::hold(0.0),
            pwm_goal: 0,
            faults: StatusError::empty(),
            runaway: false,
            overload_s: 0.0,
            supply_raw: SUPPLY_RAW,
            temperature_raw: AMBIENT_TEMPERATURE_RAW,
            supply_normal: SUPPLY_RAW,
            baud: 0,
        };
        s.reboot(theta);
        s
    }

    /// Set to `baud` in EEP, as if at the factory, and rebooted at shaft angle `theta`.
    pub fn with_baud(mut self, baud: u32, theta: f64) -> SimServo {
        if let Some(code) = tellegen_herkulex::units::code_from_baud(baud) {
            put(
                &mut self.eep,
                reg::BAUD_RATE.eep.unwrap_or(4),
                reg::BAUD_RATE.size,
                u16::from(code),
            );
        }
        self.reboot(theta);
        self
    }

    /// The baud rate its UART runs at: its EEP Baud Rate at its last reboot (a write to the
    /// register takes effect at the next).
    pub fn baud(&self) -> u32 {
        self.baud
    }

    /// The id it answers to (RAM 0).
    /// Its supply \[V\] (what its Voltage register reads).
    pub fn supply_volts(&self) -> f64 {
        f64::from(self.supply_raw) * tellegen_herkulex::units::VOLTS_PER_COUNT
    }

    /// Supply it at `volts` (within its register's 0..=255 counts).
    pub fn set_supply(&mut self, volts: f64) {
        self.supply_raw = (volts / tellegen_herkulex::units::VOLTS_PER_COUNT)
            .round()
            .clamp(0.0, 255.0) as u8;
        self.supply_normal = self.supply_raw;
    }

    /// Its id (RAM register ID).
    pub fn id(&self) -> u8 {
        self.ram_value(&reg::ID) as u8
    }

    /// A RAM register's present value.
    pub fn ram_value(&self, r: &Register) -> u16 {
        r.ram.map_or(0, |a| get(&self.ram, a, r.size))
    }

    /// An EEP register's stored value.
    pub fn eep_value(&self, r: &Register) -> u16 {
        r.eep.map_or(0, |a| get(&self.eep, a, r.size))
    }

    /// Its status (error and detail), as a STAT request would read it.
    pub fn status(&self) -> Status {
        Status::from_bytes(
            self.ram_value(&reg::STATUS_ERROR) as u8,
            self.ram_value(&reg::STATUS_DETAIL) as u8,
        )
    }

    /// Force a fault condition (it persists until [`SimServo::clear_fault`]).
    pub fn inject(&mut self, fault: Fault) {
        self.faults |= fault.error();
        self.runaway |= fault == Fault::Runaway;
        if fault == Fault::Overheat {
            self.temperature_raw = self.eep_value(&reg::MAX_TEMPERATURE).saturating_add(5) as u8;
        }
        if fault == Fault::Voltage {
            self.supply_raw = (self.eep_value(&reg::MIN_VOLTAGE) as u8).saturating_sub(5);
        }
    }

    /// Take a forced fault away (the condition ends; see [`SimServo::inject`]).
    pub fn clear_fault(&mut self, fault: Fault) {
        self.faults.remove(fault.error());
        if fault == Fault::Runaway {
            self.runaway = false;
        }
        match fault {
            Fault::Overheat => self.temperature_raw = AMBIENT_TEMPERATURE_RAW,
            Fault::Voltage => self.supply_raw = self.supply_normal,
            _ => {}
        }
    }

    pub(crate) fn reboot(&mut self, theta: f64) {
        let code = self.eep[usize::from(reg::BAUD_RATE.eep.unwrap_or(4))];
        self.baud = tellegen_herkulex::units::baud_from_code(code);
        self.ram = [0u8; reg::RAM_SIZE];
        let n = usize::from(reg::CALIBRATION_DIFFERENCE.eep.unwrap_or(53)) + 1;
        let off = usize::from(EEP_TO_RAM);
        self.ram[..n - off].copy_from_slice(&self.eep[off..n]);
        self.pwm_goal = 0;
        self.overload_s = 0.0;
        let counts = counts_of(theta);
        self.profile = Profile::hold(counts);
        self.set(&reg::TORQUE_CONTROL, u16::from(torque::FREE));
        self.sense(theta, 0.0, 0, counts, 0.0);
    }

    fn set(&mut self, r: &Register, v: u16) {
        if let Some(a) = r.ram {
            put(&mut self.ram, a, r.size, v);
        }
    }

    fn flag(&mut self, error: StatusError, detail: StatusDetail) {
        let s = self.status();
        self.set(&reg::STATUS_ERROR, u16::from((s.error | error).bits()));
        self.set(&reg::STATUS_DETAIL, u16::from((s.detail | detail).bits()));
    }

    /// A defect on the wire addressed to this servo (or seen by all: garbage).
    pub fn bus_error(&mut self, detail: StatusDetail) {
        self.flag(StatusError::INVALID_PACKET, detail);
    }

    /// Handle a request addressed to `pid` (this servo's id or broadcast) at time `now`, the
    /// shaft at `theta` \[rad\]; the ACK to send, if the ACK policy asks for one.
    pub fn handle(&mut self, pid: u8, request: &Request, now: f64, theta: f64) -> Option<Ack> {
        let mut read = None;
        let me = self.id();
        match request {
            Request::Read { memory, addr, len } => {
                let m = self.memory(*memory);
                let (a, n) = (usize::from(*addr), usize::from(*len));
                // a memory is smaller than one packet's registers: what is in range fits
                let bytes = m
                    .get(a..a + n)
                    .and_then(|b| RegisterBytes::try_from(b).ok());
                if bytes.is_none() {
                    self.flag(StatusError::INVALID_PACKET, StatusDetail::REGISTER_RANGE);
                }
                read = Some(ReadReply {
                    addr: *addr,
                    bytes: bytes.unwrap_or_default(),
                });
            }
            Request::Write {
                memory,
                addr,
                bytes,
            } => self.write(*memory, *addr, bytes),
            Request::IJog(jogs) => {
                for j in jogs.iter().filter(|j| j.jog.id == me) {
                    self.jog(&j.jog, j.playtime, now, theta);
                }
            }
            Request::SJog { playtime, jogs } => {
                for j in jogs.iter().filter(|j| j.id == me) {
                    self.jog(j, *playtime, now, theta);
                }
            }
            Request::Stat => {}
            Request::Rollback { keep_id, keep_baud } => {
                let (id, baud) = (self.eep_value(&reg::ID), self.eep_value(&reg::BAUD_RATE));
                *self = SimServo::new(if *keep_id { id as u8 } else { 0xFD }, theta);
                if *keep_baud {
                    put(&mut self.eep, reg::BAUD_RATE.eep.unwrap_or(4), 1, baud);
                }
            }
            Request::Reboot => self.reboot(theta),
        }
        let policy = self.ram_value(&reg::ACK_POLICY) as u8;
        request.answered(pid, policy).then(|| Ack {
            id: self.id(),
            command: request.command(),
            read,
            status: self.status(),
        })
    }

    fn memory(&self, memory: Memory) -> &[u8] {
        match memory {
            Memory::Eep => &self.eep,
            Memory::Ram => &self.ram,
        }
    }

    fn write(&mut self, memory: Memory, addr: u8, bytes: &[u8]) {
        let writable = (0..bytes.len()).all(|k| {
            u8::try_from(usize::from(addr) + k)
                .ok()
                .and_then(|a| reg::covering(memory, a))
                .is_some_and(|r| r.access(memory) == Access::ReadWrite)
        });
        if !writable || bytes.is_empty() {
            self.flag(StatusError::INVALID_PACKET, StatusDetail::REGISTER_RANGE);
            return;
        }
        let a = usize::from(addr);
        match memory {
            Memory::Eep => self.eep[a..a + bytes.len()].copy_from_slice(bytes),
            Memory::Ram => {
                self.ram[a..a + bytes.len()].copy_from_slice(bytes);
                // clearing the status error clears the packet-defect details with it
                if self.status().error.is_empty() {
                    let d = self.status().detail
                        - (StatusDetail::CHECKSUM_ERROR
                            | StatusDetail::UNKNOWN_COMMAND
                            | StatusDetail::REGISTER_RANGE
                            | StatusDetail::GARBAGE);
                    self.set(&reg::STATUS_DETAIL, u16::from(d.bits()));
                }
                // torque cannot come on while a torque-policy error stands
                let blocked =
                    self.status().error.bits() & self.ram_value(&reg::TORQUE_POLICY) as u8;
                if blocked != 0 && self.ram_value(&reg::TORQUE_CONTROL) as u8 != torque::FREE {
                    self.set(&reg::TORQUE_CONTROL, u16::from(torque::FREE));
                }
            }
        }
    }

    fn jog(&mut self, jog: &Jog, playtime: u8, now: f64, theta: f64) {
        if jog.set.contains(Set::INVALID) {
            return;
        }
        let led = self.ram_value(&reg::LED_CONTROL) as u8 & 0x04;
        self.set(&reg::LED_CONTROL, u16::from(jog.set.led_control() | led));
        let counts = counts_of(theta);
        if jog.set.contains(Set::STOP) {
            self.pwm_goal = 0;
            self.profile = Profile::hold(counts);
            return;
        }
        match jog.goal() {
            Goal::Position(goal) => {
                self.set(&reg::CURRENT_CONTROL_MODE, 0);
                let (lo, hi) = (
                    self.ram_value(&reg::MIN_POSITION),
                    self.ram_value(&reg::MAX_POSITION),
                );
                if goal < lo || goal > hi {
                    self.flag(StatusError::POSITION_LIMIT, StatusDetail::empty());
                }
                let goal = f64::from(goal.clamp(lo, hi.max(lo)));
                let duration = f64::from(playtime) * TICK_S;
                let ramp_cap = if duration > 0.0 {
                    f64::from(self.ram_value(&reg::MAX_ACCELERATION_TIME)) * TICK_S / duration
                } else {
                    0.0
                };
                let ratio = f64::from(self.ram_value(&reg::ACCELERATION_RATIO).min(50)) / 100.0;
                // a new goal starts from where the trajectory is now, not from the shaft
                let (from, _) = self.profile.at(now);
                self.profile = Profile {
                    start: now,
                    duration,
                    from,
                    to: goal,
                    ramp: ratio.min(ramp_cap),
                };
            }
            Goal::Pwm(pwm) => {
                self.set(&reg::CURRENT_CONTROL_MODE, 1);
                self.pwm_goal = pwm;
                self.profile = Profile::hold(counts);
            }
        }
    }

    /// One physics step of `dt` at time `now`, shaft at `theta` \[rad\] turning at `omega`
    /// [rad/s]: the conditions are checked, the controller runs and the registers are updated.
    /// Returns what the drive applies over the step.
    pub fn step(&mut self, now: f64, dt: f64, theta: f64, omega: f64) -> Drive {
        let counts = counts_of(theta);
        let quantised = counts.round().clamp(0.0, f64::from(MAX_COUNTS));
        // conditions
        let mut error = self.faults;
        let (lo, hi) = (
            f64::from(self.ram_value(&reg::MIN_POSITION)),
            f64::from(self.ram_value(&reg::MAX_POSITION)),
        );
        if quantised < lo || quantised > hi {
            error |= StatusError::POSITION_LIMIT;
        }
        let v = self.supply_raw;
        if v < self.ram_value(&reg::MIN_VOLTAGE) as u8
            || v > self.ram_value(&reg::MAX_VOLTAGE) as u8
        {
            error |= StatusError::INPUT_VOLTAGE;
        }
        if self.temperature_raw > self.ram_value(&reg::MAX_TEMPERATURE) as u8 {
            error |= StatusError::TEMPERATURE;
        }
        let pwm_now = self.ram_value(&reg::PWM) as i16;
        if pwm_now.unsigned_abs() >= self.ram_value(&reg::OVERLOAD_PWM_THRESHOLD) {
            self.overload_s += dt;
        } else {
            self.overload_s = 0.0;
        }
        if self.overload_s > f64::from(self.ram_value(&reg::OVERLOAD_DETECTION_PERIOD)) * TICK_S {
            error |= StatusError::OVERLOAD;
        }
        if !error.is_empty() {
            self.flag(error, StatusDetail::empty());
        }
        let standing = self.status().error.bits();
        if standing & self.ram_value(&reg::TORQUE_POLICY) as u8 != 0 {
            self.set(&reg::TORQUE_CONTROL, u16::from(torque::FREE));
        }
        let alarm = standing & self.ram_value(&reg::ALARM_LED_POLICY) as u8 != 0;
        let leds = self.ram_value(&reg::LED_CONTROL) as u8;
        self.set(
            &reg::LED_CONTROL,
            u16::from(if alarm { leds | 0x04 } else { leds }),
        );
        // drive
        let (desired, desired_speed) = self.profile.at(now);
        let torque_control = self.ram_value(&reg::TORQUE_CONTROL) as u8;
        let max_pwm = f64::from(self.ram_value(&reg::MAX_PWM).min(1023));
        let pwm = match torque_control {
            torque::ON if self.runaway => max_pwm,
            torque::ON if self.ram_value(&reg::CURRENT_CONTROL_MODE) == 1 => {
                f64::from(self.pwm_goal).clamp(-max_pwm, max_pwm)
            }
            torque::ON => {
                let mut e = desired - quantised;
                if e.abs() <= f64::from(self.ram_value(&reg::DEAD_ZONE)) {
                    e = 0.0;
                }
                let speed = omega / RAD_PER_COUNT; // counts/s
                let e_rate = (desired_speed - speed) * TICK_S; // counts/tick
                let kp = f64::from(self.ram_value(&reg::POSITION_KP));
                let kd = f64::from(self.ram_value(&reg::POSITION_KD));
                let ff1 = f64::from(self.ram_value(&reg::POSITION_FF1));
                let u = (kp * e + kd * e_rate + ff1 * desired_speed * TICK_S) / GAIN_SCALE;
                let u = u.clamp(-max_pwm, max_pwm).round();
                let min_pwm = f64::from(self.ram_value(&reg::MIN_PWM));
                if u != 0.0 && u.abs() < min_pwm {
                    min_pwm.copysign(u)
                } else {
                    u
                }
            }
            _ => 0.0,
        };
        let drive = match torque_control {
            torque::ON => Drive::Duty(pwm / 1023.0),
            torque::BRAKE => Drive::Brake,
            _ => Drive::Free,
        };
        self.sense(theta, omega, pwm as i16, desired, desired_speed);
        self.set(&reg::TICK, ((now / TICK_S) as u64 % 256) as u16);
        drive
    }

    /// Update the measurement registers and the status detail.
    fn sense(&mut self, theta: f64, omega: f64, pwm: i16, desired: f64, desired_speed: f64) {
        let counts = counts_of(theta);
        let position = counts.round().clamp(0.0, f64::from(MAX_COUNTS)) as u16;
        let differential = differential_from_rad_per_s(omega);
        self.set(&reg::CALIBRATED_POSITION, position);
        self.set(&reg::ABSOLUTE_POSITION, position);
        self.set(&reg::DIFFERENTIAL_POSITION, differential as u16);
        self.set(&reg::PWM, pwm as u16);
        self.set(&reg::ABSOLUTE_GOAL_POSITION, self.profile.to.round() as u16);
        self.set(
            &reg::ABSOLUTE_DESIRED_TRAJECTORY_POSITION,
            desired.round().clamp(0.0, f64::from(MAX_COUNTS)) as u16,
        );
        self.set(
            &reg::DESIRED_VELOCITY,
            ((desired_speed * TICK_S).round() as i16) as u16,
        );
        self.set(&reg::VOLTAGE, u16::from(self.supply_raw));
        self.set(&reg::TEMPERATURE, u16::from(self.temperature_raw));
        let mut detail = self.status().detail
            - (StatusDetail::MOVING | StatusDetail::INPOSITION | StatusDetail::MOTOR_ON);
        if differential.unsigned_abs() > self.ram_value(&reg::STOP_THRESHOLD) {
            detail |= StatusDetail::MOVING;
        }
        let on = self.ram_value(&reg::TORQUE_CONTROL) as u8 == torque::ON;
        if on {
            detail |= StatusDetail::MOTOR_ON;
        }
        if on
            && self.ram_value(&reg::CURRENT_CONTROL_MODE) == 0
            && (self.profile.to - counts).abs()
                <= f64::from(self.ram_value(&reg::INPOSITION_MARGIN))
        {
            detail |= StatusDetail::INPOSITION;
        }
        self.set(&reg::STATUS_DETAIL, u16::from(detail.bits()));
    }
}

/// Calibrated position [counts, not rounded] of shaft angle `theta` from the centre.
fn counts_of(theta: f64) -> f64 {
    theta / RAD_PER_COUNT + f64::from(tellegen_herkulex::units::CENTRE_COUNTS)
}

fn put(mem: &mut [u8], addr: u8, size: u8, v: u16) {
    let a = usize::from(addr);
    let [lo, hi] = v.to_le_bytes();
    mem[a] = lo;
    if size == 2 {
        mem[a + 1] = hi;
    }
}

fn get(mem: &[u8], addr: u8, size: u8) -> u16 {
    let a = usize::from(addr);
    if size == 2 {
        u16::from_le_bytes([mem[a], mem[a + 1]])
    } else {
        u16::from(mem[a])
    }
}
