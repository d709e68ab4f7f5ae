//! The loop runner: a body's error and a body's panic come back typed, early wake-ups are taken
//! and counted, the timing is the body's, and the last second's window rolls.

use std::time::{Duration, Instant};

use tellegen_transport::{Cycle, LoopError, LoopHandle, LoopSpec, LoopTiming, Tick, Wake};

#[derive(Debug, thiserror::Error)]
#[error("failed at cycle {0}")]
struct Failed(u64);

/// Works `work` per cycle, asks to wake half a period early every `early_every` cycles, fails
/// or panics at a given cycle.
struct Body {
    work: Duration,
    early_every: u64,
    fail_at: Option<u64>,
    panic_at: Option<u64>,
    seconds: u32,
    last_window_p99_us: f64,
}

impl Cycle for Body {
    type Error = Failed;
    type Report = (u32, f64);

    fn cycle(&mut self, tick: &Tick) -> Result<Wake, Failed> {
        if Some(tick.index) == self.fail_at {
            return Err(Failed(tick.index));
        }
        assert_ne!(Some(tick.index), self.panic_at, "the body panics");
        if tick.second_completed {
            self.seconds += 1;
            self.last_window_p99_us = tick.last_second().work.p99_us;
        }
        let until = tick.now + self.work;
        while Instant::now() < until {
            std::hint::spin_loop();
        }
        Ok(if tick.index.is_multiple_of(self.early_every) {
            Wake::At(tick.now + Duration::from_micros(1000))
        } else {
            Wake::Grid
        })
    }

    fn finish(self, _: &LoopTiming) -> (u32, f64) {
        (self.seconds, self.last_window_p99_us)
    }
}

fn body() -> Body {
    Body {
        work: Duration::from_micros(200),
        early_every: 10,
        fail_at: None,
        panic_at: None,
        seconds: 0,
        last_window_p99_us: 0.0,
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
    let ((seconds, window_p99), t) = LoopHandle::run_until(spec(), body(), stop).await.unwrap();
    println!("{t}");
    // 2.3 s at 500 Hz, a tenth of them woken 1 ms after the previous wake-up
    assert!((1050..=1300).contains(&t.cycles), "{t:?}");
    assert!(
        t.early >= t.cycles / 10 - 5 && t.early <= t.cycles / 10 + 5,
        "{t:?}"
    );
    // the work is the body's 200 us (spun), within the histogram's 1 %
    assert!((195.0..=1000.0).contains(&t.work.p50_us), "{t:?}");
    assert!(
        t.work.max_us >= t.work.p99_us && t.work.p99_us >= t.work.p50_us,
        "{t:?}"
    );
    // two seconds completed, and their window came from the histogram of that second
    assert_eq!(seconds, 2);
    assert!(window_p99 >= 195.0, "{window_p99}");
    assert_eq!(t.last_second.work.p99_us, window_p99);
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
