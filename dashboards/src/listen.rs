//! The one way the monitoring tools receive: a Zenoh session subscribed to key expressions,
//! every sample queued (unbounded: a tool keeps up or grows, it does not drop) with its key and
//! receive time.

use std::time::Instant;

use tellegen_transport::ZenohConfig;
use tokio::sync::mpsc::UnboundedReceiver;

use crate::error::{Error, Result};
use crate::view::View;

/// One received sample.
#[derive(Debug, Clone)]
pub struct Incoming {
    /// Its key.
    pub topic: String,
    /// Receive time, ns since the Unix epoch (recordings) and as an instant (staleness).
    pub unix_ns: u64,
    /// (see `unix_ns`).
    pub at: Instant,
    /// The wire payload.
    pub payload: Vec<u8>,
}

/// A liveliness token that appeared (`alive`) or went (its process ended or its session was
/// lost).
#[derive(Debug, Clone)]
pub struct Token {
    /// The token's key.
    pub key: String,
    /// Appeared (true) or went (false).
    pub alive: bool,
    /// When it was heard.
    pub at: Instant,
}

/// An open session with its subscribers and their queue.
pub struct Listener {
    /// The session.
    pub session: zenoh::Session,
    subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    tokens: Vec<zenoh::pubsub::Subscriber<()>>,
    /// Every sample received, in order.
    pub rx: UnboundedReceiver<Incoming>,
}

impl std::fmt::Debug for Listener {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Listener({} subscribers)", self.subscribers.len())
    }
}

/// Opens a session and subscribes to `keys`.
pub async fn listen(zenoh: &ZenohConfig, keys: &[String]) -> Result<Listener> {
    let session = zenoh::open(zenoh.to_zenoh()?)
        .await
        .map_err(|e| Error::Zenoh(e.to_string()))?;
    let (tx, rx) = tokio::sync::mpsc::unbounded_channel();
    let mut subscribers = Vec::new();
    for key in keys {
        let tx = tx.clone();
        let sub = session
            .declare_subscriber(key.as_str())
            .callback(move |sample| {
                let _ = tx.send(Incoming {
                    topic: sample.key_expr().as_str().to_owned(),
                    unix_ns: tellegen_transport::unix_now_ns(),
                    at: Instant::now(),
                    payload: sample.payload().to_bytes().into_owned(),
                });
            })
            .await
            .map_err(|e| Error::Zenoh(format!("subscribing to {key}: {e}")))?;
        subscribers.push(sub);
    }
    Ok(Listener {
        session,
        subscribers,
        tokens: Vec::new(),
        rx,
    })
}

impl Listener {
    /// Watches the liveliness tokens under `key`, those already declared first.
    pub async fn liveliness(&mut self, key: &str) -> Result<UnboundedReceiver<Token>> {
        let (tx, rx) = tokio::sync::mpsc::unbounded_channel();
        let sub = self
            .session
            .liveliness()
            .declare_subscriber(key)
            .history(true)
            .callback(move |sample| {
                let _ = tx.send(Token {
                    key: sample.key_expr().as_str().to_owned(),
                    alive: sample.kind() == zenoh::sample::SampleKind::Put,
                    at: Instant::now(),
                });
            })
            .await
            .map_err(|e| Error::Zenoh(format!("watching liveliness {key}: {e}")))?;
        self.tokens.push(sub);
        Ok(rx)
    }

    /// Stops the subscriptions; what is queued stays in `rx`.
    pub async fn unsubscribe(&mut self) -> Result<()> {
        for sub in self.subscribers.drain(..) {
            sub.undeclare()
                .await
                .map_err(|e| Error::Zenoh(e.to_string()))?;
        }
        for sub in self.tokens.drain(..) {
            sub.undeclare()
                .await
                .map_err(|e| Error::Zenoh(e.to_string()))?;
        }
        Ok(())
    }

    /// Undeclare the subscribers and close the session.
    pub async fn close(mut self) -> Result<()> {
        self.unsubscribe().await?;
        self.session
            .close()
            .await
            .map_err(|e| Error::Zenoh(e.to_string()))
    }
}

/// What a live view is fed from: the monitoring topics and the processes' liveliness tokens.
#[derive(Debug)]
pub struct Feed {
    /// The samples' listener.
    pub listener: Listener,
    tokens: UnboundedReceiver<Token>,
}

impl Feed {
    /// Subscribes to `keys` and watches the liveliness tokens under `tokens`.
    pub async fn open(zenoh: &ZenohConfig, keys: &[String], tokens: &str) -> Result<Feed> {
        let mut listener = listen(zenoh, keys).await?;
        let tokens = listener.liveliness(tokens).await?;
        Ok(Feed { listener, tokens })
    }

    /// Takes everything queued into `view`.
    pub fn drain(&mut self, view: &mut View) {
        while let Ok(t) = self.tokens.try_recv() {
            view.token(&t.key, t.alive);
        }
        while let Ok(m) = self.listener.rx.try_recv() {
            view.update(&m.payload, m.at);
        }
    }
}
