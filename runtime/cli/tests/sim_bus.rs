//! `tellegen sim-bus --pty` as its own process, driven from this one through the real serial
//! backend: the emulated servos answer at the set's initial pose, turn torque on and move.

use std::time::Duration;

use tellegen_e2e::{Binary, signal};
use tellegen_herkulex::registers::{self as reg, Memory};
use tellegen_herkulex::units::{counts_from_rad, rad_from_counts};
use tellegen_herkulex::{BROADCAST, Jog, Request, Set, StatusDetail};
use tellegen_launch::SetConfig;
use tellegen_port::{BusError, Client, ClientConfig, SerialPort};

#[test]
fn a_serial_client_drives_the_simulated_servos_through_a_pty() {
    let tellegen = Binary::new(env!("CARGO_BIN_EXE_tellegen"));
    let mut sim = tellegen.spawn(&["sim-bus", "--pty", "--bus", "sim://?baud=115200"]);
    let line = sim.wait_for(Duration::from_secs(20), |l| {
        l.starts_with("sim-bus:") && l.contains(" on /dev/")
    });
    let path = line.rsplit(" on ").next().unwrap().trim().to_string();
    let port =
        SerialPort::open(&path, 115_200).unwrap_or_else(|e| sim.fail(&format!("{path}: {e}")));
    let mut c = Client::new(
        port,
        ClientConfig {
            margin: Duration::from_millis(100),
            ..ClientConfig::default()
        },
    );
    // the servos stand at the set's initial pose (the case study's start)
    let set = SetConfig::sim().unwrap();
    for (j, q0) in set.joints().iter().zip(&set.q0) {
        let (counts, status) = c
            .read(j.id, Memory::Ram, &reg::CALIBRATED_POSITION)
            .unwrap();
        assert!(
            (rad_from_counts(counts) - q0).abs() <= tellegen_herkulex::units::RAD_PER_COUNT,
            "servo {}: {counts} counts for q0 {q0}",
            j.id
        );
        assert!(status.error.is_empty(), "{status:?}");
    }
    c.write(
        1,
        Memory::Ram,
        &reg::TORQUE_CONTROL,
        u16::from(reg::torque::ON),
    )
    .unwrap();
    let goal = counts_from_rad(set.q0[0] + 0.3).unwrap();
    c.transact(
        BROADCAST,
        &Request::s_jog(40, &[Jog::position(1, goal, Set::GREEN).unwrap()]).unwrap(),
    )
    .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let (pos, status) = c.read(1, Memory::Ram, &reg::CALIBRATED_POSITION).unwrap();
    assert!(pos.abs_diff(goal) <= 3, "at {pos}, goal {goal}");
    assert!(
        status
            .detail
            .contains(StatusDetail::MOTOR_ON | StatusDetail::INPOSITION),
        "{status:?}"
    );
    assert_eq!(c.stats().failures, 0, "{:?}", c.stats());
    signal(sim.pid(), "-TERM");
    let (status, log) = sim.finish(Duration::from_secs(10));
    assert!(status.success(), "{log}");
    assert!(
        log.contains("requests") && log.contains("0 frame errors"),
        "{log}"
    );
    // the port vanished under the client: an error, not a panic or a hang
    match c.read(1, Memory::Ram, &reg::CALIBRATED_POSITION) {
        Err(BusError::Io(e)) => println!("after the bus vanished: {e}"),
        other => panic!("expected an IO error, got {other:?}"),
    }
}
