//! Commands from ROS 2: `trajectory_msgs/msg/JointTrajectory` on
//! `/tellegen/<robot>/joint_trajectory`, turned into planner tasks and validated as any task
//! is. The role is then a client of the planner as `tellegen move` is: it sends tasks, never
//! torques or setpoints, and the planner stays the one commander of the arm's setpoints.
//!
//! A trajectory's points are reached one after the other: point k is a `Joints` task to its
//! positions in the time from point k-1 (from the trajectory's start for the first), sent when
//! point k-1 completed; the planner's trapezoidal profile comes to rest at each point, and the
//! points' velocities, accelerations and efforts are not used. A new trajectory replaces the
//! one running (the planner aborts its task), an empty one stops the arm. A trajectory that does
//! not fit the model is refused before any task, with the reason logged; a point the planner
//! rejects (a joint limit, too short a time) ends its trajectory, with the planner's reason.

use std::collections::VecDeque;
use std::time::Duration;

use tellegen_dynamics::Model;
use tellegen_msgs::{Task, TaskRequest, TaskState, TaskStatus, keys};
use tellegen_transport::Node;

use crate::domain::Subscription;
use crate::msg::JointTrajectory;

/// Why a trajectory was refused before any of it ran.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TrajectoryError {
    #[error("joint `{0}` is none of the model's joints")]
    UnknownJoint(String),
    #[error("joint `{0}` is named twice")]
    DuplicateJoint(String),
    #[error("joint `{0}` of the model is not in `joint_names` (a trajectory moves every joint)")]
    MissingJoint(String),
    #[error("point {point}: {len} positions for {expected} joint names")]
    Positions {
        point: usize,
        len: usize,
        expected: usize,
    },
    #[error("point {point}: position {value} of joint `{joint}` is not finite")]
    NotFinite {
        point: usize,
        joint: String,
        value: f64,
    },
    #[error(
        "point {point}: time_from_start {time_s} s is not after the previous point's ({previous_s} s)"
    )]
    NotIncreasing {
        point: usize,
        time_s: f64,
        previous_s: f64,
    },
}

/// A point of a trajectory as a task: the model's joints at `q` \[rad or m\] in `duration_s`
/// from the previous point.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    pub q: Vec<f64>,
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
    /// Points the planner completed.
    pub points_completed: u64,
    /// Points the planner rejected or aborted (each ends its trajectory).
    pub points_failed: u64,
}

impl std::fmt::Display for CommandReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} trajectories received, {} refused; {} points completed, {} failed",
            self.trajectories, self.refused, self.points_completed, self.points_failed
        )
    }
}

/// How long the planner has to answer a task.
const TASK_ANSWER: Duration = Duration::from_secs(5);

/// The follower of the trajectories: the steps left and the task running.
struct Follower<'a> {
    node: &'a Node,
    steps: VecDeque<Step>,
    /// The task of the step running.
    running: Option<u64>,
    next_id: u64,
    report: CommandReport,
}

impl Follower<'_> {
    /// Send `task`; its id once the planner accepted it, else its reason logged.
    async fn send(&mut self, task: Task) -> Option<u64> {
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
        match reply.map(|s| s.state) {
            Ok(TaskState::Accepted { .. }) => Some(id),
            Ok(state) => {
                tracing::warn!(
                    id,
                    "joint trajectory: the planner did not accept task {id}: {state:?}"
                );
                None
            }
            Err(e) => {
                tracing::warn!(
                    id,
                    "joint trajectory: the planner did not answer task {id}: {e}"
                );
                None
            }
        }
    }

    /// The next step, if any, as the running task; a step the planner refuses ends the
    /// trajectory.
    async fn next(&mut self) {
        self.running = None;
        let Some(step) = self.steps.pop_front() else {
            return;
        };
        let task = Task::Joints {
            q: step.q,
            duration_s: step.duration_s,
        };
        self.running = self.send(task).await;
        if self.running.is_none() {
            self.report.points_failed += 1;
            self.steps.clear();
        }
    }

    async fn on_trajectory(&mut self, model: &Model, t: crate::Result<JointTrajectory>) {
        self.report.trajectories += 1;
        let steps = t
            .map_err(|e| e.to_string())
            .and_then(|t| steps(model, &t).map_err(|e| e.to_string()));
        match steps {
            Err(reason) => {
                self.report.refused += 1;
                tracing::warn!("joint trajectory refused: {reason}");
            }
            Ok(steps) if steps.is_empty() => {
                self.steps.clear();
                self.running = None;
                tracing::info!("joint trajectory: empty, the arm stops");
                self.send(Task::Stop).await;
            }
            Ok(steps) => {
                tracing::info!(points = steps.len(), "joint trajectory accepted");
                self.steps = steps.into();
                self.next().await;
            }
        }
    }

    async fn on_status(&mut self, status: TaskStatus) {
        if self.running != Some(status.id) {
            return;
        }
        match status.state {
            TaskState::Completed => {
                self.report.points_completed += 1;
                self.next().await;
            }
            TaskState::Aborted { reason } | TaskState::Rejected { reason, .. } => {
                tracing::warn!(id = status.id, "joint trajectory: point aborted: {reason}");
                self.report.points_failed += 1;
                self.steps.clear();
                self.running = None;
            }
            TaskState::Accepted { .. } | TaskState::Running { .. } => {}
        }
    }
}

/// Follow the trajectories of `subscription` on `node` (a client of the set with the right to
/// send tasks) until `shutdown`.
pub async fn follow(
    node: Node,
    model: Model,
    subscription: Subscription<JointTrajectory>,
    shutdown: impl std::future::Future<Output = ()>,
) -> crate::Result<CommandReport> {
    let statuses = node
        .subscriber::<TaskStatus>(&keys::task_status(node.robot()))
        .await
        .map_err(crate::Error::Transport)?;
    let mut follower = Follower {
        node: &node,
        steps: VecDeque::new(),
        running: None,
        // ids no earlier command used: the Unix time in microseconds, counting up
        next_id: tellegen_transport::unix_now_ns() / 1000,
        report: CommandReport::default(),
    };
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            () = &mut shutdown => break,
            t = subscription.recv() => match t {
                Some(t) => follower.on_trajectory(&model, t).await,
                None => break,
            },
            s = statuses.recv() => match s {
                Ok(s) => follower.on_status(s).await,
                Err(_) => break,
            },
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
