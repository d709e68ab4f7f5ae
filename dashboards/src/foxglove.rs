//! Foxglove live: a read-only client of a running set that serves the arm to the Foxglove app
//! over the Foxglove WebSocket protocol, through the Foxglove SDK's server
//! (`foxglove::WebSocketServer`). Each channel is advertised with its schema, so that the app
//! (or any client of the protocol) decodes what it subscribes to without this project's code:
//!
//! | topic | encoding, schema | from |
//! |---|---|---|
//! | `/tf` | protobuf, `foxglove.FrameTransforms`: every link that moves, from the root link | each joint state (at most `rate`) |
//! | `/tf_static` | protobuf, `foxglove.FrameTransforms`: the links fixed to the base | to each client as it subscribes |
//! | `/robot_description` | cdr, `ros2msg` `std_msgs/msg/String`: the model's URDF (generated for a model that has none), for the 3D panel's URDF layer | to each client as it subscribes |
//! | `/joint_states` | cdr, `ros2msg` `sensor_msgs/msg/JointState`: measured position and velocity, commanded effort (the torques) | each joint state (at most `rate`) |
//! | `/tellegen/<robot>/reactions/<joint>` | cdr, `ros2msg` `geometry_msgs/msg/WrenchStamped` | each reaction message (at most `rate`) |
//! | `/diagnostics` | cdr, `ros2msg` `diagnostic_msgs/msg/DiagnosticArray` | 1 Hz |
//!
//! The messages are the ROS 2 role's ([`tellegen_ros2::translate`]), so that Foxglove shows
//! live what it shows from a `record --profile ros2` file. The protocol has no access control:
//! the server listens on loopback by default, where every user of the host can connect.

use std::future::Future;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use foxglove::messages::{FrameTransform, FrameTransforms, Quaternion, Timestamp, Vector3};
use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{Channel, ChannelBuilder, Context, RawChannel, Schema, WebSocketServer};
use tellegen_dynamics::Model;
use tellegen_msgs::RobotId;
use tellegen_ros2::interface::{self, Interface};
use tellegen_ros2::msg::{RosMessage, TfMessage, Time};
use tellegen_ros2::translate::{Stream, Topics, Translated, Translator};
use tellegen_transport::{ZenohConfig, unix_now_ns};

use crate::error::{Error, Result};
use crate::listen::listen;
use crate::ros2_recording::{MESSAGE_ENCODING, SCHEMA_ENCODING};

/// What the server reads and where it listens.
#[derive(Debug, Clone)]
pub struct FoxgloveConfig {
    /// The session on the set (read-only: the `monitor` identity of a secured set).
    pub zenoh: ZenohConfig,
    /// The robot it shows.
    pub robot: RobotId,
    /// The arm's model (its links for the transforms).
    pub model: Model,
    /// The URDF file's text, served as it is; `None`: generated from the model.
    pub description: Option<String>,
    /// The WebSocket server's address (`127.0.0.1:8765`, the app's default; port 0: any).
    pub listen: SocketAddr,
    /// Joint states, transforms and reactions at most this often \[Hz\]; `None`: each one.
    pub rate_hz: Option<f64>,
}

/// What the server did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct FoxgloveReport {
    /// Joint states received from the set.
    pub joint_states: u64,
    /// Of those, sent on `/joint_states` and `/tf`.
    pub sent: u64,
    /// Set messages that did not decode (skipped).
    pub undecodable: u64,
    /// Clients connected when the server stopped.
    pub clients: usize,
}

impl std::fmt::Display for FoxgloveReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} joint states received, {} sent; {} set messages that did not decode; {} clients \
             connected at the end",
            self.joint_states, self.sent, self.undecodable, self.clients
        )
    }
}

/// A channel of ROS 2 messages `interface` on `topic`, in CDR with its `.msg` schema.
fn ros2_channel(
    context: &Arc<Context>,
    topic: &str,
    interface: &'static Interface,
) -> Result<Arc<RawChannel>> {
    ChannelBuilder::new(topic)
        .context(context)
        .message_encoding(MESSAGE_ENCODING)
        .schema(Schema::new(
            interface.name,
            SCHEMA_ENCODING,
            interface.definition().into_bytes(),
        ))
        .build_raw()
        .map_err(|source| Error::Foxglove {
            what: format!("channel {topic}"),
            source,
        })
}

/// `message` as the CDR a ROS 2 channel carries.
fn cdr<M: RosMessage>(message: &M, buffer: &mut Vec<u8>) -> Result<()> {
    Ok(tellegen_ros2::cdr::encode(message, buffer)?)
}

/// ROS 2 transforms as Foxglove's.
fn frame_transforms(tf: &TfMessage, out: &mut FrameTransforms) {
    out.transforms.clear();
    out.transforms.extend(tf.transforms.iter().map(|t| {
        let (v, q) = (&t.transform.translation, &t.transform.rotation);
        FrameTransform {
            timestamp: Timestamp::new_checked(
                u32::try_from(t.header.stamp.sec).unwrap_or(0),
                t.header.stamp.nanosec,
            ),
            parent_frame_id: t.header.frame_id.clone(),
            child_frame_id: t.child_frame_id.clone(),
            translation: Some(Vector3 {
                x: v.x,
                y: v.y,
                z: v.z,
            }),
            rotation: Some(Quaternion {
                x: q.x,
                y: q.y,
                z: q.z,
                w: q.w,
            }),
        }
    }));
}

