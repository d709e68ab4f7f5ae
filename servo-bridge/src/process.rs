//! `run(config, shutdown)`: the bridge. Its loop is a [`Cycle`] on the transport's loop runner
//! ([`LoopHandle`]): an actuator thread (real-time priority if allowed) owns the bus and runs the
//! cycle at `rate_hz`: take the queued commands, setpoints and e-stops, decide, actuate, measure,
//! publish the joint state, the actuator state, the servos' status and the heartbeat, all without
//! an async hop and, once it runs, without allocating (the messages are made at the start and
//! decoded and encoded in place). The async side only waits for shutdown.
//!
//! Safe state ([`Actuators`] decides what it means on its bus: brake or torque off): without a
//! valid command newer than `command_timeout`, with a command that is out of range, while the
//! e-stop is engaged, while a servo reports a fault, and on shutdown. The decision is taken in
//! the actuator thread every cycle, so its delay is bounded by one cycle, and a command going
//! stale between two cycles wakes the thread at its deadline; entering it is logged
//! with the reason and timed ([`BridgeStats::max_safe_latency_us`]: the longest delay from a
//! command going stale to the safe state being commanded). A command's age counts from its
//! arrival, as the transport's receiving thread saw it, less the time the actuator thread itself
//! was late since then ([`Tick::late`]: the host did not run it): a bridge that was not run
//! published no joint state to answer, and its lateness is not the commander's.

use std::fmt::Write as _;
use std::future::Future;
use std::mem::take;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use tellegen_dynamics::Model;
use tellegen_herkulex::units::volts_from_raw;
use tellegen_msgs::{
    ActuatorState, EStop, Heartbeat, JointState, RecoverReply, RecoverRequest, ServoStatus,
    Setpoint, Source, TorqueCommand, keys,
};
use tellegen_transport::realtime::LOOP_PRIORITY;
use tellegen_transport::setting::Invalid;
use tellegen_transport::{
    ClaimWatch, Cycle, Grantor, LeaseView, LoopHandle, LoopPublisher, LoopSpec, LoopTiming, Node,
    RobotId, RunDir, Stamp, Subscriber, Tally, Tick, TransportConfig, Wake,
};

use crate::actuators::{Actuation, Actuators, Fault, Reading, SafeState};
use crate::bus::{Bus, TakenOver, take_over};
use crate::envelope::{Breach, Envelope};
use crate::{BridgeSettings, Error, Mode, Result, StaleHold};

/// Everything the bridge needs.
#[derive(Debug, Clone)]
pub struct BridgeConfig {
    /// The robot it drives (its keys' prefix).
    pub robot: RobotId,
    /// Its instance among the bridges (its messages' header).
    pub instance: u16,
    /// The arm's model, validated.
    pub model: Model,
    /// The set file's `[bridge]`.
    pub settings: BridgeSettings,
    /// Initial pose of a simulated arm [rad or m]: `bridge.q0`, or as the set resolved it.
    pub q0: Vec<f64>,
    /// How it meets the other processes.
    pub transport: TransportConfig,
    /// The set's runtime directory, where an engaged protective stop is kept (`None`: nothing
    /// outlives the process; in-process tests).
    pub run_dir: Option<RunDir>,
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
        Ok(match take_over(&self.settings, &self.model, &self.q0)? {
            TakenOver::Ideal(arm) => arm,
            TakenOver::Sim(servos) => servos,
            TakenOver::Serial(servos) => servos,
        })
    }
}

/// What the loop did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BridgeStats {
    /// Cycles that followed a valid command.
    pub commands: u64,
    /// Commands refused (wrong size, not finite, beyond a limit).
    pub rejected: u64,
    /// Torque commands (setpoints in position mode) ignored because they did not carry the
    /// lease ([`tellegen_transport::lease`]): from a process that is not the one commander.
    pub foreign: u64,
    /// Torque commands ignored because they answered no joint state published within the
    /// command timeout.
    pub late: u64,
    /// Cycles whose torque command was beyond a drive's reach at its joint's speed, and was
    /// applied saturated ([`Envelope::saturate`]).
    pub saturated: u64,
    /// Safe actions: times the actuators stopped following commands (a hold of a late command,
    /// or the safe state).
    pub safe_entries: u64,
    /// Of those, holds of a late command (`bridge.stale_hold`).
    pub holds: u64,
    /// Longest delay from a command's deadline (`command_timeout_ms`, `brake_after_ms`) to the
    /// action it called for \[us\].
    pub max_safe_latency_us: f64,
    /// The oldest a followed command was at a cycle \[us\]: how close the stream came to the
    /// command timeout.
    pub max_command_age_us: f64,
    /// Early wake-ups, for a command that might have gone stale before the next deadline, that
    /// found a newer one: no bus cycle then (the loop's timing counts them as cycles).
    pub early_idle: u64,
    /// The loop's cycles, overruns and timing (a cycle: decide, actuate, measure, publish).
    pub timing: LoopTiming,
}

