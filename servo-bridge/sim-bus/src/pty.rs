//! The simulated bus behind a pseudo-terminal: any serial client ([`SerialPort`],
//! another HerkuleX library, a terminal) opens [`PtyBus::path`] and talks to the emulated
//! servos. Bus time follows the wall clock; the pty itself passes bytes instantly and the bus adds
//! the wire time of its baud rate. The server wakes when a request's last byte is in (the servos
//! take it then) and when a reply's last byte is (it hands the reply over as one burst, as a UART
//! with an idle-line timeout does), not on a polling grid. The client's baud rate is read from
//! the pty's line settings: servos at another rate do not answer, as on a wire.
//!
//! The server thread stands for the servos' firmware, which no host load delays: the caller
//! raises its priority ([`PtyBus::serve`]'s `prepare`), else the host's load shows as the
//! servos' lateness.
//!
//! [`SerialPort`]: tellegen_port::SerialPort

use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use serialport::{SerialPort as _, TTYPort};

use crate::{SimBus, SimBusStats};

/// Longest the server sleeps between looks at the pty [s].
const POLL_S: f64 = 0.5e-3;

/// A running pty server; stops (and closes the pty) when dropped or [`PtyBus::stop`]ped.
#[derive(Debug)]
pub struct PtyBus {
    path: PathBuf,
    stop: Arc<AtomicBool>,
    /// Poses a hand places the arm at ([`PtyBus::place`]).
    hand: std::sync::mpsc::Sender<Placing>,
    thread: Option<JoinHandle<io::Result<SimBus>>>,
}

impl PtyBus {
    /// Open a pty pair and serve `bus` on it from a thread, which runs `prepare` first (to
    /// raise its scheduling priority, say).
    pub fn serve(bus: SimBus, prepare: impl FnOnce() + Send + 'static) -> io::Result<PtyBus> {
        let (master, slave) = TTYPort::pair().map_err(io::Error::other)?;
        let path = PathBuf::from(
            slave
                .name()
                .ok_or_else(|| io::Error::other("pseudo-terminal without a name"))?,
        );
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let (hand, placed) = std::sync::mpsc::channel();
        let thread = std::thread::Builder::new()
            .name("sim-bus-pty".into())
            .spawn(move || {
                prepare();
                serve(master, slave, bus, &flag, &placed)
            })?;
        Ok(PtyBus {
            path,
            stop,
            hand,
            thread: Some(thread),
        })
    }

    /// The serial device to open (`/dev/pts/N`).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// A hand on the served arm, for another thread.
    pub fn hand(&self) -> Hand {
        Hand(self.hand.clone())
    }

    /// Stop serving; returns the bus (its arm, servos and counters) as it was left.
    pub fn stop(mut self) -> io::Result<SimBus> {
        self.shutdown()
    }

    fn shutdown(&mut self) -> io::Result<SimBus> {
        self.stop.store(true, Ordering::Relaxed);
        match self.thread.take() {
            Some(t) => t
                .join()
                .map_err(|_| io::Error::other("sim-bus pty thread panicked"))?,
            None => Err(io::Error::other("sim-bus pty already stopped")),
        }
    }
}

impl Drop for PtyBus {
    fn drop(&mut self) {
        if self.thread.is_some() {
            let _ = self.shutdown();
        }
    }
}

/// A hand on an arm a [`PtyBus`] serves.
#[derive(Debug, Clone)]
pub struct Hand(std::sync::mpsc::Sender<Placing>);

/// A pose for the server to place the arm at, and where to say it has.
type Placing = (Vec<f64>, std::sync::mpsc::SyncSender<Result<(), String>>);

impl Hand {
    /// Place the arm's joints at `q`, at rest, as a hand does (a bring-up's reference pose):
    /// returns once the servos have sensed it (a physics step after the server's next look,
    /// which comes within half a millisecond), or why it could not be (a pose the arm cannot
    /// take, the server stopped).
    pub fn place(&self, q: Vec<f64>) -> Result<(), String> {
        let (done, placed) = std::sync::mpsc::sync_channel(1);
        let stopped = || "the sim-bus server has stopped".to_owned();
        self.0.send((q, done)).map_err(|_| stopped())?;
        placed.recv().map_err(|_| stopped())?
    }
}

/// Counters of a pty server, for `tellegen sim-bus` to print.
pub fn describe(stats: &SimBusStats) -> String {
    format!(
        "{} requests, {} ACKs, {} bytes in, {} bytes out, {} frame errors, {} corrupted bytes, {} dropped ACKs, {} collided replies",
        stats.requests,
        stats.acks,
        stats.bytes_from_host,
        stats.bytes_to_host,
        stats.frame_errors,
        stats.corrupted,
        stats.dropped,
        stats.collisions
    )
}

fn serve(
    mut master: TTYPort,
    // held open so the pty stays up while no client has it open; its termios are the client's
    // (a pty's line settings belong to the terminal, not to one descriptor of it)
    slave: TTYPort,
    mut bus: SimBus,
    stop: &AtomicBool,
    placed: &std::sync::mpsc::Receiver<Placing>,
) -> io::Result<SimBus> {
    let epoch = bus.start_wall_clock();
    let mut chunk = [0u8; 512];
    let mut out = Vec::new();
    let mut sensing: Vec<(std::sync::mpsc::SyncSender<Result<(), String>>, f64)> = Vec::new();
    while !stop.load(Ordering::Relaxed) {
        let now = epoch.elapsed().as_secs_f64();
        bus.advance_to(now).map_err(io::Error::other)?;
        // a placed arm is said placed once the servos have sensed it: after a physics step
        sensing.retain(|(done, at)| {
            let sensed = now >= *at;
            if sensed {
                let _ = done.send(Ok(()));
            }
            !sensed
        });
        while let Ok((q, done)) = placed.try_recv() {
            match bus.place(&q) {
                Ok(()) => sensing.push((done, now + 1.0 / bus.config().physics_hz)),
                Err(e) => {
                    let _ = done.send(Err(e.to_string()));
                }
            }
        }
        out.clear();
        if bus.burst_end().is_some_and(|end| end <= now) && bus.receive(&mut out, usize::MAX) > 0 {
            master.write_all(&out)?;
        }
        // the next event: a request taken by the servos, a reply complete at the host
        let next = [bus.host_bytes_arrived_at(), bus.burst_end()]
            .into_iter()
            .flatten()
            .reduce(f64::min);
        let wait = next.map_or(POLL_S, |t| (t - now).clamp(0.0, POLL_S));
        master
            .set_timeout(Duration::from_secs_f64(wait.max(1e-5)))
            .map_err(io::Error::other)?;
        match master.read(&mut chunk) {
            Ok(n) if n > 0 => {
                bus.advance_to(epoch.elapsed().as_secs_f64())
                    .map_err(io::Error::other)?;
                // the rate the client set its port to: servos at another hear nothing
                if let Ok(baud) = slave.baud_rate() {
                    bus.set_host_baud(baud);
                }
                bus.send(&chunk[..n]);
            }
            Ok(_) => {}
            Err(e) if e.kind() == io::ErrorKind::TimedOut => {}
            Err(e) => return Err(e),
        }
    }
    Ok(bus)
}
