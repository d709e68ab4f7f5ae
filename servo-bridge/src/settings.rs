//! The `[bridge]` section of a set file: the bridge's settings, their defaults (stated once,
//! here; `configs/sim.toml` documents them and a test holds the two equal) and their checks,
//! those of keys that only make sense together (the rate against the bus, the servos against
//! the model) included.

use std::time::Duration;

use serde::Deserialize;
use tellegen_drive::{JointServo, Motor};
use tellegen_dynamics::Model;
use tellegen_port::ModemLine;
use tellegen_sim_bus::SimBusConfig;
use tellegen_transport::setting::{Invalid, in_range};

use crate::actuators::{SafeState, worst_cycle_time};
use crate::bus::Bus;

/// What the bridge follows (`bridge.mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// Torque commands of the torque process (through the motor model on a servo bus).
    #[default]
    Torque,
    /// The planner's setpoints as goal positions (servo buses only).
    Position,
}

/// How the bridge holds a late command (`bridge.stale_hold`), from `command_timeout_ms` until
/// `brake_after_ms`, when the safe state follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StaleHold {
    /// The last command goes on being applied (saturated at the joints' present speed): what
    /// the servos would do on their own. When the lease holder is gone (its process ended) it
    /// is not held: the safe state follows at once.
    #[default]
    Last,
    /// The servos hold the measured pose in HerkuleX position mode (their own controller,
    /// against gravity): for an arm a brake would let sag. Also when the lease holder is gone,
    /// until `brake_after_ms`. Servo buses only.
    Position,
}

/// `[bridge]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BridgeSettings {
    /// The bus, by URL ([`Bus`]).
    pub bus: Bus,
    /// What it follows: torque commands or setpoints.
    pub mode: Mode,
    /// Cycle rate \[Hz\]: on a servo bus one cycle reads every servo's position and writes one
    /// S_JOG, so the bus's baud rate bounds it ([`BridgeSettings::validate`]).
    pub rate_hz: f64,
    /// Integration rate of a simulated arm and its servo drives \[Hz\].
    pub physics_hz: f64,
    /// A command older than this \[ms\] from its arrival is held (`stale_hold`): the first stage
    /// of the stale response.
    pub command_timeout_ms: f64,
    /// A command older than this \[ms\] from its arrival puts the actuators in the safe state:
    /// the second stage (at least `command_timeout_ms`).
    pub brake_after_ms: f64,
    /// How a late command is held until `brake_after_ms`.
    pub stale_hold: StaleHold,
    /// Brake damping `b` of the ideal arm's safe state `T = -b q'` [N m s/rad or N s/m].
    pub brake_damping: f64,
    /// What the actuators do in the safe state: brake or free.
    pub safe_state: SafeState,
    /// Clear standing servo status errors at start-up (otherwise a servo with one refuses the
    /// start).
    pub clear_errors: bool,
    /// Discount per cycle of the alpha-beta velocity tracker on a servo bus (0..1: larger is
    /// smoother and slower).
    pub velocity_filter: f64,
    /// The divisor the servo firmware applies to its position controller's gains, `PWM = (Kp e +
    /// Kd e' + FF1 v) / scale`: position mode writes the velocity feedforward FF1 from it. Not in
    /// the HerkuleX manual: 16 is the simulated servos' controller model, unverified on a real
    /// DRS-0101 (a calibration: measure it there).
    pub position_gain_scale: f64,
    /// Position mode writes the servos' velocity feedforward FF1 from the motor model and
    /// `position_gain_scale`; `false` leaves each servo's own FF1 (a real arm whose gain scale
    /// is not calibrated yet).
    pub position_feedforward: bool,
    /// How far a measured joint may be outside its limits before every servo is braked
    /// ([`crate::envelope`]) [rad or m].
    pub position_margin: f64,
    /// How far beyond its limits a joint's servo itself flags a position-limit error: its Min /
    /// Max Position registers, written at start ([`crate::firmware`]) [rad or m at the joint].
    /// At least `position_margin`, so that the bridge brakes first while it lives.
    pub servo_margin: f64,
    /// Per joint, whether its servo's torque policy releases the drive on a position-limit
    /// error; without it, for the joints gravity does no work on ([`crate::firmware`]).
    pub release_at_position_limit: Option<Vec<bool>>,
    /// How much faster than its drive's no-load speed a measured joint may move before every
    /// servo is braked [rad/s or m/s].
    pub speed_margin: f64,
    /// Joint i is driven by `servo[i]` (`[[bridge.servo]]`, in joint order once
    /// [`BridgeSettings::order_by_joint`] has put tables that name their joint there); without
    /// it servo i+1 drives joint i directly.
    pub servo: Option<Vec<ServoTable>>,
    /// The initial pose of a simulated arm [rad or m]; without it the set's task start decides.
    pub q0: Option<Vec<f64>>,
    /// Run the actuator thread under `SCHED_FIFO` where permitted (else a warning).
    pub realtime: bool,
    /// The adapter's modem line the bridge toggles once per cycle for a watchdog relay in the
    /// servos' supply (docs/hardware.md): `"dtr"` or `"rts"`; none without it.
    pub watchdog: Option<ModemLine>,
    /// The servos' drive (`[bridge.motor]`, as `tellegen servos identify` writes it): without
    /// it the DRS-0101's quoted figures ([`Motor::DRS_0101`], not verified on a servo).
    pub motor: Option<MotorTable>,
}