impl std::fmt::Display for BridgeStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let t = &self.timing;
        write!(
            f,
            "{} cycles ({} of them early wake-ups with nothing to do), {} commands applied ({} saturated; oldest followed {:.0} us), {} refused, {} without the lease, {} late, {} safe actions ({} holds; longest stale-to-action {:.0} us), {} overruns, {}",
            t.cycles,
            self.early_idle,
            self.commands,
            self.saturated,
            self.max_command_age_us,
            self.rejected,
            self.foreign,
            self.late,
            self.safe_entries,
            self.holds,
            self.max_safe_latency_us,
            t.overruns,
            t
        )
    }
}

/// Why the actuators are in the safe state.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Safe {
    NoCommand,
    /// The command is older than `command_timeout_ms`: held (`bridge.stale_hold`), not yet
    /// the safe state.
    Hold,
    /// The lease holder is gone (its process ended): its last command is not held.
    Lost,
    /// The command is older than `brake_after_ms`.
    Stale,
    /// A command was refused (why: [`Inputs::refused`]).
    Rejected,
    /// The e-stop is engaged (why: [`Inputs::estop_reason`]).
    EStop,
    /// The measured state left the envelope (held until a restart).
    Envelope(Breach),
    Fault(Fault),
}

/// [`Safe`] with its reason, written where it is shown (the log, the actuator state) without a
/// string of its own.
struct Why<'a>(Safe, &'a Inputs);

impl std::fmt::Display for Why<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.0 {
            Safe::NoCommand => f.write_str("no command received yet"),
            Safe::Hold => f.write_str("commands late: holding"),
            Safe::Lost if self.1.given_back => {
                f.write_str("the commander stopped (it gave its lease back)")
            }
            Safe::Lost => f.write_str("the commander is gone (its lease ended)"),
            Safe::Stale => f.write_str("commands stopped"),
            Safe::Rejected => write!(f, "command refused: {}", self.1.refused),
            Safe::EStop => write!(f, "e-stop engaged: {}", self.1.estop_reason),
            Safe::Envelope(breach) => write!(f, "{breach}"),
            Safe::Fault(fault) => write!(f, "actuator fault: {fault}"),
        }
    }
}

/// Room for a reason (a refusal, an e-stop's) before its string has to grow.
const REASON_ROOM: usize = 256;

/// Put `text` in `slot` in `slot`'s buffer or `spare`'s, and a `None` back in `spare`'s: an
/// optional string of a preallocated message changes without allocating.
fn write_text(slot: &mut Option<String>, spare: &mut String, text: Option<impl std::fmt::Display>) {
    match text {
        Some(t) => {
            let mut s = slot.take().unwrap_or_else(|| std::mem::take(spare));
            s.clear();
            let _ = write!(s, "{t}");
            *slot = Some(s);
        }
        None => {
            if let Some(s) = slot.take() {
                *spare = s;
            }
        }
    }
}

/// What the actuator thread has taken from its subscribers, in messages made at the start.
#[derive(Debug)]
struct Inputs {
    /// Decoded into, and kept only when valid.
    command: TorqueCommand,
    setpoint: Setpoint,
    estop_msg: EStop,
    /// The newest valid command: torques `tau` and the setpoint `q`, `qd` they track (a torque
    /// command's `q_d`, `qd_d`), or the setpoint alone (position mode).
    tau: Vec<f64>,
    q: Vec<f64>,
    qd: Vec<f64>,
    /// When the newest valid command arrived (`None`: none held).
    arrived: Option<Instant>,
    /// How long the actuator thread was late ([`Tick::late`]) since that arrival: the command's
    /// deadlines move by as much.
    late_since: Duration,
    /// Why the last refused command was refused, and whether one was refused since the last
    /// cycle.
    refused: String,
    refused_now: bool,
    /// Commands refused in all.
    rejected: u64,
    /// The lease, and the commands ignored for not carrying it (those of a holder that gave it
    /// back are ignored uncounted: sent as it stopped).
    lease: LeaseView,
    /// In position mode, the setpoint lease (one planner per robot), and the setpoints ignored
    /// for not carrying it.
    setpoint_lease: Option<LeaseView>,
    unleased_setpoints: Tally,
    /// The lease the newest valid torque command carried (`None`: its sender is known to be
    /// gone).
    held_lease: Option<u64>,
    /// Whether the lease of the newest command was given back by its holder
    /// ([`LeaseView::given_back`]): an orderly stop, not a lost commander.
    given_back: bool,
    foreign: Tally,
    /// The commands ignored for answering no recent joint state, and how many joint states back
    /// a command may answer (`ceil(command timeout / period) + 1`).
    late: Tally,
    max_lag: u64,
    /// The e-stop is engaged, for this reason.
    estop: bool,
    estop_reason: String,
}

