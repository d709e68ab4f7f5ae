//! The set's messages as ROS 2 messages: one translation that the live role
//! ([`crate::role`]) publishes and a ROS 2 recording writes, so that what `ros2 topic echo`
//! shows and what `ros2 bag play` replays are the same messages.
//!
//! | topic | type | from |
//! |---|---|---|
//! | `/joint_states` | `sensor_msgs/msg/JointState`: the model's joint names, measured position and velocity, commanded effort | each joint state (at most `rate`) and the newest torque command |
//! | `/tf` | `tf2_msgs/msg/TFMessage`: every link that moves, from the root link | with the joint states |
//! | `/tf_static` | `tf2_msgs/msg/TFMessage`: the links fixed to the base | once |
//! | `/robot_description` | `std_msgs/msg/String`: the model's URDF (generated for a model that has none) | once |
//! | `/tellegen/<robot>/reactions/<joint>` | `geometry_msgs/msg/WrenchStamped`: the wrench from the parent body onto the joint's body, in the joint's frame | each reaction message (at most `rate`) |
//! | `/diagnostics` | `diagnostic_msgs/msg/DiagnosticArray`: each process's loop rate, overruns and loop time, each servo's status, the actuators' state | when asked (1 Hz) |
//!
//! The set's messages are stamped with its monotonic clocks; the ROS messages carry the wall
//! clock at which they were received.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use tellegen_dynamics::{Data, Model, forward_kinematics};
use tellegen_msgs::{Message, RobotId, keys};
use zenoh::key_expr::OwnedKeyExpr;

use crate::frames::{Links, urdf};
use crate::msg::{
    DiagnosticArray, DiagnosticStatus, Header, JointState, KeyValue, StringMsg, TfMessage, Time,
    Vector3, Wrench, WrenchStamped,
};

/// The set's streams a translation reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// The bridge's joint states.
    JointState,
    /// The torque process's commands (the efforts of `/joint_states`).
    TorqueCommand,
    /// The joint reactions.
    Reactions,
    /// Every servo's status.
    Servo,
    /// Every process's heartbeat.
    Heartbeat,
    /// The bridge's actuator state.
    Actuators,
}

impl Stream {
    /// Every stream.
    pub const ALL: [Stream; 6] = [
        Stream::JointState,
        Stream::TorqueCommand,
        Stream::Reactions,
        Stream::Servo,
        Stream::Heartbeat,
        Stream::Actuators,
    ];

    /// Its key expression on the set of `robot`.
    pub fn key(self, robot: &RobotId) -> String {
        match self {
            Stream::JointState => keys::joint_state(robot).as_str().to_owned(),
            Stream::TorqueCommand => keys::torque_command(robot).as_str().to_owned(),
            Stream::Reactions => keys::reactions(robot).as_str().to_owned(),
            Stream::Servo => keys::Plane::Servo.wildcard(Some(robot)),
            Stream::Heartbeat => keys::heartbeat_wildcard(Some(robot)),
            Stream::Actuators => keys::actuator_state(robot).as_str().to_owned(),
        }
    }
}

/// The ROS topics of one robot's node, under its namespace (`/` for none): the node's own
/// topics in the namespace, `/tf`, `/tf_static` and `/diagnostics` global as ROS has them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Topics {
    /// `<namespace>/joint_states`.
    pub joint_states: String,
    /// `/tf`.
    pub tf: String,
    /// `/tf_static`.
    pub tf_static: String,
    /// `<namespace>/robot_description`.
    pub robot_description: String,
    /// `/diagnostics`.
    pub diagnostics: String,
    /// Per joint, its reaction wrench: `/tellegen/<robot>/reactions/<joint>`.
    pub reactions: Vec<String>,
    /// The trajectories the role takes when it takes commands ([`crate::commands`]):
    /// `/tellegen/<robot>/joint_trajectory`.
    pub joint_trajectory: String,
    /// The `FollowJointTrajectory` action the role serves when it takes commands
    /// ([`crate::action`]): `/tellegen/<robot>/follow_joint_trajectory`.
    pub follow_joint_trajectory: String,
}

