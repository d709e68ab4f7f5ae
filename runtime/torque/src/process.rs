//! `run(config, shutdown)`: the periodic loop over the transport.
//!
//! The loop runs on its own thread (real-time priority if allowed), not in an async task: it
//! sleeps to absolute deadlines, takes the queued joint states and setpoints without waiting and
//! publishes straight from the thread. The async side only opens the node and waits for shutdown.

use std::future::Future;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use tellegen_dynamics::Model;
use tellegen_msgs::{
    ControlMode, Heartbeat, JointReactions, JointState, Setpoint, Source, TorqueCommand, keys,
};
use tellegen_transport::{Deadlines, Node, Publisher, RobotId, Stamp, Subscriber, TransportConfig};

use crate::{Controller, Error, Result, TorqueSettings};

/// Everything the torque process needs.
#[derive(Debug, Clone)]
pub struct TorqueConfig {
    pub robot: RobotId,
    pub instance: u16,
    /// A validated model (loading refuses invalid files, so the process never starts with one).
    pub model: Model,
    /// The set file's `[torque]`.
    pub settings: TorqueSettings,
    pub transport: TransportConfig,
}

/// What the loop did (returned at shutdown, and summarised in the heartbeats).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LoopStats {
    pub cycles: u64,
    pub commands: u64,
    /// Cycles whose work exceeded the period, or ticks that were late by more than a period.
    pub overruns: u64,
    /// Cycles without a fresh joint state.
    pub stale_cycles: u64,
    /// Messages dropped for the wrong number of joints.
    pub rejected: u64,
    /// Work time per cycle [us]: median, 99th percentile, maximum.
    pub work_p50_us: f64,
    pub work_p99_us: f64,
    pub work_max_us: f64,
    /// Deviation of the tick-to-tick interval from the period [us]: median, 99th percentile, max.
    pub jitter_p50_us: f64,
    pub jitter_p99_us: f64,
    pub jitter_max_us: f64,
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

/// Run the torque process until `shutdown` completes.
pub async fn run(config: TorqueConfig, shutdown: impl Future<Output = ()>) -> Result<LoopStats> {
    let t = &config.settings;
    t.validate(&config.model)?;
    let controller = Controller::new(config.model.clone(), t.gains(config.model.nv()), t.mode)?;
    let robot = config.robot.clone();
    let node = Node::open(
        &config.transport,
        robot.clone(),
        Source::Torque,
        config.instance,
    )
    .await?
    .with_realtime_readers(config.settings.realtime);
    let ports = Ports {
        states: node
            .subscriber::<JointState>(&keys::joint_state(&robot))
            .await?,
        setpoints: node.subscriber::<Setpoint>(&keys::setpoint(&robot)).await?,
        torque: node.publisher(&keys::torque_command(&robot)).await?,
        reactions: node.publisher(&keys::reactions(&robot)).await?,
        heartbeat: node
            .publisher(&keys::heartbeat(&robot, Source::Torque))
            .await?,
        stamp: node.stamp(),
    };
    tracing::info!(robot = %robot, rate_hz = config.settings.rate_hz, mode = ?config.settings.mode, "torque process running");
    let stop = Arc::new(AtomicBool::new(false));
    let (done_tx, done_rx) = tokio::sync::oneshot::channel();
    let thread = {
        let stop = stop.clone();
        std::thread::Builder::new()
            .name("torque-loop".into())
            .spawn(move || {
                let r = control_loop(&config, controller, &ports, &stop);
                let _ = done_tx.send(());
                r
            })
            .map_err(|e| Error::Config(format!("cannot start the loop thread: {e}")))?
    };
    tokio::select! {
        _ = shutdown => {}
        // the loop ended on its own: an error
        _ = done_rx => {}
    }
    stop.store(true, Ordering::Relaxed);
    let stats = tokio::task::spawn_blocking(move || thread.join())
        .await
        .map_err(|e| Error::Config(format!("loop thread: {e}")))?
        .map_err(|_| Error::Config("the loop thread panicked".into()))??;
    tracing::info!(?stats, "torque process stopped");
    node.close().await?;
    Ok(stats)
}

/// What the loop thread reads and writes.
struct Ports {
    states: Subscriber<JointState>,
    setpoints: Subscriber<Setpoint>,
    torque: Publisher<TorqueCommand>,
    reactions: Publisher<JointReactions>,
    heartbeat: Publisher<Heartbeat>,
    stamp: Stamp,
}

