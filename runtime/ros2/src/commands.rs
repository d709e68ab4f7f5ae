//! Commands from ROS 2: `trajectory_msgs/msg/JointTrajectory` on
//! `/tellegen/<robot>/joint_trajectory` and the goals of the `FollowJointTrajectory` action
//! ([`crate::action`]), turned into planner tasks and validated as any task is. The role is
//! then a client of the planner as `tellegen move` is: it sends tasks, never torques or
//! setpoints, and the planner stays the one commander of the arm's setpoints.
//!
//! A trajectory's points are reached one after the other: point k is a `Joints` task to its
//! positions in the time from point k-1 (from the trajectory's start for the first), sent when
//! point k-1 completed; the planner's trapezoidal profile comes to rest at each point, and the
//! points' velocities, accelerations and efforts are not used. A new trajectory replaces the
//! one running (the planner aborts its task), an empty one stops the arm. A trajectory that does
//! not fit the model is refused before any task, with the reason logged; a point the planner
//! rejects (a joint limit, too short a time) ends its trajectory, with the planner's reason.
//! A goal runs as a trajectory does, with its feedback, tolerances, cancel and result
//! ([`crate::action`] says how); a goal and a trajectory replace each other.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use tellegen_dynamics::Model;
use tellegen_msgs::{JointState, Setpoint, Task, TaskRequest, TaskState, TaskStatus, keys};
use tellegen_transport::{Node, Subscriber};

use crate::action::{ActionServer, Goal, Goals};
use crate::domain::{Publisher, Request, Subscription};
use crate::msg::{
    CancelGoal, FollowJointTrajectoryFeedback, FollowJointTrajectoryFeedbackMessage,
    FollowJointTrajectoryResult as FjtResult, GetResult, GoalStatus, GoalStatusArray, Header,
    JointTrajectory, JointTrajectoryPoint, SendGoal, SendGoalResponse, Time, Uuid,
};

/// Why a trajectory was refused before any of it ran.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TrajectoryError {
    /// A name in `joint_names` that is none of the model's joints.
    #[error("joint `{0}` is none of the model's joints")]
    UnknownJoint(String),
    /// A joint named twice in `joint_names`.
    #[error("joint `{0}` is named twice")]
    DuplicateJoint(String),
    /// A joint of the model that `joint_names` leaves out.
    #[error("joint `{0}` of the model is not in `joint_names` (a trajectory moves every joint)")]
    MissingJoint(String),
    /// A point with another number of positions than joint names.
    #[error("point {point}: {len} positions for {expected} joint names")]
    Positions {
        /// The point (0-based).
        point: usize,
        /// Its positions.
        len: usize,
        /// The joint names.
        expected: usize,
    },
    /// A position that is not finite.
    #[error("point {point}: position {value} of joint `{joint}` is not finite")]
    NotFinite {
        /// The point (0-based).
        point: usize,
        /// The joint.
        joint: String,
        /// The position.
        value: f64,
    },
    /// A point not after the one before it.
    #[error(
        "point {point}: time_from_start {time_s} s is not after the previous point's ({previous_s} s)"
    )]
    NotIncreasing {
        /// The point (0-based).
        point: usize,
        /// Its `time_from_start` \[s\].
        time_s: f64,
        /// The previous point's \[s\].
        previous_s: f64,
    },
}

/// A point of a trajectory as a task: the model's joints at `q` \[rad or m\] in `duration_s`
/// from the previous point.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// Positions of the model's joints \[rad or m\].
    pub q: Vec<f64>,
    /// Time from the previous point \[s\].
    pub duration_s: f64,
}

