//! `run(config, shutdown)`: the bridge. An actuator thread (real-time priority if allowed) owns
//! the bus and runs the cycle at `rate_hz`: take the queued commands, setpoints and e-stops,
//! decide, actuate, measure, publish the joint state, all without an async hop. The async side
//! publishes the servo status and heartbeats from what the thread hands it.
//!
//! Safe state ([`Actuators`] decides what it means on its bus: brake or torque off): without a
//! valid command newer than `command_timeout`, with a command that is out of range, while the
//! e-stop is engaged, while a servo reports a fault, and on shutdown. The decision is taken in
//! the actuator thread every cycle, so its delay is bounded by one cycle, and a command going
//! stale between two cycles wakes the thread at its deadline; entering it is logged
//! with the reason and timed ([`BridgeStats::max_safe_latency_us`]: the longest delay from a
//! command going stale to the safe state being commanded). A command's age counts from its
//! arrival, as the transport's receiving thread saw it.

use std::future::Future;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use tellegen_dynamics::Model;
use tellegen_herkulex::units::volts_from_raw;
use tellegen_msgs::{
    ActuatorState, EStop, Heartbeat, JointState, ServoStatus, Setpoint, Source, TorqueCommand, keys,
};
use tellegen_transport::{Deadlines, Node, Publisher, RobotId, Stamp, Subscriber, TransportConfig};

use tellegen_port::{Client, ClientConfig};
use tellegen_sim_bus::{Pacing, SimPort};

use tellegen_transport::setting::Invalid;

use crate::actuators::{Actuation, Actuators, ServoReading, ServoSettings, Servos};
use crate::bus::{Bus, BusArm, OpenBus, open_bus};
use crate::{BridgeSettings, Error, Mode, Result};

/// Everything the bridge needs.
#[derive(Debug, Clone)]
pub struct BridgeConfig {
    pub robot: RobotId,
    pub instance: u16,
    pub model: Model,
    /// The set file's `[bridge]`.
    pub settings: BridgeSettings,
    /// Initial pose of a simulated arm [rad or m]: `bridge.q0`, or as the set resolved it.
    pub q0: Vec<f64>,
    pub transport: TransportConfig,
}

impl BridgeConfig {
    fn validate(&self) -> Result<()> {
        self.settings.validate(&self.model)?;
        let n = self.model.nv();
        if self.q0.len() != n {
            return Err(Invalid::new(
                "bridge.q0",
                format!("{} values for the model's {n} joints", self.q0.len()),
            )
            .into());
        }
        Ok(())
    }

    /// Open the bus and take over its actuators.
    fn actuators(&self) -> Result<Box<dyn Actuators>> {
        let b = &self.settings;
        let settings = ServoSettings::new(b, self.model.nv());
        let arm = BusArm {
            model: &self.model,
            joints: &settings.joints,
            q0: &self.q0,
            physics_hz: b.physics_hz,
            brake_damping: b.brake_damping,
        };
        let model = self.model.clone();
        Ok(match open_bus(&b.bus, &arm)? {
            OpenBus::Ideal(arm) => arm,
            OpenBus::Sim(bus) => {
                let client = ClientConfig::at_baud(bus.config().baud);
                let port = SimPort::new(*bus, Pacing::WallClock);
                Box::new(Servos::start(Client::new(port, client), settings, model)?)
            }
            OpenBus::Serial(port) => {
                let client = ClientConfig::at_baud(port.baud());
                Box::new(Servos::start(Client::new(port, client), settings, model)?)
            }
        })
    }
}

/// What the loop did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BridgeStats {
    pub cycles: u64,
    /// Cycles that followed a valid command.
    pub commands: u64,
    /// Commands refused (wrong size, not finite, beyond a limit).
    pub rejected: u64,
    /// Times the actuators entered the safe state.
    pub safe_entries: u64,
    /// Longest delay from a command going stale to the safe state being commanded [us].
    pub max_safe_latency_us: f64,
    /// Cycle deadlines lost because a cycle started more than one period late.
    pub overruns: u64,
    /// Longest cycle (measure + actuate) [us].
    pub max_cycle_us: f64,
    /// Readings the async side could not take in time (no servo status published for them).
    pub unpublished: u64,
}

