//! `control_msgs/action/FollowJointTrajectory`, the action MoveIt and ros2_control's clients
//! send, served as rmw_zenoh carries an action: three services and two topics under
//! `<action>/_action/` (`send_goal`, `cancel_goal`, `get_result`; `feedback`, `status`).
//!
//! This module holds the action's entities on the ROS domain ([`ActionServer`]), the goals'
//! bookkeeping ([`Goals`]: the status array and the results, bounded) and a goal's check
//! against the model ([`Goal::check`]); [`crate::commands`] runs the goals as planner tasks,
//! one point after the other as it runs a joint trajectory.
//!
//! Tolerances, as ros2_control's joint trajectory controller reads them: a position tolerance
//! of 0 is the server's default, which is none (the controller's default when its parameters
//! set none); -1 erases it; a positive one is checked. A path tolerance is checked at every
//! feedback (10 Hz) against the planner's setpoint; a goal tolerance when the last point's
//! task completed, and again at each feedback until `goal_time_tolerance` has passed.
//! Velocity and acceleration tolerances, and the component tolerances (for joints of several
//! degrees of freedom, which these arms do not have), are not checked.

use std::collections::VecDeque;

use tellegen_dynamics::Model;

use crate::Result;
use crate::commands::{Step, TrajectoryError, steps};
use crate::domain::{Domain, Publisher, ServiceServer};
use crate::msg::{
    CancelGoal, CancelGoalRequest, CancelGoalResponse, FollowJointTrajectoryFeedbackMessage,
    FollowJointTrajectoryGoal, FollowJointTrajectoryResult as FjtResult, GetResult,
    GetResultResponse, GoalInfo, GoalStatus, GoalStatusArray, JointTolerance, SendGoal, Time, Uuid,
};
use crate::wire::Qos;

/// The action's entities on the ROS domain.
#[derive(Debug)]
pub struct ActionServer {
    /// `_action/send_goal`: goals in, accepted or refused.
    pub send_goal: ServiceServer<SendGoal>,
    /// `_action/cancel_goal`.
    pub cancel_goal: ServiceServer<CancelGoal>,
    /// `_action/get_result`: a goal's result once it ends.
    pub get_result: ServiceServer<GetResult>,
    /// `_action/feedback`: the running goal's desired and actual joints.
    pub feedback: Publisher<FollowJointTrajectoryFeedbackMessage>,
    /// `_action/status`: every goal's status.
    pub status: Publisher<GoalStatusArray>,
}

impl ActionServer {
    /// QoS of the status topic (rcl_action's `rcl_action_qos_profile_status_default`):
    /// reliable, transient local, the last one, so that a client that comes later reads it.
    pub const STATUS_QOS: Qos = Qos::LATCHED;

    /// Serve action `name` (a fully qualified name) on `domain`; the services and the feedback
    /// with ROS's default profiles (`rmw_qos_profile_services_default`, `rmw_qos_profile_default`:
    /// reliable, volatile, 10 deep).
    pub async fn declare(domain: &mut Domain, name: &str) -> Result<ActionServer> {
        let under = |leaf: &str| format!("{name}/_action/{leaf}");
        Ok(ActionServer {
            send_goal: domain
                .service_server(&under("send_goal"), Qos::DEFAULT)
                .await?,
            cancel_goal: domain
                .service_server(&under("cancel_goal"), Qos::DEFAULT)
                .await?,
            get_result: domain
                .service_server(&under("get_result"), Qos::DEFAULT)
                .await?,
            feedback: domain.publisher(&under("feedback"), Qos::DEFAULT).await?,
            status: domain.publisher(&under("status"), Self::STATUS_QOS).await?,
        })
    }
}

