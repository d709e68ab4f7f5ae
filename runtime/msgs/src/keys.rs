//! Key expressions: one function per key, returning a [`Key`] typed with its payload.
//!
//! `tellegen/<robot>/<plane>/...` with the planes of [`Plane`]. Control traffic (`cmd`, `ctl/estop`)
//! lives in planes of its own, so a monitoring wildcard ([`Plane::wildcard`] of a monitoring
//! plane) never matches it. iceoryx2 service names are derived from the same strings
//! ([`Key::service_name`]).

use std::fmt;
use std::marker::PhantomData;

use crate::types::{
    ActuatorState, EStop, Heartbeat, JointReactions, JointState, LeaseRequest, ServoStatus,
    Setpoint, Source, TaskRequest, TaskStatus, TorqueCommand,
};

/// The root of every key.
pub const ROOT: &str = "tellegen";

/// A validated robot id: 1 to 32 characters of `a-z`, `0-9`, `_`, `-`, starting with a letter or
/// digit (safe in key expressions, file names and iceoryx2 service names).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct RobotId(String);

/// An unacceptable robot id.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("robot id `{id}`: {reason}")]
pub struct RobotIdError {
    /// The id as given.
    pub id: String,
    /// What is wrong with it.
    pub reason: &'static str,
}

impl RobotId {
    /// `id` as a robot id: 1-32 of `a-z 0-9 _ -`, starting with a letter or digit.
    pub fn new(id: &str) -> Result<Self, RobotIdError> {
        let err = |reason| {
            Err(RobotIdError {
                id: id.to_owned(),
                reason,
            })
        };
        if id.is_empty() || id.len() > 32 {
            return err("must have 1 to 32 characters");
        }
        if !id
            .bytes()
            .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_' || b == b'-')
        {
            return err("only a-z, 0-9, `_` and `-` are allowed");
        }
        if !id.as_bytes()[0].is_ascii_alphanumeric() {
            return err("must start with a letter or digit");
        }
        Ok(RobotId(id.to_owned()))
    }

    /// The id.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl fmt::Display for RobotId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// The planes of the key space.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Plane {
    /// Measured state (joint state). Monitoring.
    State,
    /// Planner output. Monitoring (and the torque process).
    Setpoint,
    /// Actuation commands. Control only.
    Cmd,
    /// Joint reactions. Monitoring.
    Reactions,
    /// Servo health. Monitoring.
    Servo,
    /// Task requests (queryable) and status.
    Task,
    /// Lifecycle: heartbeats (monitoring) and the e-stop (control).
    Ctl,
}

impl Plane {
    /// Every plane.
    pub const ALL: [Plane; 7] = [
        Plane::State,
        Plane::Setpoint,
        Plane::Cmd,
        Plane::Reactions,
        Plane::Servo,
        Plane::Task,
        Plane::Ctl,
    ];

    /// Its segment in the key expressions (`state`, `cmd`, ...).
    pub fn as_str(&self) -> &'static str {
        match self {
            Plane::State => "state",
            Plane::Setpoint => "setpoint",
            Plane::Cmd => "cmd",
            Plane::Reactions => "reactions",
            Plane::Servo => "servo",
            Plane::Task => "task",
            Plane::Ctl => "ctl",
        }
    }

    /// Everything in this plane, for one robot or (`None`) all of them.
    pub fn wildcard(&self, robot: Option<&RobotId>) -> String {
        let r = robot.map_or("*", RobotId::as_str);
        match self {
            // the setpoint and reactions planes are single keys
            Plane::Setpoint | Plane::Reactions => format!("{ROOT}/{r}/{}", self.as_str()),
            _ => format!("{ROOT}/{r}/{}/**", self.as_str()),
        }
    }
}

/// The key expressions a read-only monitor subscribes to: every plane but `cmd`, and of `ctl`
/// only the heartbeats.
pub fn monitor_wildcards(robot: Option<&RobotId>) -> Vec<String> {
    let mut v: Vec<String> = [
        Plane::State,
        Plane::Setpoint,
        Plane::Reactions,
        Plane::Servo,
        Plane::Task,
    ]
    .iter()
    .map(|p| p.wildcard(robot))
    .collect();
    v.push(heartbeat_wildcard(robot));
    v
}

/// Every process's heartbeat ([`heartbeat`]) of one robot or (`None`) of all of them.
pub fn heartbeat_wildcard(robot: Option<&RobotId>) -> String {
    let r = robot.map_or("*", RobotId::as_str);
    format!("{ROOT}/{r}/{}/heartbeat/*", Plane::Ctl.as_str())
}

/// A key expression carrying payloads of type `T`.
pub struct Key<T> {
    expr: String,
    plane: Plane,
    _payload: PhantomData<fn() -> T>,
}

impl<T> Key<T> {
    fn new(robot: &RobotId, plane: Plane, rest: &str) -> Self {
        let expr = if rest.is_empty() {
            format!("{ROOT}/{robot}/{}", plane.as_str())
        } else {
            format!("{ROOT}/{robot}/{}/{rest}", plane.as_str())
        };
        Key {
            expr,
            plane,
            _payload: PhantomData,
        }
    }

    /// The Zenoh key expression.
    pub fn as_str(&self) -> &str {
        &self.expr
    }

    /// The plane the key is on.
    pub fn plane(&self) -> Plane {
        self.plane
    }

