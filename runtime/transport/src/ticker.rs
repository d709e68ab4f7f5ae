//! The loop clock of async loops (the planner's setpoint stream).
//!
//! tokio's timer has a resolution of 1 ms, which at a 1 ms period gives ticks of 0 or 2 ms. The
//! [`Ticker`] instead keeps a thread that sleeps to absolute [`Deadlines`] and wakes the loop's
//! task at each one; a loop that falls behind loses ticks (counted) rather than running a burst
//! of late ones. Hard control loops do not use it: they run on their own thread
//! ([`crate::realtime`]).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use crate::realtime::{Deadlines, precise_sleeps};

/// Periodic ticks at absolute deadlines, for an async loop.
#[derive(Debug)]
pub struct Ticker {
    rx: tokio::sync::mpsc::Receiver<Instant>,
    stop: Arc<AtomicBool>,
    missed: Arc<AtomicU64>,
}

impl Ticker {
    /// Ticks every `period`, the first one period from now.
    pub fn new(period: Duration) -> std::io::Result<Ticker> {
        let (tx, rx) = tokio::sync::mpsc::channel(1);
        let stop = Arc::new(AtomicBool::new(false));
        let missed = Arc::new(AtomicU64::new(0));
        let (stop_t, missed_t) = (stop.clone(), missed.clone());
        std::thread::Builder::new()
            .name("ticker".into())
            .spawn(move || {
                precise_sleeps();
                let mut clock = Deadlines::new(period);
                // ticks the loop had not taken yet when the next one came
                let mut untaken = 0;
                while !stop_t.load(Ordering::Relaxed) {
                    let deadline = clock.wait();
                    match tx.try_send(deadline) {
                        Ok(()) => {}
                        Err(tokio::sync::mpsc::error::TrySendError::Full(_)) => untaken += 1,
                        Err(tokio::sync::mpsc::error::TrySendError::Closed(_)) => return,
                    }
                    missed_t.store(clock.missed() + untaken, Ordering::Relaxed);
                }
            })?;
        Ok(Ticker { rx, stop, missed })
    }

    /// Wait for the next deadline; returns it.
    pub async fn tick(&mut self) -> Instant {
        match self.rx.recv().await {
            Some(t) => t,
            // the thread only ends after `drop`; never reached while `self` is alive
            None => std::future::pending().await,
        }
    }

    /// Deadlines that passed while the loop had not yet taken the previous tick.
    pub fn missed(&self) -> u64 {
        self.missed.load(Ordering::Relaxed)
    }
}

impl Drop for Ticker {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}
