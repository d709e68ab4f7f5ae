//! The `ros2` role: a read-only client of a running set that republishes what the set measures
//! on the ROS domain, as a ROS 2 node would (`tellegen_<robot>` by default):
//!
//! | topic | type | QoS | when |
//! |---|---|---|---|
//! | `/joint_states` | `sensor_msgs/msg/JointState`: the model's joint names, measured position and velocity, commanded effort | reliable, 10 | each joint state, or at most `rate_hz` |
//! | `/tf` | `tf2_msgs/msg/TFMessage`: every link that moves, from the root link | reliable, 100 | with the joint states |
//! | `/tf_static` | `tf2_msgs/msg/TFMessage`: the links fixed to the base | reliable, transient local, 1 | once |
//! | `/robot_description` | `std_msgs/msg/String`: the model's URDF (generated for a model that has none) | reliable, transient local, 1 | once |
//! | `/tellegen/<robot>/reactions/<joint>` | `geometry_msgs/msg/WrenchStamped`: the wrench from the parent body onto the joint's body, in the joint's frame | reliable, 10 | each reaction message, or at most `rate_hz` |
//! | `/diagnostics` | `diagnostic_msgs/msg/DiagnosticArray`: each process's loop rate, overruns and loop time, each servo's status, the actuators' state | reliable, 10 | 1 Hz |
//!
//! The set's messages are stamped with its monotonic clocks; the ROS messages carry the wall
//! clock at which this role received them (also the attachment's source timestamp).

use std::collections::BTreeMap;
use std::future::Future;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use tellegen_dynamics::{Data, Model, forward_kinematics};
use tellegen_msgs::{Message, RobotId, keys};
use tellegen_transport::ZenohConfig;
use zenoh::sample::Sample;

use crate::domain::{Domain, Publisher};
use crate::frames::{Links, urdf};
use crate::msg::{
    DiagnosticArray, DiagnosticStatus, Header, JointState, KeyValue, StringMsg, TfMessage, Time,
    Vector3, Wrench, WrenchStamped,
};
use crate::wire::{Distro, Durability, Qos, Reliability};
use crate::{Error, Result};

/// What the role reads and where it publishes.
#[derive(Debug, Clone)]
pub struct Ros2Config {
    /// The session on the set: a client of it (read-only: the `monitor` identity of a secured
    /// set).
    pub set: ZenohConfig,
    pub robot: RobotId,
    pub model: Model,
    /// The URDF text of the model's file, published as it is; `None`: a model from a DH table
    /// or a JSON frame list, whose URDF is generated ([`urdf`]).
    pub description: Option<String>,
    /// The session on the ROS domain (rmw_zenoh's router listens on `tcp/localhost:7447`).
    pub domain: ZenohConfig,
    /// `ROS_DOMAIN_ID`.
    pub domain_id: u32,
    /// Whose rmw_zenoh the wire follows.
    pub distro: Distro,
    /// The node's namespace (`/` for none) and name.
    pub namespace: String,
    pub node: String,
    /// Joint states, transforms and reactions at most this often \[Hz\]; `None`: each one.
    pub rate_hz: Option<f64>,
}

impl Ros2Config {
    /// The node's default name: `tellegen_<robot>`.
    pub fn default_node(robot: &RobotId) -> String {
        format!("tellegen_{}", ros_name(robot))
    }
}

/// A robot id as a ROS name may carry it: `-` becomes `_`.
fn ros_name(robot: &RobotId) -> String {
    robot.as_str().replace('-', "_")
}

/// What the role did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Ros2Report {
    /// Joint states received from the set.
    pub joint_states: u64,
    /// Of those, published on `/joint_states` (all of them without a rate limit).
    pub published: u64,
    /// Set messages that did not decode (skipped).
    pub undecodable: u64,
    /// Diagnostics published.
    pub diagnostics: u64,
}

impl std::fmt::Display for Ros2Report {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} joint states received, {} published on /joint_states; {} diagnostics; {} set \
             messages that did not decode",
            self.joint_states, self.published, self.diagnostics, self.undecodable
        )
    }
}

/// The QoS `/tf` broadcasters use (tf2's `DynamicBroadcasterQoS`): reliable, 100 deep.
const TF: Qos = Qos {
    reliability: Reliability::Reliable,
    durability: Durability::Volatile,
    depth: 100,
};