/// `[bridge.motor]`: the drive's torque-speed line at the DRS-0101's nominal 7.4 V.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorTable {
    /// Output torque at full duty and zero speed [N m].
    pub stall_torque: f64,
    /// Output speed at full duty and zero torque [rad/s].
    pub no_load_speed: f64,
}

impl Default for BridgeSettings {
    fn default() -> Self {
        BridgeSettings {
            bus: Bus::Sim(SimBusConfig {
                baud: 666_666,
                ..SimBusConfig::default()
            }),
            mode: Mode::Torque,
            rate_hz: 500.0,
            physics_hz: 1000.0,
            command_timeout_ms: 3.0,
            brake_after_ms: 30.0,
            stale_hold: StaleHold::Last,
            brake_damping: 0.5,
            safe_state: SafeState::Brake,
            clear_errors: false,
            velocity_filter: 0.9,
            position_gain_scale: 16.0,
            position_feedforward: true,
            position_margin: 0.1,
            servo_margin: 0.2,
            release_at_position_limit: None,
            speed_margin: 1.0,
            servo: None,
            q0: None,
            realtime: true,
            watchdog: None,
            motor: None,
        }
    }
}

/// A `[[bridge.servo]]` table: the servo driving a joint ([`JointServo`], whose docs its keys
/// carry; every key but `id` defaults to the servo driving the joint directly, 0 at its centre),
/// optionally which joint by the model's name for it (`joint = "joint2"`; without a name, table
/// i drives joint i), and optionally the joint's own mode.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoTable {
    /// The joint it drives, by name (without it: the tables' order).
    #[serde(default)]
    pub joint: Option<String>,
    /// `"position"` in a torque-mode set: the servo's own controller positions this joint (a
    /// gripper beside an arm in torque mode), its goal the setpoint the torque commands track
    /// (`TorqueCommand::q_d`); without it, `bridge.mode`.
    #[serde(default)]
    pub mode: Option<Mode>,
    /// [`JointServo::id`].
    pub id: u8,
    /// [`JointServo::direction`] (default 1).
    #[serde(default = "one")]
    pub direction: f64,
    /// [`JointServo::zero_counts`] (default the centre, 512).
    #[serde(default = "centre")]
    pub zero_counts: f64,
    /// [`JointServo::gear`] (default 1).
    #[serde(default = "one")]
    pub gear: f64,
}

fn one() -> f64 {
    1.0
}

fn centre() -> f64 {
    JointServo::direct(0).zero_counts
}

impl ServoTable {
    /// The mapping it writes.
    pub fn servo(&self) -> JointServo {
        JointServo {
            id: self.id,
            direction: self.direction,
            zero_counts: self.zero_counts,
            gear: self.gear,
        }
    }
}

impl BridgeSettings {
    /// Joint i is driven by `joints(n)[i]`: the `[[bridge.servo]]` tables, or servos 1..=n
    /// directly.
    pub fn joints(&self, n: usize) -> Vec<JointServo> {
        match &self.servo {
            Some(servos) => servos.iter().map(ServoTable::servo).collect(),
            None => (1..=n as u8).map(JointServo::direct).collect(),
        }
    }

    /// Joint i's mode: its table's `mode`, or `bridge.mode`.
    pub fn modes(&self, n: usize) -> Vec<Mode> {
        (0..n)
            .map(|i| {
                self.servo
                    .as_ref()
                    .and_then(|t| t.get(i))
                    .and_then(|t| t.mode)
                    .unwrap_or(self.mode)
            })
            .collect()
    }