/// Why a goal was refused before any of it ran.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum GoalError {
    /// The goal's trajectory itself (its joints, its points).
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
    /// A trajectory with no points.
    #[error("the trajectory has no points")]
    Empty,
    /// A multi-DOF trajectory, which this arm has no joints for.
    #[error("a multi-DOF trajectory ({0} points): the arm has no planar or floating joints")]
    MultiDof(usize),
    /// A tolerance for a joint the model does not have.
    #[error("{which} tolerance of joint `{joint}`: it is none of the model's joints")]
    UnknownTolerance {
        /// `path` or `goal`.
        which: &'static str,
        /// The joint named.
        joint: String,
    },
    /// A position tolerance that is neither -1 (erase), 0 (the default: none) nor positive.
    #[error("{which} position tolerance {value} of joint `{joint}`: not -1, 0 or positive")]
    BadTolerance {
        /// `path` or `goal`.
        which: &'static str,
        /// The joint.
        joint: String,
        /// The tolerance given.
        value: f64,
    },
    /// A negative `goal_time_tolerance` \[s\].
    #[error("goal_time_tolerance {0} s is negative")]
    GoalTime(f64),
}

impl GoalError {
    /// The result's error code for this refusal.
    pub fn code(&self) -> i32 {
        match self {
            GoalError::Trajectory(
                TrajectoryError::UnknownJoint(_)
                | TrajectoryError::DuplicateJoint(_)
                | TrajectoryError::MissingJoint(_),
            )
            | GoalError::UnknownTolerance { .. } => FjtResult::INVALID_JOINTS,
            _ => FjtResult::INVALID_GOAL,
        }
    }
}

/// A goal as the server runs it: its points as steps, its tolerances per joint of the model.
#[derive(Debug, Clone, PartialEq)]
pub struct Goal {
    /// Its points as tasks, in order.
    pub steps: Vec<Step>,
    /// The trajectory's joint names, in its order (the feedback's).
    pub joint_names: Vec<String>,
    /// For each of those, the model's joint index.
    pub columns: Vec<usize>,
    /// Per joint of the model, the position tolerance along the path and at the goal
    /// \[rad or m\] (`None`: not checked).
    pub path_tolerance: Vec<Option<f64>>,
    /// The same at the goal.
    pub goal_tolerance: Vec<Option<f64>>,
    /// How long after the last point's task completed the joints may take to come within
    /// the goal tolerance \[s\].
    pub goal_time_tolerance_s: f64,
}

impl Goal {
    /// `goal` checked against `model`.
    pub fn check(model: &Model, goal: &FollowJointTrajectoryGoal) -> Result<Goal, GoalError> {
        let steps = steps(model, &goal.trajectory)?;
        if steps.is_empty() {
            return Err(GoalError::Empty);
        }
        if !goal.multi_dof_trajectory.points.is_empty() {
            return Err(GoalError::MultiDof(goal.multi_dof_trajectory.points.len()));
        }
        let goal_time_tolerance_s = goal.goal_time_tolerance.as_secs_f64();
        if goal_time_tolerance_s < 0.0 {
            return Err(GoalError::GoalTime(goal_time_tolerance_s));
        }
        let columns = goal
            .trajectory
            .joint_names
            .iter()
            .map(|n| model.joints.iter().position(|j| &j.name == n))
            .collect::<Option<Vec<usize>>>()
            .expect("steps() checked every name");
        Ok(Goal {
            steps,
            joint_names: goal.trajectory.joint_names.clone(),
            columns,
            path_tolerance: tolerances(model, "path", &goal.path_tolerance)?,
            goal_tolerance: tolerances(model, "goal", &goal.goal_tolerance)?,
            goal_time_tolerance_s,
        })
    }

    /// The first joint of the model (by index) farther from `target` than its tolerance in
    /// `tolerance`, with its distance and tolerance.
    pub fn violation(
        tolerance: &[Option<f64>],
        target: &[f64],
        q: &[f64],
    ) -> Option<(usize, f64, f64)> {
        tolerance
            .iter()
            .zip(target.iter().zip(q))
            .enumerate()
            .find_map(|(i, (tol, (t, q)))| {
                let e = (t - q).abs();
                tol.filter(|&tol| e > tol || !e.is_finite())
                    .map(|tol| (i, e, tol))
            })
    }
}