/// Run until `shutdown`; `ready` is called once every publisher is declared and the latched
/// topics are out.
pub async fn run(
    config: Ros2Config,
    ready: impl FnOnce(&Domain),
    shutdown: impl Future<Output = ()>,
) -> Result<Ros2Report> {
    let set = zenoh::open(config.set.to_zenoh().map_err(Error::Transport)?)
        .await
        .map_err(Error::Zenoh)?;
    let robot = &config.robot;
    let subscribe = |key: String| {
        let set = &set;
        async move { set.declare_subscriber(key).await.map_err(Error::Zenoh) }
    };
    let joint_states = subscribe(keys::joint_state(robot).as_str().to_owned()).await?;
    let commands = subscribe(keys::torque_command(robot).as_str().to_owned()).await?;
    let reactions = subscribe(keys::reactions(robot).as_str().to_owned()).await?;
    let servos = subscribe(keys::Plane::Servo.wildcard(Some(robot))).await?;
    let heartbeats = subscribe(keys::heartbeat_wildcard(Some(robot))).await?;
    let actuators = subscribe(keys::actuator_state(robot).as_str().to_owned()).await?;

    let mut domain = Domain::open(
        config.domain.to_zenoh().map_err(Error::Transport)?,
        config.domain_id,
        config.distro,
        &config.namespace,
        &config.node,
    )
    .await?;
    let relative = |topic: &str| match config.namespace.trim_end_matches('/') {
        "" => format!("/{topic}"),
        ns => format!("{ns}/{topic}"),
    };
    let mut p_joints = domain
        .publisher::<JointState>(&relative("joint_states"), Qos::DEFAULT)
        .await?;
    let mut p_tf = domain.publisher::<TfMessage>("/tf", TF).await?;
    let mut p_static = domain
        .publisher::<TfMessage>("/tf_static", Qos::LATCHED)
        .await?;
    let mut p_description = domain
        .publisher::<StringMsg>(&relative("robot_description"), Qos::LATCHED)
        .await?;
    let mut p_diagnostics = domain
        .publisher::<DiagnosticArray>("/diagnostics", Qos::DEFAULT)
        .await?;
    let model = &config.model;
    let mut p_reactions = Vec::with_capacity(model.nv());
    for joint in &model.joints {
        let topic = format!("/tellegen/{}/reactions/{}", ros_name(robot), joint.name);
        p_reactions.push(
            domain
                .publisher::<WrenchStamped>(&topic, Qos::DEFAULT)
                .await?,
        );
    }

    let links = Links::of(model);
    let (stamp, unix_ns) = now();
    let description = StringMsg {
        data: config.description.clone().unwrap_or_else(|| urdf(model)),
    };
    p_description.put(&description, unix_ns).await?;
    p_static.put(&links.fixed(model, stamp), unix_ns).await?;
    ready(&domain);

    let mut state = State {
        report: Ros2Report::default(),
        data: Data::new(model),
        ros_joints: JointState {
            header: Header::default(),
            name: model.joints.iter().map(|j| j.name.clone()).collect(),
            position: Vec::with_capacity(model.nv()),
            velocity: Vec::with_capacity(model.nv()),
            effort: Vec::with_capacity(model.nv()),
        },
        tf: TfMessage::default(),
        effort: Vec::new(),
        processes: BTreeMap::new(),
        servos: BTreeMap::new(),
        actuators: None,
        every: config.rate_hz.map(|hz| Duration::from_secs_f64(1.0 / hz)),
        last_joints: None,
        last_reactions: None,
    };
    let mut diagnostics = tokio::time::interval(Duration::from_secs(1));
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            s = joint_states.recv_async() => {
                let Ok(s) = s else { break };
                state.on_joint_state(&s, model, &links, &mut p_joints, &mut p_tf).await?;
            }
            s = commands.recv_async() => {
                let Ok(s) = s else { break };
                if let Some(c) = state.decode::<tellegen_msgs::TorqueCommand>(&s) {
                    state.effort = c.tau;
                }
            }
            s = reactions.recv_async() => {
                let Ok(s) = s else { break };
                state.on_reactions(&s, &links, &mut p_reactions).await?;
            }
            s = servos.recv_async() => {
                let Ok(s) = s else { break };
                if let Some(m) = state.decode::<tellegen_msgs::ServoStatus>(&s) {
                    state.servos.insert(m.servo_id, m);
                }
            }
            s = heartbeats.recv_async() => {
                let Ok(s) = s else { break };
                let process = s.key_expr().as_str().rsplit('/').next().unwrap_or("").to_owned();
                if let Some(m) = state.decode::<tellegen_msgs::Heartbeat>(&s) {
                    state.processes.insert(process, m);
                }
            }
            s = actuators.recv_async() => {
                let Ok(s) = s else { break };
                if let Some(m) = state.decode::<tellegen_msgs::ActuatorState>(&s) {
                    state.actuators = Some(m);
                }
            }
            _ = diagnostics.tick() => {
                let (stamp, unix_ns) = now();
                p_diagnostics.put(&state.diagnostics(robot, stamp), unix_ns).await?;
                state.report.diagnostics += 1;
            }
        }
    }
    drop((
        joint_states,
        commands,
        reactions,
        servos,
        heartbeats,
        actuators,
    ));
    domain.close().await?;
    set.close().await.map_err(Error::Zenoh)?;
    Ok(state.report)
}

