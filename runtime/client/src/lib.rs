#![doc = include_str!("../README.md")]
#![warn(unreachable_pub, missing_docs)]

use std::future::Future;
use std::time::Duration;

use tellegen_msgs::{
    ActuatorState, EStop, JointState, Source, Task, TaskRequest, TaskState, TaskStatus, keys,
};
use tellegen_transport::{Node, RobotId, Subscriber, TransportConfig};

/// What went wrong, each with what the set said.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The transport failed (the session, a request with no reply).
    #[error(transparent)]
    Transport(#[from] tellegen_transport::Error),
    /// The planner refused the task (its reason names the minimum feasible time where there is
    /// one).
    #[error("task rejected: {reason}")]
    Rejected {
        /// The task's id.
        id: u64,
        /// The planner's reason.
        reason: String,
    },
    /// The task started and did not complete.
    #[error("task aborted: {reason}")]
    Aborted {
        /// The task's id.
        id: u64,
        /// Why it stopped (the planner's, the bridge's or the stop's words).
        reason: String,
    },
    /// A Unix-socket endpoint that cannot be connected to ([`reach`]).
    #[error("cannot reach the set at {endpoint}")]
    Unreachable {
        /// The endpoint (`unixsock-stream/<path>`).
        endpoint: String,
        /// Why the socket could not be connected to.
        #[source]
        source: std::io::Error,
    },
    /// No bridge reported the stop (or its release) in time.
    #[error(
        "the e-stop was sent but not {what}: no bridge of `{robot}` reported it within \
         {within:?} (last actuator state: {last}). The set's access control may refuse this \
         identity, or the bridge is not running"
    )]
    NotConfirmed {
        /// What was not confirmed: `engaged` or `released`.
        what: &'static str,
        /// The robot the stop was for.
        robot: RobotId,
        /// How long the client waited.
        within: Duration,
        /// The last actuator state heard, or that none was.
        last: String,
    },
}

/// The client's results.
pub type Result<T> = std::result::Result<T, Error>;

/// How long the planner has to be live after connecting.
pub const PLANNER_WAIT: Duration = Duration::from_secs(10);
/// How long the planner has to answer a task request.
pub const TASK_ANSWER: Duration = Duration::from_secs(5);
/// How long the bridge has to report an e-stop (or its release) in its actuator state.
pub const ESTOP_CONFIRM: Duration = Duration::from_secs(3);
/// How often the e-stop is sent again until the bridge reports it: an e-stop is a state, so a
/// repeat is harmless, and a message put just before a session closes can be lost (Zenoh's QUIC
/// link drops what it has not sent when it closes).
pub const ESTOP_REPEAT: Duration = Duration::from_millis(100);

/// Try a Unix-socket endpoint at once: it says why it cannot be reached (another user's set, a
/// set that is gone), where Zenoh would retry in silence. Other endpoints pass untried.
pub fn reach(endpoint: &str) -> Result<()> {
    if let Some(path) = endpoint.strip_prefix("unixsock-stream/") {
        let path = path.split('#').next().unwrap_or(path);
        std::os::unix::net::UnixStream::connect(path).map_err(|source| Error::Unreachable {
            endpoint: endpoint.to_owned(),
            source,
        })?;
    }
    Ok(())
}

/// A task the planner took ([`Client::send`]).
#[derive(Debug)]
pub struct Sent {
    id: u64,
    answer: TaskState,
    statuses: Subscriber<TaskStatus>,
}

impl Sent {
    /// The planner's answer to the request (`Accepted`, with the task's time).
    pub fn answer(&self) -> &TaskState {
        &self.answer
    }

    /// The task's end: `Completed`, or an error if `Aborted`; the last state seen if `until`
    /// comes first.
    pub async fn outcome(self, until: impl Future<Output = ()>) -> Result<TaskState> {
        let id = self.id;
        let mut last = self.answer;
        if matches!(last, TaskState::Accepted { .. }) {
            tokio::pin!(until);
            loop {
                tokio::select! {
                    _ = &mut until => break,
                    st = self.statuses.recv() => {
                        let st = st?;
                        if st.id == id && !matches!(st.state, TaskState::Running { .. }) {
                            last = st.state;
                            break;
                        }
                    }
                }
            }
        }
        match last {
            TaskState::Aborted { reason } => Err(Error::Aborted { id, reason }),
            other => Ok(other),
        }
    }
}

