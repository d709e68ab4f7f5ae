//! The launcher's supervision of its processes, one method per event: start them in order
//! (each once the one before is live), restart one that ended per the set's policy, send the
//! set's task (again, after the planner restarted, per `[restart] task`) and follow its status.

use std::future::Future;
use std::process::ExitStatus;
use std::time::Duration;

use tellegen_msgs::{TaskState, TaskStatus};
use tellegen_transport::{Node, ShmScope, Watchdog};
use tokio::sync::mpsc;

use crate::config::{RestartPolicy, TaskAfterRestart};
use crate::launcher::{
    CRASH_LOOP, Exit, Launch, RESTART_PAUSE, Role, Running, ended, exit_status, spawn, submit,
};
use crate::monitor::Monitor;
use crate::outcome::Outcome;
use crate::{Error, Result};

/// Whether the launcher goes on watching the set or winds it down.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Flow {
    Continue,
    Done,
}

/// The launcher's supervision of its processes: what runs, how the run is going, the task.
pub(crate) struct Supervisor<'a> {
    pub(crate) launch: &'a Launch,
    /// The launcher's session endpoint, which the children connect to.
    pub(crate) hub: Option<&'a str>,
    pub(crate) exit_tx: mpsc::Sender<Exit>,
    pub(crate) realtime_refused: bool,
    /// The set's shared-memory scope, which the launcher cleans.
    pub(crate) shm: Option<&'a ShmScope>,
    pub(crate) node: &'a Node,
    pub(crate) watchdog: &'a Watchdog,
    /// Whether this launcher runs the planner, and so submits the set's task.
    pub(crate) submits: bool,
    pub(crate) running: Vec<Running>,
    pub(crate) outcome: Outcome,
    /// The record of the set's task, while it runs.
    pub(crate) monitor: Option<Monitor>,
    /// The id the set's task runs under (it changes when the task is sent again).
    pub(crate) task_id: Option<u64>,
}

