//! Liveliness of the robot's processes: [`Watchdog`] and [`PeerEvent`].

use std::sync::Mutex;

use zenoh::handlers::FifoChannelHandler;
use zenoh::sample::{Sample, SampleKind};

use crate::{Error, Result};

/// A peer appeared or vanished.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PeerEvent {
    /// The liveliness key of a process that appeared.
    Alive(String),
    /// The liveliness key of a process that vanished.
    Lost(String),
}

/// Liveliness events of the robot's processes.
pub struct Watchdog {
    pub(crate) inner: zenoh::pubsub::Subscriber<FifoChannelHandler<Sample>>,
    /// The liveliness keys alive as of the events taken so far.
    pub(crate) alive: Mutex<std::collections::BTreeSet<String>>,
}

impl Watchdog {
    /// Wait until a process whose liveliness key ends with `suffix` (e.g. `torque/0`) is alive,
    /// or return at once if an event already taken said so (waits for several processes may
    /// come in any order).
    pub async fn wait_alive(&self, suffix: &str, timeout: std::time::Duration) -> Result<()> {
        let known = self
            .alive
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .iter()
            .any(|k| k.ends_with(suffix));
        if known {
            return Ok(());
        }
        let wait = async {
            loop {
                if let PeerEvent::Alive(k) = self.next().await?
                    && k.ends_with(suffix)
                {
                    return Ok(());
                }
            }
        };
        tokio::time::timeout(timeout, wait)
            .await
            .map_err(|_| Error::NotAlive {
                suffix: suffix.to_owned(),
                timeout,
            })?
    }

    /// The next event.
    pub async fn next(&self) -> Result<PeerEvent> {
        let s = self.inner.recv_async().await.map_err(|_| Error::Closed {
            key: "liveliness".into(),
        })?;
        let key = s.key_expr().to_string();
        let mut alive = self.alive.lock().unwrap_or_else(|p| p.into_inner());
        Ok(match s.kind() {
            SampleKind::Put => {
                alive.insert(key.clone());
                PeerEvent::Alive(key)
            }
            SampleKind::Delete => {
                alive.remove(&key);
                PeerEvent::Lost(key)
            }
        })
    }
}

impl std::fmt::Debug for Watchdog {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Watchdog")
    }
}