    /// A control-loop topic (joint state, setpoint, torque command): carried over iceoryx2 shared
    /// memory between co-located processes, besides Zenoh.
    pub fn control_loop(&self) -> bool {
        matches!(self.plane, Plane::State | Plane::Setpoint | Plane::Cmd)
    }

    /// The iceoryx2 service name of the same topic.
    pub fn service_name(&self) -> String {
        self.expr.clone()
    }
}

impl<T> Clone for Key<T> {
    fn clone(&self) -> Self {
        Key {
            expr: self.expr.clone(),
            plane: self.plane,
            _payload: PhantomData,
        }
    }
}

impl<T> fmt::Debug for Key<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Key({} : {})", self.expr, std::any::type_name::<T>())
    }
}

impl<T> fmt::Display for Key<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.expr)
    }
}

/// `tellegen/<robot>/state/joints`
pub fn joint_state(r: &RobotId) -> Key<JointState> {
    Key::new(r, Plane::State, "joints")
}

/// `tellegen/<robot>/state/actuators`
pub fn actuator_state(r: &RobotId) -> Key<ActuatorState> {
    Key::new(r, Plane::State, "actuators")
}

/// `tellegen/<robot>/setpoint`
pub fn setpoint(r: &RobotId) -> Key<Setpoint> {
    Key::new(r, Plane::Setpoint, "")
}

/// `tellegen/<robot>/cmd/torque`
pub fn torque_command(r: &RobotId) -> Key<TorqueCommand> {
    Key::new(r, Plane::Cmd, "torque")
}

/// `tellegen/<robot>/reactions`
pub fn reactions(r: &RobotId) -> Key<JointReactions> {
    Key::new(r, Plane::Reactions, "")
}

/// `tellegen/<robot>/servo/<id>/status`
pub fn servo_status(r: &RobotId, servo_id: u8) -> Key<ServoStatus> {
    Key::new(r, Plane::Servo, &format!("{servo_id}/status"))
}

/// `tellegen/<robot>/task`: the planner's queryable (request [`TaskRequest`], reply [`TaskStatus`]).
pub fn task(r: &RobotId) -> Key<TaskRequest> {
    Key::new(r, Plane::Task, "")
}

/// `tellegen/<robot>/task/status`
pub fn task_status(r: &RobotId) -> Key<TaskStatus> {
    Key::new(r, Plane::Task, "status")
}

/// `tellegen/<robot>/ctl/heartbeat/<source>`
pub fn heartbeat(r: &RobotId, source: Source) -> Key<Heartbeat> {
    Key::new(r, Plane::Ctl, &format!("heartbeat/{}", source_name(source)))
}

/// `tellegen/<robot>/ctl/estop`
pub fn estop(r: &RobotId) -> Key<EStop> {
    Key::new(r, Plane::Ctl, "estop")
}

/// `tellegen/<robot>/ctl/lease/torque`: the bridge's queryable granting the lease that torque
/// commands carry (answered with a [`crate::LeaseReply`]).
pub fn torque_lease(r: &RobotId) -> Key<LeaseRequest> {
    Key::new(r, Plane::Ctl, "lease/torque")
}

/// `tellegen/<robot>/ctl/lease/setpoint`: the queryable granting the lease that setpoints carry
/// (one planner per robot), served by the setpoints' consumer: the torque process, or the bridge
/// in position mode (answered with a [`crate::LeaseReply`]).
pub fn setpoint_lease(r: &RobotId) -> Key<LeaseRequest> {
    Key::new(r, Plane::Ctl, "lease/setpoint")
}

/// `tellegen/<robot>/ctl/recover`: the bridge's queryable recovering without a restart
/// (answered with a [`crate::RecoverReply`]).
pub fn recover(r: &RobotId) -> Key<crate::RecoverRequest> {
    Key::new(r, Plane::Ctl, "recover")
}

/// `tellegen/<robot>/ctl/alive/<source>/<instance>`: the liveliness token each process declares
/// while its session is open (a Zenoh liveliness key, no payload).
pub fn alive(r: &RobotId, s: Source, instance: u16) -> String {
    format!(
        "{ROOT}/{r}/{}/alive/{}/{instance}",
        Plane::Ctl.as_str(),
        source_name(s)
    )
}

/// Every liveliness token of one robot or (`None`) of all of them.
pub fn alive_wildcard(robot: Option<&RobotId>) -> String {
    let r = robot.map_or("*", RobotId::as_str);
    format!("{ROOT}/{r}/{}/alive/**", Plane::Ctl.as_str())
}

/// A liveliness key taken apart: `(robot, source name, instance)`.
pub fn parse_alive(key: &str) -> Option<(&str, &str, u16)> {
    let rest = key.strip_prefix(ROOT)?.strip_prefix('/')?;
    let (robot, rest) = rest.split_once('/')?;
    let rest = rest
        .strip_prefix(Plane::Ctl.as_str())?
        .strip_prefix("/alive/")?;
    let (source, instance) = rest.split_once('/')?;
    Some((robot, source, instance.parse().ok()?))
}

/// Lower-case name of a source, as used in keys.
pub fn source_name(s: Source) -> &'static str {
    match s {
        Source::Planner => "planner",
        Source::Torque => "torque",
        Source::Bridge => "bridge",
        Source::Monitor => "monitor",
        Source::Cli => "cli",
        Source::Launcher => "launcher",
    }
}
