//! Sessions, typed publishers and subscribers, liveliness.

use std::collections::VecDeque;
use std::hash::{Hash, Hasher};
use std::marker::PhantomData;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use crossbeam_queue::ArrayQueue;
use tellegen_msgs::{
    Header, Key, Message, RobotId, Source, decode, decode_into, encode, encode_into, keys,
};
use zenoh::Wait;
use zenoh::handlers::FifoChannelHandler;
use zenoh::sample::{Sample, SampleKind};

use crate::local::{Buffers, Incoming, LocalNode, LocalPublisher, LocalSubscription, Path, filled};
use crate::{Error, Local, Result, TransportConfig};
use tellegen_msgs::DecodeError;

/// Messages a subscriber queues before it counts further arrivals as dropped.
const SUBSCRIBER_QUEUE: usize = 256;
/// Recent payload hashes a dual-path subscriber remembers to drop the second copy of a message.
const DEDUPE_WINDOW: usize = 64;

/// One process's connection: a Zenoh session (and an iceoryx2 node unless the control loop is
/// Zenoh only) plus who it is.
pub struct Node {
    session: zenoh::Session,
    local: Option<(Local, LocalNode)>,
    stamp: Stamp,
    _token: zenoh::liveliness::LivelinessToken,
}

/// Who sends and the node's clock: makes message headers. Cloned into loop threads, which
/// stamp their messages without the [`Node`].
#[derive(Debug, Clone)]
pub struct Stamp {
    robot: RobotId,
    source: Source,
    instance: u16,
    epoch: Instant,
}

impl Stamp {
    /// Monotonic nanoseconds since the node opened.
    pub fn now_ns(&self) -> u64 {
        self.epoch.elapsed().as_nanos() as u64
    }

    /// A header for the next message with sequence number `seq`.
    pub fn header(&self, seq: u64) -> Header {
        Header {
            robot: self.robot.to_string(),
            source: self.source,
            instance: self.instance,
            seq,
            stamp_ns: self.now_ns(),
        }
    }

    /// Make `header` (one of [`Stamp::header`]'s) the header of the next message with sequence
    /// number `seq`, in place: a loop's preallocated message is stamped without allocating.
    pub fn restamp(&self, header: &mut Header, seq: u64) {
        header.seq = seq;
        header.stamp_ns = self.now_ns();
    }
}

impl std::fmt::Debug for Node {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Node({}/{}/{}, local {})",
            self.stamp.robot,
            keys::source_name(self.stamp.source),
            self.stamp.instance,
            self.local_mode().as_str()
        )
    }
}

impl Node {
    /// Open the session (after removing stale shared memory of crashed processes, when iceoryx2
    /// is in use) and declare the liveliness token.
    pub async fn open(
        config: &TransportConfig,
        robot: RobotId,
        source: Source,
        instance: u16,
    ) -> Result<Node> {
        let local = match config.local {
            Local::Zenoh => None,
            mode => {
                let name = format!("tellegen-{robot}-{}-{instance}", keys::source_name(source));
                Some((mode, LocalNode::open(&name, config.shm.as_ref())?))
            }
        };
        // on TLS links a process presents its role's certificate unless told otherwise
        let mut zenoh = config.zenoh.clone();
        zenoh
            .identity
            .get_or_insert_with(|| keys::source_name(source).to_owned());
        let session = zenoh::open(zenoh.to_zenoh()?).await.map_err(Error::zenoh)?;
        let token = session
            .liveliness()
            .declare_token(keys::alive(&robot, source, instance))
            .await
            .map_err(Error::zenoh)?;
        Ok(Node {
            session,
            local,
            stamp: Stamp {
                robot,
                source,
                instance,
                epoch: Instant::now(),
            },
            _token: token,
        })
    }

    /// Deliver the iceoryx2 samples of the subscribers made from now on at the control loops'
    /// real-time priority ([`crate::realtime::LOOP_PRIORITY`]), when `realtime`: for the
    /// processes whose loops run real-time. Without it a loop on time can still read a command a
    /// scheduler slice late, behind the machine's normal threads (a browser, a build).
    pub fn with_realtime_readers(mut self, realtime: bool) -> Node {
        if let Some((_, local)) = &mut self.local {
            local.set_reader_priority(realtime.then_some(crate::realtime::LOOP_PRIORITY));
        }
        self
    }

    pub fn robot(&self) -> &RobotId {
        &self.stamp.robot
    }

    /// The header maker, for a loop thread.
    pub fn stamp(&self) -> Stamp {
        self.stamp.clone()
    }

    pub fn session(&self) -> &zenoh::Session {
        &self.session
    }