    /// Put `[[bridge.servo]]` tables that name their joint (`joint = "elbow"`, a joint of
    /// `model`) in joint order: every table names one, each joint once; tables that name none
    /// stay in the order written (table i drives joint i).
    pub fn order_by_joint(&mut self, model: &Model) -> Result<(), Invalid> {
        let Some(tables) = &mut self.servo else {
            return Ok(());
        };
        let named = tables.iter().filter(|t| t.joint.is_some()).count();
        if named == 0 {
            return Ok(());
        }
        let names: Vec<&str> = model.joints.iter().map(|j| j.name.as_str()).collect();
        let mut index = Vec::with_capacity(tables.len());
        for (i, t) in tables.iter().enumerate() {
            let key = format!("bridge.servo[{i}].joint");
            let Some(name) = &t.joint else {
                return Err(Invalid::new(
                    key,
                    format!("missing: {named} of the tables name their joint, so each must"),
                ));
            };
            let k = names.iter().position(|n| n == name).ok_or_else(|| {
                Invalid::new(
                    key.clone(),
                    format!(
                        "{name:?} is not a joint of the model ({})",
                        names.join(", ")
                    ),
                )
            })?;
            if index.contains(&k) {
                return Err(Invalid::new(key, format!("{name:?} is driven twice")));
            }
            index.push(k);
        }
        let mut ordered: Vec<(usize, ServoTable)> =
            index.into_iter().zip(tables.drain(..)).collect();
        ordered.sort_by_key(|(k, _)| *k);
        tables.extend(ordered.into_iter().map(|(_, t)| t));
        Ok(())
    }

    /// The servos' drive: `[bridge.motor]`, or the DRS-0101's quoted figures.
    pub fn motor(&self) -> Motor {
        match self.motor {
            Some(m) => Motor {
                stall_torque: m.stall_torque,
                no_load_speed: m.no_load_speed,
                ..Motor::DRS_0101
            },
            None => Motor::DRS_0101,
        }
    }

    /// The cycle period (`1 / rate_hz`).
    pub fn period(&self) -> Duration {
        Duration::from_secs_f64(1.0 / self.rate_hz)
    }

