//! The recorder: a read-only Zenoh peer that subscribes to key expressions and writes every
//! sample to an MCAP file ([`crate::recording`]). It never publishes.

use std::future::Future;
use std::path::PathBuf;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use tellegen_transport::ZenohConfig;

use crate::error::{Error, Result};
use crate::recording::RecordWriter;

#[derive(Debug, Clone)]
pub struct RecordConfig {
    pub zenoh: ZenohConfig,
    /// Key expressions to record (wildcards allowed).
    pub keys: Vec<String>,
    pub output: PathBuf,
    /// Longest time a received message stays in memory before it is in the file.
    pub flush_every: Duration,
}

/// What a recording session wrote.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RecordReport {
    pub written: u64,
    /// Of those, payloads that did not decode (kept raw).
    pub raw: u64,
}

fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// Records until `shutdown`; `ready` is called once every subscriber is declared.
pub async fn run(
    config: RecordConfig,
    ready: impl FnOnce(),
    shutdown: impl Future<Output = ()>,
) -> Result<RecordReport> {
    let mut writer = RecordWriter::create(&config.output, config.flush_every)?;
    let session = zenoh::open(config.zenoh.to_zenoh()?)
        .await
        .map_err(|e| Error::Zenoh(e.to_string()))?;
    // unbounded: the recorder keeps up or grows, it does not drop
    let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel::<(String, u64, Vec<u8>)>();
    let mut subscribers = Vec::new();
    for key in &config.keys {
        let tx = tx.clone();
        let sub = session
            .declare_subscriber(key.as_str())
            .callback(move |sample| {
                let _ = tx.send((
                    sample.key_expr().as_str().to_owned(),
                    now_ns(),
                    sample.payload().to_bytes().into_owned(),
                ));
            })
            .await
            .map_err(|e| Error::Zenoh(format!("subscribing to {key}: {e}")))?;
        subscribers.push(sub);
    }
    drop(tx);
    ready();
    let mut tick = tokio::time::interval(config.flush_every);
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            m = rx.recv() => match m {
                Some((topic, t, payload)) => writer.write(&topic, t, &payload)?,
                None => break,
            },
            _ = tick.tick() => writer.flush()?,
            () = &mut shutdown => break,
        }
    }
    for sub in subscribers {
        sub.undeclare()
            .await
            .map_err(|e| Error::Zenoh(e.to_string()))?;
    }
    while let Ok((topic, t, payload)) = rx.try_recv() {
        writer.write(&topic, t, &payload)?;
    }
    let report = RecordReport {
        written: writer.written,
        raw: writer.raw,
    };
    writer.finish()?;
    session
        .close()
        .await
        .map_err(|e| Error::Zenoh(e.to_string()))?;
    Ok(report)
}
