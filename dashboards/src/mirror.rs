//! The JSON mirror: the monitoring topics republished as JSON under `tellegen-json/...`, at most
//! `rate_hz` per key, for clients that have a Zenoh binding but not the Rust types (Python, C,
//! a browser through a Zenoh bridge). `tellegen/arm1/state/joints` appears as
//! `tellegen-json/arm1/state/joints`. It is a view: between two mirrored messages of a key the
//! others are skipped (counted). It publishes only under its own root, which no command key
//! matches.

use std::collections::HashMap;
use std::future::Future;
use std::time::{Duration, Instant};

use tellegen_transport::ZenohConfig;

use crate::codec::kind_of;
use crate::error::{Error, Result};
use crate::listen::listen;

/// The root of the mirrored keys.
pub const JSON_ROOT: &str = "tellegen-json";

/// What `tellegen mirror` republishes as JSON.
#[derive(Debug, Clone)]
pub struct MirrorConfig {
    /// The session on the set (it publishes the JSON there, under [`JSON_ROOT`]).
    pub zenoh: ZenohConfig,
    /// Key expressions to mirror (a monitor's: no command keys).
    pub keys: Vec<String>,
    /// Most messages per second and key.
    pub rate_hz: f64,
}

/// What a mirror did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MirrorReport {
    /// Messages republished as JSON.
    pub mirrored: u64,
    /// Skipped by the rate limit.
    pub skipped: u64,
    /// Payloads that did not decode.
    pub undecodable: u64,
}

/// The mirrored key of a runtime key.
pub fn json_key(topic: &str) -> Option<String> {
    topic
        .strip_prefix(tellegen_msgs::keys::ROOT)
        .map(|rest| format!("{JSON_ROOT}{rest}"))
}

/// Mirrors until `shutdown`; `ready` once subscribed.
pub async fn run(
    config: MirrorConfig,
    ready: impl FnOnce(),
    shutdown: impl Future<Output = ()>,
) -> Result<MirrorReport> {
    let mut listener = listen(&config.zenoh, &config.keys).await?;
    ready();
    let min_gap = Duration::from_secs_f64(1.0 / config.rate_hz);
    let mut last: HashMap<String, Instant> = HashMap::new();
    let mut report = MirrorReport::default();
    tokio::pin!(shutdown);
    loop {
        let (topic, payload) = tokio::select! {
            m = listener.rx.recv() => match m { Some(m) => (m.topic, m.payload), None => break },
            () = &mut shutdown => break,
        };
        let now = Instant::now();
        if last
            .get(&topic)
            .is_some_and(|t| now.duration_since(*t) < min_gap)
        {
            report.skipped += 1;
            continue;
        }
        let (Some(key), Ok(json)) = (
            json_key(&topic),
            kind_of(&payload).and_then(|k| k.to_json(&payload)),
        ) else {
            report.undecodable += 1;
            continue;
        };
        last.insert(topic, now);
        listener
            .session
            .put(key.as_str(), serde_json::to_vec(&json).expect("JSON"))
            .encoding(zenoh::bytes::Encoding::APPLICATION_JSON)
            .await
            .map_err(|e| Error::Zenoh(format!("publishing on {key}: {e}")))?;
        report.mirrored += 1;
    }
    listener.close().await?;
    Ok(report)
}
