//! Typed publishers: [`Publisher`], and [`LoopPublisher`] for a control loop's thread.

use std::marker::PhantomData;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use crossbeam_queue::ArrayQueue;
use tellegen_msgs::{Message, encode, encode_into};

use crate::local::{Buffers, LocalPublisher};
use crate::node::Stamp;
use crate::{Error, Result};

/// Publishes messages of type `T` on one key; numbers them.
pub struct Publisher<T> {
    pub(crate) inner: Arc<zenoh::pubsub::Publisher<'static>>,
    pub(crate) local: Option<LocalPublisher>,
    pub(crate) seq: AtomicU64,
    pub(crate) _t: PhantomData<fn(T)>,
}

/// A [`Publisher`] for a control loop's thread ([`crate::Node::loop_publisher`]).
pub struct LoopPublisher<T> {
    pub(crate) publisher: Publisher<T>,
    /// The shared-memory copy's sender (control-loop topics, unless Zenoh only).
    pub(crate) local: Option<Handoff>,
    pub(crate) zenoh: Handoff,
    pub(crate) stamp: Stamp,
    /// The message being put, encoded.
    pub(crate) scratch: Vec<u8>,
}

impl<T> std::fmt::Debug for LoopPublisher<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Loop{:?}", self.publisher)
    }
}

/// Messages a control loop may have on their way to one transport before further ones are
/// dropped (and counted): 128 ms at 500 Hz. Also the number of buffers that carry them.
const LOOP_QUEUE: usize = 64;

/// A control loop's hand-off to a transport: a sender thread that puts a copy of each encoded
/// message, then hands its buffer back. The loop thread touches neither transport: a Zenoh put
/// can wait on Zenoh's locks and queues (0.5-1.3 ms was seen on a loaded two-core machine, with
/// the loop's next cycle late for it), and iceoryx2 0.10 allocates a shared-state block for
/// every sample it loans (eclipse-iceoryx/iceoryx2#101) and maps a subscriber's memory on the
/// sending thread when one connects. The buffers are made with the first message
/// ([`LOOP_QUEUE`] of them, each with room for twice its size) and the queue (`std`'s bounded
/// channel) has its slots from the start: handing over allocates nothing; when every buffer is on
/// its way the copy is dropped and counted, as when the queue is full.
pub(crate) struct Handoff {
    pub(crate) tx: std::sync::mpsc::SyncSender<Vec<u8>>,
    /// Buffers the sender thread is done with (none made yet while `made` is false).
    pub(crate) spare: Buffers,
    pub(crate) made: bool,
    pub(crate) dropped: u64,
    /// The key and the transport, for messages.
    pub(crate) what: String,
}

impl Handoff {
    /// A thread named `name` at `priority` (`SCHED_FIFO`; `None`: normal) calling `put` on each
    /// message handed over; its failures are logged (the first, then every 1000th).
    pub(crate) fn start(
        name: &str,
        what: String,
        priority: Option<u8>,
        mut put: impl FnMut(&[u8]) -> Result<()> + Send + 'static,
    ) -> std::io::Result<Handoff> {
        let (tx, rx) = std::sync::mpsc::sync_channel::<Vec<u8>>(LOOP_QUEUE);
        let spare: Buffers = Arc::new(ArrayQueue::new(LOOP_QUEUE));
        let back = spare.clone();
        let thread_what = what.clone();
        std::thread::Builder::new()
            .name(name.into())
            .spawn(move || {
                match priority {
                    Some(p) => {
                        if let Err(e) = crate::realtime::promote_current_thread(p) {
                            tracing::debug!("{thread_what}: sender at normal priority: {e}");
                        }
                    }
                    // started from a loop thread, it would inherit SCHED_FIFO
                    None => crate::realtime::demote_current_thread(),
                }
                let mut failed = 0u64;
                // ends when the loop publisher (the only sender) is dropped
                while let Ok(bytes) = rx.recv() {
                    if let Err(e) = put(&bytes) {
                        failed += 1;
                        // (a put that meets the session this process is closing is no fault)
                        if crate::node::closing() {
                            tracing::debug!("{thread_what}: put failed as the session closes: {e}");
                        } else if failed == 1 || failed.is_multiple_of(1000) {
                            tracing::warn!("{thread_what}: put failed ({failed} in all): {e}");
                        }
                    }
                    let _ = back.push(bytes);
                }
            })?;
        Ok(Handoff {
            tx,
            spare,
            made: false,
            dropped: 0,
            what,
        })
    }