/// The role's working state between messages.
struct State {
    report: Ros2Report,
    data: Data,
    ros_joints: JointState,
    tf: TfMessage,
    /// The newest torque command's torques \[N m or N\].
    effort: Vec<f64>,
    processes: BTreeMap<String, tellegen_msgs::Heartbeat>,
    servos: BTreeMap<u8, tellegen_msgs::ServoStatus>,
    actuators: Option<tellegen_msgs::ActuatorState>,
    every: Option<Duration>,
    last_joints: Option<Instant>,
    last_reactions: Option<Instant>,
}

/// The wall clock now, as a ROS time and in nanoseconds since the Unix epoch.
fn now() -> (Time, i64) {
    let ns = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    (Time::from_unix_ns(ns), ns as i64)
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

impl State {
    fn decode<T: Message>(&mut self, s: &Sample) -> Option<T> {
        match tellegen_msgs::decode::<T>(&s.payload().to_bytes()) {
            Ok(m) => Some(m),
            Err(e) => {
                self.report.undecodable += 1;
                tracing::debug!(key = %s.key_expr(), "{e}");
                None
            }
        }
    }

    async fn on_joint_state(
        &mut self,
        s: &Sample,
        model: &Model,
        links: &Links,
        joints: &mut Publisher<JointState>,
        tf: &mut Publisher<TfMessage>,
    ) -> Result<()> {
        let Some(m) = self.decode::<tellegen_msgs::JointState>(s) else {
            return Ok(());
        };
        self.report.joint_states += 1;
        let n = model.nv();
        if m.q.len() != n || m.qd.len() != n || !due(self.every, &mut self.last_joints) {
            return Ok(());
        }
        let (stamp, unix_ns) = now();
        let out = &mut self.ros_joints;
        out.header.stamp = stamp;
        out.position.clone_from(&m.q);
        out.velocity.clone_from(&m.qd);
        out.effort.clear();
        if self.effort.len() == n {
            out.effort.extend_from_slice(&self.effort);
        }
        joints.put(out, unix_ns).await?;
        self.report.published += 1;
        if forward_kinematics(model, &mut self.data, &m.q).is_ok() {
            links.moving_into(model, &self.data, stamp, &mut self.tf);
            tf.put(&self.tf, unix_ns).await?;
        }
        Ok(())
    }

    async fn on_reactions(
        &mut self,
        s: &Sample,
        links: &Links,
        out: &mut [Publisher<WrenchStamped>],
    ) -> Result<()> {
        let Some(m) = self.decode::<tellegen_msgs::JointReactions>(s) else {
            return Ok(());
        };
        if m.wrenches.len() != out.len() || !due(self.every, &mut self.last_reactions) {
            return Ok(());
        }
        let (stamp, unix_ns) = now();
        for (i, (w, p)) in m.wrenches.iter().zip(out.iter_mut()).enumerate() {
            let wrench = WrenchStamped {
                header: Header {
                    stamp,
                    frame_id: links.joint_frames[i].clone(),
                },
                wrench: Wrench {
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
                },
            };
            p.put(&wrench, unix_ns).await?;
        }
        Ok(())
    }

    fn diagnostics(&self, robot: &RobotId, stamp: Time) -> DiagnosticArray {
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

fn on_off(on: bool) -> &'static str {
    match on {
        true => "on",
        false => "off",
    }
}
