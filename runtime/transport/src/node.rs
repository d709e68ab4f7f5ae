//! The session of one process ([`Node`]): it opens the typed publishers, subscribers, queryables
//! and the liveliness watchdog of the sibling modules.

use std::collections::VecDeque;
use std::marker::PhantomData;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use crossbeam_queue::ArrayQueue;
use tellegen_msgs::{Header, Key, Message, RobotId, Source, keys};
use zenoh::Wait;
use zenoh::sample::Sample;

use crate::local::{Buffers, Incoming, LocalNode, Path, filled};
use crate::publisher::{Handoff, LoopPublisher, Publisher};
use crate::query::{Queryable, request};
use crate::subscriber::{Counters, SUBSCRIBER_QUEUE, Subscriber};
use crate::watchdog::Watchdog;
use crate::{Error, Local, Result, TransportConfig};

/// The wall clock now, in nanoseconds since the Unix epoch (0 for a clock set before it): the
/// receive times of recordings and monitors, and the stamps of ROS messages.
pub fn unix_now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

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
        let session = zenoh::open(zenoh.to_zenoh()?).await.map_err(Error::Zenoh)?;
        let token = session
            .liveliness()
            .declare_token(keys::alive(&robot, source, instance))
            .await
            .map_err(Error::Zenoh)?;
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

    /// The robot whose keys this node uses.
    pub fn robot(&self) -> &RobotId {
        &self.stamp.robot
    }

    /// The header maker, for a loop thread.
    pub fn stamp(&self) -> Stamp {
        self.stamp.clone()
    }

    /// The node's Zenoh session (for what the node does not wrap: liveliness, raw keys).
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
            .map_err(Error::Zenoh)?;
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
        let spawn = Error::SenderThread;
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
            inner.put(b).wait().map_err(Error::Zenoh)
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
                .map_err(Error::Zenoh)?;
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
            .map_err(Error::Zenoh)?;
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
            .map_err(Error::Zenoh)?;
        Ok(Watchdog {
            inner,
            alive: Mutex::new(std::collections::BTreeSet::new()),
        })
    }

    /// Close the session (the liveliness token goes with it).
    pub async fn close(self) -> Result<()> {
        CLOSING.store(true, Ordering::Release);
        self.session.close().await.map_err(Error::Zenoh)
    }
}

/// Set once this process closes a session ([`Node::close`], at its end).
static CLOSING: AtomicBool = AtomicBool::new(false);

/// Whether `meta` is Zenoh's own session log while this process closes its session, for a log
/// filter to leave out: Zenoh 1.10 empties a session's key-expression tables before it closes
/// its links (`close_inner` in `zenoh/src/api/session.rs`), and logs each message that a peer
/// sent in between as an ERROR, "Received Data for unknown expr_id: N". Nothing is lost that the
/// closing process would still have read.
pub fn closing_noise(meta: &tracing::Metadata<'_>) -> bool {
    meta.target() == "zenoh::api::session" && closing()
}

/// Whether this process has begun to close its session ([`Node::close`]).
pub(crate) fn closing() -> bool {
    CLOSING.load(Ordering::Acquire)
}
