//! The loop clock: deadlines exactly one period apart, a slow loop loses ticks and they are counted.

use std::time::Duration;

use tellegen_transport::Ticker;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn deadlines_are_periodic_and_lost_ticks_are_counted() {
    let period = Duration::from_millis(5);
    let mut ticker = Ticker::new(period).unwrap();
    let mut last = ticker.tick().await;
    for _ in 0..5 {
        let t = ticker.tick().await;
        // absolute deadlines: the spacing is a whole number of periods, never drifting
        let k = (t - last).as_secs_f64() / period.as_secs_f64();
        assert!((k - k.round()).abs() < 1e-6 && k.round() >= 1.0, "{k}");
        last = t;
    }
    let before = ticker.missed();
    std::thread::sleep(Duration::from_millis(40)); // the loop stalls for 8 periods
    let after = ticker.tick().await;
    assert!(ticker.missed() >= before + 4, "missed {}", ticker.missed());
    // the next tick is the pending one (at most a period old), not a burst of stale ones
    let next = ticker.tick().await;
    assert!(next > after);
}
