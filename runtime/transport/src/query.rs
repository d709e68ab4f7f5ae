//! Requests and their answers: [`Queryable`], [`Request`] and [`Node::request`]'s body.

use std::marker::PhantomData;
use std::sync::atomic::{AtomicU64, Ordering};

use tellegen_msgs::{Key, Message, decode, encode};
use zenoh::handlers::FifoChannelHandler;

use crate::{Error, Result};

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
            .map_err(Error::Zenoh)?;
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
        Ok(sample) => decode::<Resp>(&sample.payload().to_bytes()).map_err(|error| Error::Reply {
            key: key.as_str().to_owned(),
            error,
        }),
        Err(e) => Err(Error::Refused {
            key: key.as_str().to_owned(),
            message: String::from_utf8_lossy(&e.payload().to_bytes()).into_owned(),
        }),
    }
}

/// Requests of type `Req`, answered with `Resp`; undecodable requests are answered with an error
/// reply and counted.
pub struct Queryable<Req, Resp> {
    pub(crate) inner: zenoh::query::Queryable<FifoChannelHandler<zenoh::query::Query>>,
    pub(crate) key: String,
    pub(crate) rejected: AtomicU64,
    pub(crate) _t: PhantomData<fn(Req) -> Resp>,
}

impl<Req, Resp> std::fmt::Debug for Queryable<Req, Resp> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Queryable({})", self.key)
    }
}

/// One pending request: read it with [`Request::body`], answer with [`Request::reply`].
#[derive(Debug)]
pub struct Request<Req, Resp> {
    pub(crate) query: zenoh::query::Query,
    pub(crate) body: Req,
    pub(crate) _t: PhantomData<fn() -> Resp>,
}

impl<Req: Message, Resp: Message> Request<Req, Resp> {
    /// The request, decoded.
    pub fn body(&self) -> &Req {
        &self.body
    }

    /// Answer it with `resp`.
    pub async fn reply(self, resp: &Resp) -> Result<()> {
        let key = self.query.key_expr().clone();
        self.query
            .reply(key, encode(resp))
            .await
            .map_err(Error::Zenoh)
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