/// What each client gets once, as it subscribes: the URDF and the fixed frames (the protocol
/// has no latching).
struct Latched {
    description: Arc<RawChannel>,
    description_cdr: Vec<u8>,
    tf_static: Channel<FrameTransforms>,
    fixed: FrameTransforms,
}

impl ServerListener for Latched {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        if channel.id() == self.description.id() {
            self.description
                .log_to_sink(&self.description_cdr, client.sink_id());
        } else if channel.id() == self.tf_static.id() {
            self.tf_static.log_to_sink(&self.fixed, client.sink_id());
        }
    }
}

/// Serve until `shutdown`; `ready` is called with the server's address once it listens and
/// the set's streams are subscribed.
pub async fn run(
    config: FoxgloveConfig,
    ready: impl FnOnce(SocketAddr),
    shutdown: impl Future<Output = ()>,
) -> Result<FoxgloveReport> {
    let robot = config.robot.clone();
    let topics = Topics::new("/", &robot, &config.model);
    let context = Context::new();
    let joint_states = ros2_channel(&context, &topics.joint_states, &interface::JOINT_STATE)?;
    let diagnostics = ros2_channel(&context, &topics.diagnostics, &interface::DIAGNOSTIC_ARRAY)?;
    let reactions = topics
        .reactions
        .iter()
        .map(|t| ros2_channel(&context, t, &interface::WRENCH_STAMPED))
        .collect::<Result<Vec<_>>>()?;
    let tf: Channel<FrameTransforms> = ChannelBuilder::new(&topics.tf).context(&context).build();
    let mut translator = Translator::new(&robot, config.model, config.rate_hz);
    let (description, fixed) = translator.latched(
        config.description.as_deref(),
        Time::from_unix_ns(unix_now_ns()),
    );
    let mut buffer = Vec::new();
    cdr(&description, &mut buffer)?;
    let mut latched = Latched {
        description: ros2_channel(&context, &topics.robot_description, &interface::STRING)?,
        description_cdr: buffer.clone(),
        tf_static: ChannelBuilder::new(&topics.tf_static)
            .context(&context)
            .build(),
        fixed: FrameTransforms::default(),
    };
    frame_transforms(&fixed, &mut latched.fixed);

    let server = WebSocketServer::new()
        .name(format!("tellegen {robot}"))
        .bind(config.listen.ip().to_string(), config.listen.port())
        .context(&context)
        .listener(Arc::new(latched))
        .start()
        .await
        .map_err(|source| Error::Foxglove {
            what: format!("listening on {}", config.listen),
            source,
        })?;
    // the port first: a taken one is an error before the set is joined
    let keys: Vec<String> = Stream::ALL.iter().map(|s| s.key(&robot)).collect();
    let mut listener = listen(&config.zenoh, &keys).await?;
    ready(SocketAddr::new(config.listen.ip(), server.port()));

    let mut report = FoxgloveReport::default();
    let mut transforms = FrameTransforms::default();
    let mut second = tokio::time::interval(Duration::from_secs(1));
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            () = &mut shutdown => break,
            m = listener.rx.recv() => {
                let Some(m) = m else { break };
                match translator.on(&m.topic, &m.payload, m.unix_ns) {
                    Translated::Nothing => {}
                    Translated::Joints { joints, tf: moving } => {
                        cdr(joints, &mut buffer)?;
                        log_raw(&joint_states, &buffer, m.unix_ns);
                        if let Some(moving) = moving {
                            frame_transforms(moving, &mut transforms);
                            tf.log_with_meta(&transforms, log_time(m.unix_ns));
                        }
                    }
                    Translated::Reactions(wrenches) => {
                        for (w, channel) in wrenches.iter().zip(&reactions) {
                            cdr(w, &mut buffer)?;
                            log_raw(channel, &buffer, m.unix_ns);
                        }
                    }
                }
            }
            _ = second.tick() => {
                let now = unix_now_ns();
                cdr(&translator.diagnostics(&robot, Time::from_unix_ns(now)), &mut buffer)?;
                log_raw(&diagnostics, &buffer, now);
            }
        }
    }
    report.clients = server.client_count();
    server.stop().wait().await;
    listener.unsubscribe().await?;
    listener.close().await?;
    let counts = translator.counts();
    report.joint_states = counts.joint_states;
    report.sent = counts.translated;
    report.undecodable = counts.undecodable;
    Ok(report)
}

fn log_time(unix_ns: u64) -> foxglove::PartialMetadata {
    foxglove::PartialMetadata {
        log_time: Some(unix_ns),
    }
}

/// `data` on a raw channel, logged at `unix_ns`.
fn log_raw(channel: &RawChannel, data: &[u8], unix_ns: u64) {
    channel.log_with_meta(data, log_time(unix_ns));
}