/// Per joint of the model, its position tolerance in `given` (`None` where none is given, 0
/// or -1).
fn tolerances(
    model: &Model,
    which: &'static str,
    given: &[JointTolerance],
) -> Result<Vec<Option<f64>>, GoalError> {
    let mut per_joint = vec![None; model.nv()];
    for t in given {
        let Some(i) = model.joints.iter().position(|j| j.name == t.name) else {
            return Err(GoalError::UnknownTolerance {
                which,
                joint: t.name.clone(),
            });
        };
        per_joint[i] = match t.position {
            p if p > 0.0 && p.is_finite() => Some(p),
            p if p == 0.0 || p == -1.0 => None,
            value => {
                return Err(GoalError::BadTolerance {
                    which,
                    joint: t.name.clone(),
                    value,
                });
            }
        };
    }
    Ok(per_joint)
}

/// How many goals that ended are kept for `get_result` and the status array (rcl_action keeps
/// them for its result timeout, 15 min by default; a bound in number keeps the memory
/// bounded whatever the rate of goals).
pub const KEPT: usize = 16;

/// A goal the server accepted.
#[derive(Debug)]
struct Accepted {
    info: GoalInfo,
    status: i8,
    /// Its result, once it ended.
    result: Option<FjtResult>,
    /// `get_result` requests waiting for it to end.
    waiting: Vec<crate::domain::Request<GetResult>>,
}

/// The goals the server accepted, the newest last: the one running (at most one) and the
/// last [`KEPT`] that ended.
#[derive(Debug, Default)]
pub struct Goals {
    goals: VecDeque<Accepted>,
}

/// Whether a status is one a goal ends in.
pub fn terminal(status: i8) -> bool {
    matches!(
        status,
        GoalStatus::STATUS_SUCCEEDED | GoalStatus::STATUS_CANCELED | GoalStatus::STATUS_ABORTED
    )
}

impl Goals {
    /// Accept goal `id` at `stamp` (status ACCEPTED).
    pub fn accept(&mut self, id: Uuid, stamp: Time) {
        self.goals.push_back(Accepted {
            info: GoalInfo { goal_id: id, stamp },
            status: GoalStatus::STATUS_ACCEPTED,
            result: None,
            waiting: Vec::new(),
        });
        let ended = self.goals.iter().filter(|g| terminal(g.status)).count();
        if ended > KEPT
            && let Some(oldest) = self.goals.iter().position(|g| terminal(g.status))
        {
            self.goals.remove(oldest);
        }
    }

    /// Goal `id`'s status, if the server knows it.
    pub fn status(&self, id: &Uuid) -> Option<i8> {
        self.find(id).map(|g| g.status)
    }

    fn find(&self, id: &Uuid) -> Option<&Accepted> {
        self.goals.iter().find(|g| &g.info.goal_id == id)
    }

    fn find_mut(&mut self, id: &Uuid) -> Option<&mut Accepted> {
        self.goals.iter_mut().find(|g| &g.info.goal_id == id)
    }

    /// Move goal `id` to `status` (EXECUTING or CANCELING).
    pub fn set(&mut self, id: &Uuid, status: i8) {
        if let Some(g) = self.find_mut(id) {
            g.status = status;
        }
    }

    /// End goal `id` with `status` and `result`: the requests waiting for it, to be answered.
    pub fn end(
        &mut self,
        id: &Uuid,
        status: i8,
        result: FjtResult,
    ) -> Vec<(crate::domain::Request<GetResult>, GetResultResponse)> {
        let Some(g) = self.find_mut(id) else {
            return Vec::new();
        };
        g.status = status;
        let response = GetResultResponse {
            status,
            result: result.clone(),
        };
        g.result = Some(result);
        g.waiting.drain(..).map(|r| (r, response.clone())).collect()
    }

