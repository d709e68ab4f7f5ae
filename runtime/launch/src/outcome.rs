//! How a run of the set ended ([`Outcome`], what the launcher saw) and whether it succeeded
//! ([`Verdict`]: each criterion of `up --once`, passed or failed, with its figure).
//!
//! A run succeeds only when every criterion holds: the task completed, the arm tracked its
//! setpoints within `[task] tolerance.tracking_rad`, the gripper ended within
//! `tolerance.goal_mm` of the goal, no process of the set died (a restart recovers the set, but
//! the run it interrupted did not go as planned), and no servo reported a status error.

use std::fmt;

use tellegen_herkulex::StatusError;
use tellegen_msgs::TaskState;
use tellegen_planner::ik::Planar3R;

use crate::config::SetConfig;
use crate::launcher::Role;

/// How the set ended.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// The final state of the set's task, if it had one and it ended.
    pub task: Option<TaskState>,
    /// Restarts per role, in [`Role::ALL`] order.
    pub restarts: [u32; 3],
    /// Every exit of a process of the set that was not asked for (a crash, a kill, an error),
    /// and every exit on the way down that was not clean: the role and its exit status.
    pub deaths: Vec<(Role, String)>,
    /// What the launcher saw of the task's motion (it monitors the set over Zenoh).
    pub tracking: Tracking,
}

/// The task's motion as a monitor sees it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Tracking {
    /// Largest `|q_d - q|` over the joints and the joint states received while the task had
    /// setpoints, against the newest setpoint [rad or m] (includes up to one setpoint period of
    /// lag).
    pub max_error: f64,
    /// Largest `|T_i|` of the torque commands during the task, per joint [N m or N].
    pub peak_torque: Vec<f64>,
    /// Task time of each peak (the newest setpoint's) \[s\].
    pub peak_time: Vec<f64>,
    /// Joint states compared.
    pub samples: u64,
    /// The last joint state received during the task [rad or m].
    pub final_q: Vec<f64>,
    /// Servos that reported a status error during the task: `(id, status error byte)`, first
    /// report of each.
    pub servo_errors: Vec<(u8, u8)>,
    /// The bus's error counters by servo, from its latest status: `(id, checksum errors,
    /// timeouts)`.
    pub bus_errors: Vec<(u8, u32, u32)>,
}

impl Outcome {
    /// Where the gripper ended and how far from the set's goal: `((x, y) \[mm\], distance \[mm\])`.
    /// `None` without a task, a joint state, or a planar 3R arm.
    pub fn gripper(&self, set: &SetConfig) -> Option<([f64; 2], f64)> {
        let goal = set.task.as_ref()?.to;
        let arm = Planar3R::from_model(&set.model).ok()?;
        let [q1, q2, q3] = self.tracking.final_q.as_slice() else {
            return None;
        };
        let p = arm.forward([*q1, *q2, *q3]);
        let at = [p[0] * 1e3, p[1] * 1e3];
        Some((at, (at[0] - goal[0]).hypot(at[1] - goal[1])))
    }

    /// What `up` prints of the run: restarts, the tracking error, the peak torques beside the
    /// paper's, where the joints and the gripper ended, and the servos' errors.
    pub fn report<'a>(&'a self, set: &'a SetConfig) -> Report<'a> {
        Report { outcome: self, set }
    }

    /// Each criterion of a successful run, judged against the set's tolerances.
    pub fn verdict(&self, set: &SetConfig) -> Verdict {
        let mut criteria = Vec::new();
        let mut judge = |name: &'static str, passed: bool, detail: String| {
            criteria.push(Criterion {
                name,
                passed,
                detail,
            });
        };
        judge(
            "task",
            self.task == Some(TaskState::Completed),
            match &self.task {
                Some(s) => format!("{s:?}"),
                None => "did not end".into(),
            },
        );
        if let Some(task) = &set.task {
            let tol = task.tolerance;
            let t = &self.tracking;
            judge(
                "tracking",
                t.samples > 0 && t.max_error <= tol.tracking_rad,
                if t.samples == 0 {
                    "no joint state was compared with a setpoint".into()
                } else {
                    format!(
                        "max error {:.5} rad over {} joint states (tolerance {} rad)",
                        t.max_error, t.samples, tol.tracking_rad
                    )
                },
            );
            match self.gripper(set) {
                Some((_, miss)) => judge(
                    "goal",
                    miss <= tol.goal_mm,
                    format!(
                        "gripper {miss:.2} mm from the goal (tolerance {} mm)",
                        tol.goal_mm
                    ),
                ),
                None if Planar3R::from_model(&set.model).is_ok() => {
                    judge("goal", false, "no joint state at the end".into());
                }
                None => {}
            }
        }
        let died: Vec<String> = self
            .deaths
            .iter()
            .map(|(r, status)| format!("{} died ({status})", r.name()))
            .collect();
        judge(
            "processes",
            died.is_empty(),
            if died.is_empty() {
                "none died".into()
            } else {
                died.join(", ")
            },
        );
        // a defective packet is the bus's (counted in its errors, judged by the tracking), any
        // other status error the servo's
        let errors: Vec<String> = self
            .tracking
            .servo_errors
            .iter()
            .map(|(id, e)| {
                (
                    id,
                    StatusError::from_bits_truncate(*e) - StatusError::INVALID_PACKET,
                )
            })
            .filter(|(_, e)| !e.is_empty())
            .map(|(id, e)| format!("servo {id}: {e}"))
            .collect();
        judge(
            "servos",
            errors.is_empty(),
            if errors.is_empty() {
                "no status error (a defective packet is the bus's)".into()
            } else {
                errors.join(", ")
            },
        );
        Verdict { criteria }
    }
}