impl Topics {
    /// The topics of `robot`'s node in `namespace`, with a reaction topic per joint of `model`.
    pub fn new(namespace: &str, robot: &RobotId, model: &Model) -> Topics {
        let relative = |topic: &str| match namespace.trim_end_matches('/') {
            "" => format!("/{topic}"),
            ns => format!("{ns}/{topic}"),
        };
        Topics {
            joint_states: relative("joint_states"),
            tf: "/tf".to_owned(),
            tf_static: "/tf_static".to_owned(),
            robot_description: relative("robot_description"),
            diagnostics: "/diagnostics".to_owned(),
            reactions: model
                .joints
                .iter()
                .map(|j| format!("/tellegen/{}/reactions/{}", ros_name(robot), j.name))
                .collect(),
            joint_trajectory: format!("/tellegen/{}/joint_trajectory", ros_name(robot)),
            follow_joint_trajectory: format!(
                "/tellegen/{}/follow_joint_trajectory",
                ros_name(robot)
            ),
        }
    }
}

/// A robot id as a ROS name may carry it: `-` becomes `_`.
pub fn ros_name(robot: &RobotId) -> String {
    robot.as_str().replace('-', "_")
}

/// What a translation read.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Counts {
    /// Joint states received from the set.
    pub joint_states: u64,
    /// Of those, translated (all of them without a rate limit).
    pub translated: u64,
    /// Set messages that did not decode (skipped).
    pub undecodable: u64,
}

/// What one set message became.
#[derive(Debug)]
pub enum Translated<'a> {
    /// Nothing to send now: a torque command, a servo status, a heartbeat or the actuators'
    /// state (they feed the next joint state and the diagnostics), a message that did not
    /// decode or that the rate skipped.
    Nothing,
    /// `/joint_states` and, where the forward kinematics succeeded, `/tf`.
    Joints {
        /// For `/joint_states`.
        joints: &'a JointState,
        /// For `/tf`.
        tf: Option<&'a TfMessage>,
    },
    /// Per joint, in the order of [`Topics::reactions`].
    Reactions(&'a [WrenchStamped]),
}

/// The translation's state between messages: buffers that each message reuses.
#[derive(Debug)]
pub struct Translator {
    model: Model,
    links: Links,
    streams: Vec<(Stream, OwnedKeyExpr)>,
    counts: Counts,
    data: Data,
    joints: JointState,
    tf: TfMessage,
    wrenches: Vec<WrenchStamped>,
    /// The newest torque command's torques \[N m or N\].
    effort: Vec<f64>,
    processes: BTreeMap<String, tellegen_msgs::Heartbeat>,
    servos: BTreeMap<u8, tellegen_msgs::ServoStatus>,
    actuators: Option<tellegen_msgs::ActuatorState>,
    every: Option<Duration>,
    last_joints: Option<Instant>,
    last_reactions: Option<Instant>,
}

impl Translator {
    /// The translation of `robot`'s set with `model`, joint states and reactions at most
    /// `rate_hz` \[Hz\] (`None`: each one).
    pub fn new(robot: &RobotId, model: Model, rate_hz: Option<f64>) -> Translator {
        let links = Links::of(&model);
        let streams = Stream::ALL
            .iter()
            .map(|&s| {
                let key = OwnedKeyExpr::autocanonize(s.key(robot))
                    .expect("the message crate's keys are key expressions");
                (s, key)
            })
            .collect();
        let n = model.nv();
        Translator {
            data: Data::new(&model),
            joints: JointState {
                header: Header::default(),
                name: model.joints.iter().map(|j| j.name.clone()).collect(),
                position: Vec::with_capacity(n),
                velocity: Vec::with_capacity(n),
                effort: Vec::with_capacity(n),
            },
            wrenches: links
                .joint_frames
                .iter()
                .map(|frame| WrenchStamped {
                    header: Header {
                        stamp: Time::default(),
                        frame_id: frame.clone(),
                    },
                    wrench: Wrench::default(),
                })
                .collect(),
            links,
            streams,
            model,
            counts: Counts::default(),
            tf: TfMessage::default(),
            effort: Vec::new(),
            processes: BTreeMap::new(),
            servos: BTreeMap::new(),
            actuators: None,
            every: rate_hz.map(|hz| Duration::from_secs_f64(1.0 / hz)),
            last_joints: None,
            last_reactions: None,
        }
    }

