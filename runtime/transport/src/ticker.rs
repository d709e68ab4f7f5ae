//! The loop clock of the periodic processes.
//!
//! tokio's timer has a resolution of 1 ms, which at a 1 ms period gives ticks of 0 or 2 ms. The
//! [`Ticker`] instead keeps a thread that sleeps to absolute deadlines (`start + k T`, so the
//! error does not accumulate) and wakes the loop's task at each one; a loop that falls behind
//! loses ticks (counted) rather than running a burst of late ones.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Periodic ticks at absolute deadlines, for an async loop.
#[derive(Debug)]
pub struct Ticker {
    rx: tokio::sync::mpsc::Receiver<Instant>,
    stop: Arc<AtomicBool>,
    missed: Arc<AtomicU64>,
}

impl Ticker {
    /// Ticks every `period`, the first one period from now.
    pub fn new(period: Duration) -> crate::Result<Ticker> {
        let (tx, rx) = tokio::sync::mpsc::channel(1);
        let stop = Arc::new(AtomicBool::new(false));
        let missed = Arc::new(AtomicU64::new(0));
        let (stop_t, missed_t) = (stop.clone(), missed.clone());
        std::thread::Builder::new()
            .name("ticker".into())
            .spawn(move || {
                let mut next = Instant::now() + period;
                while !stop_t.load(Ordering::Relaxed) {
                    let now = Instant::now();
                    if next > now {
                        std::thread::sleep(next - now);
                    }
                    match tx.try_send(next) {
                        Ok(()) => {}
                        Err(tokio::sync::mpsc::error::TrySendError::Full(_)) => {
                            missed_t.fetch_add(1, Ordering::Relaxed);
                        }
                        Err(tokio::sync::mpsc::error::TrySendError::Closed(_)) => return,
                    }
                    next += period;
                    let now = Instant::now();
                    if now > next + period {
                        // far behind (suspended, overloaded): skip the lost deadlines
                        let lost = ((now - next).as_secs_f64() / period.as_secs_f64()) as u32;
                        missed_t.fetch_add(u64::from(lost), Ordering::Relaxed);
                        next += period * lost;
                    }
                }
            })
            .map_err(|e| crate::Error::Thread(format!("ticker: {e}")))?;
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
