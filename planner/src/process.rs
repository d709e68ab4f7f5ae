//! The planner process: tasks in, setpoints out.
//!
//! Tasks arrive on the queryable `tellegen/<robot>/task` ([`TaskRequest`] -> [`TaskStatus`]) and
//! are planned from the newest measured joint state: [`Task::MoveTo`] by the planar 3R inverse
//! kinematics ([`crate::ik::resolve_goal`]), [`Task::Reach`] by damped least squares
//! ([`crate::dls::solve_position`]), [`Task::Joints`] directly, both as synchronised
//! trapezoids under the model's limits; an infeasible task is rejected with the reason and, where
//! it exists, the minimum feasible time. While a task runs, setpoints go out at `rate_hz`; after
//! it, the final setpoint keeps going out (the torque process holds it). A task is reported
//! `Completed` only when the measured joints reach the goal within `settle_tolerance`, `Aborted`
//! if they do not within `settle_timeout` after the planned end. The last task's final status
//! goes out again every second, so that a monitor that joins later learns how it ended.

use std::future::Future;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use tellegen_dynamics::Model;
use tellegen_msgs::{
    EStop, Heartbeat, JointState, Setpoint, Source, Task, TaskRequest, TaskState, TaskStatus, keys,
};
use tellegen_transport::{
    Holder, Node, Publisher, Request, RobotId, RunDir, Subscriber, TransportConfig,
};

use crate::dls::{DlsOptions, solve_position};
use crate::ik::{Planar3R, resolve_goal};
use crate::profile::{JointLimits, Trapezoid};
use crate::{PlanError, PlannerSettings};

/// Everything the planner process needs.
#[derive(Debug, Clone)]
pub struct PlannerConfig {
    /// The robot it plans for (its keys' prefix).
    pub robot: RobotId,
    /// Its instance among the planners (its messages' header).
    pub instance: u16,
    /// The arm's model, validated.
    pub model: Model,
    /// The set file's `[planner]`.
    pub settings: PlannerSettings,
    /// How it meets the other processes.
    pub transport: TransportConfig,
    /// The set's runtime directory, where an engaged protective stop is kept (`None`: nothing
    /// outlives the process; in-process tests).
    pub run_dir: Option<RunDir>,
}