impl Inputs {
    fn new(
        stamp: &Stamp,
        n: usize,
        lease: LeaseView,
        setpoint_lease: Option<LeaseView>,
        max_lag: u64,
    ) -> Inputs {
        Inputs {
            command: TorqueCommand {
                header: stamp.header(0),
                mode: tellegen_msgs::ControlMode::Hold,
                state_seq: 0,
                lease: 0,
                tau: Vec::with_capacity(n),
                q_d: Vec::with_capacity(n),
                qd_d: Vec::with_capacity(n),
            },
            setpoint: Setpoint {
                header: stamp.header(0),
                task: 0,
                t_ns: 0,
                lease: 0,
                q: Vec::with_capacity(n),
                qd: Vec::with_capacity(n),
                qdd: Vec::with_capacity(n),
            },
            estop_msg: EStop {
                header: stamp.header(0),
                engaged: false,
                reason: String::with_capacity(REASON_ROOM),
            },
            tau: vec![0.0; n],
            q: vec![0.0; n],
            qd: vec![0.0; n],
            arrived: None,
            late_since: Duration::ZERO,
            refused: String::with_capacity(REASON_ROOM),
            refused_now: false,
            rejected: 0,
            lease,
            setpoint_lease,
            unleased_setpoints: Tally::default(),
            held_lease: None,
            given_back: false,
            foreign: Tally::default(),
            late: Tally::default(),
            max_lag,
            estop: false,
            estop_reason: String::with_capacity(REASON_ROOM),
        }
    }

    /// A command that arrived `at`, taken at `tick`, valid or not (then [`Inputs::refused`] says
    /// why): held (its torques, if it has any, and its setpoint copied), or refused (dropping the
    /// one held).
    fn offer(
        &mut self,
        valid: bool,
        tau: Option<&[f64]>,
        q: &[f64],
        qd: &[f64],
        at: Instant,
        tick: &Tick,
    ) {
        if valid {
            if let Some(t) = tau {
                self.tau.copy_from_slice(t);
            }
            self.q.copy_from_slice(q);
            self.qd.copy_from_slice(qd);
            self.arrived = Some(at);
            // of this cycle's lateness, what came after the command's arrival
            self.late_since = tick.late.min(tick.now.saturating_duration_since(at));
        } else {
            self.arrived = None;
            self.refused_now = true;
            self.rejected += 1;
        }
    }

    /// Everything queued since the last cycle, checked against the model. A command's age counts
    /// from its arrival in the transport's receiving thread, not from this cycle, less the
    /// actuator thread's lateness since (`tick`'s, added to the held command's). A torque
    /// command is considered only if it carries the lease and answers one of the joint states
    /// published in the last `max_lag` cycles; the others are ignored (counted, logged), which
    /// leaves the one held to go stale.
    /// `published`: the sequence number of the newest joint state published (none yet: no
    /// command can answer one). `modes`: each joint's ([`BridgeSettings::modes`]); a joint in
    /// position mode gets its setpoint checked against its limits.
    fn take(
        &mut self,
        ports: &Ports,
        model: &Model,
        (mode, modes): (Mode, &[Mode]),
        tick: &Tick,
        published: Option<u64>,
    ) {
        let now = tick.now;
        self.late_since += tick.late;
        while let Some(at) = ports.commands.try_recv_into(&mut self.command) {
            if mode == Mode::Torque {
                let c = &self.command;
                if !self.lease.carries(c.lease) {
                    if !self.lease.given_back(c.lease) {
                        self.foreign.note(Some(&c.header));
                    }
                    continue;
                }
                if !published.is_some_and(|p| c.state_seq <= p && p - c.state_seq <= self.max_lag) {
                    self.late.note(Some(&c.header));
                    continue;
                }
                // beyond the drive's reach is not refused but saturated, before it is applied
                let why = &mut self.refused;
                let valid = check_joint_values(model, &c.tau, "torque", why, |_, _| None)
                    && check_joint_values(model, &c.q_d, "goal position", why, |i, j| {
                        positioned_within(modes, i, j)
                    })
                    && check_joint_values(model, &c.qd_d, "goal velocity", why, |_, _| None);
                let c = &mut self.command;
                let (tau, q, qd) = (take(&mut c.tau), take(&mut c.q_d), take(&mut c.qd_d));
                self.offer(valid, Some(&tau), &q, &qd, at, tick);
                (self.command.tau, self.command.q_d, self.command.qd_d) = (tau, q, qd);
                // the token it carried, which the check above found current
                self.held_lease = Some(self.command.lease);
            }
        }
        while let Some(at) = ports.setpoints.try_recv_into(&mut self.setpoint) {
            if mode == Mode::Position {
                let s = &self.setpoint;
                if let Some(l) = &self.setpoint_lease
                    && !l.carries(s.lease)
                {
                    if !l.given_back(s.lease) {
                        self.unleased_setpoints.note(Some(&s.header));
                    }
                    continue;
                }
                let why = &mut self.refused;
                let valid = check_joint_values(model, &s.q, "position", why, |_, j| {
                    Some((j.limits.lower, j.limits.upper))
                }) && check_joint_values(model, &s.qd, "velocity", why, |_, _| None);
                let (q, qd) = (take(&mut self.setpoint.q), take(&mut self.setpoint.qd));
                self.offer(valid, None, &q, &qd, at, tick);
                (self.setpoint.q, self.setpoint.qd) = (q, qd);
            }
        }
        self.foreign
            .report(now, "ignored without the lease", "torque command(s)");
        self.unleased_setpoints
            .report(now, "ignored without the setpoint lease", "setpoint(s)");
        self.late.report(
            now,
            "ignored, answering no recent joint state",
            "torque command(s)",
        );
        while ports.estops.try_recv_into(&mut self.estop_msg).is_some() {
            let e = &self.estop_msg;
            self.estop = e.engaged;
            if e.engaged && self.estop_reason != e.reason {
                self.estop_reason.clear();
                self.estop_reason.push_str(&e.reason);
            }
        }
    }
}