    /// A `get_result` request: its answer now (the goal ended, or is unknown: status UNKNOWN),
    /// or `None` when it waits for the goal to end.
    pub fn get_result(
        &mut self,
        request: crate::domain::Request<GetResult>,
    ) -> Option<(crate::domain::Request<GetResult>, GetResultResponse)> {
        let Some(g) = self.find_mut(&request.request.goal_id) else {
            let unknown = GetResultResponse {
                status: GoalStatus::STATUS_UNKNOWN,
                result: FjtResult::default(),
            };
            return Some((request, unknown));
        };
        match &g.result {
            Some(result) => {
                let response = GetResultResponse {
                    status: g.status,
                    result: result.clone(),
                };
                Some((request, response))
            }
            None => {
                g.waiting.push(request);
                None
            }
        }
    }

    /// The goals a cancel request names that have not ended, and its response (rcl_action's
    /// rules: a zero id and a zero stamp cancel every goal; a zero id and a stamp, every goal
    /// accepted at or before it; an id, that goal and, with a stamp, every goal accepted at or
    /// before the stamp).
    pub fn cancel(&self, request: &CancelGoalRequest) -> (Vec<Uuid>, CancelGoalResponse) {
        let GoalInfo { goal_id, stamp } = request.goal_info;
        let zero_id = goal_id == Uuid::default();
        let zero_stamp = stamp == Time::default();
        let named = |g: &Accepted| {
            (zero_id && zero_stamp)
                || (!zero_id && g.info.goal_id == goal_id)
                || (!zero_stamp && g.info.stamp <= stamp)
        };
        let canceling: Vec<&Accepted> = self
            .goals
            .iter()
            .filter(|g| named(g) && !terminal(g.status))
            .collect();
        let return_code = match (canceling.is_empty(), zero_id, self.find(&goal_id)) {
            (false, _, _) | (true, true, _) => CancelGoalResponse::ERROR_NONE,
            (true, false, None) => CancelGoalResponse::ERROR_UNKNOWN_GOAL_ID,
            (true, false, Some(_)) => CancelGoalResponse::ERROR_GOAL_TERMINATED,
        };
        let response = CancelGoalResponse {
            return_code,
            goals_canceling: canceling.iter().map(|g| g.info).collect(),
        };
        (canceling.iter().map(|g| g.info.goal_id).collect(), response)
    }