    /// What it translated and skipped so far.
    pub fn counts(&self) -> &Counts {
        &self.counts
    }

    /// The messages sent once, with transient-local durability: `/robot_description`
    /// (`description`, the URDF file's text, or a URDF generated from the model) and
    /// `/tf_static`, stamped `stamp`.
    pub fn latched(&self, description: Option<&str>, stamp: Time) -> (StringMsg, TfMessage) {
        let description = StringMsg {
            data: description.map_or_else(|| urdf(&self.model), str::to_owned),
        };
        (description, self.links.fixed(&self.model, stamp))
    }

    /// One sample of the set: its `key` and `payload`, received at `unix_ns` (ns since the Unix
    /// epoch, the stamp of what it becomes). A key of none of the [`Stream`]s is nothing.
    pub fn on(&mut self, key: &str, payload: &[u8], unix_ns: u64) -> Translated<'_> {
        let Some(stream) = self.stream_of(key) else {
            return Translated::Nothing;
        };
        let stamp = Time::from_unix_ns(unix_ns);
        match stream {
            Stream::JointState => self.on_joint_state(key, payload, stamp),
            Stream::Reactions => self.on_reactions(key, payload, stamp),
            Stream::TorqueCommand => {
                if let Some(c) = self.decode::<tellegen_msgs::TorqueCommand>(key, payload) {
                    self.effort = c.tau;
                }
                Translated::Nothing
            }
            Stream::Servo => {
                if let Some(m) = self.decode::<tellegen_msgs::ServoStatus>(key, payload) {
                    self.servos.insert(m.servo_id, m);
                }
                Translated::Nothing
            }
            Stream::Heartbeat => {
                if let Some(m) = self.decode::<tellegen_msgs::Heartbeat>(key, payload) {
                    let process = key.rsplit('/').next().unwrap_or_default().to_owned();
                    self.processes.insert(process, m);
                }
                Translated::Nothing
            }
            Stream::Actuators => {
                if let Some(m) = self.decode::<tellegen_msgs::ActuatorState>(key, payload) {
                    self.actuators = Some(m);
                }
                Translated::Nothing
            }
        }
    }

    fn stream_of(&self, key: &str) -> Option<Stream> {
        let key = zenoh::key_expr::keyexpr::new(key).ok()?;
        self.streams
            .iter()
            .find(|(_, k)| k.includes(key))
            .map(|&(s, _)| s)
    }

    fn decode<T: Message>(&mut self, key: &str, payload: &[u8]) -> Option<T> {
        match tellegen_msgs::decode::<T>(payload) {
            Ok(m) => Some(m),
            Err(e) => {
                self.counts.undecodable += 1;
                tracing::debug!(key, "{e}");
                None
            }
        }
    }

    fn on_joint_state(&mut self, key: &str, payload: &[u8], stamp: Time) -> Translated<'_> {
        let Some(m) = self.decode::<tellegen_msgs::JointState>(key, payload) else {
            return Translated::Nothing;
        };
        self.counts.joint_states += 1;
        let n = self.model.nv();
        if m.q.len() != n || m.qd.len() != n || !due(self.every, &mut self.last_joints) {
            return Translated::Nothing;
        }
        self.counts.translated += 1;
        let out = &mut self.joints;
        out.header.stamp = stamp;
        out.position.clone_from(&m.q);
        out.velocity.clone_from(&m.qd);
        out.effort.clear();
        if self.effort.len() == n {
            out.effort.extend_from_slice(&self.effort);
        }
        let tf = match forward_kinematics(&self.model, &mut self.data, &m.q) {
            Ok(()) => {
                self.links
                    .moving_into(&self.model, &self.data, stamp, &mut self.tf);
                Some(&self.tf)
            }
            Err(_) => None,
        };
        Translated::Joints {
            joints: &self.joints,
            tf,
        }
    }

    fn on_reactions(&mut self, key: &str, payload: &[u8], stamp: Time) -> Translated<'_> {
        let Some(m) = self.decode::<tellegen_msgs::JointReactions>(key, payload) else {
            return Translated::Nothing;
        };
        if m.wrenches.len() != self.wrenches.len() || !due(self.every, &mut self.last_reactions) {
            return Translated::Nothing;
        }
        for (w, out) in m.wrenches.iter().zip(self.wrenches.iter_mut()) {
            out.header.stamp = stamp;
            out.wrench = Wrench {
                force: Vector3 {
                    x: w[0],
                    y: w[1],
                    z: w[2],
                },
                torque: Vector3 {
                    x: w[3],
                    y: w[4],
                    z: w[5],
                },
            };
        }
        Translated::Reactions(&self.wrenches)
    }

    /// `/diagnostics` as of now, stamped `stamp`.
    pub fn diagnostics(&self, robot: &RobotId, stamp: Time) -> DiagnosticArray {
        let kv = |key: &str, value: String| KeyValue {
            key: key.to_owned(),
            value,
        };
        let mut status: Vec<DiagnosticStatus> = self
            .processes
            .iter()
            .map(|(process, h)| DiagnosticStatus {
                level: match h.overruns {
                    0 => DiagnosticStatus::OK,
                    _ => DiagnosticStatus::WARN,
                },
                name: format!("tellegen/{robot}: {process}"),
                message: format!("{:.0} Hz, {} overruns", h.rate_hz, h.overruns),
                hardware_id: robot.to_string(),
                values: vec![
                    kv("rate_hz", format!("{:.1}", h.rate_hz)),
                    kv("overruns", h.overruns.to_string()),
                    kv("loop_p99_us", format!("{:.1}", h.loop_p99_us)),
                ],
            })
            .collect();
        status.extend(self.servos.values().map(|s| DiagnosticStatus {
            level: match (s.status_error, s.timeouts + s.checksum_errors) {
                (0, 0) => DiagnosticStatus::OK,
                (0, _) => DiagnosticStatus::WARN,
                _ => DiagnosticStatus::ERROR,
            },
            name: format!("tellegen/{robot}: servo {}", s.servo_id),
            message: match s.status_error {
                0 => format!("{:.2} V, torque {}", s.voltage_v, on_off(s.torque_on)),
                e => format!("status error {e:#04x}"),
            },
            hardware_id: format!("herkulex/{}", s.servo_id),
            values: vec![
                kv("voltage_v", format!("{:.2}", s.voltage_v)),
                kv("temperature_raw", s.temperature_raw.to_string()),
                kv("status_error", format!("{:#04x}", s.status_error)),
                kv("status_detail", format!("{:#04x}", s.status_detail)),
                kv("checksum_errors", s.checksum_errors.to_string()),
                kv("timeouts", s.timeouts.to_string()),
            ],
        }));
        if let Some(a) = &self.actuators {
            let (level, message) = match (&a.estop, &a.safe) {
                (Some(reason), _) => (DiagnosticStatus::ERROR, format!("stopped: {reason}")),
                (None, Some(why)) => (DiagnosticStatus::WARN, format!("held safe: {why}")),
                (None, None) => (DiagnosticStatus::OK, "following commands".to_owned()),
            };
            status.push(DiagnosticStatus {
                level,
                name: format!("tellegen/{robot}: actuators"),
                message,
                hardware_id: robot.to_string(),
                values: Vec::new(),
            });
        }
        DiagnosticArray {
            header: Header {
                stamp,
                frame_id: String::new(),
            },
            status,
        }
    }
}

/// Whether a message now is due, `every` after the `last` one (each one without a rate).
fn due(every: Option<Duration>, last: &mut Option<Instant>) -> bool {
    let now = Instant::now();
    match (every, *last) {
        (Some(every), Some(at)) if now.duration_since(at) < every => false,
        _ => {
            *last = Some(now);
            true
        }
    }
}

fn on_off(on: bool) -> &'static str {
    match on {
        true => "on",
        false => "off",
    }
}
