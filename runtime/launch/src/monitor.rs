//! What the launcher records of the set's task as it runs ([`Monitor`] into
//! [`crate::outcome::Tracking`]): the tracking error against the planner's setpoints, the peak
//! torque commands, where the joints ended, and the servos' errors, from the set's own messages.

use tellegen_msgs::{JointState, ServoStatus, Setpoint, TorqueCommand, keys};
use tellegen_transport::{Node, Subscriber};

use crate::Result;
use crate::outcome::Tracking;

/// The launcher's record of one task's motion, from the set's own messages.
pub(crate) struct Monitor {
    /// The task whose motion is recorded.
    pub(crate) task: u64,
    setpoints: Subscriber<Setpoint>,
    states: Subscriber<JointState>,
    torques: Subscriber<TorqueCommand>,
    /// Status reports of the bus's servos (polled with each joint state).
    statuses: Vec<Subscriber<ServoStatus>>,
    /// The newest setpoint of the task.
    setpoint: Option<Setpoint>,
    pub(crate) tracking: Tracking,
}

impl Monitor {
    pub(crate) async fn open(node: &Node, task: u64, servo_ids: &[u8]) -> Result<Monitor> {
        let robot = node.robot();
        let mut statuses = Vec::new();
        for id in servo_ids {
            statuses.push(node.subscriber(&keys::servo_status(robot, *id)).await?);
        }
        Ok(Monitor {
            task,
            setpoints: node.subscriber(&keys::setpoint(robot)).await?,
            states: node.subscriber(&keys::joint_state(robot)).await?,
            torques: node.subscriber(&keys::torque_command(robot)).await?,
            statuses,
            setpoint: None,
            tracking: Tracking::default(),
        })
    }

    /// Take the next message of the motion into the record (never returns without a monitor).
    pub(crate) async fn next(monitor: &mut Option<Monitor>) -> Result<()> {
        let Some(m) = monitor else {
            return std::future::pending().await;
        };
        tokio::select! {
            sp = m.setpoints.recv() => {
                let sp = sp?;
                if sp.task == m.task {
                    m.setpoint = Some(sp);
                }
            }
            js = m.states.recv() => {
                let js = js?;
                if let Some(sp) = m.setpoint.as_ref().filter(|sp| sp.q.len() == js.q.len()) {
                    let e = sp.q.iter().zip(&js.q).map(|(d, q)| (d - q).abs()).fold(0.0, f64::max);
                    m.tracking.max_error = m.tracking.max_error.max(e);
                    m.tracking.samples += 1;
                    m.tracking.final_q = js.q;
                }
                for sub in &m.statuses {
                    while let Some(st) = sub.try_recv() {
                        let errors = &mut m.tracking.servo_errors;
                        if st.status_error != 0 && !errors.iter().any(|(id, _)| *id == st.servo_id) {
                            errors.push((st.servo_id, st.status_error));
                        }
                        let counters = (st.servo_id, st.checksum_errors, st.timeouts);
                        let bus = &mut m.tracking.bus_errors;
                        match bus.iter_mut().find(|(id, ..)| *id == st.servo_id) {
                            Some(c) => *c = counters,
                            None => bus.push(counters),
                        }
                    }
                }
            }
            tc = m.torques.recv() => {
                let tc = tc?;
                if let Some(sp) = &m.setpoint {
                    let n = tc.tau.len();
                    let tr = &mut m.tracking;
                    tr.peak_torque.resize(n, 0.0);
                    tr.peak_time.resize(n, 0.0);
                    for ((p, at), t) in tr.peak_torque.iter_mut().zip(&mut tr.peak_time).zip(&tc.tau) {
                        if t.abs() > *p {
                            *p = t.abs();
                            *at = sp.t_ns as f64 * 1e-9;
                        }
                    }
                }
            }
        }
        Ok(())
    }
}