/// Why the actuators are in the safe state.
#[derive(Debug, Clone, PartialEq)]
enum Safe {
    NoCommand,
    Stale,
    Rejected(String),
    EStop(String),
    Fault(String),
}

impl std::fmt::Display for Safe {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Safe::NoCommand => f.write_str("no command received yet"),
            Safe::Stale => f.write_str("commands stopped"),
            Safe::Rejected(why) => write!(f, "command refused: {why}"),
            Safe::EStop(why) => write!(f, "e-stop engaged: {why}"),
            Safe::Fault(why) => write!(f, "actuator fault: {why}"),
        }
    }
}

/// What the actuator thread has taken from its subscribers.
#[derive(Debug, Default)]
struct Inputs {
    /// The newest valid command and when it arrived: torques, or positions and their rates.
    command: Option<(Vec<f64>, Vec<f64>, Instant)>,
    /// A command refused since the last cycle.
    refused: Option<String>,
    /// Commands refused in all.
    rejected: u64,
    estop: Option<String>,
}

impl Inputs {
    /// A command checked by `verdict`, arrived at `now`: held, or refused (dropping the one held).
    fn offer(
        &mut self,
        verdict: std::result::Result<(), String>,
        values: Vec<f64>,
        rates: Vec<f64>,
        now: Instant,
    ) {
        match verdict {
            Ok(()) => self.command = Some((values, rates, now)),
            Err(why) => {
                self.command = None;
                self.refused = Some(why);
                self.rejected += 1;
            }
        }
    }
}

/// Check a torque command against the model: `n` finite torques within the effort limits.
fn validate_torque(model: &Model, c: &TorqueCommand) -> std::result::Result<(), String> {
    check_joint_values(model, &c.tau, "torque", |j| {
        j.limits.effort.map(|e| (-e, e))
    })
}

/// Check a setpoint against the model: `n` finite positions within the joint limits.
fn validate_setpoint(model: &Model, s: &Setpoint) -> std::result::Result<(), String> {
    check_joint_values(model, &s.q, "position", |j| {
        Some((j.limits.lower, j.limits.upper))
    })
}

fn check_joint_values(
    model: &Model,
    v: &[f64],
    what: &str,
    limits: impl Fn(&tellegen_dynamics::Joint) -> Option<(f64, f64)>,
) -> std::result::Result<(), String> {
    let n = model.nv();
    if v.len() != n {
        return Err(format!("{} {what} values for {n} joints", v.len()));
    }
    for (i, (x, j)) in v.iter().zip(&model.joints).enumerate() {
        if !x.is_finite() {
            return Err(format!("joint {i}: {what} {x} is not finite"));
        }
        if let Some((lo, hi)) = limits(j)
            && !(lo..=hi).contains(x)
        {
            return Err(format!(
                "joint {i}: {what} {x} outside the limits {lo}..={hi}"
            ));
        }
    }
    Ok(())
}

/// What the actuator thread reads and writes.
struct Ports {
    commands: Subscriber<TorqueCommand>,
    setpoints: Subscriber<Setpoint>,
    estops: Subscriber<EStop>,
    state: Publisher<JointState>,
    /// What the actuators do, on change and every [`ACTUATOR_STATE_EVERY`].
    actuator_state: Publisher<ActuatorState>,
    stamp: Stamp,
}

/// How often the actuator state is published when nothing changes (a tool that engaged the
/// e-stop waits for it as confirmation).
const ACTUATOR_STATE_EVERY: Duration = Duration::from_millis(100);

impl Ports {
    /// Everything queued since the last cycle, checked against the model, into `inputs`.
    /// Takes what is queued; a command's age counts from its arrival in the transport's
    /// receiving thread, not from this cycle.
    fn take(&self, model: &Model, mode: Mode, inputs: &mut Inputs) {
        while let Some((c, at)) = self.commands.try_recv_arrived() {
            if mode == Mode::Torque {
                let verdict = validate_torque(model, &c);
                inputs.offer(verdict, c.tau, Vec::new(), at);
            }
        }
        while let Some((s, at)) = self.setpoints.try_recv_arrived() {
            if mode == Mode::Position {
                let verdict = validate_setpoint(model, &s);
                inputs.offer(verdict, s.q, s.qd, at);
            }
        }
        while let Some(e) = self.estops.try_recv() {
            inputs.estop = e.engaged.then_some(e.reason);
        }
    }
}