    /// How this node carries the control-loop topics.
    pub fn local_mode(&self) -> Local {
        self.local.as_ref().map_or(Local::Zenoh, |(m, _)| *m)
    }

    /// The iceoryx2 node, if `key` is a control-loop topic and shared memory is in use.
    fn local_for<T>(&self, key: &Key<T>) -> Option<(Local, &LocalNode)> {
        self.local
            .as_ref()
            .filter(|_| key.control_loop())
            .map(|(m, n)| (*m, n))
    }

    /// Monotonic nanoseconds since the node opened.
    pub fn now_ns(&self) -> u64 {
        self.stamp.now_ns()
    }

    /// A header for the next message with sequence number `seq`.
    pub fn header(&self, seq: u64) -> Header {
        self.stamp.header(seq)
    }

    /// A publisher of `T` on `key`: Zenoh (express: no batching, for latency) always, and iceoryx2
    /// as well for control-loop topics unless the node is Zenoh only.
    pub async fn publisher<T: Message>(&self, key: &Key<T>) -> Result<Publisher<T>> {
        let local = self
            .local_for(key)
            .map(|(_, n)| n.publisher(&key.service_name()))
            .transpose()?;
        let inner = self
            .session
            .declare_publisher(key.as_str().to_owned())
            .express(true)
            .await
            .map_err(Error::zenoh)?;
        Ok(Publisher {
            inner: Arc::new(inner),
            local,
            seq: AtomicU64::new(0),
            _t: PhantomData,
        })
    }

    /// A publisher for a control loop's thread ([`LoopPublisher::put_now`]): the topics of
    /// [`Node::publisher`], each transport's put on a sender thread of its own, started here, so
    /// that a put neither waits on a transport nor allocates.
    pub async fn loop_publisher<T: Message>(&self, key: &Key<T>) -> Result<LoopPublisher<T>> {
        let mut publisher = self.publisher(key).await?;
        let spawn = |e: std::io::Error| Error::Zenoh(format!("starting a sender thread: {e}"));
        let local = match publisher.local.take() {
            Some(l) => {
                // at the loop's priority: the shared-memory copy is the loop's own path
                let priority = self.local.as_ref().and_then(|(_, n)| n.reader_priority());
                let what = format!("{key}: shared memory");
                Some(
                    Handoff::start("iox2-send", what, priority, move |b| l.send(b))
                        .map_err(spawn)?,
                )
            }
            None => None,
        };
        let inner = publisher.inner.clone();
        let what = format!("{key}: Zenoh");
        let zenoh = Handoff::start("zenoh-put", what, None, move |b| {
            inner.put(b).wait().map_err(Error::zenoh)
        })
        .map_err(spawn)?;
        Ok(LoopPublisher {
            publisher,
            local,
            zenoh,
            stamp: self.stamp(),
            scratch: Vec::new(),
        })
    }

    /// A subscriber of `T` on `key`. Control-loop topics come over iceoryx2 (mode `iceoryx2`), or
    /// over both with the second copy dropped (mode `auto`); everything else over Zenoh.
    pub async fn subscriber<T: Message>(&self, key: &Key<T>) -> Result<Subscriber<T>> {
        let local = self.local_for(key);
        let zenoh = !matches!(local, Some((Local::Iceoryx2, _)));
        self.subscribe(
            key.as_str(),
            zenoh,
            local.map(|(_, n)| (n, key.service_name())),
        )
        .await
    }

    async fn subscribe<T: Message>(
        &self,
        key: &str,
        zenoh: bool,
        local: Option<(&LocalNode, String)>,
    ) -> Result<Subscriber<T>> {
        let (tx, rx) = flume::bounded(SUBSCRIBER_QUEUE);
        let counters = Arc::new(Counters::default());
        let spare: Buffers = Arc::new(ArrayQueue::new(SUBSCRIBER_QUEUE));
        let local_sub = match &local {
            Some((n, service)) => {
                let c = counters.clone();
                Some(n.subscribe(service, tx.clone(), spare.clone(), move || {
                    c.dropped.fetch_add(1, Ordering::Relaxed);
                })?)
            }
            None => None,
        };
        let zenoh_sub = if zenoh {
            let c = counters.clone();
            let pool = spare.clone();
            let sub = self
                .session
                .declare_subscriber(key.to_owned())
                .callback(move |sample: Sample| {
                    let bytes = filled(&pool, &sample.payload().to_bytes());
                    if let Err(flume::TrySendError::Full(_)) = tx.try_send(Incoming {
                        bytes,
                        path: Path::Zenoh,
                        at: std::time::Instant::now(),
                    }) {
                        c.dropped.fetch_add(1, Ordering::Relaxed);
                    }
                })
                .await
                .map_err(Error::zenoh)?;
            Some(sub)
        } else {
            None
        };
        let dedupe = (zenoh && local.is_some()).then(|| Mutex::new(VecDeque::new()));
        Ok(Subscriber {
            rx,
            spare,
            _zenoh: zenoh_sub,
            _local: local_sub,
            dedupe,
            key: key.to_owned(),
            counters,
            _t: PhantomData,
        })
    }

