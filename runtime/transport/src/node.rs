//! Sessions, typed publishers and subscribers, liveliness.

use std::marker::PhantomData;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use tellegen_msgs::{Header, Key, Message, RobotId, Source, decode, encode, keys};
use zenoh::handlers::FifoChannelHandler;
use zenoh::sample::{Sample, SampleKind};

use crate::{Error, Result, ZenohConfig};

/// One process's connection: a Zenoh session plus who it is.
pub struct Node {
    session: zenoh::Session,
    robot: RobotId,
    source: Source,
    instance: u16,
    epoch: Instant,
    _token: zenoh::liveliness::LivelinessToken,
}

impl std::fmt::Debug for Node {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Node({}/{}/{})",
            self.robot,
            keys::source_name(self.source),
            self.instance
        )
    }
}

/// The liveliness key of a process.
pub fn alive_key(robot: &RobotId, source: Source, instance: u16) -> String {
    format!(
        "{}/{robot}/ctl/alive/{}/{instance}",
        keys::ROOT,
        keys::source_name(source)
    )
}

impl Node {
    /// Open the session and declare the liveliness token.
    pub async fn open(
        config: &ZenohConfig,
        robot: RobotId,
        source: Source,
        instance: u16,
    ) -> Result<Node> {
        let session = zenoh::open(config.to_zenoh()?)
            .await
            .map_err(Error::zenoh)?;
        let token = session
            .liveliness()
            .declare_token(alive_key(&robot, source, instance))
            .await
            .map_err(Error::zenoh)?;
        Ok(Node {
            session,
            robot,
            source,
            instance,
            epoch: Instant::now(),
            _token: token,
        })
    }

    pub fn robot(&self) -> &RobotId {
        &self.robot
    }

    pub fn session(&self) -> &zenoh::Session {
        &self.session
    }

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

    /// A publisher of `T` on `key` (express: no batching, for latency).
    pub async fn publisher<T: Message>(&self, key: &Key<T>) -> Result<Publisher<T>> {
        let inner = self
            .session
            .declare_publisher(key.as_str().to_owned())
            .express(true)
            .await
            .map_err(Error::zenoh)?;
        Ok(Publisher {
            inner,
            seq: AtomicU64::new(0),
            _t: PhantomData,
        })
    }

    /// A subscriber of `T` on `key` (or on a wildcard of keys of type `T`).
    pub async fn subscriber<T: Message>(&self, key: &str) -> Result<Subscriber<T>> {
        let inner = self
            .session
            .declare_subscriber(key.to_owned())
            .await
            .map_err(Error::zenoh)?;
        Ok(Subscriber {
            inner,
            key: key.to_owned(),
            rejected: Arc::new(AtomicU64::new(0)),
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

    /// Send `req` to the queryable on `key` and wait up to `timeout` for its answer.
    pub async fn request<Req: Message, Resp: Message>(
        &self,
        key: &Key<Req>,
        req: &Req,
        timeout: std::time::Duration,
    ) -> Result<Resp> {
        let replies = self
            .session
            .get(key.as_str().to_owned())
            .payload(encode(req))
            .timeout(timeout)
            .await
            .map_err(Error::zenoh)?;
        let reply = replies.recv_async().await.map_err(|_| Error::NoReply {
            key: key.as_str().to_owned(),
            timeout,
        })?;
        match reply.into_result() {
            Ok(sample) => decode::<Resp>(&sample.payload().to_bytes())
                .map_err(|e| Error::Zenoh(format!("reply on `{key}`: {e}"))),
            Err(e) => Err(Error::Zenoh(format!(
                "`{key}` answered with an error: {}",
                String::from_utf8_lossy(&e.payload().to_bytes())
            ))),
        }
    }

    /// Watch the liveliness of every process of this robot.
    pub async fn watchdog(&self) -> Result<Watchdog> {
        let key = format!("{}/{}/ctl/alive/**", keys::ROOT, self.robot);
        let inner = self
            .session
            .liveliness()
            .declare_subscriber(key)
            .history(true)
            .await
            .map_err(Error::zenoh)?;
        Ok(Watchdog { inner })
    }

    /// Close the session (the liveliness token goes with it).
    pub async fn close(self) -> Result<()> {
        self.session.close().await.map_err(Error::zenoh)
    }
}

impl<T> std::fmt::Debug for Publisher<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Publisher({})", self.inner.key_expr())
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
    inner: zenoh::pubsub::Publisher<'static>,
    seq: AtomicU64,
    _t: PhantomData<fn(T)>,
}

impl<T: Message> Publisher<T> {
    /// The next sequence number (use it in the header).
    pub fn next_seq(&self) -> u64 {
        self.seq.fetch_add(1, Ordering::Relaxed)
    }

    /// Encode and send.
    pub async fn put(&self, msg: &T) -> Result<()> {
        self.inner.put(encode(msg)).await.map_err(Error::zenoh)
    }
}

/// Receives messages of type `T`; payloads that do not decode are logged, counted and skipped.
pub struct Subscriber<T> {
    inner: zenoh::pubsub::Subscriber<FifoChannelHandler<Sample>>,
    key: String,
    rejected: Arc<AtomicU64>,
    _t: PhantomData<fn() -> T>,
}

impl<T: Message> Subscriber<T> {
    fn accept(&self, sample: &Sample) -> Option<T> {
        match decode::<T>(&sample.payload().to_bytes()) {
            Ok(m) => Some(m),
            Err(e) => {
                self.rejected.fetch_add(1, Ordering::Relaxed);
                tracing::warn!(key = %sample.key_expr(), "dropped a payload that is not a {}: {e}", T::NAME);
                None
            }
        }
    }

    /// The next valid message.
    pub async fn recv(&self) -> Result<T> {
        loop {
            let sample = self.inner.recv_async().await.map_err(|_| Error::Closed {
                key: self.key.clone(),
            })?;
            if let Some(m) = self.accept(&sample) {
                return Ok(m);
            }
        }
    }

    /// A valid message if one is queued.
    pub fn try_recv(&self) -> Option<T> {
        while let Ok(Some(sample)) = self.inner.try_recv() {
            if let Some(m) = self.accept(&sample) {
                return Some(m);
            }
        }
        None
    }

    /// Payloads dropped because they did not decode.
    pub fn rejected(&self) -> u64 {
        self.rejected.load(Ordering::Relaxed)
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
}

impl Watchdog {
    /// Wait until a process whose liveliness key ends with `suffix` (e.g. `torque/0`) is alive.
    pub async fn wait_alive(&self, suffix: &str, timeout: std::time::Duration) -> Result<()> {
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
        Ok(match s.kind() {
            SampleKind::Put => PeerEvent::Alive(key),
            SampleKind::Delete => PeerEvent::Lost(key),
        })
    }
}