/// Run the bridge until `shutdown` completes.
pub async fn run(config: BridgeConfig, shutdown: impl Future<Output = ()>) -> Result<BridgeStats> {
    config.validate()?;
    // the bus first: a bridge announces itself live only once it holds its actuators
    let actuators = config.actuators()?;
    let robot = config.robot.clone();
    let node = Node::open(
        &config.transport,
        robot.clone(),
        Source::Bridge,
        config.instance,
    )
    .await?
    .with_realtime_readers(config.settings.realtime);
    let ports = Ports {
        commands: node
            .subscriber::<TorqueCommand>(&keys::torque_command(&robot))
            .await?,
        setpoints: node.subscriber::<Setpoint>(&keys::setpoint(&robot)).await?,
        estops: node.subscriber::<EStop>(&keys::estop(&robot)).await?,
        state: node.publisher(&keys::joint_state(&robot)).await?,
        actuator_state: node.publisher(&keys::actuator_state(&robot)).await?,
        stamp: node.stamp(),
    };
    let heartbeat_pub = node
        .publisher(&keys::heartbeat(&robot, Source::Bridge))
        .await?;
    let mut status_pubs = Vec::new();
    if config.settings.bus != Bus::Ideal {
        for j in &config.settings.joints(config.model.nv()) {
            status_pubs.push(node.publisher(&keys::servo_status(&robot, j.id)).await?);
        }
    }
    let stop = Arc::new(AtomicBool::new(false));
    let (tx, mut rx) = tokio::sync::mpsc::channel::<Vec<ServoReading>>(64);
    let thread = {
        let stop = stop.clone();
        let config = config.clone();
        std::thread::Builder::new()
            .name("bridge-actuators".into())
            .spawn(move || actuator_loop(actuators, &config, &ports, &tx, &stop))
            .map_err(|e| Error::Config(format!("cannot start the actuator thread: {e}")))?
    };
    let b = &config.settings;
    tracing::info!(robot = %robot, rate_hz = b.rate_hz, bus = %b.bus, mode = ?b.mode, "bridge running");
    let status_every = u64::from(crate::actuators::STATUS_EVERY);
    let heartbeat_every = (b.rate_hz.round() as u64).max(1);
    let mut published = 0u64;
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            m = rx.recv() => {
                // none: the actuator thread ended (an error, reported by the join below)
                let Some(servos) = m else { break };
                published += 1;
                if published.is_multiple_of(status_every) {
                    for (p, s) in status_pubs.iter().zip(&servos) {
                        p.put(&ServoStatus {
                            header: node.header(p.next_seq()),
                            servo_id: s.id,
                            temperature_raw: s.temperature_raw,
                            voltage_v: volts_from_raw(s.voltage_raw),
                            status_error: s.status.error.bits(),
                            status_detail: s.status.detail.bits(),
                            checksum_errors: s.frame_errors,
                            timeouts: s.failures,
                            torque_on: s.torque_on,
                        })
                        .await?;
                    }
                }
                if published.is_multiple_of(heartbeat_every) {
                    heartbeat_pub
                        .put(&Heartbeat {
                            header: node.header(heartbeat_pub.next_seq()),
                            rate_hz: b.rate_hz,
                            overruns: 0,
                            loop_p99_us: 0.0,
                        })
                        .await?;
                }
            }
        }
    }
    stop.store(true, Ordering::Relaxed);
    drop(rx);
    let stats = tokio::task::spawn_blocking(move || thread.join())
        .await
        .map_err(|e| Error::Config(format!("actuator thread: {e}")))?
        .map_err(|_| Error::Config("actuator thread panicked".into()))??;
    tracing::info!(?stats, "bridge stopped");
    node.close().await?;
    Ok(stats)
}

/// Past a command's stale deadline when the loop wakes for it (sleeps end a little late, never
/// early, but `now > deadline` must hold).
const STALE_SLACK: Duration = Duration::from_micros(20);