/// Errors of the planner process.
#[derive(Debug, thiserror::Error)]
pub enum ProcessError {
    /// The transport failed (the session, a claim, the lease).
    #[error(transparent)]
    Transport(#[from] tellegen_transport::Error),
    /// A setting of `[planner]` out of its range.
    #[error(transparent)]
    Setting(#[from] tellegen_transport::setting::Invalid),
    /// A configuration the process cannot run with (its message says which).
    #[error("invalid configuration: {0}")]
    Config(String),
}

/// How long a task that arrives before any joint state waits for the first one.
const FIRST_STATE_WAIT: Duration = Duration::from_millis(500);

/// The newest joint state: its positions, when it arrived, and the first joint that was not
/// finite, if one was.
struct Measured {
    q: Vec<f64>,
    at: Instant,
    not_finite: Option<usize>,
}

impl Measured {
    fn of(q: Vec<f64>) -> Measured {
        Measured {
            not_finite: q.iter().position(|v| !v.is_finite()),
            q,
            at: Instant::now(),
        }
    }

    /// The positions, if they may be planned from or judged on: finite and at most `timeout`
    /// old; else why not.
    fn usable(this: &Option<Measured>, timeout: Duration) -> Result<&[f64], String> {
        let Some(m) = this else {
            return Err("no joint state received yet".into());
        };
        if let Some(i) = m.not_finite {
            return Err(format!(
                "the newest joint state is not finite (q[{i}] = {})",
                m.q[i]
            ));
        }
        let age = m.at.elapsed();
        if age > timeout {
            return Err(format!(
                "joint states stopped arriving: the newest is {:.0} ms old \
                 (planner.state_timeout_ms = {:.0})",
                age.as_secs_f64() * 1e3,
                timeout.as_secs_f64() * 1e3
            ));
        }
        Ok(&m.q)
    }
}

struct Active {
    id: u64,
    plan: Trapezoid,
    started: Instant,
    /// Since when (task time [s]) every joint has been within the settle tolerance after the
    /// planned end, without a break.
    settling_since: Option<f64>,
    /// How the task ended, once it has.
    ended: Option<TaskState>,
}

/// The share of its velocity and acceleration limits a joint outside its position limits is
/// driven back inside at (after `tellegen recover`).
pub const RECOVERY_SPEED: f64 = 0.25;

/// The limits a joint move from `q` to `goal` is planned within: as they are, but a joint that
/// starts outside its position limits while its goal lies inside them (or is where it is: a
/// stop) may start where it is,
/// at [`RECOVERY_SPEED`] of its velocity and acceleration limits (the straight line back does
/// not leave the span between the two). A goal outside stays refused.
fn back_inside(limits: &[JointLimits], q: &[f64], goal: &[f64]) -> Vec<JointLimits> {
    limits
        .iter()
        .zip(q.iter().zip(goal))
        .map(|(l, (&q, &g))| {
            let outside = q.is_finite() && !(l.lower..=l.upper).contains(&q);
            if outside && ((l.lower..=l.upper).contains(&g) || g == q) {
                JointLimits {
                    lower: l.lower.min(q),
                    upper: l.upper.max(q),
                    velocity: l.velocity * RECOVERY_SPEED,
                    acceleration: l.acceleration * RECOVERY_SPEED,
                }
            } else {
                *l
            }
        })
        .collect()
}

/// Plan `task` from the measured `q`.
pub fn plan_task(model: &Model, q: &[f64], task: &Task) -> Result<Trapezoid, PlanError> {
    let limits = JointLimits::of_model(model)?;
    match task {
        Task::Joints {
            q: goal,
            duration_s,
        } => {
            if goal.len() != q.len() {
                return Err(PlanError::Invalid(format!(
                    "{} joint targets for {} joints",
                    goal.len(),
                    q.len()
                )));
            }
            Trapezoid::plan(q, goal, *duration_s, &back_inside(&limits, q, goal))
        }
        Task::MoveTo { x, y, duration_s } => {
            let arm = Planar3R::from_model(model)?;
            let l: [JointLimits; 3] = [limits[0], limits[1], limits[2]];
            let r = resolve_goal(&arm, [q[0], q[1], q[2]], [*x, *y], &l)?;
            Trapezoid::plan(q, &r.goal, *duration_s, &limits)
        }
        // (where it is: inside its limits or not)
        Task::Stop => Trapezoid::plan(q, q, 1e-3, &back_inside(&limits, q, q)),
        Task::Reach {
            position,
            duration_s,
            frame,
        } => {
            let frame = match frame {
                None => model.tool_frame(),
                Some(name) => model.frame(name).ok_or_else(|| {
                    let all: Vec<&str> = model.frames.iter().map(|f| f.name.as_str()).collect();
                    PlanError::Invalid(format!(
                        "no frame `{name}` in model `{}` (its frames: {})",
                        model.name,
                        all.join(", ")
                    ))
                })?,
            };
            let goal = solve_position(model, frame, q, *position, &DlsOptions::default())?;
            Trapezoid::plan(q, &goal, *duration_s, &limits)
        }
    }
}

/// Take an e-stop message: engaging the stop aborts the running task (its status is returned,
/// header to be filled in) and ends the setpoints, so that nothing from before the stop is
/// followed after it; once released, the torque process holds the measured pose and the next task
/// is planned from it.
fn on_estop(
    stopped: &mut Option<String>,
    active: &mut Option<Active>,
    e: EStop,
) -> Option<TaskStatus> {
    if !e.engaged {
        if stopped.take().is_some() {
            tracing::info!("protective stop released: tasks are taken again");
        }
        return None;
    }
    if stopped.is_none() {
        tracing::warn!("protective stop engaged ({}): tasks are refused", e.reason);
    }
    let reason = format!("stopped: {}", e.reason);
    *stopped = Some(e.reason);
    let a = active.take()?;
    a.ended.is_none().then_some(TaskStatus {
        header: e.header,
        id: a.id,
        state: TaskState::Aborted { reason },
    })
}

/// Where a running task stands at task time `t` [s] on the measured joints: aborted when they
/// cannot be judged on; `Running` (when `report` says it is time for a progress report) before
/// the planned end; after it `Completed` once every joint has stayed within the settle
/// tolerance of the goal for the settle time (`settling_since`: since when it has), `Aborted`
/// once the settle timeout has passed; else nothing new.
fn progress(
    plan: &Trapezoid,
    t: f64,
    measured: Result<&[f64], String>,
    settings: &PlannerSettings,
    report: bool,
    settling_since: &mut Option<f64>,
) -> Option<TaskState> {
    let q = match measured {
        Err(reason) => {
            tracing::warn!("task aborted: {reason}");
            return Some(TaskState::Aborted { reason });
        }
        Ok(q) => q,
    };
    if t < plan.duration {
        return report.then(|| TaskState::Running {
            progress: t / plan.duration,
        });
    }
    let goal = plan.sample(plan.duration).q;
    let err = q
        .iter()
        .zip(&goal)
        .map(|(x, g)| (x - g).abs())
        .fold(0.0, f64::max);
    *settling_since = match err <= settings.settle_tolerance {
        true => settling_since.or(Some(t)),
        false => None,
    };
    if settling_since.is_some_and(|since| t - since >= settings.settle_time_s) {
        Some(TaskState::Completed)
    } else if t > plan.duration + settings.settle_timeout_s {
        Some(TaskState::Aborted {
            reason: format!(
                "joints did not settle within {:?} of the planned end (error {err:.4})",
                settings.settle_timeout()
            ),
        })
    } else {
        None
    }
}

/// The planner's loop between the events it answers (`run`'s `select!`): its ports and what it
/// keeps from one event to the next.
struct Planning<'a> {
    config: &'a PlannerConfig,
    node: &'a Node,
    states: Subscriber<JointState>,
    setpoints: Publisher<Setpoint>,
    statuses: Publisher<TaskStatus>,
    heartbeats: Publisher<Heartbeat>,
    /// The setpoint lease's token (0: not granted yet), and whether its absence was said.
    token: Arc<AtomicU64>,
    unleased_reported: bool,
    /// The protective stop's reason while it is engaged.
    stopped: Option<String>,
    measured: Option<Measured>,
    active: Option<Active>,
    ticks: u64,
}

impl Planning<'_> {
    /// Publish task `id`'s `state`.
    async fn status(&self, id: u64, state: TaskState) -> Result<(), ProcessError> {
        let header = self.node.header(self.statuses.next_seq());
        let status = TaskStatus { header, id, state };
        Ok(self.statuses.put(&status).await?)
    }

