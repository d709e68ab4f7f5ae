//! `run(config, shutdown)`: the periodic loop over the transport.
//!
//! The loop is a [`Cycle`] on the transport's loop runner ([`LoopHandle`]): its own thread
//! (real-time priority if allowed), absolute deadlines, timing in bounded memory. Each cycle
//! takes the queued joint states and setpoints without waiting, decoding them into messages made
//! at the start, and publishes from preallocated messages: nothing is allocated once it runs. The
//! async side only opens the node and waits for shutdown.

use std::future::Future;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use tellegen_dynamics::Model;
use tellegen_msgs::{
    ControlMode, EStop, Heartbeat, JointReactions, JointState, Setpoint, Source, TorqueCommand,
    keys,
};
use tellegen_transport::realtime::LOOP_PRIORITY;
use tellegen_transport::{
    Cycle, Grantor, Holder, LeaseView, LoopHandle, LoopPublisher, LoopSpec, LoopTiming, Node,
    RobotId, RunDir, Subscriber, Tally, Tick, TransportConfig, Wake,
};

use crate::{Controller, Error, Result, TorqueSettings};

/// Everything the torque process needs.
#[derive(Debug, Clone)]
pub struct TorqueConfig {
    /// The robot it commands (its keys' prefix).
    pub robot: RobotId,
    /// Its instance among the torque processes (its messages' header, [`tellegen_msgs::Header`]).
    pub instance: u16,
    /// A validated model (loading refuses invalid files, so the process never starts with one).
    pub model: Model,
    /// The set file's `[torque]`.
    pub settings: TorqueSettings,
    /// How it meets the other processes (Zenoh, and iceoryx2 for the control loop).
    pub transport: TransportConfig,
    /// The set's runtime directory, where an engaged protective stop is kept (`None`: nothing
    /// outlives the process; in-process tests).
    pub run_dir: Option<RunDir>,
    /// Serve the setpoint lease (one planner per robot): the setpoints' consumer does, this
    /// process when the bridge follows torque commands, the bridge in position mode.
    pub grants_setpoint_lease: bool,
}

/// What the loop did (returned at shutdown; its timing is summarised in the heartbeats).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LoopStats {
    /// Torque commands published.
    pub commands: u64,
    /// Cycles without a fresh joint state.
    pub stale_cycles: u64,
    /// Messages dropped for the wrong number of joints or values that are not finite.
    pub rejected: u64,
    /// Commands saturated at a joint's effort limit (the model's `limits.effort`).
    pub saturated: u64,
    /// The loop's timing (periods, work, late cycles).
    pub timing: LoopTiming,
}

impl std::fmt::Display for LoopStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let t = &self.timing;
        write!(
            f,
            "{} cycles, {} commands ({} saturated), {} stale cycles, {} overruns, {}",
            t.cycles, self.commands, self.saturated, self.stale_cycles, t.overruns, t
        )
    }
}