    /// Serve requests of type `Req` on `key`, answering with `Resp` (see [`Queryable`]).
    pub async fn queryable<Req: Message, Resp: Message>(
        &self,
        key: &Key<Req>,
    ) -> Result<Queryable<Req, Resp>> {
        let inner = self
            .session
            .declare_queryable(key.as_str().to_owned())
            .await
            .map_err(Error::zenoh)?;
        Ok(Queryable {
            inner,
            key: key.as_str().to_owned(),
            rejected: AtomicU64::new(0),
            _t: PhantomData,
        })
    }

    /// Send `req` to the queryable on `key` and wait up to `timeout` for its answer. While no
    /// queryable is declared on `key` yet (a process that just became live may not have
    /// propagated it), the request is sent again every 20 ms; a queryable that is there but slow
    /// gets the whole remaining time and the request only once.
    pub async fn request<Req: Message, Resp: Message>(
        &self,
        key: &Key<Req>,
        req: &Req,
        timeout: std::time::Duration,
    ) -> Result<Resp> {
        request(&self.session, key, req, timeout).await
    }

    /// Watch the liveliness of every process of this robot.
    pub async fn watchdog(&self) -> Result<Watchdog> {
        let key = keys::alive_wildcard(Some(&self.stamp.robot));
        let inner = self
            .session
            .liveliness()
            .declare_subscriber(key)
            .history(true)
            .await
            .map_err(Error::zenoh)?;
        Ok(Watchdog {
            inner,
            alive: Mutex::new(std::collections::BTreeSet::new()),
        })
    }

    /// Close the session (the liveliness token goes with it).
    pub async fn close(self) -> Result<()> {
        self.session.close().await.map_err(Error::zenoh)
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

impl<T> std::fmt::Debug for Subscriber<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Subscriber({})", self.key)
    }
}

impl std::fmt::Debug for Watchdog {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Watchdog")
    }
}

/// Publishes messages of type `T` on one key; numbers them.
pub struct Publisher<T> {
    inner: Arc<zenoh::pubsub::Publisher<'static>>,
    local: Option<LocalPublisher>,
    seq: AtomicU64,
    _t: PhantomData<fn(T)>,
}