/// Joint `i`'s position limits if it is in position mode (`modes`), its goal then held to them.
fn positioned_within(modes: &[Mode], i: usize, j: &tellegen_dynamics::Joint) -> Option<(f64, f64)> {
    (modes.get(i) == Some(&Mode::Position)).then_some((j.limits.lower, j.limits.upper))
}

/// Whether `v` holds one finite value per joint of `model`, joint i's within its `limits(i,
/// joint)` (a setpoint: the position limits); if not, why, in `why` (left as it was otherwise:
/// a valid command after a refused one in the same cycle does not blank its reason).
fn check_joint_values(
    model: &Model,
    v: &[f64],
    what: &str,
    why: &mut String,
    limits: impl Fn(usize, &tellegen_dynamics::Joint) -> Option<(f64, f64)>,
) -> bool {
    let n = model.nv();
    let mut say = |reason: std::fmt::Arguments| {
        why.clear();
        let _ = why.write_fmt(reason);
        false
    };
    if v.len() != n {
        return say(format_args!("{} {what} values for {n} joints", v.len()));
    }
    for (i, (x, j)) in v.iter().zip(&model.joints).enumerate() {
        if !x.is_finite() {
            return say(format_args!("joint {i}: {what} {x} is not finite"));
        }
        if let Some((lo, hi)) = limits(i, j)
            && !(lo..=hi).contains(x)
        {
            return say(format_args!(
                "joint {i}: {what} {x} outside the limits {lo}..={hi}"
            ));
        }
    }
    true
}

/// What the actuator thread reads and writes.
struct Ports {
    commands: Subscriber<TorqueCommand>,
    setpoints: Subscriber<Setpoint>,
    estops: Subscriber<EStop>,
    state: LoopPublisher<JointState>,
    /// What the actuators do, on change and every [`ACTUATOR_STATE_EVERY`].
    actuator_state: LoopPublisher<ActuatorState>,
    /// One per servo, every [`STATUS_EVERY`] cycles (none on the ideal bus).
    status: Vec<LoopPublisher<ServoStatus>>,
    heartbeat: LoopPublisher<Heartbeat>,
    stamp: Stamp,
}

/// How often the actuator state is published when nothing changes (a tool that engaged the
/// e-stop waits for it as confirmation).
const ACTUATOR_STATE_EVERY: Duration = Duration::from_millis(100);

/// How long `tellegen recover` waits for the loop (which rewrites every servo's registers).
const RECOVER_ANSWER: Duration = Duration::from_secs(5);

/// How long a recovery may take to bring every joint back inside its limits; then the limits
/// are restored whatever (a joint still outside breaches the envelope again).
pub(crate) const RECOVERY_TIME: Duration = Duration::from_secs(30);

/// Past a command's stale deadline when the loop wakes for it (sleeps end a little late, never
/// early, but `now > deadline` must hold).
const STALE_SLACK: Duration = Duration::from_micros(20);