/// `trajectory` as steps in the model's joint order (none for an empty trajectory: stop).
pub fn steps(model: &Model, trajectory: &JointTrajectory) -> Result<Vec<Step>, TrajectoryError> {
    let names = &trajectory.joint_names;
    let mut column = Vec::with_capacity(model.nv());
    for (k, name) in names.iter().enumerate() {
        if !model.joints.iter().any(|j| &j.name == name) {
            return Err(TrajectoryError::UnknownJoint(name.clone()));
        }
        if names[..k].contains(name) {
            return Err(TrajectoryError::DuplicateJoint(name.clone()));
        }
    }
    for joint in &model.joints {
        match names.iter().position(|n| n == &joint.name) {
            Some(k) => column.push(k),
            None if trajectory.points.is_empty() => {}
            None => return Err(TrajectoryError::MissingJoint(joint.name.clone())),
        }
    }
    let mut previous_s = 0.0;
    let mut steps = Vec::with_capacity(trajectory.points.len());
    for (point, p) in trajectory.points.iter().enumerate() {
        if p.positions.len() != names.len() {
            return Err(TrajectoryError::Positions {
                point,
                len: p.positions.len(),
                expected: names.len(),
            });
        }
        if let Some(k) = p.positions.iter().position(|x| !x.is_finite()) {
            return Err(TrajectoryError::NotFinite {
                point,
                joint: names[k].clone(),
                value: p.positions[k],
            });
        }
        let time_s = p.time_from_start.as_secs_f64();
        if time_s <= previous_s {
            return Err(TrajectoryError::NotIncreasing {
                point,
                time_s,
                previous_s,
            });
        }
        steps.push(Step {
            q: column.iter().map(|&k| p.positions[k]).collect(),
            duration_s: time_s - previous_s,
        });
        previous_s = time_s;
    }
    Ok(steps)
}

/// What the commands did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CommandReport {
    /// Trajectories received.
    pub trajectories: u64,
    /// Of those, refused: they did not decode or fit the model.
    pub refused: u64,
    /// Points the planner completed (of trajectories and goals).
    pub points_completed: u64,
    /// Points the planner rejected or aborted (each ends its trajectory or goal).
    pub points_failed: u64,
    /// `FollowJointTrajectory` goals received.
    pub goals: u64,
    /// Goals refused before any of them ran.
    pub goals_refused: u64,
    /// Goals that ended succeeded.
    pub goals_succeeded: u64,
    /// Goals canceled.
    pub goals_canceled: u64,
    /// Goals aborted.
    pub goals_aborted: u64,
}

impl std::fmt::Display for CommandReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} trajectories received, {} refused; {} points completed, {} failed",
            self.trajectories, self.refused, self.points_completed, self.points_failed
        )?;
        if self.goals > 0 {
            write!(
                f,
                "; {} goals received, {} refused, {} succeeded, {} canceled, {} aborted",
                self.goals,
                self.goals_refused,
                self.goals_succeeded,
                self.goals_canceled,
                self.goals_aborted
            )?;
        }
        Ok(())
    }
}

/// How long the planner has to answer a task.
const TASK_ANSWER: Duration = Duration::from_secs(5);

/// How often a running goal's feedback goes out, and its path tolerance is checked.
pub const FEEDBACK_PERIOD: Duration = Duration::from_millis(100);

/// The action's outputs: its feedback and status topics.
struct ActionOut {
    feedback: Publisher<FollowJointTrajectoryFeedbackMessage>,
    status: Publisher<GoalStatusArray>,
}

/// The goal whose points are running.
struct RunningGoal {
    id: Uuid,
    goal: Goal,
    /// The point being moved to (or, between points, the one reached), in the model's order.
    target: Vec<f64>,
    /// Once the last point's task completed outside the goal tolerance: until when the joints
    /// may still come within it.
    settle_until: Option<Instant>,
}

impl RunningGoal {
    /// The goal's last point, in the model's joint order.
    fn last(&self) -> &[f64] {
        // a goal has a point at least (`Goal::check`)
        self.goal.steps.last().map_or(&[], |s| s.q.as_slice())
    }
}

/// The newest measured joint state and setpoint, drained from their subscribers when needed.
struct Measured {
    joint_states: Subscriber<JointState>,
    setpoints: Subscriber<Setpoint>,
    q: Option<JointState>,
    setpoint: Option<Setpoint>,
}

