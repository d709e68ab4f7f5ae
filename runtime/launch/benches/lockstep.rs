//! Simulation speed with wire timing off: the case study (gripper A -> B in 2 s) on the simulated
//! HerkuleX bus in lockstep with the shipped set's settings, wall time per run (median of 30).
//! Run: `cargo bench -p tellegen-launch --bench lockstep`; figures go into BENCHMARKS.md.

use std::time::Instant;

use tellegen_launch::SetConfig;
use tellegen_launch::lockstep::{LockstepConfig, run};

fn main() {
    let set = SetConfig::sim().unwrap();
    let config = LockstepConfig::of_set(&set, 0.0).unwrap();
    let task = set.task.clone().unwrap();
    let mut walls: Vec<f64> = (0..30)
        .map(|_| {
            let t = Instant::now();
            let r = run(&config).unwrap();
            std::hint::black_box(r.max_error);
            t.elapsed().as_secs_f64()
        })
        .collect();
    walls.sort_by(f64::total_cmp);
    let median = walls[walls.len() / 2];
    println!(
        "lockstep case study ({} s simulated, bridge {} Hz, bus {}, physics {} Hz): median {:.2} ms wall, min {:.2} ms, {:.0}x real time",
        task.time_s,
        config.rate_hz,
        config.bus,
        config.physics_hz,
        median * 1e3,
        walls[0] * 1e3,
        task.time_s / median
    );
}