/// The run as `up` reports it ([`Outcome::report`]), one `up: ` line per fact.
#[derive(Debug, Clone, Copy)]
pub struct Report<'a> {
    outcome: &'a Outcome,
    set: &'a SetConfig,
}

impl fmt::Display for Report<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (outcome, set) = (self.outcome, self.set);
        let r = &outcome.restarts;
        writeln!(
            f,
            "up: task {:?}, restarts bridge {} torque {} planner {}",
            outcome.task, r[0], r[1], r[2]
        )?;
        let t = &outcome.tracking;
        if t.samples == 0 {
            return Ok(());
        }
        let peaks: Vec<String> = t.peak_torque.iter().map(|p| format!("{p:.4}")).collect();
        writeln!(
            f,
            "up: tracking error max {:.5} rad over {} joint states; peak |T| per joint [{}] N m",
            t.max_error,
            t.samples,
            peaks.join(", ")
        )?;
        let peaks: Vec<(f64, f64)> = t
            .peak_torque
            .iter()
            .copied()
            .zip(t.peak_time.iter().copied())
            .collect();
        if peaks.len() == 3 {
            tellegen_planner::case_study::torque_table(f, "ours (this run)", &peaks)?;
        }
        let q: Vec<String> = t.final_q.iter().map(|q| format!("{q:.4}")).collect();
        writeln!(f, "up: joints end at [{}]", q.join(", "))?;
        if let (Some((at, miss)), Some(task)) = (outcome.gripper(set), &set.task) {
            writeln!(
                f,
                "up: gripper ends at ({:.2}, {:.2}) mm, {miss:.2} mm from the goal ({:.1}, {:.1}) mm",
                at[0], at[1], task.to[0], task.to[1]
            )?;
        }
        if set.servo_ids().is_empty() {
            return Ok(());
        }
        for (id, checksum, timeouts) in &t.bus_errors {
            writeln!(
                f,
                "up: servo {id} bus errors: {checksum} checksum, {timeouts} timeouts"
            )?;
        }
        if t.servo_errors.is_empty() {
            writeln!(f, "up: servo status errors: none")?;
        }
        for (id, e) in &t.servo_errors {
            writeln!(
                f,
                "up: servo {id} reported status error {:?}",
                StatusError::from_bits_truncate(*e)
            )?;
        }
        Ok(())
    }
}

/// One criterion of a successful run.
#[derive(Debug, Clone, PartialEq)]
pub struct Criterion {
    /// `task`, `tracking`, `goal`, `processes` or `servos`.
    pub name: &'static str,
    /// Whether the run met it.
    pub passed: bool,
    /// The figure it was judged on.
    pub detail: String,
}

/// Whether a run succeeded, criterion by criterion.
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    /// Every criterion, in the report's order.
    pub criteria: Vec<Criterion>,
}

impl Verdict {
    /// Every criterion held.
    pub fn passed(&self) -> bool {
        self.criteria.iter().all(|c| c.passed)
    }

    /// The criteria that failed.
    pub fn failed(&self) -> impl Iterator<Item = &Criterion> {
        self.criteria.iter().filter(|c| !c.passed)
    }
}

/// One line per criterion: `up: ok     task: Completed`, `up: FAILED goal: ...`.
impl fmt::Display for Verdict {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for c in &self.criteria {
            let mark = if c.passed { "ok    " } else { "FAILED" };
            writeln!(f, "up: {mark} {}: {}", c.name, c.detail)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run of the embedded set that ended at `q` after tracking within `max_error`.
    fn run(task: Option<TaskState>, max_error: f64, q: Vec<f64>) -> Outcome {
        Outcome {
            task,
            restarts: [0; 3],
            deaths: Vec::new(),
            tracking: Tracking {
                max_error,
                samples: 1000,
                final_q: q,
                ..Tracking::default()
            },
        }
    }