impl Measured {
    fn update(&mut self) {
        while let Some(s) = self.joint_states.try_recv() {
            self.q = Some(s);
        }
        while let Some(s) = self.setpoints.try_recv() {
            self.setpoint = Some(s);
        }
    }
}

/// The follower of the trajectories and goals: the steps left and the task running.
struct Follower<'a> {
    node: &'a Node,
    model: &'a Model,
    steps: VecDeque<Step>,
    /// The task of the step running.
    running: Option<u64>,
    /// The goal the steps belong to (none: a trajectory of the topic's).
    goal: Option<RunningGoal>,
    goals: Goals,
    action: ActionOut,
    measured: Measured,
    next_id: u64,
    report: CommandReport,
}

impl Follower<'_> {
    /// Send `task`; its id once the planner accepted it, else the planner's reason.
    async fn send(&mut self, task: Task) -> Result<u64, String> {
        let id = self.next_id;
        self.next_id += 1;
        let req = TaskRequest {
            header: self.node.header(0),
            id,
            task,
        };
        let reply: Result<TaskStatus, _> = self
            .node
            .request(&keys::task(self.node.robot()), &req, TASK_ANSWER)
            .await;
        let why = match reply.map(|s| s.state) {
            Ok(TaskState::Accepted { .. }) => return Ok(id),
            Ok(state) => format!("the planner did not accept task {id}: {state:?}"),
            Err(e) => format!("the planner did not answer task {id}: {e}"),
        };
        tracing::warn!(id, "joint trajectory: {why}");
        Err(why)
    }

    /// Drop the steps left and the task running: nothing more is sent for them.
    fn halt(&mut self) {
        self.steps.clear();
        self.running = None;
    }

    /// Halt, and stop the arm where it is (the planner's `Stop` task).
    async fn stop_arm(&mut self) -> Result<u64, String> {
        self.halt();
        self.send(Task::Stop).await
    }

    /// The next step, if any, as the running task; a step the planner refuses ends the
    /// trajectory or goal. With no step left, a goal's end is checked.
    async fn next(&mut self) -> crate::Result<()> {
        self.running = None;
        let Some(step) = self.steps.pop_front() else {
            return self.goal_reached().await;
        };
        if let Some(g) = &mut self.goal {
            g.target.clone_from(&step.q);
        }
        let task = Task::Joints {
            q: step.q,
            duration_s: step.duration_s,
        };
        match self.send(task).await {
            Ok(id) => {
                self.running = Some(id);
                if let Some(g) = &self.goal
                    && self.goals.status(&g.id) == Some(GoalStatus::STATUS_ACCEPTED)
                {
                    let id = g.id;
                    self.goals.set(&id, GoalStatus::STATUS_EXECUTING);
                    self.publish_status().await?;
                }
                Ok(())
            }
            Err(why) => {
                self.report.points_failed += 1;
                self.steps.clear();
                self.end_goal(GoalStatus::STATUS_ABORTED, FjtResult::INVALID_GOAL, why)
                    .await
            }
        }
    }

    /// The last point's task completed: the goal, if any, succeeded when its joints are within
    /// its goal tolerance; else they have until `goal_time_tolerance` to come within it.
    async fn goal_reached(&mut self) -> crate::Result<()> {
        let Some(g) = &mut self.goal else {
            return Ok(());
        };
        self.measured.update();
        let Some(state) = &self.measured.q else {
            return self
                .end_goal(
                    GoalStatus::STATUS_ABORTED,
                    FjtResult::GOAL_TOLERANCE_VIOLATED,
                    "no joint state measured".to_owned(),
                )
                .await;
        };
        match Goal::violation(&g.goal.goal_tolerance, g.last(), &state.q) {
            None => {
                self.end_goal(
                    GoalStatus::STATUS_SUCCEEDED,
                    FjtResult::SUCCESSFUL,
                    String::new(),
                )
                .await
            }
            Some((i, e, tol)) => {
                let now = Instant::now();
                let until = *g
                    .settle_until
                    .get_or_insert(now + Duration::from_secs_f64(g.goal.goal_time_tolerance_s));
                if now < until {
                    return Ok(());
                }
                let why = format!(
                    "joint `{}` ended {e:.4} from its goal, beyond its goal tolerance {tol}",
                    self.model.joints[i].name
                );
                self.end_goal(
                    GoalStatus::STATUS_ABORTED,
                    FjtResult::GOAL_TOLERANCE_VIOLATED,
                    why,
                )
                .await
            }
        }
    }

    /// End the running goal, if any, with `status` and a result of `code` and `why`, and
    /// answer the `get_result` requests waiting for it.
    async fn end_goal(&mut self, status: i8, code: i32, why: String) -> crate::Result<()> {
        let Some(g) = self.goal.take() else {
            return Ok(());
        };
        match status {
            GoalStatus::STATUS_SUCCEEDED => self.report.goals_succeeded += 1,
            GoalStatus::STATUS_CANCELED => self.report.goals_canceled += 1,
            _ => self.report.goals_aborted += 1,
        }
        tracing::info!(
            "follow joint trajectory: goal {} ended {}{}",
            goal_name(&g.id),
            status_name(status),
            match why.is_empty() {
                true => String::new(),
                false => format!(": {why}"),
            }
        );
        let result = FjtResult {
            error_code: code,
            error_string: why,
        };
        for (request, response) in self.goals.end(&g.id, status, result) {
            request.reply(&response).await?;
        }
        self.publish_status().await
    }

    async fn publish_status(&mut self) -> crate::Result<()> {
        let now = tellegen_transport::unix_now_ns() as i64;
        let array = self.goals.status_array();
        self.action.status.put(&array, now).await
    }

    /// Replace what runs by `steps` (of the goal `goal`, if any): the goal running before, if
    /// any, is aborted as preempted.
    async fn start(&mut self, steps: Vec<Step>, goal: Option<RunningGoal>) -> crate::Result<()> {
        let by = match &goal {
            Some(g) => format!("goal {}", goal_name(&g.id)),
            None => "a joint trajectory on the topic".to_owned(),
        };
        self.end_goal(
            GoalStatus::STATUS_ABORTED,
            FjtResult::INVALID_GOAL,
            format!("preempted by {by}"),
        )
        .await?;
        self.steps = steps.into();
        self.goal = goal;
        self.next().await
    }

    async fn on_trajectory(&mut self, t: crate::Result<JointTrajectory>) -> crate::Result<()> {
        self.report.trajectories += 1;
        let steps = t
            .map_err(|e| e.to_string())
            .and_then(|t| steps(self.model, &t).map_err(|e| e.to_string()));
        match steps {
            Err(reason) => {
                self.report.refused += 1;
                tracing::warn!("joint trajectory refused: {reason}");
                Ok(())
            }
            Ok(steps) if steps.is_empty() => {
                tracing::info!("joint trajectory: empty, the arm stops");
                self.end_goal(
                    GoalStatus::STATUS_ABORTED,
                    FjtResult::INVALID_GOAL,
                    "stopped by an empty joint trajectory on the topic".to_owned(),
                )
                .await?;
                let _ = self.stop_arm().await;
                Ok(())
            }
            Ok(steps) => {
                tracing::info!(points = steps.len(), "joint trajectory accepted");
                self.start(steps, None).await
            }
        }
    }

    async fn on_goal(&mut self, request: Request<SendGoal>) -> crate::Result<()> {
        self.report.goals += 1;
        let id = request.request.goal_id;
        let stamp = Time::from_unix_ns(tellegen_transport::unix_now_ns());
        let checked = match self.goals.status(&id) {
            Some(_) => Err(format!("goal id {} is taken", goal_name(&id))),
            None => Goal::check(self.model, &request.request.goal).map_err(|e| e.to_string()),
        };
        let goal = match checked {
            Ok(goal) => goal,
            Err(why) => {
                self.report.goals_refused += 1;
                tracing::warn!(
                    "follow joint trajectory: goal {} refused: {why}",
                    goal_name(&id)
                );
                let refused = SendGoalResponse {
                    accepted: false,
                    stamp,
                };
                return request.reply(&refused).await;
            }
        };
        tracing::info!(
            points = goal.steps.len(),
            "follow joint trajectory: goal {} accepted",
            goal_name(&id)
        );
        self.goals.accept(id, stamp);
        request
            .reply(&SendGoalResponse {
                accepted: true,
                stamp,
            })
            .await?;
        self.publish_status().await?;
        let steps = goal.steps.clone();
        let running = RunningGoal {
            id,
            goal,
            // each step sets it as it goes out
            target: Vec::new(),
            settle_until: None,
        };
        self.start(steps, Some(running)).await
    }

    async fn on_cancel(&mut self, request: Request<CancelGoal>) -> crate::Result<()> {
        let (ids, response) = self.goals.cancel(&request.request);
        request.reply(&response).await?;
        for id in ids {
            // the running goal (the only one not ended): the arm stops where it is
            self.goals.set(&id, GoalStatus::STATUS_CANCELING);
            self.publish_status().await?;
            let why = match self.stop_arm().await {
                Ok(_) => "canceled: the arm stopped".to_owned(),
                Err(why) => format!("canceled, but the stop was not taken: {why}"),
            };
            self.end_goal(GoalStatus::STATUS_CANCELED, FjtResult::SUCCESSFUL, why)
                .await?;
        }
        Ok(())
    }

    async fn on_get_result(&mut self, request: Request<GetResult>) -> crate::Result<()> {
        match self.goals.get_result(request) {
            Some((request, response)) => request.reply(&response).await,
            None => Ok(()),
        }
    }

    async fn on_status(&mut self, status: TaskStatus) -> crate::Result<()> {
        if self.running != Some(status.id) {
            return Ok(());
        }
        match status.state {
            TaskState::Completed => {
                self.report.points_completed += 1;
                self.next().await
            }
            TaskState::Aborted { reason } | TaskState::Rejected { reason, .. } => {
                tracing::warn!(id = status.id, "joint trajectory: point aborted: {reason}");
                self.report.points_failed += 1;
                self.halt();
                self.end_goal(
                    GoalStatus::STATUS_ABORTED,
                    FjtResult::INVALID_GOAL,
                    format!("the planner aborted a point: {reason}"),
                )
                .await
            }
            TaskState::Accepted { .. } | TaskState::Running { .. } => Ok(()),
        }
    }

    /// A running goal's feedback (the planner's setpoint as desired, the measured state as
    /// actual, in the goal's joint order) and its tolerances checked. The measured state is
    /// taken at every tick, goal or not, so that it is never older than a tick.
    async fn on_tick(&mut self) -> crate::Result<()> {
        self.measured.update();
        let Some(g) = &self.goal else {
            return Ok(());
        };
        if g.settle_until.is_some() {
            return self.goal_reached().await;
        }
        let Some(state) = &self.measured.q else {
            return Ok(());
        };
        let now = tellegen_transport::unix_now_ns();
        // the planner's setpoint of the point running, else (before its first setpoint, and
        // between points) the point moved to
        let setpoint = match (&self.measured.setpoint, self.running) {
            (Some(s), Some(task)) if s.task == task => Some(s.q.as_slice()),
            _ => None,
        };
        let desired_q = setpoint.unwrap_or(g.target.as_slice());
        let order = |v: &[f64]| -> Vec<f64> {
            g.goal
                .columns
                .iter()
                .map(|&i| v.get(i).copied().unwrap_or(f64::NAN))
                .collect()
        };
        let desired = order(desired_q);
        let actual = order(&state.q);
        let feedback = FollowJointTrajectoryFeedback {
            header: Header {
                stamp: Time::from_unix_ns(now),
                frame_id: String::new(),
            },
            joint_names: g.goal.joint_names.clone(),
            error: JointTrajectoryPoint {
                positions: desired.iter().zip(&actual).map(|(d, a)| d - a).collect(),
                ..JointTrajectoryPoint::default()
            },
            desired: JointTrajectoryPoint {
                positions: desired,
                ..JointTrajectoryPoint::default()
            },
            actual: JointTrajectoryPoint {
                positions: actual,
                velocities: order(&state.qd),
                ..JointTrajectoryPoint::default()
            },
            ..FollowJointTrajectoryFeedback::default()
        };
        let message = FollowJointTrajectoryFeedbackMessage {
            goal_id: g.id,
            feedback,
        };
        self.action.feedback.put(&message, now as i64).await?;
        // the path is the planner's setpoints: without one there is nothing to hold it to
        let Some((i, e, tol)) =
            setpoint.and_then(|sp| Goal::violation(&g.goal.path_tolerance, sp, &state.q))
        else {
            return Ok(());
        };
        let why = format!(
            "joint `{}` {e:.4} from its path, beyond its path tolerance {tol}",
            self.model.joints[i].name
        );
        let _ = self.stop_arm().await;
        self.end_goal(
            GoalStatus::STATUS_ABORTED,
            FjtResult::PATH_TOLERANCE_VIOLATED,
            why,
        )
        .await
    }
}

