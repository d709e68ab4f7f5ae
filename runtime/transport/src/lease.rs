//! One commander per robot: a lease granted by the process the commands go to.
//!
//! The [`Grantor`] (the bridge for torque commands, `keys::torque_lease`; the setpoints'
//! consumer for setpoints, `keys::setpoint_lease`) serves a queryable on a lease key. A
//! request with token 0, or with a token that is no longer the current one, asks for the lease:
//! it is granted, as a new random token, when nobody holds it or the holder let it lapse (no
//! renewal for a [`Grantor::TERM`], or its process's liveliness token vanished: a crashed holder's
//! successor need not wait out the term); otherwise it is refused, naming the holder. A request with
//! the current token renews it. The grantor's loop reads the current token
//! ([`Grantor::view`], 0 while nobody holds it) and applies only the commands that carry it.
//!
//! The [`Holder`] (the torque process, the planner) asks for the lease until it is granted and renews it
//! several times per term; its loop stamps every command with [`Holder::token`] (0: no lease,
//! command nothing). A holder that stops gives the lease back ([`Holder::release`]): the grantor
//! records the token as released on purpose ([`LeaseView::given_back`]), so that its loop can tell
//! an orderly end from a lost commander. It keeps a token only as long as the grantor does at most (a term from the
//! last request it sent that was granted), and takes a new one when a restarted grantor no
//! longer knows its old one. A holder refused for longer than a term meets a live holder: it
//! reports it ([`Holder::refused`]), and its process stops with that message.
//!
//! The token is a capability, not a secret from the set's own processes: it travels in every
//! command, so whoever can read the commands can copy it. It keeps accidents (a second torque
//! process, a replay, a second set) from commanding; against a hostile process it holds only
//! where that process cannot read the commands (Zenoh's access control on a secured set whose
//! control loop runs over Zenoh, docs/security.md).

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use tellegen_msgs::{Header, LeaseReply, LeaseRequest, Source, keys};
use tokio::sync::watch;
use tokio::task::JoinHandle;
use tokio::time::Instant;

use crate::query::request;
use crate::{Error, Key, Node, PeerEvent, Result, Stamp};

/// Whether a message stamped with `token` carries the lease whose current token is `current`
/// (0: nobody holds it, and nothing carries it).
pub fn carries(current: u64, token: u64) -> bool {
    current != 0 && token == current
}

/// A lease as the loop that applies its holder's messages reads it, without locks: the current
/// token and the one its holder last gave back. Made before the [`Grantor`] that keeps it
/// ([`Grantor::serve_into`]); until then nothing carries it.
#[derive(Debug, Clone, Default)]
pub struct LeaseView {
    current: Arc<AtomicU64>,
    released: Arc<AtomicU64>,
}

impl LeaseView {
    /// The current token (0: nobody holds the lease).
    pub fn current(&self) -> u64 {
        self.current.load(Ordering::Acquire)
    }

    /// Whether a message stamped with `token` carries the lease ([`carries`]).
    pub fn carries(&self, token: u64) -> bool {
        carries(self.current(), token)
    }

    /// Whether `token` is the lease its holder gave back ([`Holder::release`]): a message of a
    /// holder that stopped in order (one still in flight as it stopped, or the last one it
    /// sent), not a foreign one.
    pub fn given_back(&self, token: u64) -> bool {
        token != 0 && token == self.released.load(Ordering::Acquire)
    }
}

/// Who holds the lease, since when it was last renewed.
struct Held {
    token: u64,
    source: Source,
    instance: u16,
    renewed: Instant,
}

/// The holder as logs name it: `torque/0`.
impl std::fmt::Display for Held {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", keys::source_name(self.source), self.instance)
    }
}

/// What the grantor answers `req` at `now`, updating `held`.
fn decide(held: &mut Option<Held>, req: &Header, token: u64, now: Instant) -> Result<u64, String> {
    match held {
        Some(h) if now.duration_since(h.renewed) <= Grantor::TERM => {
            if token == h.token {
                h.renewed = now;
                Ok(token)
            } else {
                let ago = now.duration_since(h.renewed).as_secs_f64() * 1e3;
                Err(format!("{h} (renewed {ago:.0} ms ago)"))
            }
        }
        _ => {
            let token = new_token();
            *held = Some(Held {
                token,
                source: req.source,
                instance: req.instance,
                renewed: now,
            });
            Ok(token)
        }
    }
}

/// A random token, never 0 (0 means "none").
fn new_token() -> u64 {
    loop {
        let mut b = [0u8; 8];
        // the OS's generator; without it no lease can be granted safely
        getrandom::fill(&mut b).expect("the operating system's random number generator failed");
        let t = u64::from_le_bytes(b);
        if t != 0 {
            return t;
        }
    }
}

/// Grants the lease on one key (see the module).
#[derive(Debug)]
pub struct Grantor {
    view: LeaseView,
    task: JoinHandle<()>,
}

impl Grantor {
    /// How long a lease holds without renewal.
    pub const TERM: Duration = Duration::from_millis(500);

