//! iceoryx2 shared memory for co-located processes.
//!
//! Each control-loop topic is one publish-subscribe service of byte slices (the same encoded
//! message as on Zenoh) plus one event service whose notification wakes the subscriber's reader
//! thread, so a waiting subscriber reacts within microseconds instead of a polling period. Service
//! names are [`tellegen_msgs::Key::service_name`] (and `<name>.event`).
//!
//! A set's processes meet in their own [`ShmScope`]: iceoryx2's files under the set's private
//! runtime directory and a random prefix, chosen at each start of the set, on its shared-memory
//! segments. iceoryx2's service names are global on a host otherwise: two sets, or a process of
//! another user that makes the segments first, would meet the set's control loop. In a scope
//! only one process removes what dead processes left ([`ShmScope::clean_stale`]): iceoryx2's
//! own clean-up at every node and service open races when several processes do it at once
//! (services left `IsMarkedForDestruction` for every later start, eclipse-iceoryx/iceoryx2#1578).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use iceoryx2::node::NodeCleanupFailure;
use iceoryx2::prelude::*;

use crossbeam_queue::ArrayQueue;

use crate::{Error, Result};

/// Encoded messages' buffers, handed back by whoever consumed them to whoever fills the next:
/// the transport's threads and a control loop pass the same few buffers round instead of
/// allocating one per message.
pub(crate) type Buffers = Arc<ArrayQueue<Vec<u8>>>;

/// A buffer from `pool` (a new one only while the pool is empty: at start, or after a burst)
/// holding `bytes`.
pub(crate) fn filled(pool: &Buffers, bytes: &[u8]) -> Vec<u8> {
    let mut buf = pool.pop().unwrap_or_default();
    buf.clear();
    buf.extend_from_slice(bytes);
    buf
}

/// Which transport delivered a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Path {
    Zenoh,
    Local,
}

/// An encoded message on its way from a transport to a [`Subscriber`].
#[derive(Debug)]
pub(crate) struct Incoming {
    pub bytes: Vec<u8>,
    pub path: Path,
    /// When the receiving thread (Zenoh's callback, the iceoryx2 listener) had it.
    pub at: std::time::Instant,
}

/// The thread-safe flavour: publishers live inside tokio tasks.
type Svc = ipc_threadsafe::Service;

/// The largest encoded message a local topic carries (a 60-joint joint state is ~1 kB).
pub const MAX_LOCAL_PAYLOAD: usize = 4096;
/// Samples queued per subscriber before the oldest is overwritten (control topics: newest wins).
const SUBSCRIBER_BUFFER: usize = 16;
/// How often a reader thread looks at its stop flag while no sample arrives.
const READER_WAKE: Duration = Duration::from_millis(50);

fn err(what: &str, e: impl std::fmt::Debug) -> Error {
    Error::Iceoryx {
        what: what.to_owned(),
        error: format!("{e:?}"),
    }
}

/// One process's iceoryx2 node.
#[derive(Clone)]
pub(crate) struct LocalNode {
    node: Arc<iceoryx2::node::Node<Svc>>,
    /// `SCHED_FIFO` priority of the reader threads started from now on (`None`: normal).
    reader_priority: Option<u8>,
}

impl std::fmt::Debug for LocalNode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "LocalNode({:?})", self.node.name())
    }
}

/// Where one set's iceoryx2 resources live, and whether this process removes those of the set's
/// dead processes (see the module docs).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ShmScope {
    /// iceoryx2's root directory: node and service files, event sockets (a private directory).
    pub root: std::path::PathBuf,
    /// The prefix of every name iceoryx2 makes, its shared-memory segments' in `/dev/shm` too.
    pub prefix: String,
    /// This process removes dead processes' resources when it opens its node: a process started
    /// alone does; the launcher's children do not (the launcher does, before it starts or
    /// restarts one).
    pub clean_stale: bool,
    /// This process's use of the scope, held while any clone lives: a launcher renews a scope
    /// only while nobody holds it ([`crate::RunDir::renew_shm_scope`]). `None`: not taken from a
    /// runtime directory.
    pub held: Option<ScopeHeld>,
}

/// A shared lock on a scope's lock file (see [`ShmScope::held`]).
#[derive(Debug, Clone)]
pub struct ScopeHeld(pub(crate) std::sync::Arc<std::fs::File>);

impl PartialEq for ScopeHeld {
    fn eq(&self, other: &Self) -> bool {
        std::sync::Arc::ptr_eq(&self.0, &other.0)
    }
}

impl Eq for ScopeHeld {}

/// The longest event socket name iceoryx2 makes in its root directory, without the prefix
/// (`<32-digit id>.event`), and the kernel's limit on a socket path.
const EVENT_SOCKET_NAME: usize = 40;
const SOCKET_PATH_MAX: usize = 107;