    /// The joints with the gripper at `to` \[mm\].
    fn at(set: &SetConfig, to: [f64; 2]) -> Vec<f64> {
        let arm = Planar3R::from_model(&set.model).unwrap();
        let limits = tellegen_planner::profile::JointLimits::of_model(&set.model).unwrap();
        let r = tellegen_planner::ik::resolve_goal(
            &arm,
            [set.q0[0], set.q0[1], set.q0[2]],
            [to[0] * 1e-3, to[1] * 1e-3],
            &[limits[0], limits[1], limits[2]],
        )
        .unwrap();
        r.goal.to_vec()
    }

    fn failed(v: &Verdict) -> Vec<&'static str> {
        v.failed().map(|c| c.name).collect()
    }

    #[test]
    fn a_run_passes_only_when_every_criterion_holds() {
        let set = SetConfig::sim().unwrap();
        let goal = set.task.as_ref().unwrap().to;
        let good = run(Some(TaskState::Completed), 0.004, at(&set, goal));
        let v = good.verdict(&set);
        assert!(v.passed(), "{v}");
        assert_eq!(v.criteria.len(), 5);
        assert!(
            v.to_string().contains("up: ok     goal: gripper 0.00 mm"),
            "{v}"
        );

        let aborted = Outcome {
            task: Some(TaskState::Aborted {
                reason: "joint states stopped arriving".into(),
            }),
            ..good.clone()
        };
        assert_eq!(failed(&aborted.verdict(&set)), ["task"]);
        assert_eq!(
            failed(&run(None, 0.004, at(&set, goal)).verdict(&set)),
            ["task"]
        );

        let lagging = run(Some(TaskState::Completed), 0.3, at(&set, goal));
        assert_eq!(failed(&lagging.verdict(&set)), ["tracking"]);
        let unseen = Outcome {
            tracking: Tracking {
                samples: 0,
                ..good.tracking.clone()
            },
            ..good.clone()
        };
        assert_eq!(failed(&unseen.verdict(&set)), ["tracking"]);

        let short = run(
            Some(TaskState::Completed),
            0.004,
            at(&set, [goal[0] - 6.0, goal[1]]),
        );
        let v = short.verdict(&set);
        assert_eq!(failed(&v), ["goal"]);
        assert!(
            v.to_string()
                .contains("up: FAILED goal: gripper 6.00 mm from the goal (tolerance 5 mm)"),
            "{v}"
        );
        let nan = run(Some(TaskState::Completed), 0.004, vec![f64::NAN, 0.0, 0.0]);
        assert_eq!(failed(&nan.verdict(&set)), ["goal"]);
        let none = run(Some(TaskState::Completed), 0.004, Vec::new());
        assert_eq!(failed(&none.verdict(&set)), ["goal"]);

        let died = Outcome {
            deaths: vec![
                (Role::Bridge, "signal: 9 (SIGKILL)".into()),
                (Role::Planner, "exit status: 1".into()),
            ],
            ..good.clone()
        };
        let v = died.verdict(&set);
        assert_eq!(failed(&v), ["processes"]);
        assert!(
            v.to_string().contains(
                "FAILED processes: bridge died (signal: 9 (SIGKILL)), planner died (exit status: 1)"
            ),
            "{v}"
        );

        // a defective packet is the bus's: not a servo error
        let mut erred = good.clone();
        erred.tracking.servo_errors = vec![(1, StatusError::INVALID_PACKET.bits())];
        assert!(erred.verdict(&set).passed());
        erred
            .tracking
            .servo_errors
            .push((2, StatusError::OVERLOAD.bits()));
        let v = erred.verdict(&set);
        assert_eq!(failed(&v), ["servos"]);
        assert!(
            v.to_string().contains("FAILED servos: servo 2: OVERLOAD"),
            "{v}"
        );
    }

    #[test]
    fn the_tolerances_come_from_the_set_file() {
        let text = crate::config::SIM_TOML.replace(
            "tolerance = { tracking_rad = 0.1, goal_mm = 5.0 }",
            "tolerance = { tracking_rad = 0.5, goal_mm = 8.0 }",
        );
        assert_ne!(text, crate::config::SIM_TOML);
        let set = SetConfig::parse(&text, "test", None).unwrap();
        let goal = set.task.as_ref().unwrap().to;
        let o = run(
            Some(TaskState::Completed),
            0.3,
            at(&set, [goal[0] - 6.0, goal[1]]),
        );
        assert!(o.verdict(&set).passed(), "{}", o.verdict(&set));
    }
}