/// The periodic loop, until `stop`.
fn control_loop(
    config: &TorqueConfig,
    mut controller: Controller,
    ports: &Ports,
    stop: &AtomicBool,
) -> Result<LoopStats> {
    let settings = &config.settings;
    tellegen_transport::realtime::promote_or_warn(settings.realtime, "torque loop");
    let n = config.model.nv();
    let period = settings.period();
    let stale_after = settings.stale_after();
    let mut clock = Deadlines::new(period);
    let mut stats = LoopStats::default();
    let mut work = Vec::with_capacity(1 << 16);
    let mut jitter = Vec::with_capacity(1 << 16);
    let mut state: Option<(JointState, Instant)> = None;
    let mut setpoint: Option<(Setpoint, Instant)> = None;
    // the pose held without a fresh setpoint: the one measured when they stopped (or before the
    // first)
    let mut hold: Option<Vec<f64>> = None;
    let mut stale_reported = false;
    let mut planner_lost = false;
    let zeros = vec![0.0; n];
    let mut last_tick = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        clock.wait();
        let start = Instant::now();
        let interval_s = start.duration_since(last_tick).as_secs_f64();
        if stats.cycles > 0 {
            jitter.push((interval_s - period.as_secs_f64()).abs() * 1e6);
        }
        if interval_s > 2.0 * period.as_secs_f64() {
            stats.overruns += 1;
        }
        last_tick = start;
        stats.cycles += 1;
        while let Some(s) = ports.states.try_recv() {
            if s.q.len() == n && s.qd.len() == n && s.q.iter().chain(&s.qd).all(|x| x.is_finite()) {
                state = Some((s, start));
            } else {
                stats.rejected += 1;
                tracing::warn!(
                    "joint state with {} / {} values for {n} joints (or not finite) dropped",
                    s.q.len(),
                    s.qd.len()
                );
            }
        }
        while let Some(sp) = ports.setpoints.try_recv() {
            let finite =
                sp.q.iter()
                    .chain(&sp.qd)
                    .chain(&sp.qdd)
                    .all(|x| x.is_finite());
            if sp.q.len() == n && sp.qd.len() == n && sp.qdd.len() == n && finite {
                setpoint = Some((sp, start));
            } else {
                stats.rejected += 1;
                tracing::warn!(
                    "setpoint with {} joints (or not finite) dropped, the model has {n}",
                    sp.q.len()
                );
            }
        }
        let fresh = state
            .as_ref()
            .filter(|(_, t)| start.duration_since(*t) <= stale_after);
        let Some((s, _)) = fresh else {
            stats.stale_cycles += 1;
            if !stale_reported {
                let why = match &state {
                    None => "no joint state received yet".to_owned(),
                    Some((_, t)) => format!(
                        "no joint state for {:.1} ms (limit {:.1} ms)",
                        start.duration_since(*t).as_secs_f64() * 1e3,
                        stale_after.as_secs_f64() * 1e3
                    ),
                };
                tracing::warn!("not commanding: {why}");
                stale_reported = true;
            }
            hold = None;
            continue;
        };
        if stale_reported {
            tracing::info!("joint state fresh again: commanding");
            stale_reported = false;
        }
        let planned = setpoint
            .as_ref()
            .filter(|(_, t)| start.duration_since(*t) <= stale_after);
        match (planned, &setpoint) {
            (None, Some((_, t))) if !planner_lost => {
                tracing::warn!(
                    "no setpoint for {:.1} ms (limit {:.1} ms): holding the measured pose",
                    start.duration_since(*t).as_secs_f64() * 1e3,
                    stale_after.as_secs_f64() * 1e3
                );
                planner_lost = true;
            }
            (Some(_), _) if planner_lost => {
                tracing::info!("setpoints again: following them");
                planner_lost = false;
            }
            _ => {}
        }
        let (q_d, qd_d, qdd_d, mode) = match planned {
            Some((sp, _)) => {
                hold = None;
                (&sp.q, &sp.qd, &sp.qdd, settings.mode.into())
            }
            None => (
                &*hold.get_or_insert_with(|| s.q.clone()),
                &zeros,
                &zeros,
                ControlMode::Hold,
            ),
        };
        let tau = controller.command(&s.q, &s.qd, q_d, qd_d, qdd_d)?.to_vec();
        let state_seq = s.header.seq;
        ports.torque.put_now(&TorqueCommand {
            header: ports.stamp.header(ports.torque.next_seq()),
            mode,
            state_seq,
            tau,
        })?;
        ports.reactions.put_now(&JointReactions {
            header: ports.stamp.header(ports.reactions.next_seq()),
            state_seq,
            wrenches: controller.reactions().to_vec(),
        })?;
        stats.commands += 1;
        let us = start.elapsed().as_secs_f64() * 1e6;
        if us > period.as_secs_f64() * 1e6 {
            stats.overruns += 1;
        }
        work.push(us);
        if stats
            .cycles
            .is_multiple_of((settings.rate_hz.round() as u64).max(1))
        {
            // the last second's cycles only: sorting the whole run would stall the loop
            let from = work.len().saturating_sub(settings.rate_hz.round() as usize);
            let mut sorted = work[from..].to_vec();
            sorted.sort_by(f64::total_cmp);
            ports.heartbeat.put_now(&Heartbeat {
                header: ports.stamp.header(ports.heartbeat.next_seq()),
                rate_hz: settings.rate_hz,
                overruns: stats.overruns,
                loop_p99_us: percentile(&sorted, 0.99),
            })?;
        }
    }
    work.sort_by(f64::total_cmp);
    stats.work_p50_us = percentile(&work, 0.5);
    stats.work_p99_us = percentile(&work, 0.99);
    stats.work_max_us = work.last().copied().unwrap_or(0.0);
    jitter.sort_by(f64::total_cmp);
    stats.jitter_p50_us = percentile(&jitter, 0.5);
    stats.jitter_p99_us = percentile(&jitter, 0.99);
    stats.jitter_max_us = jitter.last().copied().unwrap_or(0.0);
    Ok(stats)
}