/// Run the bridge until `shutdown` completes.
pub async fn run(config: BridgeConfig, shutdown: impl Future<Output = ()>) -> Result<BridgeStats> {
    config.validate()?;
    // the bus first: a bridge announces itself live only once it holds its actuators
    let actuators = config.actuators()?;
    let robot = config.robot.clone();
    let b = &config.settings;
    let node = Node::open(
        &config.transport,
        robot.clone(),
        Source::Bridge,
        config.instance,
    )
    .await?
    .with_realtime_readers(b.realtime);
    let stamp = node.stamp();
    let mut status = Vec::new();
    let mut statuses = Vec::new();
    if b.bus != Bus::Ideal {
        for j in &b.joints(config.model.nv()) {
            status.push(
                node.loop_publisher(&keys::servo_status(&robot, j.id))
                    .await?,
            );
            statuses.push(ServoStatus {
                header: stamp.header(0),
                servo_id: j.id,
                temperature_raw: 0,
                voltage_v: 0.0,
                status_error: 0,
                status_detail: 0,
                checksum_errors: 0,
                timeouts: 0,
                torque_on: false,
            });
        }
    }
    let ports = Ports {
        commands: node.subscriber(&keys::torque_command(&robot)).await?,
        setpoints: node.subscriber(&keys::setpoint(&robot)).await?,
        estops: node.subscriber(&keys::estop(&robot)).await?,
        state: node.loop_publisher(&keys::joint_state(&robot)).await?,
        actuator_state: node.loop_publisher(&keys::actuator_state(&robot)).await?,
        status,
        heartbeat: node
            .loop_publisher(&keys::heartbeat(&robot, Source::Bridge))
            .await?,
        stamp: stamp.clone(),
    };
    let n = config.model.nv();
    let joints = b.joints(n);
    let motor = b.motor();
    let damping = match (b.safe_state, &b.bus) {
        (SafeState::Free, _) => None,
        (SafeState::Brake, Bus::Ideal) => Some(vec![b.brake_damping; n]),
        (SafeState::Brake, _) => Some(Envelope::servo_damping(&joints, motor)),
    };
    let envelope = Envelope::new(
        &config.model,
        &joints,
        motor,
        damping,
        b.position_margin,
        b.speed_margin,
    );
    // the one commander: torque commands count only with the lease this bridge grants
    let grantor = Grantor::serve(&node, &keys::torque_lease(&robot)).await?;
    let max_lag = (b.command_timeout().as_secs_f64() / b.period().as_secs_f64()).ceil() as u64 + 1;
    // in position mode the setpoints are its commands: one planner, by the setpoint lease
    let setpoint_grantor = match b.mode {
        Mode::Position => Some(Grantor::serve(&node, &keys::setpoint_lease(&robot)).await?),
        Mode::Torque => None,
    };
    let mut inputs = Inputs::new(
        &stamp,
        n,
        grantor.view(),
        setpoint_grantor.as_ref().map(Grantor::view),
        max_lag,
    );
    // a stop engaged before this process started holds (it is released on purpose only)
    if let Some(reason) = RunDir::engaged_stop(config.run_dir.as_ref())? {
        tracing::warn!(
            "the protective stop is engaged ({reason}): the servos stay braked until \
             `tellegen estop --release`"
        );
        inputs.estop = true;
        inputs.estop_reason.push_str(&reason);
    }
    // recovery without a restart: asked on the queryable, done by the loop, answered from it
    let recover = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let (recovered_tx, mut recovered_rx) = tokio::sync::mpsc::channel(1);
    let recoveries = node
        .queryable::<RecoverRequest, RecoverReply>(&keys::recover(&robot))
        .await?;
    let answering = {
        let (recover, stamp) = (recover.clone(), stamp.clone());
        tokio::spawn(async move {
            let mut seq = 0;
            while let Ok(req) = recoveries.recv().await {
                // (an answer to a request that timed out is not this one's)
                while recovered_rx.try_recv().is_ok() {}
                recover.store(true, Ordering::Release);
                let answer = match tokio::time::timeout(RECOVER_ANSWER, recovered_rx.recv()).await {
                    Ok(Some(a)) => a,
                    _ => Err("the bridge's loop did not answer".into()),
                };
                seq += 1;
                let (report, refused) = match answer {
                    Ok(r) => (r, None),
                    Err(e) => (String::new(), Some(e)),
                };
                let reply = RecoverReply {
                    header: stamp.header(seq),
                    report,
                    refused,
                };
                let _ = req.reply(&reply).await;
            }
        })
    };
    let modes = b.modes(n);
    if modes.iter().any(|m| *m != b.mode) {
        let name = |i: usize| config.model.joints[i].name.as_str();
        let positioned: Vec<&str> = (0..n)
            .filter(|i| modes[*i] == Mode::Position)
            .map(name)
            .collect();
        tracing::info!(
            "in position mode on their servos' own controllers, to the setpoint the torques track: {}",
            positioned.join(", ")
        );
    }
    let body = BridgeLoop {
        bus_cycled_at: None,
        heartbeat_due: false,
        reading: Reading::with_capacity(n, actuators.servos()),
        actuators,
        model: config.model.clone(),
        mode: b.mode,
        modes,
        timeout: b.command_timeout(),
        brake_after: b.brake_after(),
        stale_hold: b.stale_hold,
        hold_q: vec![0.0; n],
        zeros: vec![0.0; n],
        torque_claim: match (&config.run_dir, b.mode) {
            (Some(dir), Mode::Torque) => Some(dir.watch("torque")?),
            _ => None,
        },
        torque_claimed: false,
        recover,
        recovered: recovered_tx,
        recovering: None,
        inputs,
        joint_state: JointState {
            header: stamp.header(0),
            measured_ns: 0,
            q: vec![0.0; n],
            qd: vec![0.0; n],
            stale: vec![false; n],
        },
        actuator_state: ActuatorState {
            header: stamp.header(0),
            safe: None,
            estop: None,
        },
        spare: [
            String::with_capacity(REASON_ROOM),
            String::with_capacity(REASON_ROOM),
        ],
        statuses,
        beat: Heartbeat {
            header: stamp.header(0),
            rate_hz: b.rate_hz,
            overruns: 0,
            loop_p99_us: 0.0,
        },
        ports,
        safe: Some(Safe::NoCommand),
        fault: None,
        envelope,
        breach: None,
        state_published: None,
        state_seq: None,
        applied: vec![0.0; n],
        saturated: Tally::default(),
        stats: BridgeStats::default(),
    };
    tracing::info!(robot = %robot, rate_hz = b.rate_hz, bus = %b.bus, mode = ?b.mode, "bridge running");
    let spec = LoopSpec {
        name: "bridge-actuators".into(),
        period: b.period(),
        priority: b.realtime.then_some(LOOP_PRIORITY),
    };
    // the body's own error as it is, the runner's (start, panic) as `Error::Loop`
    let (stats, _) = LoopHandle::run_until(spec, body, shutdown)
        .await
        .map_err(|e| e.into_body_error(|e| Error::Loop(Box::new(e))))?;
    tracing::info!(%stats, "bridge stopped");
    answering.abort();
    drop((grantor, setpoint_grantor));
    node.close().await?;
    Ok(stats)
}