    /// An e-stop message ([`on_estop`]).
    async fn on_estop(&mut self, e: EStop) -> Result<(), ProcessError> {
        match on_estop(&mut self.stopped, &mut self.active, e) {
            Some(s) => self.status(s.id, s.state).await,
            None => Ok(()),
        }
    }

    /// A task: planned from the newest measured joints (waiting a little for the first), then
    /// accepted (superseding a running task) or rejected with the reason.
    async fn on_task(&mut self, req: Request<TaskRequest, TaskStatus>) -> Result<(), ProcessError> {
        let (id, task) = (req.body().id, req.body().task.clone());
        let (model, settings) = (&self.config.model, &self.config.settings);
        if self.measured.is_none() {
            // just started: the first joint state is a few bridge periods away
            let first = tokio::time::timeout(FIRST_STATE_WAIT, self.states.recv()).await;
            if let Ok(Ok(s)) = first
                && s.q.len() == model.nv()
            {
                self.measured = Some(Measured::of(s.q));
            }
        }
        let usable = match &self.stopped {
            Some(reason) => Err(format!("stopped: {reason}")),
            None => Measured::usable(&self.measured, settings.state_timeout()),
        };
        let state = match usable.map(|q| plan_task(model, q, &task)) {
            Err(reason) => TaskState::Rejected {
                reason,
                minimum_time_s: None,
            },
            Ok(Ok(plan)) => {
                let duration_s = plan.duration;
                if let Some(old) = self.active.take().filter(|a| a.ended.is_none()) {
                    let reason = format!("superseded by task {id}");
                    self.status(old.id, TaskState::Aborted { reason }).await?;
                }
                tracing::info!(id, ?task, duration_s, "task accepted");
                self.active = Some(Active {
                    id,
                    plan,
                    started: Instant::now(),
                    settling_since: None,
                    ended: None,
                });
                TaskState::Accepted { duration_s }
            }
            Ok(Err(e)) => {
                let minimum_time_s = match &e {
                    PlanError::TooShort { minimum, .. } => Some(*minimum),
                    _ => None,
                };
                tracing::warn!(id, "task rejected: {e}");
                TaskState::Rejected {
                    reason: e.to_string(),
                    minimum_time_s,
                }
            }
        };
        let header = self.node.header(self.statuses.next_seq());
        req.reply(&TaskStatus { header, id, state }).await?;
        Ok(())
    }

