//! `run(config, shutdown)`: the bridge loop. Every tick it takes the newest torque command,
//! advances the bus (now: the simulated arm with ideal torque actuators) to the present and
//! publishes the measured joint state.
//!
//! Safe state: without a valid torque command newer than `command_timeout`, with a command that
//! is out of range, or while the e-stop is engaged, the actuators brake (`T = -b q'`, what a
//! servo with shorted motor windings does) until a fresh valid command arrives. Entering it is
//! logged with the reason and timed: [`BridgeStats::max_safe_latency_us`] is the longest delay
//! from a command going stale to the brake acting.

use std::future::Future;
use std::time::{Duration, Instant};

use tellegen_dynamics::Model;
use tellegen_msgs::{EStop, Heartbeat, JointState, Source, TorqueCommand, keys};
use tellegen_transport::{Node, RobotId, TransportConfig};

use crate::{ArmSim, Error, Result};

/// The bus behind the bridge.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Bus {
    /// The simulated arm driven by ideal torque actuators: the commanded joint torques act
    /// exactly (no motor, gearbox or protocol in between).
    #[default]
    Ideal,
}

/// Everything the bridge needs.
#[derive(Debug, Clone)]
pub struct BridgeConfig {
    pub robot: RobotId,
    pub instance: u16,
    pub model: Model,
    pub bus: Bus,
    /// Initial pose of the simulated arm [rad or m].
    pub q0: Vec<f64>,
    /// Joint-state rate [Hz].
    pub rate_hz: f64,
    /// Integration rate of the simulated arm [Hz] (at least 1000).
    pub physics_hz: f64,
    /// A torque command older than this puts the actuators in the safe state.
    pub command_timeout: Duration,
    /// Brake damping `b` of the safe state [N m s/rad or N s/m].
    pub brake_damping: f64,
    pub transport: TransportConfig,
}

impl BridgeConfig {
    fn check(&self) -> Result<()> {
        let range = |name: &str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(Error::Config(format!(
                    "{name} = {v}: must be within {lo}..={hi}"
                )))
            }
        };
        range("rate_hz", self.rate_hz, 1.0, 10_000.0)?;
        range("physics_hz", self.physics_hz, 1000.0, 100_000.0)?;
        range("brake_damping", self.brake_damping, 0.0, 1e6)?;
        if self.command_timeout.is_zero() {
            return Err(Error::Config("command_timeout must be positive".into()));
        }
        Ok(())
    }
}

/// What the loop did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BridgeStats {
    pub cycles: u64,
    /// Valid torque commands applied.
    pub commands: u64,
    /// Commands refused (wrong size, not finite, beyond the effort limit).
    pub rejected: u64,
    /// Times the actuators entered the safe state.
    pub safe_entries: u64,
    /// Longest delay from a command going stale to the brake acting [us].
    pub max_safe_latency_us: f64,
    /// Ticks later than two periods.
    pub overruns: u64,
}

/// Why the actuators are braking.
#[derive(Debug, Clone, PartialEq)]
enum Safe {
    NoCommand,
    Stale,
    Rejected(String),
    EStop(String),
}

impl std::fmt::Display for Safe {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Safe::NoCommand => f.write_str("no torque command received yet"),
            Safe::Stale => f.write_str("torque commands stopped"),
            Safe::Rejected(why) => write!(f, "command refused: {why}"),
            Safe::EStop(why) => write!(f, "e-stop engaged: {why}"),
        }
    }
}

/// Check a command against the model: `n` finite torques within the effort limits.
fn validate(model: &Model, c: &TorqueCommand) -> std::result::Result<(), String> {
    let n = model.nv();
    if c.tau.len() != n {
        return Err(format!("{} torques for {n} joints", c.tau.len()));
    }
    for (i, (t, j)) in c.tau.iter().zip(&model.joints).enumerate() {
        if !t.is_finite() {
            return Err(format!("joint {i}: torque {t} is not finite"));
        }
        if let Some(max) = j.limits.effort
            && t.abs() > max
        {
            return Err(format!(
                "joint {i}: torque {t} beyond the effort limit {max}"
            ));
        }
    }
    Ok(())
}

