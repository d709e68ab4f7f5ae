//! What the web dashboard sends the browser, several times a second: one [`Frame`] made from the
//! [`View`] and the robot's model. Pure (no IO), so tests build frames from synthetic messages.
//!
//! Besides what the messages carry, the model gives:
//! * the torque the model predicts for the planned motion, `T_pred = ID(q_d, q_d', q_d'')` (the
//!   computed-torque feedforward; the command adds the feedback on the tracking error);
//! * the arm's pose, measured and planned: the world origin `O0`, the joint-frame origins
//!   `C_{i-1,i}` and the tool point, world frame \[m\];
//! * the paths of the tool point since the current task began, planned and measured.

use std::collections::BTreeMap;
use std::time::Instant;

use serde::Serialize;
use tellegen_dynamics::{Data, Model, forward_kinematics, inverse_dynamics, tool_pose};
use tellegen_herkulex::{StatusDetail, StatusError};
use tellegen_msgs::TaskState;

use crate::view::{Robot, View};

/// The robot counts as disconnected after this long without a message \[s\].
pub const SILENT_AFTER_S: f64 = 1.0;

/// Points kept per path (the oldest go first).
pub const PATH_POINTS: usize = 1000;

/// A path grows by a point when the tool moved at least this far \[m\].
pub const PATH_STEP_M: f64 = 1e-3;

/// A point for drawing \[m\], rounded to 0.1 mm (short JSON: a frame goes out many times a second).
pub type Point = [f32; 3];

/// One update of the dashboard: every robot heard.
#[derive(Debug, Clone, Serialize)]
pub struct Frame {
    /// Its number, from 0.
    pub seq: u64,
    /// Seconds since the dashboard started.
    pub t: f64,
    /// Zenoh peers this dashboard's session is connected to (0: cut off from the set).
    pub peers: usize,
    /// Payloads that did not decode (another wire version, garbage).
    pub undecodable: u64,
    /// Per robot, by id.
    pub robots: Vec<RobotFrame>,
}

/// One robot's part of a frame.
#[derive(Debug, Clone, Serialize)]
pub struct RobotFrame {
    /// Its robot id.
    pub id: String,
    /// A message came within [`SILENT_AFTER_S`].
    pub live: bool,
    /// Seconds since the last message (`None`: none yet).
    pub silent_s: Option<f64>,
    /// Messages heard from it.
    pub messages: u64,
    /// Its latest task.
    pub task: Option<TaskRow>,
    /// Control mode of the last torque command.
    pub mode: Option<String>,
    /// Per joint.
    pub joints: Vec<JointRow>,
    /// `None` when the robot's joints do not match the model.
    pub pose: Option<Pose>,
    /// Per process heard.
    pub processes: Vec<ProcessRow>,
    /// Per servo heard.
    pub servos: Vec<ServoRow>,
}

/// A task's status.
#[derive(Debug, Clone, Serialize)]
pub struct TaskRow {
    /// Its id.
    pub id: u64,
    /// `Accepted`, `Running`, `Completed`, `Rejected` or `Aborted`.
    pub state: String,
    /// Running: 0..1; Completed: 1.
    pub progress: Option<f64>,
    /// Why it was rejected or aborted.
    pub reason: Option<String>,
}

/// One joint [rad or m, rad/s or m/s, N m or N]. Reactions are of joint i on body i, world
/// frame, at `C_{i-1,i}`.
#[derive(Debug, Clone, Default, Serialize)]
pub struct JointRow {
    /// Measured position.
    pub q: Option<f64>,
    /// Planned position.
    pub q_plan: Option<f64>,
    /// `q_plan - q`.
    pub error: Option<f64>,
    /// Measured velocity.
    pub qd: Option<f64>,
    /// Planned velocity.
    pub qd_plan: Option<f64>,
    /// The last torque command's.
    pub tau_cmd: Option<f64>,
    /// The model's for the planned motion, `ID(q_d, q_d', q_d'')`.
    pub tau_pred: Option<f64>,
    /// `|F|` \[N\] and `|N|` [N m] of the joint reaction.
    pub force: Option<f64>,
    /// (see `force`).
    pub moment: Option<f64>,
}

/// Points in the world frame.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Pose {
    /// `O0`, the joint origins, the tool point (measured joint state).
    pub measured: Vec<Point>,
    /// The same at the planned joint state.
    pub planned: Vec<Point>,
    /// The tool point's planned and measured paths in the current task.
    pub path_planned: Vec<Point>,
    /// (see `path_planned`).
    pub path_measured: Vec<Point>,
}