    /// One tick: the heartbeat (once a second, with the last task's end again), the newest
    /// joint state, the running task's setpoint (with the lease) and its progress.
    async fn on_tick(&mut self) -> Result<(), ProcessError> {
        let (n, settings) = (self.config.model.nv(), &self.config.settings);
        self.ticks += 1;
        if self
            .ticks
            .is_multiple_of((settings.rate_hz.round() as u64).max(1))
        {
            let header = self.node.header(self.heartbeats.next_seq());
            let beat = Heartbeat {
                header,
                rate_hz: settings.rate_hz,
                overruns: 0,
                loop_p99_us: 0.0,
            };
            self.heartbeats.put(&beat).await?;
            // once a second, how the last task ended: for monitors that join later
            if let Some(a) = &self.active
                && let Some(state) = &a.ended
            {
                self.status(a.id, state.clone()).await?;
            }
        }
        while let Some(s) = self.states.try_recv() {
            if s.q.len() == n {
                self.measured = Some(Measured::of(s.q));
            }
        }
        let Some(a) = self.active.as_mut() else {
            return Ok(());
        };
        let t = a.started.elapsed().as_secs_f64();
        let sp = a.plan.sample(t);
        let lease = self.token.load(Ordering::Acquire);
        if lease == 0 {
            if !self.unleased_reported {
                // at start, until the consumer answers (its refusal or silence warns elsewhere)
                tracing::info!("no setpoints: waiting for the setpoint lease");
                self.unleased_reported = true;
            }
        } else {
            if self.unleased_reported {
                tracing::info!("the setpoint lease granted: setpoints out");
                self.unleased_reported = false;
            }
            let setpoint = Setpoint {
                header: self.node.header(self.setpoints.next_seq()),
                task: a.id,
                t_ns: (t * 1e9) as u64,
                lease,
                q: sp.q,
                qd: sp.qd,
                qdd: sp.qdd,
            };
            self.setpoints.put(&setpoint).await?;
        }
        if a.ended.is_some() {
            return Ok(());
        }
        let usable = Measured::usable(&self.measured, settings.state_timeout());
        let report = self.ticks.is_multiple_of(10);
        let Some(state) = progress(&a.plan, t, usable, settings, report, &mut a.settling_since)
        else {
            return Ok(());
        };
        if !matches!(state, TaskState::Running { .. }) {
            a.ended = Some(state.clone());
        }
        let id = a.id;
        self.status(id, state).await
    }
}

