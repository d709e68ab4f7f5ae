//! The `ros2` role: a read-only client of a running set that republishes what the set measures
//! on the ROS domain, as a ROS 2 node would (`tellegen_<robot>` by default): the topics and
//! messages of [`crate::translate`], with these QoS:
//!
//! | topic | QoS |
//! |---|---|
//! | `/joint_states`, `/tellegen/<robot>/reactions/<joint>`, `/diagnostics` | reliable, 10 |
//! | `/tf` | reliable, 100 |
//! | `/tf_static`, `/robot_description` | reliable, transient local, 1 |
//!
//! The attachment's source timestamp is the wall clock at which the role received the set's
//! message, as the message's stamp is.

use std::future::Future;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use tellegen_dynamics::Model;
use tellegen_msgs::{RobotId, Source};
use tellegen_transport::{Local, Node, TransportConfig, ZenohConfig, unix_now_ns};

use crate::action::ActionServer;
use crate::commands::CommandReport;
use crate::domain::Domain;
use crate::msg::{
    DiagnosticArray, JointState, JointTrajectory, StringMsg, TfMessage, Time, WrenchStamped,
};
use crate::translate::{Stream, Topics, Translated, Translator, ros_name};
use crate::wire::{Distro, Qos};
use crate::{Error, Result};

/// What the role reads and where it publishes.
#[derive(Debug, Clone)]
pub struct Ros2Config {
    /// The session on the set: a client of it (read-only: the `monitor` identity of a secured
    /// set).
    pub set: ZenohConfig,
    /// The robot it shows (the set's keys, the topics' `<robot>`).
    pub robot: RobotId,
    /// The arm's model (its joints' names, its links for `/tf`).
    pub model: Model,
    /// The URDF text of the model's file, published as it is; `None`: a model from a DH table
    /// or a JSON frame list, whose URDF is generated ([`crate::frames::urdf`]).
    pub description: Option<String>,
    /// The session on the ROS domain (rmw_zenoh's router listens on `tcp/localhost:7447`).
    pub domain: ZenohConfig,
    /// `ROS_DOMAIN_ID`.
    pub domain_id: u32,
    /// Whose rmw_zenoh the wire follows.
    pub distro: Distro,
    /// The node's namespace (`/` for none) and name.
    pub namespace: String,
    /// The node's name.
    pub node: String,
    /// Joint states, transforms and reactions at most this often \[Hz\]; `None`: each one.
    pub rate_hz: Option<f64>,
    /// Take joint trajectories on `/tellegen/<robot>/joint_trajectory` and serve the
    /// `FollowJointTrajectory` action on `/tellegen/<robot>/follow_joint_trajectory`
    /// ([`crate::commands`], [`crate::action`]):
    /// only on a secured domain (mutual TLS and access control: the caller checks it), and
    /// `set` must carry an identity that may send tasks.
    pub commands: bool,
}

impl Ros2Config {
    /// The node's default name: `tellegen_<robot>`.
    pub fn default_node(robot: &RobotId) -> String {
        format!("tellegen_{}", ros_name(robot))
    }
}

/// The instance of the `cli` source that the role's commands go out as (`tellegen move` is
/// instance 0).
pub const COMMANDS_INSTANCE: u16 = 2;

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
    /// Set messages that arrived while a queue of [`QUEUE`] waited to be published (dropped).
    pub dropped: u64,
    /// The commands from ROS 2, when taken.
    pub commands: Option<CommandReport>,
}

/// The set's messages waiting to be published, at most (a ROS side that falls behind loses the
/// newest, counted, rather than grow the role's memory).
pub const QUEUE: usize = 4096;

