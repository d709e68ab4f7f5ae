//! The loop clock: deadlines exactly one period apart, a slow loop loses deadlines and they are
//! counted.

use std::time::Duration;

use tellegen_transport::Deadlines;

#[test]
fn deadlines_are_periodic_and_lost_ones_are_counted() {
    let period = Duration::from_millis(5);
    let mut clock = Deadlines::new(period);
    let mut last = clock.wait();
    for _ in 0..5 {
        let t = clock.wait();
        // absolute deadlines: exactly one period apart, never drifting
        assert_eq!(t - last, period);
        last = t;
    }
    std::thread::sleep(Duration::from_millis(40)); // the loop stalls for 8 periods
    let after = clock.wait();
    assert!(clock.missed() >= 6, "missed {}", clock.missed());
    // the next deadline is the pending one, not a burst of stale ones
    assert_eq!(after - last, period * (clock.missed() as u32 + 1));
    let next = clock.wait();
    assert_eq!(next - after, period);
}