    /// The status array the `status` topic carries.
    pub fn status_array(&self) -> GoalStatusArray {
        GoalStatusArray {
            status_list: self
                .goals
                .iter()
                .map(|g| GoalStatus {
                    goal_info: g.info,
                    status: g.status,
                })
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::{Duration as RosDuration, JointTrajectory, JointTrajectoryPoint};
    use tellegen_dynamics::Validation;

    fn model() -> Model {
        tellegen_dynamics::load::builtin("paper-arm", Validation::default()).unwrap()
    }

    fn goal(names: &[&str], tolerance: &[(&str, f64)]) -> FollowJointTrajectoryGoal {
        FollowJointTrajectoryGoal {
            trajectory: JointTrajectory {
                joint_names: names.iter().map(|n| n.to_string()).collect(),
                points: vec![JointTrajectoryPoint {
                    positions: vec![0.1; names.len()],
                    time_from_start: RosDuration { sec: 2, nanosec: 0 },
                    ..JointTrajectoryPoint::default()
                }],
                ..JointTrajectory::default()
            },
            goal_tolerance: tolerance
                .iter()
                .map(|(n, p)| JointTolerance {
                    name: n.to_string(),
                    position: *p,
                    ..JointTolerance::default()
                })
                .collect(),
            ..FollowJointTrajectoryGoal::default()
        }
    }

    #[test]
    fn a_goal_is_checked_against_the_model_with_its_tolerances_per_joint() {
        let m = model();
        let names = ["joint3", "joint1", "joint2"];
        let g = Goal::check(&m, &goal(&names, &[("joint2", 0.01), ("joint3", -1.0)])).unwrap();
        assert_eq!(g.columns, [2, 0, 1]);
        assert_eq!(g.goal_tolerance, [None, Some(0.01), None]);
        assert_eq!(g.path_tolerance, [None, None, None]);
        assert_eq!(
            Goal::violation(&g.goal_tolerance, &[0.0; 3], &[0.5, 0.02, 0.5]),
            Some((1, 0.02, 0.01))
        );
        assert_eq!(
            Goal::violation(&g.goal_tolerance, &[0.0; 3], &[0.5, 0.005, 0.5]),
            None
        );
        let refused = [
            (goal(&names, &[("elbow", 0.1)]), FjtResult::INVALID_JOINTS),
            (goal(&names, &[("joint1", -0.5)]), FjtResult::INVALID_GOAL),
            (goal(&["joint1", "joint2"], &[]), FjtResult::INVALID_JOINTS),
            (
                FollowJointTrajectoryGoal {
                    trajectory: JointTrajectory {
                        joint_names: names.iter().map(|n| n.to_string()).collect(),
                        ..JointTrajectory::default()
                    },
                    ..FollowJointTrajectoryGoal::default()
                },
                FjtResult::INVALID_GOAL,
            ),
        ];
        for (g, code) in refused {
            let e = Goal::check(&m, &g).unwrap_err();
            assert_eq!(e.code(), code, "{e}");
        }
    }

    fn id(n: u8) -> Uuid {
        Uuid { uuid: [n; 16] }
    }

    fn at(sec: i32) -> Time {
        Time { sec, nanosec: 0 }
    }

    #[test]
    fn cancel_requests_name_goals_by_id_and_stamp_as_rcl_action_does() {
        let mut goals = Goals::default();
        goals.accept(id(1), at(10));
        goals.accept(id(2), at(20));
        goals.accept(id(3), at(30));
        let _ = goals.end(&id(1), GoalStatus::STATUS_SUCCEEDED, FjtResult::default());
        let cancel = |goals: &Goals, goal_id, stamp| {
            goals.cancel(&CancelGoalRequest {
                goal_info: GoalInfo { goal_id, stamp },
            })
        };
        // every goal that has not ended
        let (ids, r) = cancel(&goals, Uuid::default(), Time::default());
        assert_eq!((ids, r.return_code), (vec![id(2), id(3)], 0));
        // those accepted at or before 25 s
        let (ids, _) = cancel(&goals, Uuid::default(), at(25));
        assert_eq!(ids, [id(2)]);
        // by id
        let (ids, r) = cancel(&goals, id(3), Time::default());
        assert_eq!((ids, r.goals_canceling.len()), (vec![id(3)], 1));
        let (ids, r) = cancel(&goals, id(1), Time::default());
        assert!(ids.is_empty());
        assert_eq!(r.return_code, CancelGoalResponse::ERROR_GOAL_TERMINATED);
        let (_, r) = cancel(&goals, id(9), Time::default());
        assert_eq!(r.return_code, CancelGoalResponse::ERROR_UNKNOWN_GOAL_ID);
    }

    #[test]
    fn the_goals_kept_are_bounded() {
        let mut goals = Goals::default();
        for n in 0..40 {
            goals.accept(id(n), at(i32::from(n)));
            let _ = goals.end(&id(n), GoalStatus::STATUS_ABORTED, FjtResult::default());
        }
        goals.accept(id(200), at(100));
        let list = goals.status_array().status_list;
        assert_eq!(list.len(), KEPT + 1);
        assert_eq!(list[0].goal_info.goal_id, id(40 - KEPT as u8));
        assert_eq!(goals.status(&id(200)), Some(GoalStatus::STATUS_ACCEPTED));
        assert_eq!(goals.status(&id(0)), None);
    }
}
