//! Bus cycle rate of the bridge's servo cycle (3 position reads + 1 S_JOG) on the simulated bus
//! with wire timing on (paced by the wall clock), against the wire limit: the rate at which the
//! cycle's bytes alone fill the line (10 bit times per byte).
//! Two backends: the bus in process (`sim://`), and the same bus served behind a
//! pseudo-terminal to the serial backend (`serial://` to `sim-bus --pty`).
//! Run: `cargo bench -p tellegen-servo-bridge --bench bus`; figures go into BENCHMARKS.md.

use std::path::Path;
use std::time::{Duration, Instant};

use tellegen_drive::JointServo;
use tellegen_dynamics::{Validation, load_model};
use tellegen_port::{Client, ClientConfig, Port, SerialPort};
use tellegen_servo_bridge::actuators::{Actuation, Actuators, Reading, ServoSettings, Servos};
use tellegen_sim_bus::{Pacing, PtyBus, SimBus, SimBusConfig, SimPort};
use tellegen_transport::realtime::{LOOP_PRIORITY, SERVO_FIRMWARE_PRIORITY, promote_or_warn};

/// One backend's run: cycles (the warm-up's too), cycles per second, median and p99 cycle
/// time [s], transactions failed.
struct Run {
    cycles: u64,
    rate: f64,
    median: f64,
    p99: f64,
    failures: u64,
}

/// Cycles to warm up, then cycles back to back for 3 s.
const WARM_UP: u64 = 50;

fn run<P: Port>(servos: &mut Servos<P>) -> Run {
    let tau = [0.0; 3];
    let mut reading = Reading::default();
    for _ in 0..WARM_UP {
        servos
            .cycle(Actuation::torque(&tau), 1e-3, &mut reading)
            .unwrap();
    }
    let t0 = Instant::now();
    let mut times = Vec::new();
    while t0.elapsed() < Duration::from_secs(3) {
        let t = Instant::now();
        servos
            .cycle(Actuation::torque(&tau), 1e-3, &mut reading)
            .unwrap();
        times.push(t.elapsed().as_secs_f64());
    }
    let wall = t0.elapsed().as_secs_f64();
    let rate = times.len() as f64 / wall;
    times.sort_by(f64::total_cmp);
    Run {
        cycles: WARM_UP + times.len() as u64,
        rate,
        median: times[times.len() / 2],
        p99: times[times.len() * 99 / 100],
        failures: servos.client().stats().failures,
    }
}

fn main() {
    let model = load_model(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/paper-arm.toml"),
        Validation::default(),
    )
    .unwrap();
    // the bridge's actuator thread as it runs (real-time where permitted)
    promote_or_warn(Some(LOOP_PRIORITY), "bench");
    println!(
        "| baud | backend | reply delay [us] | bytes per cycle | wire limit [Hz] | cycles/s (mean) | ratio | cycle median / p99 [us] | ratio at the median | failed transactions |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for baud in [115_200u32, 666_666] {
        let config = SimBusConfig {
            baud,
            ..SimBusConfig::default()
        };
        let reply_delay = config.reply_delay;
        let joints: Vec<JointServo> = (1..=3).map(JointServo::direct).collect();
        let bus = || SimBus::new(model.clone(), joints.clone(), &[0.0; 3], config.clone()).unwrap();
        // in process: the bus counts the cycle's bytes, which fix the wire limit for both
        let client = Client::new(
            SimPort::new(bus(), Pacing::WallClock),
            ClientConfig::at_baud(baud),
        );
        let mut servos = Servos::start(client, ServoSettings::direct(3), model.clone()).unwrap();
        let before = servos.client().port().bus().stats();
        let sim = run(&mut servos);
        let after = servos.client().port().bus().stats();
        let bytes = (after.bytes_from_host - before.bytes_from_host)
            + (after.bytes_to_host - before.bytes_to_host);
        let per_cycle = bytes as f64 / sim.cycles as f64;
        let limit = f64::from(baud) / 10.0 / per_cycle;
        // through a pseudo-terminal and the serial backend, as `sim-bus --pty` serves it (its
        // thread at the servos' firmware priority)
        let pty = PtyBus::serve(bus(), || {
            promote_or_warn(Some(SERVO_FIRMWARE_PRIORITY), "bench sim-bus")
        })
        .unwrap();
        let port = SerialPort::open(pty.path().to_str().unwrap(), baud).unwrap();
        let client = Client::new(port, ClientConfig::at_baud(baud));
        let mut servos = Servos::start(client, ServoSettings::direct(3), model.clone()).unwrap();
        let serial = run(&mut servos);
        drop(servos);
        pty.stop().unwrap();
        // behind an emulated FTDI adapter at its latency timer's 1 ms and 16 ms (in process)
        let ftdi = |ms: f64| {
            let config = SimBusConfig {
                ftdi_latency: Some(ms * 1e-3),
                ..config.clone()
            };
            let bus = SimBus::new(model.clone(), joints.clone(), &[0.0; 3], config).unwrap();
            let client = Client::new(
                SimPort::new(bus, Pacing::WallClock),
                ClientConfig::through_adapter(baud, ms * 1e-3),
            );
            run(&mut Servos::start(client, ServoSettings::direct(3), model.clone()).unwrap())
        };
        let (ftdi_1, ftdi_16) = (ftdi(1.0), ftdi(16.0));
        for (backend, r) in [
            ("sim://", sim),
            ("pty, serial://", serial),
            ("sim://, FTDI 1 ms", ftdi_1),
            ("sim://, FTDI 16 ms", ftdi_16),
        ] {
            println!(
                "| {baud} | {backend} | {:.0} | {per_cycle:.1} | {limit:.0} | {:.0} | {:.2} | {:.0} / {:.0} | {:.2} | {} |",
                reply_delay * 1e6,
                r.rate,
                r.rate / limit,
                r.median * 1e6,
                r.p99 * 1e6,
                1.0 / r.median / limit,
                r.failures
            );
        }
    }
}
