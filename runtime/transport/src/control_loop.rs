//! The one way a control loop runs: on its own OS thread (named, under `SCHED_FIFO` at its
//! priority where permitted), waking at absolute deadlines ([`Deadlines`]) or earlier when its
//! body asks, timed in bounded memory, stopped and joined by its handle, its panic a typed error.
//!
//! A loop is a [`Cycle`]: one call per wake-up, no IO wait of its own beyond what the cycle does
//! (a bus transaction), nothing allocated once it runs. [`LoopHandle::spawn`] starts it;
//! [`LoopHandle::ended`] resolves if it ends on its own (its body failed); [`LoopHandle::stop`]
//! stops it, joins it and returns the body's report with the loop's [`LoopTiming`].
//!
//! Timing: the work of each cycle (wake-up to the end of the body's call) and the jitter of each
//! wake-up on the grid (`|interval - period|`) go into fixed histograms ([`hdrhistogram`], 2
//! significant digits, 1 ns to 60 s): percentiles of the whole run and of the last completed
//! second, without keeping samples. Memory stays what it was at the start however long the loop
//! runs.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use hdrhistogram::Histogram;

use crate::realtime::{Deadlines, promote_or_warn};

/// What a control loop is called and how it runs.
#[derive(Debug, Clone)]
pub struct LoopSpec {
    /// The thread's name (`torque-loop`, `bridge-actuators`), also in messages.
    pub name: String,
    /// The grid of deadlines.
    pub period: Duration,
    /// `SCHED_FIFO` at this priority where permitted (a warning, not an error, where not; the
    /// loops use [`crate::realtime::LOOP_PRIORITY`]); `None`: the normal scheduler.
    pub priority: Option<u8>,
}

/// When a cycle wants the next one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// At the grid's next deadline.
    Grid,
    /// At this moment if it comes before the grid's next deadline (a command going stale), else
    /// on the grid.
    At(Instant),
}

/// The body of a control loop.
pub trait Cycle: Send + 'static {
    /// What ends the loop with a failure.
    type Error: std::error::Error + Send + Sync + 'static;
    /// What the body has to say once the loop has stopped.
    type Report: Send + 'static;

    /// One cycle at `tick`.
    fn cycle(&mut self, tick: &Tick) -> Result<Wake, Self::Error>;

    /// After the last cycle (stopped, or failed), in the loop's thread: the body's resources are
    /// released there, at once (the bridge's actuators leave the servos in their safe state).
    fn finish(self, timing: &LoopTiming) -> Self::Report;
}

/// One wake-up of a loop.
#[derive(Debug)]
pub struct Tick<'a> {
    /// When the loop woke.
    pub now: Instant,
    /// How long after it was due (the grid's deadline, or the early wake-up asked for) the loop
    /// woke: the scheduler's latency, or the whole time the host did not run the loop's thread
    /// (lost deadlines included).
    pub late: Duration,
    /// Since the previous cycle's wake-up (one period on time).
    pub since_last: Duration,
    /// Cycles before this one.
    pub index: u64,
    /// Woken at the grid's deadline; `false` for an early wake-up the body asked for
    /// ([`Wake::At`]) and the loop took.
    pub on_grid: bool,
    /// A second of timing completed at this wake-up ([`Tick::last_second`] is new): once a second,
    /// for a heartbeat.
    pub second_completed: bool,
    timing: &'a Timing,
}

impl Tick<'_> {
    /// The loop's timing over its last completed second.
    pub fn last_second(&self) -> &Window {
        &self.timing.window
    }

    /// Deadlines missed and cycles longer than a period, since the start.
    pub fn overruns(&self) -> u64 {
        self.timing.overruns()
    }
}

/// Median, 99th percentile and maximum \[us\].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Percentiles {
    /// The median.
    pub p50_us: f64,
    /// The 99th percentile.
    pub p99_us: f64,
    /// The maximum.
    pub max_us: f64,
}

impl Percentiles {
    fn of(h: &Histogram<u64>) -> Percentiles {
        let us = |ns: u64| ns as f64 * 1e-3;
        if h.is_empty() {
            return Percentiles::default();
        }
        Percentiles {
            p50_us: us(h.value_at_quantile(0.5)),
            p99_us: us(h.value_at_quantile(0.99)),
            max_us: us(h.max()),
        }
    }
}

impl std::fmt::Display for Percentiles {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "p50 {:.1} us p99 {:.1} us max {:.1} us",
            self.p50_us, self.p99_us, self.max_us
        )
    }
}

/// A loop's timing over one second.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Window {
    /// Each cycle's work: from its wake-up to the end of the body's call.
    pub work: Percentiles,
    /// How far each wake-up was from its deadline.
    pub jitter: Percentiles,
    /// Overruns in the second.
    pub overruns: u64,
}