/// A request that did not decode, or came without rmw_zenoh's attachment: logged, unanswered.
fn refused(what: &str, e: &crate::Error) {
    tracing::warn!("follow joint trajectory: a {what} request refused: {e}");
}

/// A goal's id as ROS tools print it (hex, with dashes).
fn goal_name(id: &Uuid) -> String {
    let h: String = id.uuid.iter().map(|b| format!("{b:02x}")).collect();
    format!(
        "{}-{}-{}-{}-{}",
        &h[..8],
        &h[8..12],
        &h[12..16],
        &h[16..20],
        &h[20..]
    )
}

fn status_name(status: i8) -> &'static str {
    match status {
        GoalStatus::STATUS_SUCCEEDED => "SUCCEEDED",
        GoalStatus::STATUS_CANCELED => "CANCELED",
        GoalStatus::STATUS_ABORTED => "ABORTED",
        _ => "in an unknown state",
    }
}

/// What the commands take from the ROS domain: the joint trajectories' subscription, and the
/// `FollowJointTrajectory` action's server.
#[derive(Debug)]
pub struct Inputs {
    /// `joint_trajectory`: `trajectory_msgs/msg/JointTrajectory` in.
    pub trajectories: Subscription<JointTrajectory>,
    /// The `follow_joint_trajectory` action's server.
    pub action: ActionServer,
}

