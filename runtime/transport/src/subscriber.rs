//! Typed subscribers: [`Subscriber`] and what it has seen ([`SubscriberStats`]).

use std::collections::VecDeque;
use std::hash::{Hash, Hasher};
use std::marker::PhantomData;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use tellegen_msgs::{DecodeError, Message, decode, decode_into};

use crate::local::{Buffers, Incoming, LocalSubscription, Path};
use crate::{Error, Result};

/// Messages a subscriber queues before it counts further arrivals as dropped.
pub(crate) const SUBSCRIBER_QUEUE: usize = 256;
/// Recent payload hashes a dual-path subscriber remembers to drop the second copy of a message.
pub(crate) const DEDUPE_WINDOW: usize = 64;

#[derive(Debug, Default)]
pub(crate) struct Counters {
    pub(crate) rejected: AtomicU64,
    pub(crate) dropped: AtomicU64,
    pub(crate) duplicates: AtomicU64,
    pub(crate) via_zenoh: AtomicU64,
    pub(crate) via_local: AtomicU64,
}

/// What a subscriber has seen (see [`Subscriber::stats`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SubscriberStats {
    /// Delivered messages that came over Zenoh.
    pub via_zenoh: u64,
    /// Delivered messages that came over iceoryx2 shared memory.
    pub via_local: u64,
    /// Payloads that did not decode as `T` (logged).
    pub rejected: u64,
    /// Arrivals lost because the subscriber's queue was full (the reader is too slow).
    pub dropped: u64,
    /// Second copies of a message that arrived over both transports.
    pub duplicates: u64,
}

/// Receives messages of type `T`; payloads that do not decode are logged, counted and skipped.
pub struct Subscriber<T> {
    pub(crate) rx: flume::Receiver<Incoming>,
    /// Buffers of messages taken, back to the receiving threads.
    pub(crate) spare: Buffers,
    pub(crate) _zenoh: Option<zenoh::pubsub::Subscriber<()>>,
    pub(crate) _local: Option<LocalSubscription>,
    /// Hashes of the latest payloads, when a message can arrive twice (mode `auto`).
    pub(crate) dedupe: Option<Mutex<VecDeque<u64>>>,
    pub(crate) key: String,
    pub(crate) counters: Arc<Counters>,
    pub(crate) _t: PhantomData<fn() -> T>,
}

impl<T: Message> Subscriber<T> {
    /// Whether `incoming` is the second copy of a message (mode `auto`).
    fn duplicate(&self, incoming: &Incoming) -> bool {
        let Some(window) = &self.dedupe else {
            return false;
        };
        let mut h = std::hash::DefaultHasher::new();
        incoming.bytes.hash(&mut h);
        let h = h.finish();
        let mut w = window.lock().unwrap_or_else(|p| p.into_inner());
        if w.contains(&h) {
            self.counters.duplicates.fetch_add(1, Ordering::Relaxed);
            return true;
        }
        if w.len() == DEDUPE_WINDOW {
            w.pop_front();
        }
        w.push_back(h);
        false
    }

    /// Count a decoded message or a refused payload; the buffer goes back to the pool.
    fn taken<R>(
        &self,
        incoming: Incoming,
        decoded: std::result::Result<R, DecodeError>,
    ) -> Option<R> {
        let r = match decoded {
            Ok(m) => {
                let c = match incoming.path {
                    Path::Zenoh => &self.counters.via_zenoh,
                    Path::Local => &self.counters.via_local,
                };
                c.fetch_add(1, Ordering::Relaxed);
                Some(m)
            }
            Err(e) => {
                self.counters.rejected.fetch_add(1, Ordering::Relaxed);
                tracing::warn!(key = %self.key, path = ?incoming.path, "dropped a payload that is not a {}: {e}", T::NAME);
                None
            }
        };
        let _ = self.spare.push(incoming.bytes);
        r
    }

    fn accept(&self, incoming: Incoming) -> Option<T> {
        if self.duplicate(&incoming) {
            let _ = self.spare.push(incoming.bytes);
            return None;
        }
        let decoded = decode::<T>(&incoming.bytes);
        self.taken(incoming, decoded)
    }

    /// The next valid message.
    pub async fn recv(&self) -> Result<T> {
        loop {
            let incoming = self.rx.recv_async().await.map_err(|_| Error::Closed {
                key: self.key.clone(),
            })?;
            if let Some(m) = self.accept(incoming) {
                return Ok(m);
            }
        }
    }

    /// A valid message if one is queued.
    pub fn try_recv(&self) -> Option<T> {
        while let Ok(incoming) = self.rx.try_recv() {
            if let Some(m) = self.accept(incoming) {
                return Some(m);
            }
        }
        None
    }

    /// The next valid queued message decoded into `scratch`, reusing its capacity (no allocation
    /// when it has the room), with the moment it arrived (taken by the receiving thread, before
    /// any queueing here: for ages that must not depend on when the queue is read). `None` when
    /// nothing valid is queued; after a refused payload `scratch` may hold a partly decoded
    /// message, so a loop keeps what it holds elsewhere and copies a message only on `Some`.
    pub fn try_recv_into(&self, scratch: &mut T) -> Option<std::time::Instant> {
        while let Ok(incoming) = self.rx.try_recv() {
            if self.duplicate(&incoming) {
                let _ = self.spare.push(incoming.bytes);
                continue;
            }
            let at = incoming.at;
            let decoded = decode_into(&incoming.bytes, scratch);
            if self.taken(incoming, decoded).is_some() {
                return Some(at);
            }
        }
        None
    }

    /// What the subscription received and dropped so far.
    pub fn stats(&self) -> SubscriberStats {
        let c = &self.counters;
        let get = |a: &AtomicU64| a.load(Ordering::Relaxed);
        SubscriberStats {
            via_zenoh: get(&c.via_zenoh),
            via_local: get(&c.via_local),
            rejected: get(&c.rejected),
            dropped: get(&c.dropped),
            duplicates: get(&c.duplicates),
        }
    }
}

impl<T> std::fmt::Debug for Subscriber<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Subscriber({})", self.key)
    }
}