/// Run the bridge until `shutdown` completes.
pub async fn run(config: BridgeConfig, shutdown: impl Future<Output = ()>) -> Result<BridgeStats> {
    config.check()?;
    let Bus::Ideal = config.bus;
    let mut arm = ArmSim::new(config.model.clone(), &config.q0)?;
    let robot = config.robot.clone();
    let node = Node::open(
        &config.transport,
        robot.clone(),
        Source::Bridge,
        config.instance,
    )
    .await?;
    let commands = node
        .subscriber::<TorqueCommand>(&keys::torque_command(&robot))
        .await?;
    let estops = node.subscriber::<EStop>(&keys::estop(&robot)).await?;
    let state_pub = node.publisher(&keys::joint_state(&robot)).await?;
    let heartbeat_pub = node
        .publisher(&keys::heartbeat(&robot, Source::Bridge))
        .await?;
    let period = Duration::from_secs_f64(1.0 / config.rate_hz);
    let max_step = 1.0 / config.physics_hz;
    let mut ticker = tellegen_transport::Ticker::new(period)?;
    let mut stats = BridgeStats::default();
    let mut command: Option<(Vec<f64>, Instant)> = None;
    let mut estop: Option<String> = None;
    let mut safe: Option<Safe> = Some(Safe::NoCommand);
    let b = config.brake_damping;
    tracing::info!(robot = %robot, rate_hz = config.rate_hz, bus = ?config.bus, "bridge running");
    tokio::pin!(shutdown);
    let mut last = Instant::now();
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            _ = ticker.tick() => {}
        }
        let now = Instant::now();
        let dt = now.duration_since(last);
        last = now;
        stats.cycles += 1;
        if dt > period * 2 {
            stats.overruns += 1;
        }
        while let Some(e) = estops.try_recv() {
            estop = e.engaged.then_some(e.reason);
        }
        let mut refused = None;
        while let Some(c) = commands.try_recv() {
            match validate(arm.model(), &c) {
                Ok(()) => command = Some((c.tau, now)),
                Err(why) => {
                    stats.rejected += 1;
                    command = None;
                    refused = Some(why);
                }
            }
        }
        let stale_since = command
            .as_ref()
            .map(|(_, t)| *t + config.command_timeout)
            .filter(|deadline| now > *deadline);
        let wanted = match (&estop, refused, &command, stale_since) {
            (Some(why), ..) => Some(Safe::EStop(why.clone())),
            (None, Some(why), ..) => Some(Safe::Rejected(why)),
            (None, None, None, _) => Some(safe.clone().unwrap_or(Safe::Stale)),
            (None, None, Some(_), Some(_)) => Some(Safe::Stale),
            (None, None, Some(_), None) => None,
        };
        if wanted != safe {
            match &wanted {
                Some(why) => {
                    stats.safe_entries += 1;
                    if let Some(deadline) = stale_since {
                        let late = now.duration_since(deadline).as_secs_f64() * 1e6;
                        stats.max_safe_latency_us = stats.max_safe_latency_us.max(late);
                    }
                    tracing::warn!("actuators braking: {why}");
                }
                None => tracing::info!("actuators following torque commands"),
            }
            safe = wanted;
        }
        let applied = if safe.is_none() {
            command.as_ref()
        } else {
            None
        };
        if applied.is_some() {
            stats.commands += 1;
        }
        arm.advance(dt.as_secs_f64().min(0.1), max_step, |_, qd| match applied {
            Some((tau, _)) => tau.clone(),
            None => qd.iter().map(|v| -b * v).collect(),
        })?;
        state_pub
            .put(&JointState {
                header: node.header(state_pub.next_seq()),
                measured_ns: (arm.t() * 1e9) as u64,
                q: arm.q().to_vec(),
                qd: arm.qd().to_vec(),
            })
            .await?;
        if stats
            .cycles
            .is_multiple_of((config.rate_hz.round() as u64).max(1))
        {
            heartbeat_pub
                .put(&Heartbeat {
                    header: node.header(heartbeat_pub.next_seq()),
                    rate_hz: config.rate_hz,
                    overruns: stats.overruns,
                    loop_p99_us: 0.0,
                })
                .await?;
        }
    }
    tracing::info!(?stats, "bridge stopped");
    node.close().await?;
    Ok(stats)
}