/// A connection to the set of one robot.
#[derive(Debug)]
pub struct Client {
    node: Node,
    robot: RobotId,
}

impl Client {
    /// Join the set through `transport` (Zenoh only: a client never uses the set's shared
    /// memory) as a command-line client.
    pub async fn connect(transport: &TransportConfig, robot: RobotId) -> Result<Client> {
        let node = Node::open(transport, robot.clone(), Source::Cli, 0).await?;
        Ok(Client { node, robot })
    }

    /// The robot this client talks to.
    pub fn robot(&self) -> &RobotId {
        &self.robot
    }

    /// The node, for what else a command reads (servo status, joint states).
    pub fn node(&self) -> &Node {
        &self.node
    }

    /// The set's joint states from now on.
    pub async fn joint_states(&self) -> Result<Subscriber<JointState>> {
        Ok(self
            .node
            .subscriber(&keys::joint_state(&self.robot))
            .await?)
    }

    /// Send `task` as task `id`: the planner's answer ([`Sent::answer`]: `Accepted`, or an error
    /// if `Rejected`), and what awaits its end ([`Sent::outcome`]).
    pub async fn send(&self, id: u64, task: Task) -> Result<Sent> {
        // subscribed before the request goes out, so that no status of the task is missed
        let statuses = self
            .node
            .subscriber::<TaskStatus>(&keys::task_status(&self.robot))
            .await?;
        self.node
            .watchdog()
            .await?
            .wait_alive("planner/0", PLANNER_WAIT)
            .await?;
        let req = TaskRequest {
            header: self.node.header(0),
            id,
            task,
        };
        let reply: TaskStatus = self
            .node
            .request(&keys::task(&self.robot), &req, TASK_ANSWER)
            .await?;
        match reply.state {
            TaskState::Rejected { reason, .. } => Err(Error::Rejected { id, reason }),
            answer => Ok(Sent {
                id,
                answer,
                statuses,
            }),
        }
    }

    /// Engage the protective stop for `reason` (or release it): sent until the bridge's actuator
    /// state reports it so, within [`ESTOP_CONFIRM`]; that state. A stop that was refused (the
    /// access control), lost, or not kept by the bridge is an error, never a silent success.
    pub async fn estop(&self, engaged: bool, reason: &str) -> Result<ActuatorState> {
        let states = self
            .node
            .subscriber::<ActuatorState>(&keys::actuator_state(&self.robot))
            .await?;
        let publisher = self.node.publisher(&keys::estop(&self.robot)).await?;
        publisher.wait_subscribed(Duration::from_secs(10)).await?;
        let wanted = engaged.then(|| reason.to_owned());
        let deadline = tokio::time::Instant::now() + ESTOP_CONFIRM;
        let mut last = None;
        loop {
            publisher
                .put(&EStop {
                    header: self.node.header(publisher.next_seq()),
                    engaged,
                    reason: reason.to_owned(),
                })
                .await?;
            let next = (tokio::time::Instant::now() + ESTOP_REPEAT).min(deadline);
            while let Ok(state) = tokio::time::timeout_at(next, states.recv()).await {
                let state = state?;
                if state.estop == wanted {
                    return Ok(state);
                }
                last = Some(state);
            }
            if tokio::time::Instant::now() >= deadline {
                return Err(Error::NotConfirmed {
                    what: if engaged { "engaged" } else { "released" },
                    robot: self.robot.clone(),
                    within: ESTOP_CONFIRM,
                    last: last.map_or("none received".to_owned(), |s| format!("{s:?}")),
                });
            }
        }
    }

    /// Leave the set.
    pub async fn close(self) -> Result<()> {
        Ok(self.node.close().await?)
    }
}
