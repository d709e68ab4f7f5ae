//! What a monitor knows about the running sets: the latest message of each kind per robot,
//! servo by servo and process by process, fed with raw payloads. Pure state, no IO: the terminal
//! monitor draws it, and tests feed it directly.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use tellegen_msgs::{
    ActuatorState, Heartbeat, JointReactions, JointState, Message, ServoStatus, Setpoint,
    TaskStatus, TorqueCommand, decode, keys, peek_kind,
};

/// A process whose last heartbeat is older than this counts as lost.
/// A process counts as lost after this long without a heartbeat.
pub const LOST_AFTER: Duration = Duration::from_secs(3);

/// One process: its liveliness token and its last heartbeat.
#[derive(Debug, Clone, Default)]
pub struct Process {
    /// Its last heartbeat.
    pub heartbeat: Option<Heartbeat>,
    /// When the last heartbeat came.
    pub received: Option<Instant>,
    /// Its liveliness token: declared (`Some(true)`), gone (`Some(false)`: the process ended or
    /// its session was lost), or not seen.
    pub token: Option<bool>,
}

/// Everything known about one robot.
#[derive(Debug, Clone, Default)]
pub struct Robot {
    /// Its last joint state.
    pub joints: Option<JointState>,
    /// Its last setpoint.
    pub setpoint: Option<Setpoint>,
    /// Its last torque command.
    pub command: Option<TorqueCommand>,
    /// Its last joint reactions.
    pub reactions: Option<JointReactions>,
    /// Each servo's last status, by id.
    pub servos: BTreeMap<u8, ServoStatus>,
    /// What the bridge's actuators do (following commands, or safe and why).
    pub actuators: Option<ActuatorState>,
    /// By `source-instance` (`bridge-0`).
    pub processes: BTreeMap<String, Process>,
    /// Its last task status.
    pub task: Option<TaskStatus>,
    /// Messages taken, and when the last one came.
    pub messages: u64,
    /// (see `messages`).
    pub last: Option<Instant>,
}

/// All robots seen, by id.
#[derive(Debug, Clone, Default)]
pub struct View {
    /// By robot id.
    pub robots: BTreeMap<String, Robot>,
    /// Payloads that did not decode (another wire version, garbage).
    pub undecodable: u64,
}

impl View {
    /// Takes one payload received at `now`.
    pub fn update(&mut self, payload: &[u8], now: Instant) {
        if self.take(payload, now).is_none() {
            self.undecodable += 1;
        }
    }

    fn take(&mut self, payload: &[u8], now: Instant) -> Option<()> {
        fn robot<'a, T: Message>(v: &'a mut View, m: &T, now: Instant) -> &'a mut Robot {
            let r = v.robots.entry(m.header().robot.clone()).or_default();
            r.messages += 1;
            r.last = Some(now);
            r
        }
        match peek_kind(payload).ok()? {
            JointState::KIND => {
                let m: JointState = decode(payload).ok()?;
                let r = robot(self, &m, now);
                r.joints = Some(m);
            }
            Setpoint::KIND => {
                let m: Setpoint = decode(payload).ok()?;
                let r = robot(self, &m, now);
                r.setpoint = Some(m);
            }
            TorqueCommand::KIND => {
                let m: TorqueCommand = decode(payload).ok()?;
                let r = robot(self, &m, now);
                r.command = Some(m);
            }
            JointReactions::KIND => {
                let m: JointReactions = decode(payload).ok()?;
                let r = robot(self, &m, now);
                r.reactions = Some(m);
            }
            ServoStatus::KIND => {
                let m: ServoStatus = decode(payload).ok()?;
                let r = robot(self, &m, now);
                r.servos.insert(m.servo_id, m);
            }
            ActuatorState::KIND => {
                let m: ActuatorState = decode(payload).ok()?;
                let r = robot(self, &m, now);
                r.actuators = Some(m);
            }
            TaskStatus::KIND => {
                let m: TaskStatus = decode(payload).ok()?;
                let r = robot(self, &m, now);
                r.task = Some(m);
            }
            Heartbeat::KIND => {
                let m: Heartbeat = decode(payload).ok()?;
                let name = format!(
                    "{}-{}",
                    keys::source_name(m.header.source),
                    m.header.instance
                );
                let r = robot(self, &m, now);
                let p = r.processes.entry(name).or_default();
                p.heartbeat = Some(m);
                p.received = Some(now);
            }
            // task requests and e-stops are commands: a monitor does not subscribe to them
            _ => return None,
        }
        Some(())
    }
}

impl View {
    /// Takes a liveliness token (`tellegen/<robot>/ctl/alive/<source>/<instance>`) that appeared
    /// or went. A process shows from its token on, before its first heartbeat.
    pub fn token(&mut self, key: &str, alive: bool) {
        let Some((robot, source, instance)) = keys::parse_alive(key) else {
            self.undecodable += 1;
            return;
        };
        let r = self.robots.entry(robot.to_owned()).or_default();
        r.processes
            .entry(format!("{source}-{instance}"))
            .or_default()
            .token = Some(alive);
    }
}

impl Process {
    /// Its token went, or its heartbeats stopped for [`LOST_AFTER`] (a process alive but stalled),
    /// or neither a token nor a heartbeat was ever seen.
    pub fn lost(&self, now: Instant) -> bool {
        let stale = self
            .received
            .is_some_and(|t| now.saturating_duration_since(t) > LOST_AFTER);
        match self.token {
            Some(false) => true,
            Some(true) => stale,
            None => stale || self.received.is_none(),
        }
    }
}