    /// Hand a copy of `bytes` over.
    fn send(&mut self, bytes: &[u8]) {
        if !self.made {
            self.made = true;
            for _ in 0..LOOP_QUEUE {
                let _ = self
                    .spare
                    .push(Vec::with_capacity(2 * bytes.len().max(128)));
            }
        }
        let queued = match self.spare.pop() {
            Some(mut buf) => {
                buf.clear();
                buf.extend_from_slice(bytes);
                self.tx.try_send(buf).is_ok()
            }
            None => false,
        };
        if !queued {
            self.dropped += 1;
            if self.dropped == 1 || self.dropped.is_multiple_of(1000) {
                tracing::warn!(
                    "{}: the transport falls behind this loop: {} message(s) not published",
                    self.what,
                    self.dropped
                );
            }
        }
    }
}

impl<T: Message> LoopPublisher<T> {
    /// [`Publisher::put`] from a control loop's thread, never waiting on a transport and, from
    /// the second message on, not allocating (the first sizes the buffers): `msg` (one of the
    /// loop's preallocated messages, its header from [`Stamp::header`]) is stamped in place with
    /// this publisher's next sequence number and the node's clock, encoded, and handed to the
    /// sender threads of shared memory (if in use) and of Zenoh. What cannot be handed over is
    /// counted and logged, as are the transports' failures: a put never fails the loop.
    pub fn put_now(&mut self, msg: &mut T) {
        self.stamp
            .restamp(msg.header_mut(), self.publisher.next_seq());
        encode_into(msg, &mut self.scratch);
        if let Some(local) = &mut self.local {
            local.send(&self.scratch);
        }
        self.zenoh.send(&self.scratch);
    }
}

impl<T: Message> Publisher<T> {
    /// The next sequence number (use it in the header).
    pub fn next_seq(&self) -> u64 {
        self.seq.fetch_add(1, Ordering::Relaxed)
    }

    /// Wait up to `timeout` until a Zenoh subscriber matches this publisher (a message put before
    /// that is not delivered to it).
    pub async fn wait_subscribed(&self, timeout: std::time::Duration) -> Result<()> {
        let deadline = tokio::time::Instant::now() + timeout;
        loop {
            if self
                .inner
                .matching_status()
                .await
                .map_err(Error::Zenoh)?
                .matching()
            {
                return Ok(());
            }
            if tokio::time::Instant::now() >= deadline {
                return Err(Error::NoSubscriber {
                    key: self.inner.key_expr().to_string(),
                    timeout,
                });
            }
            tokio::time::sleep(std::time::Duration::from_millis(10)).await;
        }
    }

    /// Encode once; send over shared memory (if in use), then over Zenoh.
    pub async fn put(&self, msg: &T) -> Result<()> {
        let bytes = self.encode_and_send_local(msg)?;
        self.inner.put(bytes).await.map_err(Error::Zenoh)
    }

    fn encode_and_send_local(&self, msg: &T) -> Result<Vec<u8>> {
        let bytes = encode(msg);
        if let Some(l) = &self.local {
            l.send(&bytes)?;
        }
        Ok(bytes)
    }
}

impl<T> std::fmt::Debug for Publisher<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Publisher({}{})",
            self.inner.key_expr(),
            if self.local.is_some() {
                ", iceoryx2"
            } else {
                ""
            }
        )
    }
}