/// A [`Publisher`] for a control loop's thread ([`Node::loop_publisher`]).
pub struct LoopPublisher<T> {
    publisher: Publisher<T>,
    /// The shared-memory copy's sender (control-loop topics, unless Zenoh only).
    local: Option<Handoff>,
    zenoh: Handoff,
    stamp: Stamp,
    /// The message being put, encoded.
    scratch: Vec<u8>,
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
struct Handoff {
    tx: std::sync::mpsc::SyncSender<Vec<u8>>,
    /// Buffers the sender thread is done with (none made yet while `made` is false).
    spare: Buffers,
    made: bool,
    dropped: u64,
    /// The key and the transport, for messages.
    what: String,
}

impl Handoff {
    /// A thread named `name` at `priority` (`SCHED_FIFO`; `None`: normal) calling `put` on each
    /// message handed over; its failures are logged (the first, then every 1000th).
    fn start(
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
                        if failed == 1 || failed.is_multiple_of(1000) {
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
                .map_err(Error::zenoh)?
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
        self.inner.put(bytes).await.map_err(Error::zenoh)
    }

    fn encode_and_send_local(&self, msg: &T) -> Result<Vec<u8>> {
        let bytes = encode(msg);
        if let Some(l) = &self.local {
            l.send(&bytes)?;
        }
        Ok(bytes)
    }
}

#[derive(Debug, Default)]
struct Counters {
    rejected: AtomicU64,
    dropped: AtomicU64,
    duplicates: AtomicU64,
    via_zenoh: AtomicU64,
    via_local: AtomicU64,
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
    rx: flume::Receiver<Incoming>,
    /// Buffers of messages taken, back to the receiving threads.
    spare: Buffers,
    _zenoh: Option<zenoh::pubsub::Subscriber<()>>,
    _local: Option<LocalSubscription>,
    /// Hashes of the latest payloads, when a message can arrive twice (mode `auto`).
    dedupe: Option<Mutex<VecDeque<u64>>>,
    key: String,
    counters: Arc<Counters>,
    _t: PhantomData<fn() -> T>,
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

/// [`Node::request`] on `session` (a task that outlives a borrow of the node holds a clone).
pub(crate) async fn request<Req: Message, Resp: Message>(
    session: &zenoh::Session,
    key: &Key<Req>,
    req: &Req,
    timeout: std::time::Duration,
) -> Result<Resp> {
    let deadline = tokio::time::Instant::now() + timeout;
    let payload = encode(req);
    let reply = loop {
        let remaining = deadline.saturating_duration_since(tokio::time::Instant::now());
        let replies = session
            .get(key.as_str().to_owned())
            .payload(payload.clone())
            .timeout(remaining)
            .await
            .map_err(Error::zenoh)?;
        match replies.recv_async().await {
            Ok(r) => break r,
            Err(_) if remaining > std::time::Duration::from_millis(20) => {
                tokio::time::sleep(std::time::Duration::from_millis(20)).await;
            }
            Err(_) => {
                return Err(Error::NoReply {
                    key: key.as_str().to_owned(),
                    timeout,
                });
            }
        }
    };
    match reply.into_result() {
        Ok(sample) => decode::<Resp>(&sample.payload().to_bytes())
            .map_err(|e| Error::Zenoh(format!("reply on `{key}`: {e}"))),
        Err(e) => Err(Error::Zenoh(format!(
            "`{key}` answered with an error: {}",
            String::from_utf8_lossy(&e.payload().to_bytes())
        ))),
    }
}

/// Requests of type `Req`, answered with `Resp`; undecodable requests are answered with an error
/// reply and counted.
pub struct Queryable<Req, Resp> {
    inner: zenoh::query::Queryable<FifoChannelHandler<zenoh::query::Query>>,
    key: String,
    rejected: AtomicU64,
    _t: PhantomData<fn(Req) -> Resp>,
}

impl<Req, Resp> std::fmt::Debug for Queryable<Req, Resp> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Queryable({})", self.key)
    }
}

/// One pending request: read it with [`Request::body`], answer with [`Request::reply`].
#[derive(Debug)]
pub struct Request<Req, Resp> {
    query: zenoh::query::Query,
    body: Req,
    _t: PhantomData<fn() -> Resp>,
}

impl<Req: Message, Resp: Message> Request<Req, Resp> {
    pub fn body(&self) -> &Req {
        &self.body
    }

    pub async fn reply(self, resp: &Resp) -> Result<()> {
        let key = self.query.key_expr().clone();
        self.query
            .reply(key, encode(resp))
            .await
            .map_err(Error::zenoh)
    }
}

impl<Req: Message, Resp: Message> Queryable<Req, Resp> {
    fn accept(&self, query: zenoh::query::Query) -> Option<Request<Req, Resp>> {
        let bytes = query
            .payload()
            .map(|p| p.to_bytes().into_owned())
            .unwrap_or_default();
        match decode::<Req>(&bytes) {
            Ok(body) => Some(Request {
                query,
                body,
                _t: PhantomData,
            }),
            Err(e) => {
                self.rejected.fetch_add(1, Ordering::Relaxed);
                tracing::warn!(key = %self.key, "rejected a request that is not a {}: {e}", Req::NAME);
                let msg = format!("not a {}: {e}", Req::NAME);
                tokio::spawn(async move {
                    let _ = query.reply_err(msg).await;
                });
                None
            }
        }
    }

    /// The next valid request.
    pub async fn recv(&self) -> Result<Request<Req, Resp>> {
        loop {
            let q = self.inner.recv_async().await.map_err(|_| Error::Closed {
                key: self.key.clone(),
            })?;
            if let Some(r) = self.accept(q) {
                return Ok(r);
            }
        }
    }

    /// A valid request if one is queued.
    pub fn try_recv(&self) -> Option<Request<Req, Resp>> {
        while let Ok(Some(q)) = self.inner.try_recv() {
            if let Some(r) = self.accept(q) {
                return Some(r);
            }
        }
        None
    }

    /// Requests rejected because they did not decode.
    pub fn rejected(&self) -> u64 {
        self.rejected.load(Ordering::Relaxed)
    }
}

/// A peer appeared or vanished.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PeerEvent {
    Alive(String),
    Lost(String),
}

/// Liveliness events of the robot's processes.
pub struct Watchdog {
    inner: zenoh::pubsub::Subscriber<FifoChannelHandler<Sample>>,
    /// The liveliness keys alive as of the events taken so far.
    alive: Mutex<std::collections::BTreeSet<String>>,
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
