//! Replay: a recording republished on its keys at real or scaled speed. Command keys (`cmd/...`,
//! `ctl/estop`) are left out unless asked for: a recording replayed next to a live set must not
//! drive its arm.

use std::collections::HashMap;
use std::future::Future;
use std::path::PathBuf;
use std::time::Duration;

use tellegen_transport::ZenohConfig;

use crate::error::{Error, Result};
use crate::recording::{Damage, read};

/// What `tellegen replay` publishes, and how fast.
#[derive(Debug, Clone)]
pub struct ReplayConfig {
    /// The session it publishes on.
    pub zenoh: ZenohConfig,
    /// The MCAP file.
    pub input: PathBuf,
    /// 1.0 = as recorded, 2.0 = twice as fast; `f64::INFINITY` = as fast as possible.
    pub speed: f64,
    /// Also republish torque commands and e-stops.
    pub allow_commands: bool,
    /// Longest wait for a subscriber of any recorded key before the clock starts (a replay
    /// into an empty network would be lost). The replay starts anyway after it.
    pub wait_for_subscriber: Duration,
}

/// What a replay did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReplayReport {
    /// Messages published.
    pub published: u64,
    /// Command messages left out.
    pub skipped_commands: u64,
    /// Recorded messages that could not be made into a payload again (kept raw and damaged).
    pub unencodable: u64,
    /// A subscriber matched before the clock started.
    pub matched: bool,
    /// Where the file was damaged (the replay stopped there).
    pub damage: Option<Damage>,
}

/// Whether a key carries actuation: the `cmd` plane, or the e-stop.
pub fn is_command(topic: &str) -> bool {
    let mut parts = topic.split('/').skip(2);
    matches!(
        (parts.next(), parts.next()),
        (Some("cmd"), _) | (Some("ctl"), Some("estop"))
    )
}

/// Replays the file; `progress(done, total)` as it goes; stops early at `shutdown`.
pub async fn run(
    config: ReplayConfig,
    mut progress: impl FnMut(u64, u64),
    shutdown: impl Future<Output = ()>,
) -> Result<ReplayReport> {
    let zenoh = |e: zenoh::Error| Error::Zenoh(e.to_string());
    let recording = read(&config.input)?;
    if recording.messages.is_empty() {
        return Err(Error::NothingToReplay {
            path: config.input.clone(),
            damage: recording.damage.as_ref().map(ToString::to_string),
        });
    }
    let session = zenoh::open(config.zenoh.to_zenoh()?).await.map_err(zenoh)?;
    let mut publishers = HashMap::new();
    for m in &recording.messages {
        if (config.allow_commands || !is_command(&m.topic)) && !publishers.contains_key(&m.topic) {
            let p = session
                .declare_publisher(m.topic.clone())
                .await
                .map_err(|e| Error::Zenoh(format!("declaring {}: {e}", m.topic)))?;
            publishers.insert(m.topic.clone(), p);
        }
    }
    let total = recording.messages.len() as u64;
    let mut report = ReplayReport {
        published: 0,
        skipped_commands: 0,
        unencodable: 0,
        matched: false,
        damage: recording.damage.clone(),
    };
    tokio::pin!(shutdown);
    let deadline = tokio::time::Instant::now() + config.wait_for_subscriber;
    while !report.matched && tokio::time::Instant::now() < deadline {
        for p in publishers.values() {
            report.matched |= p.matching_status().await.map_err(zenoh)?.matching();
        }
        tokio::select! {
            () = tokio::time::sleep(Duration::from_millis(20)) => {}
            () = &mut shutdown => return Ok(report),
        }
    }
    let t0 = recording.messages.first().map_or(0, |m| m.log_time_ns);
    let start = tokio::time::Instant::now();
    for (k, m) in recording.messages.iter().enumerate() {
        progress(k as u64, total);
        let Some(publisher) = publishers.get(&m.topic) else {
            report.skipped_commands += 1;
            continue;
        };
        if config.speed.is_finite() {
            let at = Duration::from_nanos(m.log_time_ns.saturating_sub(t0)).div_f64(config.speed);
            tokio::select! {
                () = tokio::time::sleep_until(start + at) => {}
                () = &mut shutdown => break,
            }
        }
        let Some(payload) = m.payload() else {
            tracing::warn!(topic = %m.topic, "a recorded message does not encode; skipped");
            report.unencodable += 1;
            continue;
        };
        publisher
            .put(payload)
            .await
            .map_err(|e| Error::Zenoh(format!("publishing on {}: {e}", m.topic)))?;
        report.published += 1;
    }
    progress(
        report.published + report.skipped_commands + report.unencodable,
        total,
    );
    for (_, p) in publishers.drain() {
        p.undeclare().await.map_err(zenoh)?;
    }
    session.close().await.map_err(zenoh)?;
    Ok(report)
}
