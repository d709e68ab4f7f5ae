//! An impaired UDP link between two hosts: a relay in one host's network namespace that takes
//! datagrams on one port and passes them to another address after a fixed one-way delay,
//! dropping each with a given probability, in both directions. It stands in for `tc netem`
//! where the kernel has none (this project's development VM: `CONFIG_NET_SCH_NETEM` unset), for
//! UDP links such as QUIC's: a QUIC connection dialled at the relay's port sees the added latency
//! and loss and recovers from the loss itself. Loss on a TCP link cannot be emulated this way
//! (TCP would have retransmitted it below the relay).
//!
//! Timing: the relay's threads run under `SCHED_FIFO` above the control loops (where the system
//! allows it) and wake by `thread::sleep` with precise timer slack, standing for a network that
//! does not wait for the host's processes. Each datagram is still late by the machine's wake-up
//! latency on top of the delay; [`Impaired::stats`] reports the lateness measured, so that
//! figures taken through the relay can be read against it.

use std::collections::HashMap;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, mpsc};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};

/// What the relay does to each datagram, in each direction.
#[derive(Debug, Clone, Copy)]
pub struct Impairment {
    /// One-way delay added.
    pub delay: Duration,
    /// Probability that a datagram is dropped, 0..=1.
    pub loss: f64,
    /// Seed of the loss draws (a run can be repeated).
    pub seed: u64,
}

/// Counts of one direction.
#[derive(Debug, Default)]
struct Direction {
    passed: AtomicU64,
    dropped: AtomicU64,
    failed: AtomicU64,
    /// Sum and maximum of how late datagrams left, beyond their delay [ns].
    late_sum_ns: AtomicU64,
    late_max_ns: AtomicU64,
}

impl Direction {
    fn sent(&self, late: Duration) {
        let ns = late.as_nanos() as u64;
        self.passed.fetch_add(1, Ordering::Relaxed);
        self.late_sum_ns.fetch_add(ns, Ordering::Relaxed);
        self.late_max_ns.fetch_max(ns, Ordering::Relaxed);
    }

    fn stats(&self) -> DirectionStats {
        let passed = self.passed.load(Ordering::Relaxed);
        DirectionStats {
            passed,
            dropped: self.dropped.load(Ordering::Relaxed),
            failed: self.failed.load(Ordering::Relaxed),
            late_mean_us: self.late_sum_ns.load(Ordering::Relaxed) as f64 / passed.max(1) as f64
                * 1e-3,
            late_max_us: self.late_max_ns.load(Ordering::Relaxed) as f64 * 1e-3,
        }
    }
}

/// What one direction of the relay did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DirectionStats {
    /// Datagrams passed on.
    pub passed: u64,
    /// Dropped by the loss draw.
    pub dropped: u64,
    /// Not sent: the socket refused (the receiver gone, or no socket towards the target).
    pub failed: u64,
    /// How late datagrams left beyond the delay, on average \[us\].
    pub late_mean_us: f64,
    /// The maximum of the same \[us\].
    pub late_max_us: f64,
}

/// Both directions: towards the relay's target, and back to whoever dialled the relay.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stats {
    /// Towards the relay's target.
    pub to_target: DirectionStats,
    /// Back to the dialler.
    pub to_dialler: DirectionStats,
}

/// A running relay; stopped when dropped.
#[derive(Debug)]
pub struct Impaired {
    stop: Arc<AtomicBool>,
    counts: Arc<[Direction; 2]>,
    main: Option<JoinHandle<()>>,
}

/// A datagram waiting out its delay: leaves at `due` through `socket` (to `to`, if the socket
/// is not connected).
struct Delayed {
    due: Instant,
    socket: Arc<UdpSocket>,
    to: Option<SocketAddr>,
    bytes: Vec<u8>,
}

const POLL: Duration = Duration::from_millis(50);

/// The relay's threads' real-time priority: above the control loops'
/// ([`tellegen_transport::realtime::LOOP_PRIORITY`]).
const RELAY_PRIORITY: u8 = tellegen_transport::realtime::LOOP_PRIORITY + 5;

/// A relay thread: real-time where allowed (else it runs on at normal priority, later).
fn spawn<F: FnOnce() + Send + 'static>(f: F) -> JoinHandle<()> {
    std::thread::spawn(move || {
        let _ = tellegen_transport::realtime::promote_current_thread(RELAY_PRIORITY);
        f()
    })
}