/// Run the torque process until `shutdown` completes.
pub async fn run(config: TorqueConfig, shutdown: impl Future<Output = ()>) -> Result<LoopStats> {
    let t = &config.settings;
    t.validate(&config.model)?;
    let n = config.model.nv();
    let controller = Controller::new(config.model.clone(), t.gains(n), t.mode)?;
    let robot = config.robot.clone();
    let node = Node::open(
        &config.transport,
        robot.clone(),
        Source::Torque,
        config.instance,
    )
    .await?
    .with_realtime_readers(t.realtime);
    let stamp = node.stamp();
    // a stop engaged before this process started holds (it is released on purpose only)
    let stopped = RunDir::engaged_stop(config.run_dir.as_ref())?;
    if let Some(reason) = &stopped {
        tracing::warn!("the protective stop is engaged ({reason}): commanding nothing");
    }
    // the one commander: the bridge's lease, without which its commands are ignored
    let lease = Holder::acquire(&node, &keys::torque_lease(&robot));
    // and one planner: the setpoint lease, which this process grants when it follows setpoints,
    // once it holds the torque lease (a second torque process, refused that, never grants it)
    let setpoint_lease = config.grants_setpoint_lease.then(LeaseView::default);
    let body = TorqueLoop {
        estops: node.subscriber(&keys::estop(&robot)).await?,
        estop: EStop {
            header: stamp.header(0),
            engaged: false,
            reason: String::with_capacity(256),
        },
        stopped: stopped.is_some(),
        lease: lease.token(),
        unleased_reported: false,
        setpoint_lease: setpoint_lease.clone(),
        unleased_setpoints: Tally::default(),
        predicted: Tally::default(),
        states: node.subscriber(&keys::joint_state(&robot)).await?,
        setpoints: node.subscriber(&keys::setpoint(&robot)).await?,
        torque: node.loop_publisher(&keys::torque_command(&robot)).await?,
        reactions: node.loop_publisher(&keys::reactions(&robot)).await?,
        heartbeat: node
            .loop_publisher(&keys::heartbeat(&robot, Source::Torque))
            .await?,
        settings: t.clone(),
        controller,
        state: Received::new(JointState {
            header: stamp.header(0),
            measured_ns: 0,
            q: vec![0.0; n],
            qd: vec![0.0; n],
            stale: Vec::with_capacity(n),
        }),
        setpoint: Received::new(Setpoint {
            header: stamp.header(0),
            task: 0,
            t_ns: 0,
            lease: 0,
            q: vec![0.0; n],
            qd: vec![0.0; n],
            qdd: vec![0.0; n],
        }),
        hold: vec![0.0; n],
        holding: false,
        zeros: vec![0.0; n],
        effort: config
            .model
            .joints
            .iter()
            .map(|j| j.limits.effort.unwrap_or(f64::INFINITY))
            .collect(),
        saturated: Tally::default(),
        command: TorqueCommand {
            header: stamp.header(0),
            mode: ControlMode::Hold,
            state_seq: 0,
            lease: 0,
            tau: vec![0.0; n],
            q_d: vec![0.0; n],
            qd_d: vec![0.0; n],
        },
        wrenches: JointReactions {
            header: stamp.header(0),
            state_seq: 0,
            wrenches: vec![[0.0; 6]; n],
        },
        beat: Heartbeat {
            header: stamp.header(0),
            rate_hz: t.rate_hz,
            overruns: 0,
            loop_p99_us: 0.0,
        },
        stats: LoopStats::default(),
        stale_reported: false,
        planner_lost: false,
    };
    tracing::info!(robot = %robot, rate_hz = t.rate_hz, mode = ?t.mode, "torque process running");
    let spec = LoopSpec {
        name: "torque-loop".into(),
        period: t.period(),
        priority: t.realtime.then_some(LOOP_PRIORITY),
    };
    // a live holder of the lease ends this process: it is not the robot's commander
    let refused = lease.refused();
    let (refused_tx, mut refusal) = tokio::sync::oneshot::channel();
    let until = async move {
        tokio::select! {
            _ = shutdown => {}
            e = refused => { let _ = refused_tx.send(e); }
        }
    };
    let token = lease.token();
    let grant_setpoints = async {
        let Some(view) = setpoint_lease else {
            return std::future::pending().await;
        };
        while token.load(Ordering::Acquire) == 0 {
            tokio::time::sleep(std::time::Duration::from_millis(5)).await;
        }
        let key = keys::setpoint_lease(&robot);
        let _grantor = Grantor::serve_into(&node, &key, view).await?;
        std::future::pending::<Result<std::convert::Infallible>>().await
    };
    // the body's own error as it is, the runner's (start, panic) as `Error::Loop`
    let (stats, _) = tokio::select! {
        r = LoopHandle::run_until(spec, body, until) => {
            r.map_err(|e| e.into_body_error(|e| Error::Loop(Box::new(e))))?
        }
        Err(e) = grant_setpoints => return Err(e),
    };
    tracing::info!(%stats, "torque process stopped");
    // an orderly stop: the lease given back, so that the bridge does not read a lost commander
    lease.release().await;
    node.close().await?;
    match refusal.try_recv() {
        Ok(e) => Err(e.into()),
        Err(_) => Ok(stats),
    }
}

/// A message taken from a subscriber: the newest valid one, when the loop took it, and a scratch
/// message of the same shape to decode the next into (kept only when valid).
struct Received<T> {
    msg: T,
    scratch: T,
    at: Option<Instant>,
}

impl<T: Clone> Received<T> {
    fn new(msg: T) -> Self {
        Received {
            scratch: msg.clone(),
            msg,
            at: None,
        }
    }

    /// The message, if one was taken no longer ago than `limit` before `now`.
    fn fresh(&self, now: Instant, limit: std::time::Duration) -> Option<&T> {
        self.at
            .filter(|t| now.duration_since(*t) <= limit)
            .map(|_| &self.msg)
    }
}