    /// Serve the lease on `key` from `node`'s session.
    pub async fn serve(node: &Node, key: &Key<LeaseRequest>) -> Result<Grantor> {
        Grantor::serve_into(node, key, LeaseView::default()).await
    }

    /// [`Grantor::serve`], keeping `view` (made before the grantor: a loop that starts first
    /// reads no lease until it serves).
    pub async fn serve_into(
        node: &Node,
        key: &Key<LeaseRequest>,
        view: LeaseView,
    ) -> Result<Grantor> {
        let queryable = node.queryable::<LeaseRequest, LeaseReply>(key).await?;
        // a holder whose session ends (a crash closes its links) loses the lease at once: its
        // restarted successor commands without waiting out the term
        let peers = node.watchdog().await?;
        let robot = node.robot().clone();
        view.current.store(0, Ordering::Release);
        let shared = view.current.clone();
        let given_back = view.released.clone();
        let stamp = node.stamp();
        let key = key.as_str().to_owned();
        let task = tokio::spawn(async move {
            let mut held: Option<Held> = None;
            let mut seq = 0;
            loop {
                let lapse = held.as_ref().map(|h| h.renewed + Grantor::TERM);
                let request = tokio::select! {
                    r = queryable.recv() => match r {
                        Ok(r) => r,
                        Err(_) => break,
                    },
                    event = peers.next() => {
                        // the session closed: so did the queryable
                        let Ok(event) = event else { break };
                        if let (PeerEvent::Lost(alive), Some(h)) = (&event, &held)
                            && *alive == keys::alive(&robot, h.source, h.instance)
                        {
                            tracing::warn!(%key, "the holder of the lease, {h}, is gone: commands refused until it is granted again");
                            held = None;
                            shared.store(0, Ordering::Release);
                        }
                        continue;
                    }
                    _ = tokio::time::sleep_until(lapse.unwrap_or_else(Instant::now)), if lapse.is_some() => {
                        if let Some(h) = held.take() {
                            tracing::warn!(%key, "the lease of {h} lapsed: commands refused until it is granted again");
                        }
                        shared.store(0, Ordering::Release);
                        continue;
                    }
                };
                let req = request.body();
                seq += 1;
                let answer = if req.release {
                    // the holder stops: its lease ends now, on purpose (answered with no token)
                    if let Some(h) = held.take_if(|h| h.token == req.token) {
                        tracing::info!(%key, "lease given back by {h}");
                        given_back.store(h.token, Ordering::Release);
                    }
                    Ok(0)
                } else {
                    let before = held.as_ref().map(|h| h.token);
                    let answer = decide(&mut held, &req.header, req.token, Instant::now());
                    if let (Ok(t), Some(h)) = (&answer, &held)
                        && before != Some(*t)
                    {
                        tracing::info!(%key, "lease granted to {h}");
                    }
                    if let Err(holder) = &answer {
                        tracing::warn!(%key, "lease refused to {}/{}: held by {holder}", keys::source_name(req.header.source), req.header.instance);
                    }
                    answer
                };
                shared.store(held.as_ref().map_or(0, |h| h.token), Ordering::Release);
                let reply = LeaseReply {
                    header: stamp.header(seq),
                    token: *answer.as_ref().unwrap_or(&0),
                    refused: answer.err(),
                };
                let _ = request.reply(&reply).await;
            }
        });
        Ok(Grantor { view, task })
    }

    /// The lease as the loop that applies commands reads it.
    pub fn view(&self) -> LeaseView {
        self.view.clone()
    }
}

impl Drop for Grantor {
    fn drop(&mut self) {
        self.task.abort();
    }
}

/// Holds the lease on one key (see the module).
#[derive(Debug)]
pub struct Holder {
    token: Arc<AtomicU64>,
    /// The holder that keeps the lease, once this one gives up.
    refused: watch::Receiver<Option<String>>,
    key: Key<LeaseRequest>,
    session: zenoh::Session,
    stamp: Stamp,
    /// The requests' sequence number, the last one sent.
    seq: Arc<AtomicU64>,
    /// Asks the renewing task to end after its request in flight ([`Holder::release`]).
    stop: Arc<tokio::sync::Notify>,
    task: JoinHandle<()>,
}

impl Holder {
    /// How often the holder renews (a fifth of the term: four renewals may go unanswered).
    pub const RENEW: Duration = Duration::from_millis(100);