impl ShmScope {
    /// iceoryx2's configuration for this scope: its own clean-ups off (one cleaner per scope).
    fn config(&self) -> Result<Config> {
        let root = self.root.to_string_lossy();
        if root.len() + 1 + self.prefix.len() + EVENT_SOCKET_NAME > SOCKET_PATH_MAX {
            return Err(Error::ShmDirTooLong {
                root: root.into_owned(),
                max: SOCKET_PATH_MAX - 1 - self.prefix.len() - EVENT_SOCKET_NAME,
            });
        }
        let mut c = Config::global_config().clone();
        let path = iceoryx2::prelude::Path::new(root.as_bytes())
            .map_err(|e| err(&format!("path `{root}`"), e))?;
        c.global.set_root_path(&path);
        c.global.prefix = FileName::new(self.prefix.as_bytes())
            .map_err(|e| err(&format!("prefix `{}`", self.prefix), e))?;
        c.global.node.cleanup_dead_nodes_on_creation = false;
        c.global.node.cleanup_dead_nodes_on_destruction = false;
        c.global.service.cleanup_dead_nodes_on_open = false;
        Ok(c)
    }
}

/// iceoryx2's configuration in `scope` (its defaults, shared by every process of the host, without
/// one: tests and programs that embed the transport).
fn config_of(scope: Option<&ShmScope>) -> Result<Config> {
    match scope {
        Some(s) => s.config(),
        None => Ok(Config::global_config().clone()),
    }
}

/// Remove what crashed processes left behind (their nodes' shared memory and port entries) in
/// `scope`. Returns how many dead nodes were cleaned up.
///
/// A node whose process is still ending (its own drop removing the same files) can fail with an
/// internal error: the dead nodes are listed again after 50 ms, and only what fails
/// then is reported.
pub fn remove_stale_resources(scope: Option<&ShmScope>) -> Result<usize> {
    let config = config_of(scope)?;
    let mut cleaned = 0;
    let mut failures = Vec::new();
    for attempt in 0..2 {
        if attempt > 0 {
            std::thread::sleep(CLEANUP_RETRY);
        }
        failures.clear();
        iceoryx2::node::Node::<Svc>::list(&config, |state| {
            if let NodeState::Dead(view) = state {
                let id = format!("{view:?}");
                match view.try_remove_stale_resources() {
                    Ok(()) => cleaned += 1,
                    // another process of the set got there first: done, not a failure
                    Err(
                        NodeCleanupFailure::ResourcesAlreadyCleanedUp
                        | NodeCleanupFailure::AnotherInstanceIsCleaningUpTheNode,
                    ) => {}
                    Err(e) => failures.push(format!("{id}: {e:?}")),
                }
            }
            CallbackProgression::Continue
        })
        .map_err(|e| err("listing iceoryx2 nodes", e))?;
        if failures.is_empty() {
            break;
        }
    }
    for f in failures {
        tracing::warn!("could not remove the stale iceoryx2 resources of dead node {f}");
    }
    if cleaned > 0 {
        tracing::info!("removed the stale iceoryx2 resources of {cleaned} dead node(s)");
    }
    Ok(cleaned)
}

/// How long [`remove_stale_resources`] waits before it tries a failed node again.
const CLEANUP_RETRY: std::time::Duration = std::time::Duration::from_millis(50);

impl LocalNode {
    /// Clean up after dead nodes (unless another process of the scope does), then create this
    /// process's node in `scope`.
    pub(crate) fn open(name: &str, scope: Option<&ShmScope>) -> Result<Self> {
        set_log_level_from_env_or(LogLevel::Warn);
        if scope.is_none_or(|s| s.clean_stale) {
            remove_stale_resources(scope)?;
        }
        let config = config_of(scope)?;
        let name: NodeName = name
            .try_into()
            .map_err(|e| err(&format!("iceoryx2 node name `{name}`"), e))?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            // Ctrl-C and SIGTERM belong to the process (tokio), not to iceoryx2.
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Svc>()
            .map_err(|e| err("creating the iceoryx2 node", e))?;
        Ok(LocalNode {
            node: Arc::new(node),
            reader_priority: None,
        })
    }

    /// Start reader threads (and the senders of loop publishers) under `SCHED_FIFO` at
    /// `priority` from now on: in a process whose control loop runs real-time, a sample for the
    /// loop must not wait behind normal threads.
    pub(crate) fn set_reader_priority(&mut self, priority: Option<u8>) {
        self.reader_priority = priority;
    }

    /// The priority of [`LocalNode::set_reader_priority`].
    pub(crate) fn reader_priority(&self) -> Option<u8> {
        self.reader_priority
    }

    fn service_name(name: &str) -> Result<ServiceName> {
        name.try_into()
            .map_err(|e| err(&format!("iceoryx2 service name `{name}`"), e))
    }