/// Follow the trajectories and goals of `inputs` on `node` (a client of the set with the right
/// to send tasks) until `shutdown`.
pub async fn follow(
    node: Node,
    model: Model,
    inputs: Inputs,
    shutdown: impl std::future::Future<Output = ()>,
) -> crate::Result<CommandReport> {
    let robot = node.robot().clone();
    let transport = crate::Error::Transport;
    let statuses = node
        .subscriber::<TaskStatus>(&keys::task_status(&robot))
        .await
        .map_err(transport)?;
    let measured = Measured {
        joint_states: node
            .subscriber(&keys::joint_state(&robot))
            .await
            .map_err(transport)?,
        setpoints: node
            .subscriber(&keys::setpoint(&robot))
            .await
            .map_err(transport)?,
        q: None,
        setpoint: None,
    };
    let Inputs {
        trajectories,
        action,
    } = inputs;
    let ActionServer {
        send_goal,
        cancel_goal,
        get_result,
        feedback,
        status,
    } = action;
    let mut follower = Follower {
        node: &node,
        model: &model,
        steps: VecDeque::new(),
        running: None,
        goal: None,
        goals: Goals::default(),
        action: ActionOut { feedback, status },
        measured,
        // ids no earlier command used: the Unix time in microseconds, counting up
        next_id: tellegen_transport::unix_now_ns() / 1000,
        report: CommandReport::default(),
    };
    // the status array, empty, for clients that come before any goal
    follower.publish_status().await?;
    let mut tick = tokio::time::interval(FEEDBACK_PERIOD);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            () = &mut shutdown => break,
            t = trajectories.recv() => match t {
                Some(t) => follower.on_trajectory(t).await?,
                None => break,
            },
            r = send_goal.recv() => match r {
                Some(Ok(r)) => follower.on_goal(r).await?,
                Some(Err(e)) => refused("goal", &e),
                None => break,
            },
            r = cancel_goal.recv() => match r {
                Some(Ok(r)) => follower.on_cancel(r).await?,
                Some(Err(e)) => refused("cancel", &e),
                None => break,
            },
            r = get_result.recv() => match r {
                Some(Ok(r)) => follower.on_get_result(r).await?,
                Some(Err(e)) => refused("result", &e),
                None => break,
            },
            s = statuses.recv() => match s {
                Ok(s) => follower.on_status(s).await?,
                Err(_) => break,
            },
            _ = tick.tick() => follower.on_tick().await?,
        }
    }
    let report = follower.report;
    node.close().await.map_err(crate::Error::Transport)?;
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::{Duration as RosDuration, JointTrajectoryPoint};
    use tellegen_dynamics::Validation;

    fn point(positions: &[f64], t: f64) -> JointTrajectoryPoint {
        JointTrajectoryPoint {
            positions: positions.to_vec(),
            time_from_start: RosDuration {
                sec: t.trunc() as i32,
                nanosec: (t.fract() * 1e9).round() as u32,
            },
            ..JointTrajectoryPoint::default()
        }
    }

    fn trajectory(names: &[&str], points: Vec<JointTrajectoryPoint>) -> JointTrajectory {
        JointTrajectory {
            joint_names: names.iter().map(|n| n.to_string()).collect(),
            points,
            ..JointTrajectory::default()
        }
    }

    #[test]
    fn points_become_steps_in_the_models_joint_order_and_bad_ones_are_named() {
        let model = tellegen_dynamics::load::builtin("paper-arm", Validation::default()).unwrap();
        let t = trajectory(
            &["joint3", "joint1", "joint2"],
            vec![point(&[0.3, 0.1, 0.2], 1.5), point(&[0.6, 0.4, 0.5], 4.0)],
        );
        assert_eq!(
            steps(&model, &t).unwrap(),
            [
                Step {
                    q: vec![0.1, 0.2, 0.3],
                    duration_s: 1.5
                },
                Step {
                    q: vec![0.4, 0.5, 0.6],
                    duration_s: 2.5
                },
            ]
        );
        assert_eq!(steps(&model, &trajectory(&[], vec![])).unwrap(), []);
        let all = ["joint1", "joint2", "joint3"];
        let cases = [
            (
                trajectory(&["joint1", "joint2"], vec![point(&[0.0, 0.0], 1.0)]),
                TrajectoryError::MissingJoint("joint3".into()),
            ),
            (
                trajectory(&["joint1", "joint1", "joint3"], vec![]),
                TrajectoryError::DuplicateJoint("joint1".into()),
            ),
            (
                trajectory(&all, vec![point(&[0.0, 0.0], 1.0)]),
                TrajectoryError::Positions {
                    point: 0,
                    len: 2,
                    expected: 3,
                },
            ),
            (
                trajectory(&all, vec![point(&[0.0, f64::NAN, 0.0], 1.0)]),
                TrajectoryError::NotFinite {
                    point: 0,
                    joint: "joint2".into(),
                    value: f64::NAN,
                },
            ),
            (
                trajectory(&all, vec![point(&[0.0; 3], 1.0), point(&[0.0; 3], 1.0)]),
                TrajectoryError::NotIncreasing {
                    point: 1,
                    time_s: 1.0,
                    previous_s: 1.0,
                },
            ),
        ];
        for (t, expected) in cases {
            let e = steps(&model, &t).unwrap_err();
            // NaN != NaN: compare what they say
            assert_eq!(e.to_string(), expected.to_string());
        }
    }
}