impl std::fmt::Display for Ros2Report {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} joint states received, {} published on /joint_states; {} diagnostics; {} set \
             messages that did not decode, {} dropped behind a full queue",
            self.joint_states, self.published, self.diagnostics, self.undecodable, self.dropped
        )?;
        match &self.commands {
            Some(c) => write!(f, "; commands: {c}"),
            None => Ok(()),
        }
    }
}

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
    let (tx, mut rx) = tokio::sync::mpsc::channel::<(String, Vec<u8>, u64)>(QUEUE);
    let dropped = Arc::new(AtomicU64::new(0));
    let mut subscribers = Vec::with_capacity(Stream::ALL.len());
    for stream in Stream::ALL {
        let (tx, dropped) = (tx.clone(), dropped.clone());
        let subscriber = set
            .declare_subscriber(stream.key(robot))
            .callback(move |s| {
                let m = (
                    s.key_expr().as_str().to_owned(),
                    s.payload().to_bytes().into_owned(),
                    unix_now_ns(),
                );
                if tx.try_send(m).is_err() {
                    dropped.fetch_add(1, Ordering::Relaxed);
                }
            })
            .await
            .map_err(Error::Zenoh)?;
        subscribers.push(subscriber);
    }
    drop(tx);

    let mut domain = Domain::open(
        config.domain.to_zenoh().map_err(Error::Transport)?,
        config.domain_id,
        config.distro,
        &config.namespace,
        &config.node,
    )
    .await?;
    let topics = Topics::new(&config.namespace, robot, &config.model);
    let mut p_joints = domain
        .publisher::<JointState>(&topics.joint_states, Qos::DEFAULT)
        .await?;
    let mut p_tf = domain.publisher::<TfMessage>(&topics.tf, Qos::TF).await?;
    let mut p_static = domain
        .publisher::<TfMessage>(&topics.tf_static, Qos::LATCHED)
        .await?;
    let mut p_description = domain
        .publisher::<StringMsg>(&topics.robot_description, Qos::LATCHED)
        .await?;
    let mut p_diagnostics = domain
        .publisher::<DiagnosticArray>(&topics.diagnostics, Qos::DEFAULT)
        .await?;
    let mut p_reactions = Vec::with_capacity(topics.reactions.len());
    for topic in &topics.reactions {
        p_reactions.push(
            domain
                .publisher::<WrenchStamped>(topic, Qos::DEFAULT)
                .await?,
        );
    }

    let (stop_commands, commands_stopped) = tokio::sync::oneshot::channel::<()>();
    let commands = match config.commands {
        true => {
            let inputs = crate::commands::Inputs {
                trajectories: domain
                    .subscription::<JointTrajectory>(&topics.joint_trajectory, Qos::DEFAULT)
                    .await?,
                action: ActionServer::declare(&mut domain, &topics.follow_joint_trajectory).await?,
            };
            // a second session on the set, the planner's client: it connects where the first
            // does and listens nowhere (the first holds the role's endpoint)
            let transport = TransportConfig {
                local: Local::Zenoh,
                zenoh: ZenohConfig {
                    listen: Vec::new(),
                    ..config.set.clone()
                },
                shm: None,
            };
            let node = Node::open(&transport, robot.clone(), Source::Cli, COMMANDS_INSTANCE)
                .await
                .map_err(Error::Transport)?;
            let model = config.model.clone();
            let stopped = async {
                let _ = commands_stopped.await;
            };
            Some(tokio::spawn(crate::commands::follow(
                node, model, inputs, stopped,
            )))
        }
        false => None,
    };
    let mut translator = Translator::new(robot, config.model, config.rate_hz);
    let unix_ns = unix_now_ns();
    let (description, fixed) =
        translator.latched(config.description.as_deref(), Time::from_unix_ns(unix_ns));
    p_description.put(&description, unix_ns as i64).await?;
    p_static.put(&fixed, unix_ns as i64).await?;
    ready(&domain);

    let mut report = Ros2Report::default();
    let mut diagnostics = tokio::time::interval(Duration::from_secs(1));
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            m = rx.recv() => {
                let Some((key, payload, unix_ns)) = m else { break };
                match translator.on(&key, &payload, unix_ns) {
                    Translated::Nothing => {}
                    Translated::Joints { joints, tf } => {
                        p_joints.put(joints, unix_ns as i64).await?;
                        if let Some(tf) = tf {
                            p_tf.put(tf, unix_ns as i64).await?;
                        }
                    }
                    Translated::Reactions(wrenches) => {
                        for (w, p) in wrenches.iter().zip(&mut p_reactions) {
                            p.put(w, unix_ns as i64).await?;
                        }
                    }
                }
            }
            _ = diagnostics.tick() => {
                let unix_ns = unix_now_ns();
                let array = translator.diagnostics(robot, Time::from_unix_ns(unix_ns));
                p_diagnostics.put(&array, unix_ns as i64).await?;
                report.diagnostics += 1;
            }
        }
    }
    drop(subscribers);
    let _ = stop_commands.send(());
    if let Some(commands) = commands {
        report.commands = Some(commands.await.map_err(Error::Commands)??);
    }
    let counts = translator.counts();
    report.joint_states = counts.joint_states;
    report.published = counts.translated;
    report.undecodable = counts.undecodable;
    report.dropped = dropped.load(Ordering::Relaxed);
    domain.close().await?;
    set.close().await.map_err(Error::Zenoh)?;
    Ok(report)
}