/// The actuator loop: the actuators, the ports, and every message it reads or writes, made once.
struct BridgeLoop {
    actuators: Box<dyn Actuators>,
    /// When the last bus cycle began (an early wake-up with nothing to do makes none).
    bus_cycled_at: Option<Instant>,
    /// A second of timing completed at such a wake-up: its heartbeat goes with the next cycle.
    heartbeat_due: bool,
    model: Model,
    mode: Mode,
    /// Each joint's mode ([`BridgeSettings::modes`]).
    modes: Vec<Mode>,
    /// The two stages of the stale response: hold, then the safe state.
    timeout: Duration,
    brake_after: Duration,
    stale_hold: StaleHold,
    /// The measured pose when the hold began (`StaleHold::Position`), and no speed.
    hold_q: Vec<f64>,
    zeros: Vec<f64>,
    /// The torque role's claim on this host, watched while commands are followed, and whether
    /// it was held at the last look: a local torque process that ends is seen at the next
    /// cycle (a remote one by its liveliness token only).
    torque_claim: Option<ClaimWatch>,
    torque_claimed: bool,
    /// `tellegen recover`: asked (set by the queryable's task), answered here; the recovery
    /// under way, since when.
    recover: Arc<std::sync::atomic::AtomicBool>,
    recovered: tokio::sync::mpsc::Sender<std::result::Result<String, String>>,
    recovering: Option<Instant>,
    ports: Ports,
    inputs: Inputs,
    reading: Reading,
    joint_state: JointState,
    actuator_state: ActuatorState,
    /// The buffers of the actuator state's strings while they are `None`.
    spare: [String; 2],
    statuses: Vec<ServoStatus>,
    beat: Heartbeat,
    /// Why the actuators are safe (`None`: following commands).
    safe: Option<Safe>,
    fault: Option<Fault>,
    envelope: Envelope,
    /// The first breach of the envelope, held until the bridge is restarted.
    breach: Option<Breach>,
    state_published: Option<Instant>,
    /// The sequence number of the newest joint state published.
    state_seq: Option<u64>,
    /// The torques applied: the command's, saturated to the drives' reach.
    applied: Vec<f64>,
    saturated: Tally,
    stats: BridgeStats,
}

impl BridgeLoop {
    /// When the next cycle is due: a command that goes stale before the grid's next deadline
    /// wakes the loop at that moment (the safe state does not wait for the grid), a breach at
    /// once.
    fn wake(
        &self,
        now: Instant,
        hold_at: Option<Instant>,
        brake_at: Option<Instant>,
        breached: bool,
    ) -> Wake {
        match (self.safe, hold_at, brake_at) {
            _ if breached => Wake::At(now),
            (None, Some(d), _) => Wake::At(d + STALE_SLACK),
            (Some(Safe::Hold | Safe::Lost), _, Some(d)) if d > now => Wake::At(d + STALE_SLACK),
            _ => Wake::Grid,
        }
    }

    /// The actuator state, on change (the reasons written anew) and every
    /// [`ACTUATOR_STATE_EVERY`] (as it was).
    fn publish_actuator_state(&mut self, now: Instant, changed: bool) -> Result<()> {
        let due = self
            .state_published
            .is_none_or(|t| now.duration_since(t) >= ACTUATOR_STATE_EVERY);
        if !(changed || due) {
            return Ok(());
        }
        if changed || self.state_published.is_none() {
            let (state, spare, i) = (&mut self.actuator_state, &mut self.spare, &self.inputs);
            write_text(&mut state.safe, &mut spare[0], self.safe.map(|s| Why(s, i)));
            let estop = i.estop.then_some(&i.estop_reason);
            write_text(&mut state.estop, &mut spare[1], estop);
        }
        self.state_published = Some(now);
        self.ports.actuator_state.put_now(&mut self.actuator_state);
        Ok(())
    }

    /// The status of the servo whose condition was read this cycle (one every
    /// [`crate::actuators::STATUS_EVERY`] cycles, round robin); once a second the heartbeat.
    fn publish_status(&mut self, tick: &Tick) -> Result<()> {
        let p = &mut self.ports;
        // a servo's status goes out when its condition was read: each message tells what the
        // servo did at a read after the one before (a stop is read back, not assumed)
        if let Some(k) = self.reading.condition_read
            && let (Some(publisher), Some(msg), Some(s)) = (
                p.status.get_mut(k),
                self.statuses.get_mut(k),
                self.reading.servos.get(k),
            )
        {
            msg.temperature_raw = s.temperature_raw;
            msg.voltage_v = volts_from_raw(s.voltage_raw);
            msg.status_error = s.status.error.bits();
            msg.status_detail = s.status.detail.bits();
            msg.checksum_errors = s.frame_errors;
            msg.timeouts = s.failures;
            msg.torque_on = s.torque_on;
            publisher.put_now(msg);
        }
        if std::mem::take(&mut self.heartbeat_due) || tick.second_completed {
            self.beat.overruns = tick.overruns();
            self.beat.loop_p99_us = tick.last_second().work.p99_us;
            p.heartbeat.put_now(&mut self.beat);
        }
        Ok(())
    }