impl Supervisor<'_> {
    fn spawn(&mut self, role: Role) -> Result<()> {
        let (launch, hub) = (self.launch, self.hub);
        let running = spawn(
            launch,
            role,
            hub,
            self.exit_tx.clone(),
            self.realtime_refused,
        )?;
        self.running.push(running);
        Ok(())
    }

    /// Start this host's processes in order, each once the one before is live (and wait for
    /// the other hosts' ones), then the ROS 2 role, then send the set's task.
    pub(crate) async fn start(
        &mut self,
        exits: &mut mpsc::Receiver<Exit>,
        shutdown: &mut (impl Future<Output = ()> + Unpin),
    ) -> Result<Flow> {
        let (launch, set) = (self.launch, &self.launch.set);
        // ours in start order, then the other hosts'
        let ours = Role::ALL.into_iter().filter(|r| launch.roles.contains(r));
        let theirs = Role::ALL.into_iter().filter(|r| !launch.roles.contains(r));
        for role in ours.chain(theirs) {
            let local = launch.roles.contains(&role);
            match local {
                true => self.spawn(role)?,
                false => eprintln!("[up] waiting for the {} of another host", role.name()),
            }
            let suffix = format!("{}/0", role.name());
            tokio::select! {
                r = self.watchdog.wait_alive(&suffix, launch.ready_timeout) => r?,
                Some((role, status)) = exits.recv() => {
                    let status = format!("{status:?}");
                    return Err(Error::NotLive { role, status });
                }
                _ = &mut *shutdown => return Ok(Flow::Done),
            }
            tracing::info!(role = role.name(), local, "live");
        }
        eprintln!(
            "[up] all {} processes live (robot {}, transport {})",
            Role::ALL.len(),
            set.robot,
            set.transport.local.as_str()
        );
        if let (Some(r), true) = (&set.ros2, self.submits) {
            self.spawn(Role::Ros2)?;
            eprintln!(
                "[up] ros2: the arm on ROS domain {} through {}",
                r.domain_id,
                r.connect.join(", ")
            );
        }
        // the set's task is task 1, submitted by the planner's launcher, followed by every one
        let Some(t) = &set.task else {
            return Ok(Flow::Continue);
        };
        self.monitor = Some(Monitor::open(self.node, 1, &set.servo_ids()).await?);
        self.task_id = Some(1);
        if !self.submits {
            return Ok(Flow::Continue);
        }
        let reply = submit(self.node, set, t, 1, Duration::from_secs(5)).await?;
        eprintln!(
            "[up] task 1 (gripper to {:?} mm in {} s): {:?}",
            t.to, t.time_s, reply.state
        );
        Ok(self.rejected(reply.state))
    }

    /// A task the planner did not take ends the set's task.
    fn rejected(&mut self, state: TaskState) -> Flow {
        match state {
            TaskState::Rejected { .. } => self.task_ended(state),
            _ => Flow::Continue,
        }
    }

    /// The set's task ended in `state`: its record goes into the outcome; `up --once` is done.
    fn task_ended(&mut self, state: TaskState) -> Flow {
        self.outcome.task = Some(state);
        if let Some(m) = self.monitor.take() {
            self.outcome.tracking = m.tracking;
        }
        match self.launch.once {
            true => Flow::Done,
            false => Flow::Continue,
        }
    }

    /// A process of this host ended: the ROS 2 role is let go, the others restarted per the
    /// set's policy (an error when it says no, or the restarts are spent).
    pub(crate) async fn on_exit(
        &mut self,
        role: Role,
        status: std::io::Result<ExitStatus>,
    ) -> Result<Flow> {
        let set = &self.launch.set;
        let lived = ended(&mut self.running, role);
        self.outcome.deaths.push((role, exit_status(&status)));
        if role == Role::Ros2 {
            eprintln!("[up] ros2 exited: {status:?} (the set goes on, off the ROS domain)");
            return Ok(Flow::Continue);
        }
        eprintln!("[up] {} exited: {status:?}", role.name());
        let failed = !matches!(&status, Ok(s) if s.success());
        let restart = match set.restart.policy {
            RestartPolicy::Never => false,
            RestartPolicy::OnFailure => failed,
            RestartPolicy::Always => true,
        };
        let i = Role::ALL.iter().position(|r| *r == role).unwrap_or(0);
        let restarts = self.outcome.restarts[i];
        let status_text = format!("{status:?}");
        if !restart {
            let policy = set.restart.policy;
            return Err(Error::NoRestart {
                role,
                status: status_text,
                policy,
            });
        }
        if restarts >= set.restart.max_restarts {
            return Err(Error::RestartsSpent {
                role,
                status: status_text,
                restarts,
            });
        }
        self.outcome.restarts[i] += 1;
        // a process that ends as it starts is restarted after a pause, not in a burst that
        // spends the restarts before the set has noticed; one killed from outside, by a signal,
        // at once: its arm waits
        let ended_itself = matches!(&status, Ok(s) if s.code().is_some());
        if ended_itself && lived.is_some_and(|l| l < CRASH_LOOP) {
            tokio::time::sleep(RESTART_PAUSE).await;
        }
        eprintln!(
            "[up] restarting {} ({} of {})",
            role.name(),
            restarts + 1,
            set.restart.max_restarts
        );
        // what it left in shared memory goes before it opens its node again
        tellegen_transport::remove_stale_resources(self.shm)?;
        self.spawn(role)?;
        match role {
            Role::Planner => self.planner_restarted().await,
            _ => Ok(Flow::Continue),
        }
    }

    /// A new planner knows no task: the set's task, if it has not ended, goes on or ends per
    /// the set's policy.
    async fn planner_restarted(&mut self) -> Result<Flow> {
        let (launch, set) = (self.launch, &self.launch.set);
        let (Some(t), Some(id), None) = (&set.task, self.task_id, &self.outcome.task) else {
            return Ok(Flow::Continue);
        };
        match set.restart.task {
            TaskAfterRestart::Continue => {
                self.watchdog
                    .wait_alive("planner/0", launch.ready_timeout)
                    .await?;
                let next = id + 1;
                let reply = submit(self.node, set, t, next, launch.ready_timeout).await?;
                eprintln!(
                    "[up] task {next} (task {id} again, from the measured pose, after the \
                     planner restarted): {:?}",
                    reply.state
                );
                self.follow(next);
                Ok(self.rejected(reply.state))
            }
            TaskAfterRestart::Abort => {
                let reason = format!("the planner was restarted during task {id}");
                let state = TaskState::Aborted { reason };
                eprintln!("[up] task {id}: {state:?}");
                Ok(self.task_ended(state))
            }
        }
    }

    /// The set's task runs under `id` from now on.
    fn follow(&mut self, id: u64) {
        self.task_id = Some(id);
        if let Some(m) = self.monitor.as_mut() {
            m.task = id;
        }
    }

    /// A task status from the planner: the set's task's final one ends it.
    pub(crate) fn on_status(&mut self, st: TaskStatus) -> Flow {
        // another host's launcher sent the task again (its planner was restarted)
        let again = self.task_id.is_some_and(|id| st.id > id);
        if !self.submits && again && self.outcome.task.is_none() {
            self.follow(st.id);
        }
        // the planner repeats a final status every second: the first one counts
        if Some(st.id) != self.task_id || self.outcome.task.is_some() {
            return Flow::Continue;
        }
        match &st.state {
            TaskState::Completed | TaskState::Aborted { .. } | TaskState::Rejected { .. } => {
                eprintln!("[up] task {}: {:?}", st.id, st.state);
                self.task_ended(st.state)
            }
            _ => Flow::Continue,
        }
    }
}
