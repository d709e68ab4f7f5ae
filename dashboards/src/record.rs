//! The recorder: a read-only Zenoh peer that subscribes to key expressions and writes every
//! sample to an MCAP file, as the runtime's own messages in JSON ([`crate::recording`]) or as
//! ROS 2 messages in CDR ([`crate::ros2_recording`]). It never publishes.

use std::future::Future;
use std::path::PathBuf;
use std::time::Duration;

use tellegen_msgs::keys;
use tellegen_ros2::translate::Stream;
use tellegen_transport::{ZenohConfig, unix_now_ns};

use crate::error::Result;
use crate::listen::listen;
use crate::recording::RecordWriter;
use crate::ros2_recording::{Ros2Profile, Ros2Writer};

/// What the monitors subscribe to (and a recording holds by default): the monitoring keys of
/// one robot (or all) and its torque commands, which they show and never send.
pub fn watched(robot: Option<&keys::RobotId>) -> Vec<String> {
    let mut k = keys::monitor_wildcards(robot);
    k.push(match robot {
        Some(r) => keys::torque_command(r).as_str().to_owned(),
        None => format!("{}/*/cmd/torque", keys::ROOT),
    });
    k
}

/// What a recording holds.
#[derive(Debug, Clone)]
pub enum Profile {
    /// The messages on these key expressions (wildcards allowed), as they are (MCAP profile
    /// `tellegen`).
    Tellegen {
        /// The key expressions.
        keys: Vec<String>,
    },
    /// The set's robot as ROS 2 sees it (MCAP profile `ros2`).
    Ros2(Box<Ros2Profile>),
}

impl Profile {
    /// The key expressions it subscribes to.
    pub fn keys(&self) -> Vec<String> {
        match self {
            Profile::Tellegen { keys } => keys.clone(),
            Profile::Ros2(p) => Stream::ALL.iter().map(|s| s.key(&p.robot)).collect(),
        }
    }
}

/// What `tellegen record` records, and where.
#[derive(Debug, Clone)]
pub struct RecordConfig {
    /// The session on the set (read-only: the `monitor` identity of a secured set).
    pub zenoh: ZenohConfig,
    /// What it holds.
    pub profile: Profile,
    /// The MCAP file to write.
    pub output: PathBuf,
    /// Longest time a received message stays in memory before it is in the file.
    pub flush_every: Duration,
}

/// What a recording session wrote.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RecordReport {
    /// Messages written.
    pub written: u64,
    /// Of those, payloads that did not decode (kept raw), or in a ROS 2 recording the set's
    /// messages that did not decode (left out).
    pub raw: u64,
}

/// The file being written, in its profile.
enum Writer {
    Tellegen(Box<RecordWriter>),
    Ros2(Box<Ros2Writer>),
}

impl Writer {
    fn write(&mut self, topic: &str, unix_ns: u64, payload: &[u8]) -> Result<()> {
        match self {
            Writer::Tellegen(w) => w.write(topic, unix_ns, payload),
            Writer::Ros2(w) => w.write(topic, unix_ns, payload),
        }
    }

    /// Once a second: a ROS 2 recording's `/diagnostics`.
    fn every_second(&mut self) -> Result<()> {
        match self {
            Writer::Tellegen(_) => Ok(()),
            Writer::Ros2(w) => w.diagnostics(unix_now_ns()),
        }
    }

    fn flush(&mut self) -> Result<()> {
        match self {
            Writer::Tellegen(w) => w.flush(),
            Writer::Ros2(w) => w.flush(),
        }
    }

    fn finish(self) -> Result<RecordReport> {
        match self {
            Writer::Tellegen(w) => {
                let report = RecordReport {
                    written: w.written,
                    raw: w.raw,
                };
                w.finish()?;
                Ok(report)
            }
            Writer::Ros2(w) => {
                let report = RecordReport {
                    written: w.written(),
                    raw: w.counts().undecodable,
                };
                w.finish()?;
                Ok(report)
            }
        }
    }
}

/// Records until `shutdown`; `ready` is called once every subscriber is declared.
pub async fn run(
    config: RecordConfig,
    ready: impl FnOnce(),
    shutdown: impl Future<Output = ()>,
) -> Result<RecordReport> {
    let keys = config.profile.keys();
    let mut writer = match config.profile {
        Profile::Tellegen { .. } => Writer::Tellegen(Box::new(RecordWriter::create(
            &config.output,
            config.flush_every,
        )?)),
        Profile::Ros2(p) => Writer::Ros2(Box::new(Ros2Writer::create(
            &config.output,
            config.flush_every,
            *p,
        )?)),
    };
    let mut listener = listen(&config.zenoh, &keys).await?;
    ready();
    let mut flush = tokio::time::interval(config.flush_every);
    let mut second = tokio::time::interval(Duration::from_secs(1));
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            m = listener.rx.recv() => match m {
                Some(m) => writer.write(&m.topic, m.unix_ns, &m.payload)?,
                None => break,
            },
            _ = flush.tick() => writer.flush()?,
            _ = second.tick() => writer.every_second()?,
            () = &mut shutdown => break,
        }
    }
    listener.unsubscribe().await?;
    while let Ok(m) = listener.rx.try_recv() {
        writer.write(&m.topic, m.unix_ns, &m.payload)?;
    }
    let report = writer.finish()?;
    listener.close().await?;
    Ok(report)
}