    fn pubsub(
        &self,
        name: &str,
    ) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, [u8], ()>>
    {
        self.node
            .service_builder(&Self::service_name(name)?)
            .publish_subscribe::<[u8]>()
            .max_publishers(8)
            .max_subscribers(16)
            .history_size(0)
            .subscriber_max_buffer_size(SUBSCRIBER_BUFFER)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| err(&format!("iceoryx2 service `{name}`"), e))
    }

    fn event(
        &self,
        name: &str,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<Svc>> {
        let name = format!("{name}.event");
        self.node
            .service_builder(&Self::service_name(&name)?)
            .event()
            .open_or_create()
            .map_err(|e| err(&format!("iceoryx2 event service `{name}`"), e))
    }

    pub(crate) fn publisher(&self, name: &str) -> Result<LocalPublisher> {
        let publisher = self
            .pubsub(name)?
            .publisher_builder()
            .initial_max_slice_len(MAX_LOCAL_PAYLOAD)
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .map_err(|e| err(&format!("iceoryx2 publisher on `{name}`"), e))?;
        let notifier = self
            .event(name)?
            .notifier_builder()
            .create()
            .map_err(|e| err(&format!("iceoryx2 notifier on `{name}`"), e))?;
        Ok(LocalPublisher {
            name: name.to_owned(),
            publisher,
            notifier,
        })
    }

    /// Start a reader thread that forwards every sample of `name` into `tx`, in buffers taken
    /// from `spare`.
    pub(crate) fn subscribe(
        &self,
        name: &str,
        tx: flume::Sender<Incoming>,
        spare: Buffers,
        on_full: impl Fn() + Send + 'static,
    ) -> Result<LocalSubscription> {
        let subscriber = self
            .pubsub(name)?
            .subscriber_builder()
            .create()
            .map_err(|e| err(&format!("iceoryx2 subscriber on `{name}`"), e))?;
        let listener = self
            .event(name)?
            .listener_builder()
            .create()
            .map_err(|e| err(&format!("iceoryx2 listener on `{name}`"), e))?;
        let stop = Arc::new(AtomicBool::new(false));
        let stop_thread = stop.clone();
        let node = self.node.clone();
        let key = name.to_owned();
        let priority = self.reader_priority;
        std::thread::Builder::new()
            .name(format!("iox2 {name}"))
            .spawn(move || {
                let _node = node; // the ports need their node alive
                if let Some(p) = priority
                    && let Err(e) = crate::realtime::promote_current_thread(p)
                {
                    // the loop that wanted it has said so already, once
                    tracing::debug!(key = %key, "iceoryx2 reader at normal priority: {e}");
                }
                while !stop_thread.load(Ordering::Relaxed) {
                    loop {
                        match subscriber.receive() {
                            Ok(Some(sample)) => {
                                let bytes = filled(&spare, sample.payload());
                                drop(sample);
                                match tx.try_send(Incoming {
                                    bytes,
                                    path: Path::Local,
                                    at: std::time::Instant::now(),
                                }) {
                                    Ok(()) => {}
                                    Err(flume::TrySendError::Full(_)) => on_full(),
                                    Err(flume::TrySendError::Disconnected(_)) => return,
                                }
                            }
                            Ok(None) => break,
                            Err(e) => {
                                tracing::error!(key = %key, "iceoryx2 receive failed: {e:?}");
                                return;
                            }
                        }
                    }
                    if let Err(e) = listener.timed_wait(|_| {}, READER_WAKE) {
                        tracing::error!(key = %key, "iceoryx2 wait failed: {e:?}");
                        return;
                    }
                }
            })
            .map_err(|e| err("spawning the iceoryx2 reader thread", e))?;
        Ok(LocalSubscription { stop })
    }
}

/// The iceoryx2 side of a [`crate::Publisher`].
pub(crate) struct LocalPublisher {
    name: String,
    publisher: iceoryx2::port::publisher::Publisher<Svc, [u8], ()>,
    notifier: iceoryx2::port::notifier::Notifier<Svc>,
}

impl LocalPublisher {
    pub(crate) fn send(&self, bytes: &[u8]) -> Result<()> {
        if bytes.len() > MAX_LOCAL_PAYLOAD {
            return Err(Error::TooLarge {
                topic: self.name.to_string(),
                len: bytes.len(),
            });
        }
        let sample = self
            .publisher
            .loan_slice_uninit(bytes.len())
            .map_err(|e| err(&format!("loaning a sample on `{}`", self.name), e))?;
        sample
            .write_from_slice(bytes)
            .send()
            .map_err(|e| err(&format!("sending on `{}`", self.name), e))?;
        self.notifier
            .notify()
            .map_err(|e| err(&format!("notifying on `{}`", self.name), e))?;
        Ok(())
    }
}

/// Stops its reader thread when dropped (within [`READER_WAKE`]).
#[derive(Debug)]
pub(crate) struct LocalSubscription {
    stop: Arc<AtomicBool>,
}

impl Drop for LocalSubscription {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}
