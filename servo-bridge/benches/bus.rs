//! Bus cycle rate of the bridge's servo cycle (3 position reads + 1 S_JOG) on the simulated bus
//! with wire timing on (paced by the wall clock), against the wire limit: the rate at which the
//! cycle's bytes alone fill the line (10 bit times per byte).
//! Run: `cargo bench -p tellegen-servo-bridge --bench bus`; figures go into BENCHMARKS.md.

use std::path::Path;
use std::time::{Duration, Instant};

use tellegen_drive::JointServo;
use tellegen_dynamics::{Validation, load_model};
use tellegen_port::{Client, ClientConfig};
use tellegen_servo_bridge::actuators::{Actuation, Actuators, Reading, ServoSettings, Servos};
use tellegen_sim_bus::{Pacing, SimBus, SimBusConfig, SimPort};

fn main() {
    let model = load_model(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/paper-arm.toml"),
        Validation::default(),
    )
    .unwrap();
    tellegen_transport::realtime::precise_sleeps();
    println!(
        "| baud | reply delay [us] | bytes per cycle | wire limit [Hz] | cycles/s (mean) | ratio | cycle median / p99 [us] | ratio at the median |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for baud in [115_200u32, 666_666] {
        let config = SimBusConfig {
            baud,
            ..SimBusConfig::default()
        };
        let reply_delay = config.reply_delay;
        let joints: Vec<JointServo> = (1..=3).map(JointServo::direct).collect();
        let bus = SimBus::new(model.clone(), joints, &[0.0; 3], config).unwrap();
        let client = Client::new(
            SimPort::new(bus, Pacing::WallClock),
            ClientConfig::at_baud(baud),
        );
        let mut servos = Servos::start(client, ServoSettings::direct(3), model.clone()).unwrap();
        let tau = [0.0; 3];
        let mut reading = Reading::default();
        // warm up, then count cycles for 3 s
        for _ in 0..50 {
            servos
                .cycle(Actuation::Torque(&tau), 1e-3, &mut reading)
                .unwrap();
        }
        let before = servos.client().port().bus().stats();
        let t0 = Instant::now();
        let mut cycles = 0u64;
        let mut times = Vec::new();
        while t0.elapsed() < Duration::from_secs(3) {
            let t = Instant::now();
            servos
                .cycle(Actuation::Torque(&tau), 1e-3, &mut reading)
                .unwrap();
            times.push(t.elapsed().as_secs_f64());
            cycles += 1;
        }
        times.sort_by(f64::total_cmp);
        let median = times[times.len() / 2];
        let p99 = times[times.len() * 99 / 100];
        let wall = t0.elapsed().as_secs_f64();
        let after = servos.client().port().bus().stats();
        let bytes = (after.bytes_from_host - before.bytes_from_host)
            + (after.bytes_to_host - before.bytes_to_host);
        let per_cycle = bytes as f64 / cycles as f64;
        let limit = f64::from(baud) / 10.0 / per_cycle;
        let rate = cycles as f64 / wall;
        assert_eq!(servos.client().stats().failures, 0);
        println!(
            "| {baud} | {:.0} | {per_cycle:.1} | {limit:.0} | {rate:.0} | {:.2} | {:.0} / {:.0} | {:.2} |",
            reply_delay * 1e6,
            rate / limit,
            median * 1e6,
            p99 * 1e6,
            1.0 / median / limit
        );
    }
}