/// A loop's timing over its whole run.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LoopTiming {
    /// Cycles run.
    pub cycles: u64,
    /// Cycles woken before the grid's deadline at the body's request ([`Wake::At`]).
    pub early: u64,
    /// Deadlines missed (the loop woke more than a period late and skipped them) and cycles whose
    /// work took longer than a period.
    pub overruns: u64,
    /// Work per cycle: wake-up to the end of the body's call.
    pub work: Percentiles,
    /// Deviation of the interval between two wake-ups on the grid from the period.
    pub jitter: Percentiles,
    /// The last completed second.
    pub last_second: Window,
}

impl std::fmt::Display for LoopTiming {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "work {}, period jitter {}, {} early wake-ups",
            self.work, self.jitter, self.early
        )
    }
}

/// Nanoseconds 1..=60 s at 2 significant digits: about 30 kB a histogram.
fn histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 60_000_000_000, 2)
        .expect("constant bounds: 1 <= low, high >= 2 low, 2 significant digits")
}

/// What the runner keeps: fixed histograms, no samples.
#[derive(Debug)]
struct Timing {
    period: Duration,
    work_run: Histogram<u64>,
    work_second: Histogram<u64>,
    jitter_run: Histogram<u64>,
    jitter_second: Histogram<u64>,
    second_started: Instant,
    overruns_at_second: u64,
    /// Cycles whose work took longer than a period.
    long: u64,
    /// Deadlines the clock skipped.
    missed: u64,
    cycles: u64,
    early: u64,
    window: Window,
}

impl Timing {
    fn new(period: Duration) -> Timing {
        Timing {
            period,
            work_run: histogram(),
            work_second: histogram(),
            jitter_run: histogram(),
            jitter_second: histogram(),
            second_started: Instant::now(),
            overruns_at_second: 0,
            long: 0,
            missed: 0,
            cycles: 0,
            early: 0,
            window: Window::default(),
        }
    }

    fn jitter(&mut self, interval: Duration) {
        let ns = interval.abs_diff(self.period).as_nanos() as u64;
        self.jitter_run.saturating_record(ns);
        self.jitter_second.saturating_record(ns);
    }

    fn work(&mut self, work: Duration) {
        let ns = work.as_nanos() as u64;
        self.work_run.saturating_record(ns);
        self.work_second.saturating_record(ns);
        if work > self.period {
            self.long += 1;
        }
    }

    fn overruns(&self) -> u64 {
        self.long + self.missed
    }

    /// At `now`: close the second if one has passed; whether it did.
    fn roll(&mut self, now: Instant) -> bool {
        if now.duration_since(self.second_started) < Duration::from_secs(1) {
            return false;
        }
        self.window = Window {
            work: Percentiles::of(&self.work_second),
            jitter: Percentiles::of(&self.jitter_second),
            overruns: self.overruns() - self.overruns_at_second,
        };
        self.work_second.reset();
        self.jitter_second.reset();
        self.overruns_at_second = self.overruns();
        self.second_started = now;
        true
    }

    fn report(&self) -> LoopTiming {
        LoopTiming {
            cycles: self.cycles,
            early: self.early,
            overruns: self.overruns(),
            work: Percentiles::of(&self.work_run),
            jitter: Percentiles::of(&self.jitter_run),
            last_second: self.window,
        }
    }
}

/// Why a loop did not end well.
#[derive(Debug, thiserror::Error)]
pub enum LoopError<E: std::error::Error + 'static> {
    /// The loop's thread could not be started.
    #[error("cannot start the loop thread `{name}`: {source}")]
    Spawn {
        /// The thread's name.
        name: String,
        /// Why it did not start.
        #[source]
        source: std::io::Error,
    },
    /// The loop's body panicked.
    #[error("the loop thread `{name}` panicked: {message}")]
    Panicked {
        /// The thread's name.
        name: String,
        /// The panic's message.
        message: String,
    },
    /// The body ended the loop with an error.
    #[error("{0}")]
    Failed(#[source] E),
}

impl<E: std::error::Error + 'static> LoopError<E> {
    /// The body's own error as it is; the runner's (a thread that did not start, a panic) made
    /// one by `runner` (for a crate's error enum that holds its loop's errors).
    pub fn into_body_error(self, runner: impl FnOnce(LoopError<E>) -> E) -> E {
        match self {
            LoopError::Failed(e) => e,
            other => runner(other),
        }
    }
}

type Joined<C> = Result<(<C as Cycle>::Report, LoopTiming), <C as Cycle>::Error>;