    /// `tellegen recover`: refused while the protective stop holds; else the actuators cleared
    /// ([`Actuators::recover`]), the envelope's hold released, and the joints outside their
    /// limits allowed back in ([`Envelope::recover_from`]) for [`RECOVERY_TIME`].
    fn recover_now(&mut self, now: Instant) -> std::result::Result<String, String> {
        if self.inputs.estop {
            return Err(format!(
                "the protective stop is engaged ({}): release it first (`tellegen estop --release`)",
                self.inputs.estop_reason
            ));
        }
        let outside = self.envelope.recover_from(&self.reading.q);
        let report = match self.actuators.recover(&outside) {
            Ok(r) => r,
            Err(e) => {
                // no recovery under way: the envelope is the limits and margin alone
                self.envelope.end_recovery();
                return Err(format!("recovery failed: {e}"));
            }
        };
        let joints: Vec<String> = outside
            .iter()
            .enumerate()
            .filter(|(_, o)| **o)
            .map(|(k, _)| format!("{k} (at {:.4})", self.reading.q[k]))
            .collect();
        self.breach = None;
        self.fault = None;
        self.recovering = (!joints.is_empty()).then_some(now);
        let back = match joints.is_empty() {
            true => "every joint is inside its limits".to_owned(),
            false => format!(
                "joint(s) {} outside their limits may be driven back inside within {RECOVERY_TIME:?}, never further out",
                joints.join(", ")
            ),
        };
        tracing::warn!("recovery: {report}; {back}");
        Ok(format!("{report}; {back}"))
    }
}

impl Cycle for BridgeLoop {
    type Error = Error;
    type Report = BridgeStats;

