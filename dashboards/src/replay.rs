//! Replay: a recording republished on its keys at real or scaled speed. Command keys (`cmd/...`,
//! `ctl/estop`) are left out unless asked for: a recording replayed next to a live set must not
//! drive its arm.

use std::future::Future;
use std::path::PathBuf;
use std::time::Duration;

use tellegen_transport::ZenohConfig;

use crate::error::{Error, Result};
use crate::recording::{Damage, read};

#[derive(Debug, Clone)]
pub struct ReplayConfig {
    pub zenoh: ZenohConfig,
    pub input: PathBuf,
    /// 1.0 = as recorded, 2.0 = twice as fast; `f64::INFINITY` = as fast as possible.
    pub speed: f64,
    /// Also republish torque commands and e-stops.
    pub allow_commands: bool,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReplayReport {
    pub published: u64,
    /// Command messages left out.
    pub skipped_commands: u64,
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

/// Replays the file; `progress(done, total)` after each message; stops early at `shutdown`.
pub async fn run(
    config: ReplayConfig,
    mut progress: impl FnMut(u64, u64),
    shutdown: impl Future<Output = ()>,
) -> Result<ReplayReport> {
    let recording = read(&config.input)?;
    let session = zenoh::open(config.zenoh.to_zenoh()?)
        .await
        .map_err(|e| Error::Zenoh(e.to_string()))?;
    let t0 = recording.messages.first().map_or(0, |m| m.log_time_ns);
    let start = tokio::time::Instant::now();
    let total = recording.messages.len() as u64;
    let mut report = ReplayReport {
        published: 0,
        skipped_commands: 0,
        damage: recording.damage.clone(),
    };
    tokio::pin!(shutdown);
    for (k, m) in recording.messages.iter().enumerate() {
        if !config.allow_commands && is_command(&m.topic) {
            report.skipped_commands += 1;
            continue;
        }
        if config.speed.is_finite() {
            let at = Duration::from_nanos(m.log_time_ns.saturating_sub(t0)).div_f64(config.speed);
            tokio::select! {
                () = tokio::time::sleep_until(start + at) => {}
                () = &mut shutdown => break,
            }
        }
        let Some(payload) = m.payload() else {
            tracing::warn!(topic = %m.topic, "a recorded message does not encode; skipped");
            continue;
        };
        session
            .put(m.topic.as_str(), payload)
            .await
            .map_err(|e| Error::Zenoh(format!("publishing on {}: {e}", m.topic)))?;
        report.published += 1;
        progress(k as u64 + 1, total);
    }
    session
        .close()
        .await
        .map_err(|e| Error::Zenoh(e.to_string()))?;
    Ok(report)
}
