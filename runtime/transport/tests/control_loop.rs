//! The loop runner: a body's error and a body's panic come back typed, early wake-ups are taken
//! and counted, the timing is the body's, and the last second's window rolls.

use std::time::{Duration, Instant};

use tellegen_transport::{Cycle, LoopError, LoopHandle, LoopSpec, LoopTiming, Tick, Wake};

#[derive(Debug, thiserror::Error)]
#[error("failed at cycle {0}")]
struct Failed(u64);

/// Works `work` per cycle, asks to wake half a period early every `early_every` cycles, fails
/// or panics at a given cycle.
#[derive(Debug)]
struct Body {
    work: Duration,
    early_every: u64,
    fail_at: Option<u64>,
    panic_at: Option<u64>,
    /// Cycle that works 30 ms, and how late the loop said the next one woke.
    stall_at: Option<u64>,
    late_after_stall: Option<Duration>,
    seconds: u32,
    last_window_p99_us: f64,
    /// Early wake-ups asked for, and those the loop took (ticks off the grid).
    early_asked: u64,
    early_seen: u64,
}

impl Cycle for Body {
    type Error = Failed;
    type Report = Body;

    fn cycle(&mut self, tick: &Tick) -> Result<Wake, Failed> {
        if Some(tick.index) == self.fail_at {
            return Err(Failed(tick.index));
        }
        assert_ne!(Some(tick.index), self.panic_at, "the body panics");
        if !tick.on_grid {
            self.early_seen += 1;
        }
        if tick.second_completed {
            self.seconds += 1;
            self.last_window_p99_us = tick.last_second().work.p99_us;
        }
        if self.stall_at.is_some_and(|k| tick.index == k + 1) {
            self.late_after_stall = Some(tick.late);
        }
        let work = match self.stall_at == Some(tick.index) {
            true => Duration::from_millis(30),
            false => self.work,
        };
        let until = tick.now + work;
        while Instant::now() < until {
            std::hint::spin_loop();
        }
        Ok(if tick.index.is_multiple_of(self.early_every) {
            self.early_asked += 1;
            Wake::At(tick.now + Duration::from_micros(1000))
        } else {
            Wake::Grid
        })
    }

    fn finish(self, _: &LoopTiming) -> Body {
        self
    }
}

fn body() -> Body {
    Body {
        work: Duration::from_micros(200),
        early_every: 10,
        fail_at: None,
        panic_at: None,
        stall_at: None,
        late_after_stall: None,
        seconds: 0,
        last_window_p99_us: 0.0,
        early_asked: 0,
        early_seen: 0,
    }
}

fn spec() -> LoopSpec {
    LoopSpec {
        name: "test-loop".into(),
        period: Duration::from_millis(2),
        priority: None,
    }
}

#[tokio::test]
async fn a_loop_runs_until_stopped_and_reports_its_timing() {
    let stop = tokio::time::sleep(Duration::from_millis(2300));
    let (b, t) = LoopHandle::run_until(spec(), body(), stop).await.unwrap();
    println!("{t}");
    // Every early wake-up the loop took is counted, and one is taken whenever the asked time
    // comes before the next deadline: on a loaded machine a late cycle can pass it, so the
    // count is the body's, not a share of the cycles.
    assert_eq!(t.early, b.early_seen, "{t:?}");
    assert!(
        t.early <= b.early_asked && t.early > 0,
        "{t:?} {}",
        b.early_asked
    );
    // 2.3 s at 500 Hz: every deadline of the run either woke a cycle or was lost (an overrun);
    // the stop comes after the cycle under way, so a late timer adds cycles, never removes them.
    let on_grid = t.cycles - t.early;
    assert!(on_grid + t.overruns >= 1149, "{t:?}");
    assert!(on_grid <= 1300, "{t:?}");
    // the work is the body's 200 us (spun), within the histogram's 1 %
    assert!((195.0..=1000.0).contains(&t.work.p50_us), "{t:?}");
    assert!(
        t.work.max_us >= t.work.p99_us && t.work.p99_us >= t.work.p50_us,
        "{t:?}"
    );
    // two seconds completed (three if the stop came late), and their window came from the
    // histogram of that second
    assert!((2..=3).contains(&b.seconds), "{}", b.seconds);
    assert!(b.last_window_p99_us >= 195.0, "{}", b.last_window_p99_us);
    assert_eq!(t.last_second.work.p99_us, b.last_window_p99_us);
}

#[tokio::test]
async fn a_tick_says_how_late_it_woke_lost_deadlines_included() {
    let b = Body {
        stall_at: Some(20),
        ..body()
    };
    let stop = tokio::time::sleep(Duration::from_millis(200));
    let (b, t) = LoopHandle::run_until(spec(), b, stop).await.unwrap();
    // due 2 ms after the stalled cycle's wake-up (or 1 ms, for an early one), woken after its
    // 30 ms: 28 ms late at least, not the one period the skipped grid would say
    let late = b.late_after_stall.expect("a cycle after the stall");
    assert!(late >= Duration::from_millis(28), "{late:?} {t:?}");
    assert!(t.overruns > 0, "{t:?}");
}

#[tokio::test]
async fn a_body_that_fails_ends_the_loop_with_its_error() {
    let b = Body {
        fail_at: Some(5),
        ..body()
    };
    let mut handle = LoopHandle::spawn(spec(), b).unwrap();
    tokio::time::timeout(Duration::from_secs(5), handle.ended())
        .await
        .expect("the loop ended on its own");
    match handle.stop().await {
        Err(LoopError::Failed(Failed(5))) => {}
        other => panic!("{other:?}"),
    }
}

#[tokio::test]
async fn a_body_that_panics_is_a_typed_error_naming_the_loop() {
    let b = Body {
        panic_at: Some(3),
        ..body()
    };
    let e = LoopHandle::run_until(spec(), b, std::future::pending())
        .await
        .unwrap_err();
    match &e {
        LoopError::Panicked { name, message } => {
            assert_eq!(name, "test-loop");
            assert!(message.contains("the body panics"), "{message}");
        }
        other => panic!("{other:?}"),
    }
    assert!(e.to_string().contains("`test-loop` panicked"), "{e}");
}