    /// Decide, actuate, measure, publish.
    fn cycle(&mut self, tick: &Tick) -> Result<Wake> {
        let now = tick.now;
        if self.recover.swap(false, Ordering::AcqRel) {
            let answer = self.recover_now(now);
            let _ = self.recovered.try_send(answer);
        }
        if let Some(since) = self.recovering {
            let back = self.envelope.recovering(&self.reading.q);
            if back || now.duration_since(since) > RECOVERY_TIME {
                self.envelope.end_recovery();
                self.actuators.restore()?;
                self.recovering = None;
                match back {
                    true => tracing::info!(
                        "recovered: every joint inside its limits, the servos keep their envelope again"
                    ),
                    false => tracing::error!(
                        "recovery ended after {RECOVERY_TIME:?} with a joint still outside its limits: the servos keep their envelope again"
                    ),
                }
            }
        }
        let published = self.state_seq;
        let modes = (self.mode, self.modes.as_slice());
        self.inputs
            .take(&self.ports, &self.model, modes, tick, published);
        self.stats.rejected = self.inputs.rejected;
        let arrived = self.inputs.arrived;
        let since = arrived.map(|t| t + self.inputs.late_since);
        let hold_at = since.map(|t| t + self.timeout);
        let brake_at = since.map(|t| t + self.brake_after);
        let late = hold_at.filter(|d| now > *d);
        let expired = brake_at.filter(|d| now > *d);
        // the lease of the newest command given back by its holder: an orderly stop (kept
        // once its command is forgotten, until a command of another lease comes)
        if let Some(held) = self.inputs.held_lease {
            self.inputs.given_back = self.inputs.lease.given_back(held);
        }
        // the torque process on this host ended (the kernel released its claim): its lease
        // goes with it at once, before its liveliness token is seen to vanish
        if let Some(w) = &self.torque_claim
            && self.mode == Mode::Torque
            && arrived.is_some()
        {
            let held = w.held();
            if self.torque_claimed && !held && self.inputs.held_lease.is_some() {
                if !self.inputs.given_back {
                    tracing::warn!("the torque process on this host has ended");
                }
                self.inputs.held_lease = None;
            }
            self.torque_claimed = held;
        }
        // the lease lapsed or passed on since the command held arrived: its sender is gone
        let lost = self.mode == Mode::Torque
            && arrived.is_some()
            && self.inputs.held_lease != Some(self.inputs.lease.current());
        let refused = std::mem::take(&mut self.inputs.refused_now);
        let wanted = match (self.inputs.estop, refused, &self.fault, arrived) {
            (true, ..) => Some(Safe::EStop),
            _ if self.breach.is_some() => self.breach.map(Safe::Envelope),
            (false, true, ..) => Some(Safe::Rejected),
            (false, false, Some(f), _) => Some(Safe::Fault(*f)),
            (false, false, None, None) => Some(self.safe.unwrap_or(Safe::Stale)),
            // (a gone commander's arm is braked already, unless its pose was held)
            _ if expired.is_some()
                && !(self.safe == Some(Safe::Lost) && self.stale_hold == StaleHold::Last) =>
            {
                Some(Safe::Stale)
            }
            _ if lost => Some(Safe::Lost),
            _ if late.is_some() => Some(Safe::Hold),
            _ => None,
        };
        let changed = wanted != self.safe;
        if !tick.on_grid && !changed {
            // woken early for a command that might have gone stale, and a newer one came (or
            // the safe state it would bring holds already): no bus cycle off the grid, or the
            // bus runs as fast as its transactions allow whenever commands arrive just after
            // the bridge's deadline (measured: 720 cycles a second at 500 Hz)
            self.stats.early_idle += 1;
            // a second that completed here is reported at the next bus cycle
            self.heartbeat_due |= tick.second_completed;
            return Ok(self.wake(now, hold_at, brake_at, false));
        }
        if changed {
            let holding = matches!(self.safe, Some(Safe::Hold | Safe::Lost));
            self.safe = wanted;
            match wanted {
                Some(why) => {
                    self.stats.safe_entries += 1;
                    if why == Safe::Hold {
                        self.stats.holds += 1;
                    }
                    if matches!(why, Safe::Hold | Safe::Lost) && !holding {
                        self.hold_q.copy_from_slice(&self.reading.q);
                    }
                    let deadline = match why {
                        Safe::Hold => late,
                        Safe::Stale => expired,
                        _ => None,
                    };
                    if let Some(d) = deadline {
                        let late = now.duration_since(d).as_secs_f64() * 1e6;
                        self.stats.max_safe_latency_us = self.stats.max_safe_latency_us.max(late);
                    }
                    let why_text = Why(why, &self.inputs);
                    match (why, self.stale_hold) {
                        // the commander stopped in order: nothing went wrong
                        (Safe::Lost, StaleHold::Position) if self.inputs.given_back => {
                            tracing::info!("actuators holding: {why_text}")
                        }
                        (Safe::Lost, _) if self.inputs.given_back => {
                            tracing::info!("actuators to the safe state: {why_text}")
                        }
                        (Safe::Hold, _) | (Safe::Lost, StaleHold::Position) => {
                            tracing::warn!("actuators holding: {why_text}")
                        }
                        _ => tracing::warn!("actuators to the safe state: {why_text}"),
                    }
                }
                None => tracing::info!("actuators following commands"),
            }
        }
        self.publish_actuator_state(now, changed)?;
        let i = &self.inputs;
        let actuation = match (self.safe, arrived, self.mode, self.stale_hold) {
            (None | Some(Safe::Hold), Some(_), Mode::Torque, StaleHold::Last)
            | (None, Some(_), Mode::Torque, _) => {
                self.applied.copy_from_slice(&i.tau);
                let saturated = self.envelope.saturate(&mut self.applied, &self.reading.qd);
                self.saturated.observe(
                    saturated,
                    now,
                    "saturated at the drives' torque-speed limits",
                    "command(s)",
                );
                Actuation::Torque {
                    tau: &self.applied,
                    // a joint in position mode: its last goal, reached and held
                    q: &i.q,
                    qd: match self.safe {
                        None => &i.qd,
                        Some(_) => &self.zeros,
                    },
                }
            }
            (None, Some(_), Mode::Position, _) => Actuation::Position { q: &i.q, qd: &i.qd },
            // the last setpoint, reached and held
            (Some(Safe::Hold), Some(_), Mode::Position, StaleHold::Last) => Actuation::Position {
                q: &i.q,
                qd: &self.zeros,
            },
            (Some(Safe::Hold | Safe::Lost), Some(_), _, StaleHold::Position) => {
                Actuation::Position {
                    q: &self.hold_q,
                    qd: &self.zeros,
                }
            }
            _ => Actuation::Safe,
        };
        if self.safe.is_none() {
            self.stats.commands += 1;
            if let Some(t) = arrived {
                let age = now.duration_since(t).as_secs_f64() * 1e6;
                self.stats.max_command_age_us = self.stats.max_command_age_us.max(age);
            }
        }
        let dt = self
            .bus_cycled_at
            .map_or(tick.since_last, |t| now.duration_since(t))
            .as_secs_f64();
        self.bus_cycled_at = Some(now);
        self.actuators.cycle(actuation, dt, &mut self.reading)?;
        if self.reading.fault != self.fault {
            if let Some(f) = &self.reading.fault {
                tracing::error!("{f}");
            }
            self.fault = self.reading.fault;
        }
        let mut breached = false;
        if self.breach.is_none()
            && let Some(b) = self.envelope.check(&self.reading.q, &self.reading.qd)
        {
            tracing::error!("{b}: every servo to the safe state until the bridge restarts");
            self.breach = Some(b);
            breached = true;
        }
        let p = &mut self.ports;
        let js = &mut self.joint_state;
        js.measured_ns = p.stamp.now_ns();
        js.q.copy_from_slice(&self.reading.q);
        js.qd.copy_from_slice(&self.reading.qd);
        js.stale.copy_from_slice(&self.reading.stale);
        p.state.put_now(js);
        self.state_seq = Some(js.header.seq);
        self.publish_status(tick)?;
        Ok(self.wake(now, hold_at, brake_at, breached))
    }

    /// The actuators go with the loop: their `Drop` leaves them in the safe state.
    fn finish(self, timing: &LoopTiming) -> BridgeStats {
        BridgeStats {
            foreign: self.inputs.foreign.count() + self.inputs.unleased_setpoints.count(),
            late: self.inputs.late.count(),
            saturated: self.saturated.count(),
            timing: *timing,
            ..self.stats
        }
    }
}
