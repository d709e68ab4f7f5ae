//! The recorder: a read-only Zenoh peer that subscribes to key expressions and writes every
//! sample to an MCAP file ([`crate::recording`]). It never publishes.

use std::future::Future;
use std::path::PathBuf;
use std::time::Duration;

use tellegen_transport::ZenohConfig;

use crate::error::Result;
use crate::listen::listen;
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

/// Records until `shutdown`; `ready` is called once every subscriber is declared.
pub async fn run(
    config: RecordConfig,
    ready: impl FnOnce(),
    shutdown: impl Future<Output = ()>,
) -> Result<RecordReport> {
    let mut writer = RecordWriter::create(&config.output, config.flush_every)?;
    let mut listener = listen(&config.zenoh, &config.keys).await?;
    ready();
    let mut tick = tokio::time::interval(config.flush_every);
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            m = listener.rx.recv() => match m {
                Some(m) => writer.write(&m.topic, m.unix_ns, &m.payload)?,
                None => break,
            },
            _ = tick.tick() => writer.flush()?,
            () = &mut shutdown => break,
        }
    }
    listener.unsubscribe().await?;
    while let Ok(m) = listener.rx.try_recv() {
        writer.write(&m.topic, m.unix_ns, &m.payload)?;
    }
    let report = RecordReport {
        written: writer.written,
        raw: writer.raw,
    };
    writer.finish()?;
    listener.close().await?;
    Ok(report)
}