impl<T: tellegen_msgs::Message> Received<T> {
    /// Take every queued message, keeping the newest that `valid` accepts at `now`; the others
    /// are handed to `refused` (to count them and say why).
    fn take(
        &mut self,
        from: &Subscriber<T>,
        now: Instant,
        valid: impl Fn(&T) -> bool,
        mut refused: impl FnMut(&T),
    ) {
        while from.try_recv_into(&mut self.scratch).is_some() {
            if valid(&self.scratch) {
                std::mem::swap(&mut self.msg, &mut self.scratch);
                self.at = Some(now);
            } else {
                refused(&self.scratch);
            }
        }
    }
}

/// The torque loop: its ports, its controller and every message it reads or writes, made once.
struct TorqueLoop {
    estops: Subscriber<EStop>,
    /// Decoded into.
    estop: EStop,
    /// The protective stop is engaged: nothing is commanded.
    stopped: bool,
    /// The bridge's lease (0: none, nothing is commanded), and whether its absence was logged.
    lease: Arc<AtomicU64>,
    unleased_reported: bool,
    /// The setpoint lease this process grants (one planner per robot; `None` in position mode,
    /// where the bridge follows the setpoints), and the setpoints ignored for not carrying it.
    setpoint_lease: Option<LeaseView>,
    unleased_setpoints: Tally,
    /// The joint states with a joint whose reading the bridge lost or refuted (its value the
    /// bridge's prediction): commanded on as they are, and counted.
    predicted: Tally,
    states: Subscriber<JointState>,
    setpoints: Subscriber<Setpoint>,
    torque: LoopPublisher<TorqueCommand>,
    reactions: LoopPublisher<JointReactions>,
    heartbeat: LoopPublisher<Heartbeat>,
    settings: TorqueSettings,
    controller: Controller,
    state: Received<JointState>,
    setpoint: Received<Setpoint>,
    /// The pose held without a fresh setpoint: the one measured when they stopped (or before the
    /// first), while `holding`.
    hold: Vec<f64>,
    holding: bool,
    zeros: Vec<f64>,
    /// Each joint's effort limit (infinite without one), and the commands saturated at it.
    effort: Vec<f64>,
    saturated: Tally,
    command: TorqueCommand,
    wrenches: JointReactions,
    beat: Heartbeat,
    stats: LoopStats,
    stale_reported: bool,
    planner_lost: bool,
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl Cycle for TorqueLoop {
    type Error = Error;
    type Report = LoopStats;

    fn cycle(&mut self, tick: &Tick) -> Result<Wake> {
        let start = tick.now;
        let n = self.zeros.len();
        let stale_after = self.settings.stale_after();
        let ms = |d: std::time::Duration| d.as_secs_f64() * 1e3;
        let rejected = &mut self.stats.rejected;
        let ok_state = |s: &JointState| {
            s.q.len() == n
                && s.qd.len() == n
                && (s.stale.is_empty() || s.stale.len() == n)
                && finite(&s.q)
                && finite(&s.qd)
        };
        self.state.take(&self.states, start, ok_state, |s| {
            *rejected += 1;
            tracing::warn!(
                "joint state with {} / {} values for {n} joints (or not finite) dropped",
                s.q.len(),
                s.qd.len()
            )
        });
        // one planner per robot: the setpoint lease this process grants, where it does
        let lease = self.setpoint_lease.as_ref();
        let leased = |s: &Setpoint| lease.is_none_or(|l| l.carries(s.lease));
        let ok_setpoint = |s: &Setpoint| {
            leased(s)
                && s.q.len() == n
                && s.qd.len() == n
                && s.qdd.len() == n
                && finite(&s.q)
                && finite(&s.qd)
                && finite(&s.qdd)
        };
        let unleased = &mut self.unleased_setpoints;
        self.setpoint
            .take(&self.setpoints, start, ok_setpoint, |s| {
                if leased(s) {
                    *rejected += 1;
                    tracing::warn!(
                        "setpoint with {} joints (or not finite) dropped, the model has {n}",
                        s.q.len()
                    )
                } else if !lease.is_some_and(|l| l.given_back(s.lease)) {
                    // (a stopped planner's last setpoints are not foreign)
                    unleased.note(Some(&s.header));
                }
            });
        unleased.report(start, "ignored without the setpoint lease", "setpoint(s)");
        while self.estops.try_recv_into(&mut self.estop).is_some() {
            if self.estop.engaged != self.stopped {
                self.stopped = self.estop.engaged;
                if self.stopped {
                    tracing::warn!(
                        "protective stop engaged ({}): commanding nothing",
                        self.estop.reason
                    );
                } else {
                    tracing::info!("protective stop released: holding the measured pose");
                }
            }
        }
        if self.stopped {
            // on release, the pose held is the one measured then
            self.holding = false;
            return self.beat(tick);
        }
        let Some(s) = self.state.fresh(start, stale_after) else {
            self.stats.stale_cycles += 1;
            if !self.stale_reported {
                match self.state.at {
                    // at start, the first joint state a few bridge periods away
                    None => tracing::info!("not commanding: no joint state received yet"),
                    Some(t) => tracing::warn!(
                        "not commanding: no joint state for {:.1} ms (limit {:.1} ms)",
                        ms(start.duration_since(t)),
                        ms(stale_after)
                    ),
                }
                self.stale_reported = true;
            }
            self.holding = false;
            return self.beat(tick);
        };
        if self.stale_reported {
            tracing::info!("joint state fresh again: commanding");
            self.stale_reported = false;
        }
        self.predicted.observe(
            s.stale.iter().any(|x| *x),
            start,
            "a joint predicted by the bridge (its reading lost or refuted)",
            "joint state(s)",
        );
        let lease = self.lease.load(Ordering::Acquire);
        if lease == 0 {
            if !self.unleased_reported {
                // at start, until the bridge answers (its refusal or silence warns elsewhere)
                tracing::info!("not commanding: waiting for the bridge's lease");
                self.unleased_reported = true;
            }
            self.holding = false;
            return self.beat(tick);
        }
        if self.unleased_reported {
            tracing::info!("the bridge's lease granted: commanding");
            self.unleased_reported = false;
        }
        let planned = self.setpoint.fresh(start, stale_after);
        match (planned, self.setpoint.at) {
            (None, Some(t)) if !self.planner_lost => {
                tracing::warn!(
                    "no setpoint for {:.1} ms (limit {:.1} ms): holding the measured pose",
                    ms(start.duration_since(t)),
                    ms(stale_after)
                );
                self.planner_lost = true;
            }
            (Some(_), _) if self.planner_lost => {
                tracing::info!("setpoints again: following them");
                self.planner_lost = false;
            }
            _ => {}
        }
        let (q_d, qd_d, qdd_d, mode) = match planned {
            Some(sp) => {
                self.holding = false;
                (&sp.q, &sp.qd, &sp.qdd, self.settings.mode.into())
            }
            None => {
                if !self.holding {
                    self.hold.copy_from_slice(&s.q);
                    self.holding = true;
                }
                (&self.hold, &self.zeros, &self.zeros, ControlMode::Hold)
            }
        };
        let tau = self.controller.command(&s.q, &s.qd, q_d, qd_d, qdd_d)?;
        self.command.tau.copy_from_slice(tau);
        // the drives give no more: what is commanded is what the bridge can apply (the joint
        // reactions stay those of the law's torques, the motion it asked for)
        let mut saturated = false;
        for (t, e) in self.command.tau.iter_mut().zip(&self.effort) {
            if t.abs() > *e {
                *t = t.clamp(-e, *e);
                saturated = true;
            }
        }
        self.saturated.observe(
            saturated,
            start,
            "saturated at the joints' effort limits",
            "command(s)",
        );
        self.command.q_d.copy_from_slice(q_d);
        self.command.qd_d.copy_from_slice(qd_d);
        self.command.mode = mode;
        self.command.state_seq = s.header.seq;
        self.command.lease = lease;
        self.torque.put_now(&mut self.command);
        self.wrenches
            .wrenches
            .copy_from_slice(self.controller.reactions());
        self.wrenches.state_seq = s.header.seq;
        self.reactions.put_now(&mut self.wrenches);
        self.stats.commands += 1;
        self.beat(tick)
    }

    fn finish(self, timing: &LoopTiming) -> LoopStats {
        LoopStats {
            saturated: self.saturated.count(),
            timing: *timing,
            ..self.stats
        }
    }
}

impl TorqueLoop {
    /// Once a second, the heartbeat: the overruns so far and the last second's work p99.
    fn beat(&mut self, tick: &Tick) -> Result<Wake> {
        if tick.second_completed {
            self.beat.overruns = tick.overruns();
            self.beat.loop_p99_us = tick.last_second().work.p99_us;
            self.heartbeat.put_now(&mut self.beat);
        }
        Ok(Wake::Grid)
    }
}
