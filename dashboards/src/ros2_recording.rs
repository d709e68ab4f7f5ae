//! Recordings in ROS 2 form: MCAP with the `ros2` profile, as rosbag2's MCAP storage writes
//! a bag, so that Foxglove, Rerun and `ros2 bag play` open it as one.
//!
//! The set's messages become the ROS 2 messages the `ros2` role publishes
//! ([`tellegen_ros2::translate`]: the same translation, the same topics): each channel is a ROS
//! topic (`/joint_states`, `/tf`, ...) with `message_encoding = "cdr"` (the encapsulation header,
//! then little-endian CDR) and a `ros2msg` schema named by the type
//! (`sensor_msgs/msg/JointState`, its `.msg` text with each type it refers to); each channel's
//! `offered_qos_profiles` says its publisher's QoS as rosbag2 records it, so that
//! `/robot_description` and `/tf_static` are latched again when the bag plays. The file opens
//! with those two, written once; `/diagnostics` follows the set at 1 Hz.
//!
//! `log_time` and `publish_time` are the receive time (ns since the Unix epoch), which is also
//! the messages' header stamp.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

use tellegen_dynamics::Model;
use tellegen_msgs::RobotId;
use tellegen_ros2::interface::Interface;
use tellegen_ros2::msg::{RosMessage, Time};
use tellegen_ros2::translate::{Counts, Topics, Translated, Translator};
use tellegen_ros2::wire::Qos;

use crate::error::Result;
use crate::recording::McapFile;

/// The schema encoding of a ROS 2 `.msg` definition.
pub const SCHEMA_ENCODING: &str = "ros2msg";
/// The message encoding of ROS 2 (CDR with its encapsulation header).
pub const MESSAGE_ENCODING: &str = "cdr";
/// The distribution the bag says it was recorded for (the type definitions are Jazzy's).
pub const ROS_DISTRO: &str = "jazzy";

/// What a ROS 2 recording translates: the set's robot and model, the node's namespace (`/`
/// for none) and the model's URDF text.
#[derive(Debug, Clone)]
pub struct Ros2Profile {
    /// The robot recorded.
    pub robot: RobotId,
    /// The arm's model.
    pub model: Model,
    /// The URDF file's text, recorded as it is; `None`: generated from the model.
    pub description: Option<String>,
    /// The node's namespace (`/` for none).
    pub namespace: String,
}

/// The channel ids of the recording's topics.
#[derive(Debug)]
struct Channels {
    joint_states: u16,
    tf: u16,
    diagnostics: u16,
    reactions: Vec<u16>,
}

/// The file and what goes into it.
#[derive(Debug)]
struct Out {
    file: McapFile,
    /// The CDR of the message being written (its capacity reused).
    cdr: Vec<u8>,
    written: u64,
}

impl Out {
    /// `message` on `channel`, received and stamped at `log_time_ns`.
    fn put<M: RosMessage>(&mut self, channel: u16, log_time_ns: u64, message: &M) -> Result<()> {
        tellegen_ros2::cdr::encode(message, &mut self.cdr)?;
        self.file
            .message(channel, log_time_ns, log_time_ns, &self.cdr)?;
        self.written += 1;
        Ok(())
    }
}

/// Writes a ROS 2 recording.
#[derive(Debug)]
pub struct Ros2Writer {
    out: Out,
    translator: Translator,
    robot: RobotId,
    channels: Channels,
}

impl Ros2Writer {
    /// A new recording at `path` that starts with `/robot_description` and `/tf_static`
    /// stamped now.
    pub fn create(path: &Path, flush_every: Duration, profile: Ros2Profile) -> Result<Self> {
        let mut file = McapFile::create(path, "ros2", flush_every)?;
        file.metadata(
            "rosbag2",
            BTreeMap::from([("ros_distro".to_owned(), ROS_DISTRO.to_owned())]),
        )?;
        let topics = Topics::new(&profile.namespace, &profile.robot, &profile.model);
        let mut schemas = BTreeMap::new();
        let mut channel = |topic: &str, interface: &'static Interface, qos: Qos| {
            let schema = match schemas.get(interface.name) {
                Some(&id) => id,
                None => {
                    let definition = interface.definition();
                    let id = file.schema(interface.name, SCHEMA_ENCODING, definition.as_bytes())?;
                    schemas.insert(interface.name, id);
                    id
                }
            };
            let metadata =
                BTreeMap::from([("offered_qos_profiles".to_owned(), qos.rosbag2_offer())]);
            file.channel(schema, topic, MESSAGE_ENCODING, &metadata)
        };
        use tellegen_ros2::interface as i;
        let description = channel(&topics.robot_description, &i::STRING, Qos::LATCHED)?;
        let tf_static = channel(&topics.tf_static, &i::TF_MESSAGE, Qos::LATCHED)?;
        let channels = Channels {
            joint_states: channel(&topics.joint_states, &i::JOINT_STATE, Qos::DEFAULT)?,
            tf: channel(&topics.tf, &i::TF_MESSAGE, Qos::TF)?,
            diagnostics: channel(&topics.diagnostics, &i::DIAGNOSTIC_ARRAY, Qos::DEFAULT)?,
            reactions: topics
                .reactions
                .iter()
                .map(|t| channel(t, &i::WRENCH_STAMPED, Qos::DEFAULT))
                .collect::<Result<_>>()?,
        };
        let translator = Translator::new(&profile.robot, profile.model, None);
        let now = tellegen_transport::unix_now_ns();
        let (description_msg, fixed) =
            translator.latched(profile.description.as_deref(), Time::from_unix_ns(now));
        let mut out = Out {
            file,
            cdr: Vec::new(),
            written: 0,
        };
        out.put(description, now, &description_msg)?;
        out.put(tf_static, now, &fixed)?;
        Ok(Ros2Writer {
            out,
            translator,
            robot: profile.robot,
            channels,
        })
    }

    /// What the translation read.
    pub fn counts(&self) -> &Counts {
        self.translator.counts()
    }

    /// ROS 2 messages written.
    pub fn written(&self) -> u64 {
        self.out.written
    }

    /// One received sample of the set on `key` at `log_time_ns`: the ROS 2 messages it becomes.
    pub fn write(&mut self, key: &str, log_time_ns: u64, payload: &[u8]) -> Result<()> {
        let (out, channels) = (&mut self.out, &self.channels);
        match self.translator.on(key, payload, log_time_ns) {
            Translated::Nothing => {}
            Translated::Joints { joints, tf } => {
                out.put(channels.joint_states, log_time_ns, joints)?;
                if let Some(tf) = tf {
                    out.put(channels.tf, log_time_ns, tf)?;
                }
            }
            Translated::Reactions(wrenches) => {
                for (w, &channel) in wrenches.iter().zip(&channels.reactions) {
                    out.put(channel, log_time_ns, w)?;
                }
            }
        }
        Ok(())
    }

    /// `/diagnostics` as of `log_time_ns`.
    pub fn diagnostics(&mut self, log_time_ns: u64) -> Result<()> {
        let array = self
            .translator
            .diagnostics(&self.robot, Time::from_unix_ns(log_time_ns));
        self.out.put(self.channels.diagnostics, log_time_ns, &array)
    }

    /// Closes the current chunk and writes it out: everything so far survives a crash.
    pub fn flush(&mut self) -> Result<()> {
        self.out.file.flush()
    }

    /// Writes the summary and the footer.
    pub fn finish(self) -> Result<()> {
        self.out.file.finish()
    }
}