    /// Ask for the lease on `key` from `node`'s session, and keep it.
    pub fn acquire(node: &Node, key: &Key<LeaseRequest>) -> Holder {
        let token = Arc::new(AtomicU64::new(0));
        let (tx, refused) = watch::channel(None);
        let shared = token.clone();
        let stamp = node.stamp();
        let session = node.session().clone();
        let lease = key.clone();
        let seq = Arc::new(AtomicU64::new(0));
        let sent_seq = seq.clone();
        let stop = Arc::new(tokio::sync::Notify::new());
        let stopped = stop.clone();
        let task = tokio::spawn(async move {
            let mut held: Option<(u64, Instant)> = None;
            let mut refused_since: Option<Instant> = None;
            let mut silent = false;
            loop {
                let seq = sent_seq.fetch_add(1, Ordering::AcqRel) + 1;
                let sent = Instant::now();
                let req = LeaseRequest {
                    header: stamp.header(seq),
                    token: held.map_or(0, |(t, _)| t),
                    release: false,
                };
                match request::<LeaseRequest, LeaseReply>(&session, &lease, &req, Grantor::TERM)
                    .await
                {
                    Ok(reply) if reply.token != 0 => {
                        if held.map(|(t, _)| t) != Some(reply.token) {
                            tracing::info!(key = %lease, "lease granted: commanding");
                        }
                        held = Some((reply.token, sent));
                        refused_since = None;
                        silent = false;
                        shared.store(reply.token, Ordering::Release);
                    }
                    Ok(reply) => {
                        held = None;
                        shared.store(0, Ordering::Release);
                        let holder = reply.refused.unwrap_or_else(|| "another process".into());
                        let since = *refused_since.get_or_insert(sent);
                        // a holder that died keeps its lease a term at most: refused longer, it lives
                        if sent.duration_since(since) > Grantor::TERM + Holder::RENEW {
                            let _ = tx.send(Some(holder));
                            break;
                        }
                    }
                    Err(e) => {
                        if !silent {
                            tracing::warn!(key = %lease, "no answer to the lease request ({e}): commanding nothing until one comes");
                            silent = true;
                        }
                    }
                }
                // a token the grantor may already have let lapse is not used
                if let Some((_, at)) = held
                    && at.elapsed() >= Grantor::TERM
                {
                    held = None;
                    shared.store(0, Ordering::Release);
                }
                tokio::select! {
                    _ = tokio::time::sleep_until(sent + Holder::RENEW) => {}
                    _ = stopped.notified() => break,
                }
            }
        });
        Holder {
            token,
            refused,
            key: key.clone(),
            session: node.session().clone(),
            stamp: node.stamp(),
            seq,
            stop,
            task,
        }
    }

    /// Stop renewing and give the lease back (an orderly stop: the grantor's side then reads
    /// the end as released, not as a lost commander). Waits for the grantor's answer a renewal
    /// period at most; without one the lease lapses or goes with this process's liveliness.
    pub async fn release(mut self) {
        // the request in flight answered first: its reply must not meet a closed channel (a
        // renewal period at most: a grantor that is gone answers nothing)
        self.stop.notify_one();
        if tokio::time::timeout(Holder::RENEW, &mut self.task)
            .await
            .is_err()
        {
            self.task.abort();
        }
        let token = self.token.swap(0, Ordering::AcqRel);
        if token == 0 {
            return;
        }
        let req = LeaseRequest {
            header: self
                .stamp
                .header(self.seq.fetch_add(1, Ordering::AcqRel) + 1),
            token,
            release: true,
        };
        let answer =
            request::<LeaseRequest, LeaseReply>(&self.session, &self.key, &req, Holder::RENEW);
        if let Err(e) = answer.await {
            tracing::debug!(key = %self.key, "the lease given back without an answer: {e}");
        }
    }

    /// The token the loop stamps its commands with (0: no lease, command nothing).
    pub fn token(&self) -> Arc<AtomicU64> {
        self.token.clone()
    }

    /// Completes with the refusal ([`Error::LeaseHeld`]) when a live holder keeps the lease (see
    /// the module).
    pub fn refused(&self) -> impl std::future::Future<Output = Error> + Send + 'static {
        let mut rx = self.refused.clone();
        let key = self.key.as_str().to_owned();
        async move {
            loop {
                if let Some(holder) = rx.borrow_and_update().clone() {
                    return Error::LeaseHeld { key, holder };
                }
                if rx.changed().await.is_err() {
                    // the holder's task ended without a refusal: never
                    std::future::pending::<()>().await;
                }
            }
        }
    }
}

impl Drop for Holder {
    fn drop(&mut self) {
        self.task.abort();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(source: Source, instance: u16) -> Header {
        Header {
            robot: "r".into(),
            source,
            instance,
            seq: 0,
            stamp_ns: 0,
        }
    }

    #[test]
    fn one_holder_renews_others_wait_for_a_lapse() {
        let t0 = Instant::now();
        let mut held = None;
        let a = header(Source::Torque, 0);
        let b = header(Source::Torque, 1);
        let ta = decide(&mut held, &a, 0, t0).unwrap();
        assert_ne!(ta, 0);
        // a renewal keeps the token
        let t1 = t0 + Duration::from_millis(100);
        assert_eq!(decide(&mut held, &a, ta, t1), Ok(ta));
        // another process is refused, named
        let why = decide(&mut held, &b, 0, t1).unwrap_err();
        assert!(why.starts_with("torque/0 (renewed 0 ms ago"), "{why}");
        // a forged token is refused as well
        assert!(decide(&mut held, &b, ta ^ 1, t1).is_err());
        // after a term without renewal the lease goes to whoever asks, with a new token
        let t2 = t1 + Grantor::TERM + Duration::from_millis(1);
        let tb = decide(&mut held, &b, 0, t2).unwrap();
        assert_ne!(tb, ta);
        // and the old holder's token is now refused
        assert!(decide(&mut held, &a, ta, t2).is_err());
    }
}