/// The actuator thread: every period, decide, actuate, measure, hand the reading over. Returns
/// when told to stop or when the async side is gone; the actuators are left in the safe state
/// (their `Drop`).
fn actuator_loop(
    mut actuators: Box<dyn Actuators>,
    config: &BridgeConfig,
    ports: &Ports,
    tx: &tokio::sync::mpsc::Sender<Vec<ServoReading>>,
    stop: &AtomicBool,
) -> Result<BridgeStats> {
    let b = &config.settings;
    tellegen_transport::realtime::promote_or_warn(b.realtime, "bridge actuator loop");
    let (timeout, mode) = (b.command_timeout(), b.mode);
    let mut clock = Deadlines::new(b.period());
    let mut stats = BridgeStats::default();
    let mut inputs = Inputs::default();
    let mut safe: Option<Safe> = Some(Safe::NoCommand);
    let mut fault: Option<String> = None;
    let mut last = Instant::now();
    let mut state_published = last;
    while !stop.load(Ordering::Relaxed) {
        // a command that goes stale before the next cycle wakes the loop at that moment: the
        // safe state does not wait for the grid
        let stale_at = inputs
            .command
            .as_ref()
            .map(|(_, _, t)| *t + timeout)
            .filter(|at| safe.is_none() && *at < clock.next());
        match stale_at {
            Some(at) => {
                std::thread::sleep(at.saturating_duration_since(Instant::now()) + STALE_SLACK)
            }
            None => {
                clock.wait();
            }
        }
        let now = Instant::now();
        let dt = now.duration_since(last).as_secs_f64();
        last = now;
        stats.cycles += 1;
        stats.overruns = clock.missed();
        ports.take(&config.model, mode, &mut inputs);
        stats.rejected = inputs.rejected;
        let stale_since = inputs
            .command
            .as_ref()
            .map(|(_, _, t)| *t + timeout)
            .filter(|deadline| now > *deadline);
        let wanted = match (
            &inputs.estop,
            inputs.refused.take(),
            &fault,
            &inputs.command,
        ) {
            (Some(why), ..) => Some(Safe::EStop(why.clone())),
            (None, Some(why), ..) => Some(Safe::Rejected(why)),
            (None, None, Some(f), _) => Some(Safe::Fault(f.clone())),
            (None, None, None, None) => Some(safe.clone().unwrap_or(Safe::Stale)),
            (None, None, None, Some(_)) if stale_since.is_some() => Some(Safe::Stale),
            (None, None, None, Some(_)) => None,
        };
        let changed = wanted != safe;
        if changed {
            match &wanted {
                Some(why) => {
                    stats.safe_entries += 1;
                    if let Some(deadline) = stale_since {
                        let late = now.duration_since(deadline).as_secs_f64() * 1e6;
                        stats.max_safe_latency_us = stats.max_safe_latency_us.max(late);
                    }
                    tracing::warn!("actuators to the safe state: {why}");
                }
                None => tracing::info!("actuators following commands"),
            }
            safe = wanted;
        }
        if changed || now.duration_since(state_published) >= ACTUATOR_STATE_EVERY {
            state_published = now;
            ports.actuator_state.put_now(&ActuatorState {
                header: ports.stamp.header(ports.actuator_state.next_seq()),
                safe: safe.as_ref().map(ToString::to_string),
                estop: inputs.estop.clone(),
            })?;
        }
        let actuation = match (&safe, &inputs.command, mode) {
            (None, Some((c, _, _)), Mode::Torque) => Actuation::Torque(c),
            (None, Some((q, qd, _)), Mode::Position) => Actuation::Position { q, qd },
            _ => Actuation::Safe,
        };
        if actuation != Actuation::Safe {
            stats.commands += 1;
        }
        let reading = actuators.cycle(actuation, dt)?;
        stats.max_cycle_us = stats.max_cycle_us.max(now.elapsed().as_secs_f64() * 1e6);
        if reading.fault != fault {
            if let Some(f) = &reading.fault {
                tracing::error!("{f}");
            }
            fault = reading.fault.clone();
        }
        ports.state.put_now(&JointState {
            header: ports.stamp.header(ports.state.next_seq()),
            measured_ns: ports.stamp.now_ns(),
            q: reading.q,
            qd: reading.qd,
        })?;
        // never wait on the async side: a reading it cannot take is counted, not queued
        match tx.try_send(reading.servos) {
            Ok(()) => {}
            Err(tokio::sync::mpsc::error::TrySendError::Full(_)) => stats.unpublished += 1,
            Err(tokio::sync::mpsc::error::TrySendError::Closed(_)) => break,
        }
    }
    Ok(stats)
}