/// One process of the set.
#[derive(Debug, Clone, Serialize)]
pub struct ProcessRow {
    /// `source-instance` (`bridge-0`).
    pub name: String,
    /// Its liveliness token withdrawn, or its heartbeats stopped.
    pub lost: bool,
    /// Liveliness token declared (`None`: not seen).
    pub token: Option<bool>,
    /// [`tellegen_msgs::Heartbeat::rate_hz`].
    pub rate_hz: Option<f64>,
    /// [`tellegen_msgs::Heartbeat::overruns`].
    pub overruns: Option<u64>,
    /// [`tellegen_msgs::Heartbeat::loop_p99_us`].
    pub loop_p99_us: Option<f64>,
    /// Seconds since the last heartbeat.
    pub heartbeat_age_s: Option<f64>,
}

/// One servo, from its [`tellegen_msgs::ServoStatus`].
#[derive(Debug, Clone, Serialize)]
pub struct ServoRow {
    /// Its id.
    pub id: u8,
    /// Its torque on, as read back.
    pub torque_on: bool,
    /// Its supply \[V\].
    pub voltage_v: f64,
    /// The servo's raw temperature reading (the manual gives no conversion).
    pub temperature_raw: u8,
    /// Its status error byte.
    pub status_error: u8,
    /// Its status detail byte.
    pub status_detail: u8,
    /// Names of the flags set in `status_error` and `status_detail`.
    pub errors: Vec<String>,
    /// (see `errors`).
    pub details: Vec<String>,
    /// [`tellegen_msgs::ServoStatus::checksum_errors`].
    pub checksum_errors: u32,
    /// [`tellegen_msgs::ServoStatus::timeouts`].
    pub timeouts: u32,
}

/// Paths of one robot's current task.
#[derive(Debug, Clone, Default)]
struct Paths {
    task: u64,
    planned: Vec<Point>,
    measured: Vec<Point>,
}

/// Makes frames: holds the model's workspace and the paths between frames.
#[derive(Debug)]
pub struct Framer {
    model: Model,
    data: Data,
    start: Instant,
    seq: u64,
    paths: BTreeMap<String, Paths>,
}

fn point(v: &nalgebra::Vector3<f64>) -> Point {
    v.map(|x| ((x * 1e4).round() / 1e4) as f32).into()
}

fn push_path(path: &mut Vec<Point>, p: Point) {
    let far = path.last().is_none_or(|l| {
        let d: f64 = l
            .iter()
            .zip(&p)
            .map(|(a, b)| f64::from(a - b).powi(2))
            .sum();
        d.sqrt() >= PATH_STEP_M
    });
    if far {
        if path.len() == PATH_POINTS {
            path.remove(0);
        }
        path.push(p);
    }
}

fn task_row(s: &tellegen_msgs::TaskStatus) -> TaskRow {
    let (state, progress, reason) = match &s.state {
        TaskState::Accepted { .. } => ("Accepted", Some(0.0), None),
        TaskState::Running { progress } => ("Running", Some(*progress), None),
        TaskState::Completed => ("Completed", Some(1.0), None),
        TaskState::Rejected { reason, .. } => ("Rejected", None, Some(reason.clone())),
        TaskState::Aborted { reason } => ("Aborted", None, Some(reason.clone())),
    };
    TaskRow {
        id: s.id,
        state: state.into(),
        progress,
        reason,
    }
}