/// Sends the datagrams of one direction in order, each when due.
fn delay_line(rx: mpsc::Receiver<Delayed>, counts: Arc<[Direction; 2]>, dir: usize) {
    for d in rx {
        let now = Instant::now();
        if d.due > now {
            std::thread::sleep(d.due - now);
        }
        let late = Instant::now().saturating_duration_since(d.due);
        let sent = match d.to {
            Some(to) => d.socket.send_to(&d.bytes, to),
            None => d.socket.send(&d.bytes),
        };
        // a peer that is gone (ICMP unreachable) loses the datagram, as a real link would
        if sent.is_ok() {
            counts[dir].sent(late);
        } else {
            counts[dir].failed.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// Runs `f` in a new thread whose network namespace is `netns` (a name of `ip netns`); sockets
/// it opens belong to that namespace, whichever thread uses them later.
fn in_netns<F: FnOnce() + Send + 'static>(netns: &str, f: F) -> Result<JoinHandle<()>, String> {
    let path = format!("/run/netns/{netns}");
    let file = std::fs::File::open(&path).map_err(|e| format!("{path}: {e}"))?;
    let (tx, rx) = mpsc::channel();
    let handle = std::thread::Builder::new()
        .name(format!("impair-{netns}"))
        .spawn(move || {
            let entered = nix::sched::setns(&file, nix::sched::CloneFlags::CLONE_NEWNET)
                .map_err(|e| format!("setns({path}): {e}"));
            let ok = entered.is_ok();
            let _ = tellegen_transport::realtime::promote_current_thread(RELAY_PRIORITY);
            let _ = tx.send(entered);
            if ok {
                f();
            }
        })
        .map_err(|e| format!("spawning the relay: {e}"))?;
    rx.recv()
        .map_err(|_| "the relay thread ended".to_owned())??;
    Ok(handle)
}

impl Impaired {
    /// A relay in the namespace `netns`, taking datagrams at `listen` and passing them to
    /// `target` (and the replies back) with `impairment`.
    pub fn start(
        netns: &str,
        listen: SocketAddr,
        target: SocketAddr,
        impairment: Impairment,
    ) -> Result<Impaired, String> {
        let stop = Arc::new(AtomicBool::new(false));
        let counts: Arc<[Direction; 2]> = Arc::default();
        let (bound_tx, bound_rx) = mpsc::channel();
        let main = {
            let (stop, counts) = (stop.clone(), counts.clone());
            in_netns(netns, move || {
                let down = match UdpSocket::bind(listen).and_then(|s| {
                    s.set_read_timeout(Some(POLL))?;
                    Ok(Arc::new(s))
                }) {
                    Ok(s) => {
                        let _ = bound_tx.send(Ok(()));
                        s
                    }
                    Err(e) => {
                        let _ = bound_tx.send(Err(format!("binding {listen}: {e}")));
                        return;
                    }
                };
                relay(down, target, impairment, &stop, &counts);
            })?
        };
        bound_rx
            .recv()
            .map_err(|_| "the relay thread ended".to_owned())??;
        Ok(Impaired {
            stop,
            counts,
            main: Some(main),
        })
    }

    /// What the relay did so far.
    pub fn stats(&self) -> Stats {
        Stats {
            to_target: self.counts[0].stats(),
            to_dialler: self.counts[1].stats(),
        }
    }
}

/// The relay's receiving loop: one socket towards the target per dialling address, each with a
/// thread reading the target's replies.
fn relay(
    down: Arc<UdpSocket>,
    target: SocketAddr,
    impairment: Impairment,
    stop: &Arc<AtomicBool>,
    counts: &Arc<[Direction; 2]>,
) {
    let rng = Arc::new(Mutex::new(rand::rngs::StdRng::seed_from_u64(
        impairment.seed,
    )));
    let keep = {
        let rng = rng.clone();
        move || {
            !rng.lock()
                .unwrap_or_else(|p| p.into_inner())
                .random_bool(impairment.loss)
        }
    };
    let line = |dir: usize| {
        let (tx, rx) = mpsc::channel::<Delayed>();
        let counts = counts.clone();
        (tx, spawn(move || delay_line(rx, counts, dir)))
    };
    let (up_tx, up_line) = line(0);
    let (down_tx, down_line) = line(1);
    let mut upstreams: HashMap<SocketAddr, Arc<UdpSocket>> = HashMap::new();
    let mut readers = Vec::new();
    let mut buf = vec![0u8; 65536];
    while !stop.load(Ordering::Relaxed) {
        let Ok((n, from)) = down.recv_from(&mut buf) else {
            continue; // the poll timeout
        };
        let at = Instant::now();
        let up = match upstreams.get(&from) {
            Some(s) => s.clone(),
            None => {
                let Ok(s) = UdpSocket::bind((target.ip(), 0))
                    .and_then(|s| s.connect(target).map(|()| s))
                    .and_then(|s| s.set_read_timeout(Some(POLL)).map(|()| Arc::new(s)))
                else {
                    counts[0].failed.fetch_add(1, Ordering::Relaxed);
                    continue;
                };
                let (s2, down, tx, stop, keep, counts) = (
                    s.clone(),
                    down.clone(),
                    down_tx.clone(),
                    stop.clone(),
                    keep.clone(),
                    counts.clone(),
                );
                readers.push(spawn(move || {
                    let mut buf = vec![0u8; 65536];
                    while !stop.load(Ordering::Relaxed) {
                        let Ok(n) = s2.recv(&mut buf) else { continue };
                        let at = Instant::now();
                        if !keep() {
                            counts[1].dropped.fetch_add(1, Ordering::Relaxed);
                            continue;
                        }
                        let d = Delayed {
                            due: at + impairment.delay,
                            socket: down.clone(),
                            to: Some(from),
                            bytes: buf[..n].to_vec(),
                        };
                        if tx.send(d).is_err() {
                            return;
                        }
                    }
                }));
                upstreams.insert(from, s.clone());
                s
            }
        };
        if !keep() {
            counts[0].dropped.fetch_add(1, Ordering::Relaxed);
            continue;
        }
        let d = Delayed {
            due: at + impairment.delay,
            socket: up,
            to: None,
            bytes: buf[..n].to_vec(),
        };
        if up_tx.send(d).is_err() {
            break;
        }
    }
    for r in readers {
        let _ = r.join();
    }
    drop((up_tx, down_tx));
    let _ = up_line.join();
    let _ = down_line.join();
}

impl Drop for Impaired {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(m) = self.main.take() {
            let _ = m.join();
        }
    }
}