    /// `command_timeout_ms` as a duration.
    pub fn command_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.command_timeout_ms * 1e-3)
    }

    /// `brake_after_ms` as a duration.
    pub fn brake_after(&self) -> Duration {
        Duration::from_secs_f64(self.brake_after_ms * 1e-3)
    }

    /// The time of the bridge's longest cycle on its bus (none on the ideal bus), the wire's and
    /// a simulated adapter's: while it lasts the bridge cannot look at its commands. (A real
    /// adapter's latency is known once its port is open: [`BridgeSettings::check_rate`].)
    pub fn bus_cycle(&self, n: usize) -> Option<Duration> {
        self.bus
            .baud()
            .map(|baud| worst_cycle_time(baud, n, self.bus.adapter_latency()))
    }

    /// The rate one the bus carries: the longest cycle of `n` servos at `baud` through an
    /// adapter of `adapter_latency` \[s\] fits a period.
    pub fn check_rate(&self, n: usize, baud: u32, adapter_latency: f64) -> Result<(), Invalid> {
        let cycle = worst_cycle_time(baud, n, adapter_latency);
        if self.period() >= cycle {
            return Ok(());
        }
        let ms = adapter_latency * 1e3;
        let adapter = match ms {
            0.0 => " on the wire".into(),
            ..=1.0 => format!(
                " through its FTDI adapter (each reply held until its {ms:.0} ms latency timer \
                 expires)"
            ),
            _ => format!(
                " through its FTDI adapter (each reply held until its {ms:.0} ms latency timer \
                 expires: set it to 1 ms, docs/hardware.md)"
            ),
        };
        Err(Invalid::new(
            "bridge.rate_hz",
            format!(
                "{} Hz is more than the bus carries: at {baud} baud the longest cycle of {n} servos \
                 takes {:.2} ms{adapter}, so at most {:.0} Hz",
                self.rate_hz,
                cycle.as_secs_f64() * 1e3,
                (1.0 / cycle.as_secs_f64()).floor()
            ),
        ))
    }

    /// Every key within its range, the servos mapped one per joint of `model`, and the rate one
    /// the bus can carry.
    pub fn validate(&self, model: &Model) -> Result<(), Invalid> {
        let n = model.nv();
        in_range("bridge.rate_hz", self.rate_hz, 1.0, 10_000.0)?;
        in_range("bridge.physics_hz", self.physics_hz, 1000.0, 100_000.0)?;
        in_range(
            "bridge.command_timeout_ms",
            self.command_timeout_ms,
            0.1,
            10_000.0,
        )?;
        in_range(
            "bridge.brake_after_ms",
            self.brake_after_ms,
            self.command_timeout_ms,
            10_000.0,
        )?;
        in_range("bridge.brake_damping", self.brake_damping, 0.0, 1e6)?;
        if let Some(m) = &self.motor {
            in_range("bridge.motor.stall_torque", m.stall_torque, 0.01, 100.0)?;
            in_range("bridge.motor.no_load_speed", m.no_load_speed, 0.1, 1000.0)?;
        }
        in_range("bridge.velocity_filter", self.velocity_filter, 0.0, 0.999)?;
        in_range("bridge.position_margin", self.position_margin, 0.0, 1.0)?;
        in_range("bridge.speed_margin", self.speed_margin, 0.0, 100.0)?;
        in_range(
            "bridge.servo_margin",
            self.servo_margin,
            self.position_margin,
            1.0,
        )?;
        if let Some(r) = &self.release_at_position_limit
            && r.len() != n
        {
            return Err(Invalid::new(
                "bridge.release_at_position_limit",
                format!("{} values for the model's {n} joints", r.len()),
            ));
        }
        in_range(
            "bridge.position_gain_scale",
            self.position_gain_scale,
            1e-3,
            1e6,
        )?;
        if let Some(servos) = &self.servo {
            if servos.len() != n {
                return Err(Invalid::new(
                    "bridge.servo",
                    format!("{} servos for the model's {n} joints", servos.len()),
                ));
            }
            for (i, t) in servos.iter().enumerate() {
                let key = |k: &str| format!("bridge.servo[{i}].{k}");
                let s = t.servo();
                s.check().map_err(|(k, m)| Invalid::new(key(k), m))?;
                if servos[..i].iter().any(|o| o.id == s.id) {
                    return Err(Invalid::new(key("id"), format!("{} is used twice", s.id)));
                }
                if self.mode == Mode::Position && t.mode == Some(Mode::Torque) {
                    return Err(Invalid::new(
                        key("mode"),
                        "torque needs bridge.mode = \"torque\": in a position-mode set no torque \
                         process commands the joints",
                    ));
                }
                // in joint order ([`BridgeSettings::order_by_joint`])
                if let Some(name) = &t.joint
                    && model.joints.get(i).is_none_or(|j| &j.name != name)
                {
                    return Err(Invalid::new(
                        key("joint"),
                        format!(
                            "{name:?} is not joint {i} of the model: tables out of joint order"
                        ),
                    ));
                }
            }
        }
        if let Bus::Sim(sim) = &self.bus {
            let mapped: Vec<u8> = self.joints(n).iter().map(|j| j.id).collect();
            sim.check_ids(&mapped)
                .map_err(|e| Invalid::new("bridge.bus", e.to_string()))?;
        }
        if self.bus == Bus::Ideal && self.watchdog.is_some() {
            return Err(Invalid::new(
                "bridge.watchdog",
                "a watchdog line needs a bus adapter (a sim:// or serial:// bus)",
            ));
        }
        if self.bus == Bus::Ideal && self.stale_hold == StaleHold::Position {
            return Err(Invalid::new(
                "bridge.stale_hold",
                "holding the measured pose needs servos (a sim:// or serial:// bus)",
            ));
        }
        if self.bus == Bus::Ideal && self.modes(n).contains(&Mode::Position) {
            let key = match self.mode {
                Mode::Position => "bridge.mode",
                Mode::Torque => "bridge.servo",
            };
            return Err(Invalid::new(
                key,
                "position mode needs servos (a sim:// or serial:// bus)",
            ));
        }
        if let Some(q0) = &self.q0 {
            if q0.len() != n {
                return Err(Invalid::new(
                    "bridge.q0",
                    format!("{} values for the model's {n} joints", q0.len()),
                ));
            }
            if let Some(x) = q0.iter().find(|x| !x.is_finite()) {
                return Err(Invalid::new("bridge.q0", format!("{x} is not finite")));
            }
        }
        match self.bus.baud() {
            Some(baud) => self.check_rate(n, baud, self.bus.adapter_latency()),
            None => Ok(()),
        }
    }
}