fn names<T>(flags: impl Iterator<Item = (&'static str, T)>) -> Vec<String> {
    flags.map(|(n, _)| n.to_owned()).collect()
}

fn servo_row(s: &tellegen_msgs::ServoStatus) -> ServoRow {
    ServoRow {
        id: s.servo_id,
        torque_on: s.torque_on,
        voltage_v: s.voltage_v,
        temperature_raw: s.temperature_raw,
        status_error: s.status_error,
        status_detail: s.status_detail,
        errors: names(StatusError::from_bits_retain(s.status_error).iter_names()),
        details: names(StatusDetail::from_bits_retain(s.status_detail).iter_names()),
        checksum_errors: s.checksum_errors,
        timeouts: s.timeouts,
    }
}

fn joint_rows(r: &Robot, tau_pred: Option<&[f64]>) -> Vec<JointRow> {
    let n = [
        r.joints.as_ref().map(|j| j.q.len()),
        r.setpoint.as_ref().map(|s| s.q.len()),
        r.command.as_ref().map(|c| c.tau.len()),
    ]
    .into_iter()
    .flatten()
    .max()
    .unwrap_or(0);
    (0..n)
        .map(|i| {
            let q = r.joints.as_ref().and_then(|j| j.q.get(i)).copied();
            let q_plan = r.setpoint.as_ref().and_then(|s| s.q.get(i)).copied();
            let wrench = r.reactions.as_ref().and_then(|x| x.wrenches.get(i));
            let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
            JointRow {
                q,
                q_plan,
                error: q.zip(q_plan).map(|(a, b)| b - a),
                qd: r.joints.as_ref().and_then(|j| j.qd.get(i)).copied(),
                qd_plan: r.setpoint.as_ref().and_then(|s| s.qd.get(i)).copied(),
                tau_cmd: r.command.as_ref().and_then(|c| c.tau.get(i)).copied(),
                tau_pred: tau_pred.and_then(|t| t.get(i)).copied(),
                force: wrench.map(|w| norm(&w[..3])),
                moment: wrench.map(|w| norm(&w[3..])),
            }
        })
        .collect()
}

impl Framer {
    /// A framer for robots of `model`.
    pub fn new(model: Model) -> Self {
        let data = Data::new(&model);
        Framer {
            model,
            data,
            start: Instant::now(),
            seq: 0,
            paths: BTreeMap::new(),
        }
    }

    /// `O0`, the joint origins and the tool point at `q`; `None` if `q` does not fit the model.
    fn points(&mut self, q: &[f64]) -> Option<Vec<Point>> {
        forward_kinematics(&self.model, &mut self.data, q).ok()?;
        let mut v = vec![[0.0; 3]];
        v.extend(self.data.origin.iter().map(point));
        v.push(point(&tool_pose(&self.model, &self.data).1));
        Some(v)
    }

    fn robot(&mut self, id: &str, r: &Robot, now: Instant) -> RobotFrame {
        let tau_pred = r.setpoint.as_ref().and_then(|s| {
            inverse_dynamics(&self.model, &mut self.data, &s.q, &s.qd, &s.qdd, None)
                .ok()
                .map(|t| t.as_slice().to_vec())
        });
        let measured = r.joints.as_ref().and_then(|j| self.points(&j.q));
        let planned = r.setpoint.as_ref().and_then(|s| self.points(&s.q));
        let pose = (measured.is_some() || planned.is_some()).then(|| {
            let paths = self.paths.entry(id.to_owned()).or_default();
            if let Some(task) = r.setpoint.as_ref().map(|s| s.task)
                && task != paths.task
            {
                *paths = Paths {
                    task,
                    ..Paths::default()
                };
            }
            if let Some(p) = planned.as_ref().and_then(|p| p.last()) {
                push_path(&mut paths.planned, *p);
            }
            if let Some(p) = measured.as_ref().and_then(|p| p.last()) {
                push_path(&mut paths.measured, *p);
            }
            Pose {
                measured: measured.unwrap_or_default(),
                planned: planned.unwrap_or_default(),
                path_planned: paths.planned.clone(),
                path_measured: paths.measured.clone(),
            }
        });
        let silent_s = r
            .last
            .map(|t| now.saturating_duration_since(t).as_secs_f64());
        RobotFrame {
            id: id.to_owned(),
            live: silent_s.is_some_and(|s| s < SILENT_AFTER_S),
            silent_s,
            messages: r.messages,
            task: r.task.as_ref().map(task_row),
            mode: r.command.as_ref().map(|c| format!("{:?}", c.mode)),
            joints: joint_rows(r, tau_pred.as_deref()),
            pose,
            processes: r
                .processes
                .iter()
                .map(|(name, p)| ProcessRow {
                    name: name.clone(),
                    lost: p.lost(now),
                    token: p.token,
                    rate_hz: p.heartbeat.as_ref().map(|h| h.rate_hz),
                    overruns: p.heartbeat.as_ref().map(|h| h.overruns),
                    loop_p99_us: p.heartbeat.as_ref().map(|h| h.loop_p99_us),
                    heartbeat_age_s: p
                        .received
                        .map(|t| now.saturating_duration_since(t).as_secs_f64()),
                })
                .collect(),
            servos: r.servos.values().map(servo_row).collect(),
        }
    }

    /// The frame of `view` at `now`, with `peers` Zenoh peers connected.
    pub fn frame(&mut self, view: &View, now: Instant, peers: usize) -> Frame {
        self.seq += 1;
        let robots = view
            .robots
            .iter()
            .map(|(id, r)| self.robot(id, r, now))
            .collect();
        Frame {
            seq: self.seq,
            t: now.saturating_duration_since(self.start).as_secs_f64(),
            peers,
            undecodable: view.undecodable,
            robots,
        }
    }
}