/// Run the planner until `shutdown` completes.
pub async fn run(
    config: PlannerConfig,
    shutdown: impl Future<Output = ()>,
) -> Result<(), ProcessError> {
    config.settings.validate(&config.model)?;
    let settings = &config.settings;
    let robot = config.robot.clone();
    let node = Node::open(
        &config.transport,
        robot.clone(),
        Source::Planner,
        config.instance,
    )
    .await?;
    let states = node
        .subscriber::<JointState>(&keys::joint_state(&robot))
        .await?;
    let tasks = node
        .queryable::<TaskRequest, TaskStatus>(&keys::task(&robot))
        .await?;
    let setpoints = node.publisher(&keys::setpoint(&robot)).await?;
    // one planner per robot: the setpoints count only with the lease their consumer grants
    let lease = Holder::acquire(&node, &keys::setpoint_lease(&robot));
    let refused = lease.refused();
    tokio::pin!(refused);
    let statuses = node.publisher(&keys::task_status(&robot)).await?;
    let heartbeats = node
        .publisher(&keys::heartbeat(&robot, Source::Planner))
        .await?;
    let mut ticker = tellegen_transport::Ticker::new(settings.period())
        .map_err(|e| ProcessError::Config(format!("cannot start the ticker thread: {e}")))?;
    let estops = node.subscriber::<EStop>(&keys::estop(&robot)).await?;
    // a stop engaged before this process started holds (it is released on purpose only)
    let stopped = RunDir::engaged_stop(config.run_dir.as_ref())?;
    if let Some(reason) = &stopped {
        tracing::warn!("the protective stop is engaged ({reason}): tasks are refused");
    }
    let mut planning = Planning {
        config: &config,
        node: &node,
        states,
        setpoints,
        statuses,
        heartbeats,
        token: lease.token(),
        unleased_reported: false,
        stopped,
        measured: None,
        active: None,
        ticks: 0,
    };
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            // a live holder of the lease ends this process: it is not the robot's planner
            e = &mut refused => return Err(e.into()),
            e = estops.recv() => planning.on_estop(e?).await?,
            req = tasks.recv() => planning.on_task(req?).await?,
            _ = ticker.tick() => planning.on_tick().await?,
        }
    }
    // an orderly stop: the lease given back, so that its consumer does not read a lost planner
    lease.release().await;
    node.close().await?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_task_completes_once_the_joints_have_stayed_at_the_goal_for_the_settle_time() {
        let model =
            tellegen_dynamics::load::builtin("paper-arm", tellegen_dynamics::Validation::default())
                .unwrap();
        let task = Task::Joints {
            q: vec![0.5, 0.0, 0.0],
            duration_s: 1.0,
        };
        let plan = plan_task(&model, &[0.0; 3], &task).unwrap();
        let settings = PlannerSettings::default();
        let (end, tol, dwell) = (
            plan.duration,
            settings.settle_tolerance,
            settings.settle_time_s,
        );
        let mut since = None;
        let mut at =
            |t: f64, q0: f64| progress(&plan, t, Ok(&[q0, 0.0, 0.0]), &settings, false, &mut since);
        // passing through the tolerance band is not settling
        assert_eq!(at(end + 0.01, 0.5 - 0.5 * tol), None);
        assert_eq!(at(end + 0.01 + dwell, 0.5 + 2.0 * tol), None);
        // within it from here: completed only once the settle time has passed
        let from = end + 0.02 + dwell;
        assert_eq!(at(from, 0.5 + 0.5 * tol), None);
        assert_eq!(at(from + 0.5 * dwell, 0.5), None);
        assert_eq!(at(from + 1.01 * dwell, 0.5), Some(TaskState::Completed));
    }

    #[test]
    fn a_joint_outside_its_limits_is_planned_back_inside_slowly_and_never_further_out() {
        let model =
            tellegen_dynamics::load::builtin("paper-arm", tellegen_dynamics::Validation::default())
                .unwrap();
        let limits = JointLimits::of_model(&model).unwrap();
        // joint 0 left at 1.9 rad (its limit: pi/2)
        let q = [1.9, 0.0, 0.0];
        let back = Task::Joints {
            q: vec![1.4, 0.0, 0.0],
            duration_s: 30.0,
        };
        let plan = plan_task(&model, &q, &back).unwrap();
        // at a quarter of the joint's speed limit, and only ever between start and goal
        let (mut fastest, mut t) = (0.0f64, 0.0);
        while t <= plan.duration {
            let s = plan.sample(t);
            fastest = fastest.max(s.qd[0].abs());
            assert!(
                (1.4 - 1e-9..=1.9 + 1e-9).contains(&s.q[0]),
                "{:?} at {t}",
                s.q
            );
            t += 0.01;
        }
        assert!(
            fastest <= limits[0].velocity * RECOVERY_SPEED + 1e-9,
            "{fastest}"
        );
        // not quicker than that allows
        let quick = Task::Joints {
            q: vec![1.4, 0.0, 0.0],
            duration_s: 0.5,
        };
        assert!(matches!(
            plan_task(&model, &q, &quick),
            Err(PlanError::TooShort { .. })
        ));
        // a goal outside the limits stays refused; so does a move to a point
        let out = Task::Joints {
            q: vec![1.8, 0.0, 0.0],
            duration_s: 30.0,
        };
        assert!(matches!(
            plan_task(&model, &q, &out),
            Err(PlanError::PositionLimit { joint: 0, .. })
        ));
    }
}