/// A running control loop.
#[derive(Debug)]
pub struct LoopHandle<C: Cycle> {
    name: String,
    stop: Arc<AtomicBool>,
    ended: tokio::sync::watch::Receiver<bool>,
    thread: std::thread::JoinHandle<Joined<C>>,
}

impl<C: Cycle> LoopHandle<C> {
    /// Start `body` on its own thread as `spec` says.
    pub fn spawn(spec: LoopSpec, body: C) -> Result<LoopHandle<C>, LoopError<C::Error>> {
        let stop = Arc::new(AtomicBool::new(false));
        let (ended_tx, ended) = tokio::sync::watch::channel(false);
        let flag = stop.clone();
        let name = spec.name.clone();
        let thread = std::thread::Builder::new()
            .name(spec.name.clone())
            .spawn(move || {
                let r = run(&spec, body, &flag);
                let _ = ended_tx.send(true);
                r
            })
            .map_err(|source| LoopError::Spawn {
                name: name.clone(),
                source,
            })?;
        Ok(LoopHandle {
            name,
            stop,
            ended,
            thread,
        })
    }

    /// Run `body` as `spec` says until `shutdown` completes or the loop ends on its own (its body
    /// failed), then stop it: the body's report and the loop's timing, or why it failed.
    pub async fn run_until(
        spec: LoopSpec,
        body: C,
        shutdown: impl std::future::Future<Output = ()>,
    ) -> Result<(C::Report, LoopTiming), LoopError<C::Error>> {
        let mut handle = LoopHandle::spawn(spec, body)?;
        tokio::select! {
            _ = shutdown => {}
            // the loop ended on its own: an error, returned by `stop`
            _ = handle.ended() => {}
        }
        handle.stop().await
    }

    /// Resolves once the loop has ended on its own (its body failed); pending while it runs.
    pub async fn ended(&mut self) {
        let _ = self.ended.wait_for(|e| *e).await;
    }

    /// Stop the loop (after the cycle under way), join its thread and return the body's report
    /// with the loop's timing.
    pub async fn stop(self) -> Result<(C::Report, LoopTiming), LoopError<C::Error>> {
        self.stop.store(true, Ordering::Relaxed);
        let name = self.name;
        let thread = self.thread;
        let joined = tokio::task::spawn_blocking(move || thread.join())
            .await
            .map_err(|e| LoopError::Panicked {
                name: name.clone(),
                message: format!("joining it: {e}"),
            })?;
        match joined {
            Ok(r) => r.map_err(LoopError::Failed),
            Err(panic) => Err(LoopError::Panicked {
                name,
                message: panic
                    .downcast_ref::<&str>()
                    .map(|s| (*s).to_owned())
                    .or_else(|| panic.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "(no message)".into()),
            }),
        }
    }
}

/// The loop's thread: wake, call the body, time it, until told to stop or the body fails.
fn run<C: Cycle>(spec: &LoopSpec, mut body: C, stop: &AtomicBool) -> Joined<C> {
    promote_or_warn(spec.priority, &spec.name);
    let mut clock = Deadlines::new(spec.period);
    let mut timing = Timing::new(spec.period);
    let mut wake = Wake::Grid;
    let mut last: Option<(Instant, bool)> = None;
    let mut failed = None;
    while !stop.load(Ordering::Relaxed) {
        // when the loop is due: the early wake-up asked for, or the grid's next deadline (which
        // `wait` skips past when the loop is that late)
        let (on_grid, due) = match wake {
            Wake::At(at) if at < clock.next() => {
                std::thread::sleep(at.saturating_duration_since(Instant::now()));
                timing.early += 1;
                (false, at)
            }
            _ => {
                let due = clock.next();
                clock.wait();
                (true, due)
            }
        };
        let now = Instant::now();
        if let Some((previous, previous_on_grid)) = last
            && on_grid
            && previous_on_grid
        {
            timing.jitter(now.duration_since(previous));
        }
        timing.missed = clock.missed();
        let second_completed = timing.roll(now);
        let tick = Tick {
            now,
            late: now.saturating_duration_since(due),
            since_last: last.map_or(spec.period, |(t, _)| now.duration_since(t)),
            index: timing.cycles,
            on_grid,
            second_completed,
            timing: &timing,
        };
        let r = body.cycle(&tick);
        timing.cycles += 1;
        timing.work(now.elapsed());
        last = Some((now, on_grid));
        match r {
            Ok(next) => wake = next,
            Err(e) => {
                failed = Some(e);
                break;
            }
        }
    }
    let report = timing.report();
    let done = body.finish(&report);
    match failed {
        Some(e) => Err(e),
        None => Ok((done, report)),
    }
}
