//! The HerkuleX client against the simulated bus: one suite run over both ports (the simulated bus
//! in lockstep, and the same bus behind a pseudo-terminal through the real serial backend), then
//! what only the simulator can show exactly: wire timing, the servo's drive, torque policy,
//! bad-bus knobs.

use std::path::Path;
use std::time::Duration;

use tellegen_drive::{JointServo, Motor};
use tellegen_dynamics::{Model, Validation, load_model};
use tellegen_herkulex::registers::{self as reg, Memory};
use tellegen_herkulex::units::{CENTRE_COUNTS, TICK_S};
use tellegen_herkulex::{BROADCAST, Decoder, Jog, Request, Set, StatusDetail, StatusError};
use tellegen_port::{BusError, Client, ClientConfig, Port, SerialPort};
use tellegen_sim_bus::{Fault, Pacing, PtyBus, SimBus, SimBusConfig, SimPort};

fn paper_arm() -> Model {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/paper-arm.toml");
    load_model(&path, Validation::default()).unwrap()
}

fn bus(config: SimBusConfig) -> SimBus {
    let joints = (1..=3).map(JointServo::direct).collect();
    SimBus::new(paper_arm(), joints, &[0.0; 3], config).unwrap()
}

fn lockstep(config: SimBusConfig) -> Client<SimPort> {
    Client::new(
        SimPort::new(bus(config), Pacing::Lockstep),
        ClientConfig::default(),
    )
}

/// Letting time pass, in the port's own clock ([`Port::idle_until`]).
trait Wait {
    fn wait(&mut self, s: f64);
}

impl<P: Port> Wait for Client<P> {
    fn wait(&mut self, s: f64) {
        let t = self.port().now() + s;
        self.port_mut().idle_until(t).unwrap();
    }
}

/// What every port must do the same.
fn suite<P: Port>(c: &mut Client<P>) {
    // identity and the power-up state
    assert_eq!(c.read(1, Memory::Eep, &reg::MODEL_NO1).unwrap().0, 0x01);
    for id in 1..=3 {
        assert_eq!(c.read(id, Memory::Ram, &reg::ID).unwrap().0, u16::from(id));
        let (pos, status) = c.read(id, Memory::Ram, &reg::CALIBRATED_POSITION).unwrap();
        assert_eq!(pos, CENTRE_COUNTS);
        assert!(status.error.is_empty(), "{status:?}");
        assert!(!status.detail.contains(StatusDetail::MOTOR_ON));
    }
    // a write without ACK (policy 1), read back
    assert_eq!(
        c.write(2, Memory::Ram, &reg::LED_CONTROL, 0x02).unwrap(),
        None
    );
    assert_eq!(c.read(2, Memory::Ram, &reg::LED_CONTROL).unwrap().0, 0x02);
    // torque on and a move in position mode
    c.write(
        1,
        Memory::Ram,
        &reg::TORQUE_CONTROL,
        u16::from(reg::torque::ON),
    )
    .unwrap();
    assert!(c.stat(1).unwrap().detail.contains(StatusDetail::MOTOR_ON));
    let goal = CENTRE_COUNTS + 100;
    c.transact(
        BROADCAST,
        &Request::s_jog(50, &[Jog::position(1, goal, Set::GREEN).unwrap()]).unwrap(),
    )
    .unwrap();
    c.wait(1.5);
    let (pos, status) = c.read(1, Memory::Ram, &reg::CALIBRATED_POSITION).unwrap();
    assert!(pos.abs_diff(goal) <= 3, "at {pos}, goal {goal}");
    assert!(
        status.detail.contains(StatusDetail::INPOSITION),
        "{status:?}"
    );
    // a write to a read-only register is refused and flagged; clearing the error clears it
    c.write(3, Memory::Ram, &reg::VOLTAGE, 1).unwrap();
    let s = c.stat(3).unwrap();
    assert!(s.error.contains(StatusError::INVALID_PACKET), "{s:?}");
    assert!(s.detail.contains(StatusDetail::REGISTER_RANGE), "{s:?}");
    c.write(3, Memory::Ram, &reg::STATUS_ERROR, 0).unwrap();
    let s = c.stat(3).unwrap();
    assert!(
        s.error.is_empty() && !s.detail.contains(StatusDetail::REGISTER_RANGE),
        "{s:?}"
    );
    // EEP acts after REBOOT: ACK policy 2 makes writes answered
    c.write(3, Memory::Eep, &reg::ACK_POLICY, 2).unwrap();
    assert_eq!(c.read(3, Memory::Ram, &reg::ACK_POLICY).unwrap().0, 1);
    c.transact(3, &Request::Reboot).unwrap();
    assert_eq!(c.read(3, Memory::Ram, &reg::ACK_POLICY).unwrap().0, 2);
    // reads beyond RAM: refused with an empty reply
    let ack = c
        .transact(
            3,
            &Request::Read {
                memory: Memory::Ram,
                addr: 70,
                len: 8,
            },
        )
        .unwrap()
        .unwrap();
    assert!(ack.read.unwrap().bytes.is_empty());
    assert!(ack.status.detail.contains(StatusDetail::REGISTER_RANGE));
    assert_eq!(c.stats().failures, 0);
}

#[test]
fn suite_on_the_simulated_bus() {
    suite(&mut lockstep(SimBusConfig::default()));
}

#[test]
fn suite_through_a_pseudo_terminal_and_the_serial_backend() {
    let pty = PtyBus::serve(bus(SimBusConfig::default()), || ()).unwrap();
    let port = SerialPort::open(pty.path().to_str().unwrap(), 115_200).unwrap();
    // the pty adds scheduling delays the wire does not have
    let config = ClientConfig {
        margin: Duration::from_millis(50),
        ..ClientConfig::default()
    };
    let mut c = Client::new(port, config);
    suite(&mut c);
    drop(c);
    let bus = pty.stop().unwrap();
    assert!(bus.stats().requests > 10);
    assert_eq!(bus.stats().frame_errors, 0);
}

#[test]
fn wire_timing_is_ten_bit_times_per_byte_plus_the_reply_delay() {
    for baud in [115_200, 666_666] {
        let mut c = lockstep(SimBusConfig {
            baud,
            ..SimBusConfig::default()
        });
        let t0 = c.port().now();
        c.read(1, Memory::Ram, &reg::CALIBRATED_POSITION).unwrap();
        let took = c.port().now() - t0;
        let expected =
            (9 + 13) as f64 * 10.0 / f64::from(baud) + SimBusConfig::default().reply_delay;
        assert!(
            (took - expected).abs() < 1e-9,
            "{baud}: {took} s, expected {expected} s"
        );
    }
}

#[test]
fn position_mode_step_response_with_the_default_gains() {
    let mut c = lockstep(SimBusConfig::default());
    c.write(
        3,
        Memory::Ram,
        &reg::TORQUE_CONTROL,
        u16::from(reg::torque::ON),
    )
    .unwrap();
    let goal = CENTRE_COUNTS + 50;
    c.transact(
        BROADCAST,
        &Request::i_jog(&[tellegen_herkulex::TimedJog {
            jog: Jog::position(3, goal, Set::empty()).unwrap(),
            playtime: 0,
        }])
        .unwrap(),
    )
    .unwrap();
    let t0 = c.port().now();
    let mut settled = None;
    while c.port().now() - t0 < 3.0 {
        c.wait(0.005);
        let (pos, _) = c.read(3, Memory::Ram, &reg::CALIBRATED_POSITION).unwrap();
        match (pos.abs_diff(goal) <= 1, settled) {
            (true, None) => settled = Some(c.port().now() - t0),
            (false, Some(_)) => settled = None,
            _ => {}
        }
    }
    let settled = settled.expect("never settled within 1 count");
    println!("joint 3, 50-count step: within 1 count after {settled:.3} s");
    assert!(settled < 1.0, "{settled} s");
}

#[test]
fn continuous_rotation_reaches_the_motor_model_speed() {
    let mut c = lockstep(SimBusConfig::default());
    for id in 1..=3 {
        c.write(
            id,
            Memory::Ram,
            &reg::TORQUE_CONTROL,
            u16::from(reg::torque::ON),
        )
        .unwrap();
    }
    // joint 1 spins at half duty, joints 2 and 3 hold their position
    c.transact(
        BROADCAST,
        &Request::s_jog(
            0,
            &[
                Jog::pwm(1, 512, Set::BLUE).unwrap(),
                Jog::position(2, CENTRE_COUNTS, Set::empty()).unwrap(),
                Jog::position(3, CENTRE_COUNTS, Set::empty()).unwrap(),
            ],
        )
        .unwrap(),
    )
    .unwrap();
    c.wait(5.0);
    let speed = c.port().bus().arm().qd()[0];
    let expected = 512.0 / 1023.0 * Motor::DRS_0101.no_load_speed;
    assert!(
        (speed / expected - 1.0).abs() < 0.01,
        "{speed} rad/s, expected {expected}"
    );
    let (diff, status) = c.read(1, Memory::Ram, &reg::DIFFERENTIAL_POSITION).unwrap();
    let counts_per_tick = expected * TICK_S / tellegen_herkulex::units::RAD_PER_COUNT;
    assert_eq!(diff as i16, counts_per_tick.round() as i16);
    assert!(status.detail.contains(StatusDetail::MOVING));
    // position and velocity in one read, as the bridge reads them after a gap: the span's
    // registers picked out of it, a register outside it not
    let (span, _) = c
        .read_span(
            1,
            Memory::Ram,
            &reg::CALIBRATED_POSITION,
            &reg::DIFFERENTIAL_POSITION,
        )
        .unwrap();
    assert_eq!((span.addr, span.bytes.len()), (58, 6));
    assert_eq!(
        span.value(Memory::Ram, &reg::DIFFERENTIAL_POSITION)
            .map(|d| d as i16),
        Some(counts_per_tick.round() as i16)
    );
    let (position, _) = c.read(1, Memory::Ram, &reg::CALIBRATED_POSITION).unwrap();
    let spanned = span.value(Memory::Ram, &reg::CALIBRATED_POSITION).unwrap();
    assert!(spanned.abs_diff(position) < 20, "{spanned} vs {position}");
    assert_eq!(span.value(Memory::Ram, &reg::PWM), None);
    assert_eq!(span.value(Memory::Ram, &reg::VOLTAGE), None);
    assert_eq!(
        c.read(1, Memory::Ram, &reg::CURRENT_CONTROL_MODE)
            .unwrap()
            .0,
        1
    );
}

#[test]
fn a_masked_fault_releases_torque_until_cleared_and_re_enabled() {
    let mut c = lockstep(SimBusConfig::default());
    let on = u16::from(reg::torque::ON);
    c.write(2, Memory::Ram, &reg::TORQUE_CONTROL, on).unwrap();
    for fault in [
        Fault::Overload,
        Fault::Overheat,
        Fault::Voltage,
        Fault::DriverFault,
    ] {
        c.port_mut().bus_mut().servo_mut(2).unwrap().inject(fault);
        c.wait(0.002);
        let s = c.stat(2).unwrap();
        assert!(!s.error.is_empty(), "{fault:?}: {s:?}");
        assert!(
            !s.detail.contains(StatusDetail::MOTOR_ON),
            "{fault:?}: {s:?}"
        );
        assert_eq!(c.read(2, Memory::Ram, &reg::TORQUE_CONTROL).unwrap().0, 0);
        // the red LED shows the alarm
        assert_eq!(
            c.read(2, Memory::Ram, &reg::LED_CONTROL).unwrap().0 & 0x04,
            0x04
        );
        // torque stays off while the error stands
        c.write(2, Memory::Ram, &reg::TORQUE_CONTROL, on).unwrap();
        assert_eq!(c.read(2, Memory::Ram, &reg::TORQUE_CONTROL).unwrap().0, 0);
        c.port_mut()
            .bus_mut()
            .servo_mut(2)
            .unwrap()
            .clear_fault(fault);
        c.write(2, Memory::Ram, &reg::STATUS_ERROR, 0).unwrap();
        c.write(2, Memory::Ram, &reg::TORQUE_CONTROL, on).unwrap();
        c.wait(0.002);
        let s = c.stat(2).unwrap();
        assert!(s.error.is_empty(), "{fault:?}: {s:?}");
        assert!(
            s.detail.contains(StatusDetail::MOTOR_ON),
            "{fault:?}: {s:?}"
        );
    }
}

#[test]
fn goals_beyond_the_position_limits_are_clamped_and_flagged() {
    let mut c = lockstep(SimBusConfig::default());
    c.transact(
        BROADCAST,
        &Request::s_jog(10, &[Jog::position(1, 1010, Set::empty()).unwrap()]).unwrap(),
    )
    .unwrap();
    c.wait(0.002);
    let s = c.stat(1).unwrap();
    assert!(s.error.contains(StatusError::POSITION_LIMIT), "{s:?}");
    assert_eq!(
        c.read(1, Memory::Ram, &reg::ABSOLUTE_GOAL_POSITION)
            .unwrap()
            .0,
        1002
    );
}

#[test]
fn ack_policy_zero_answers_only_stat_and_broadcast_stat_is_answered_by_all() {
    let mut c = lockstep(SimBusConfig::default());
    c.write(1, Memory::Ram, &reg::ACK_POLICY, 0).unwrap();
    let mut quiet = Client::new(
        SimPort::new(bus(SimBusConfig::default()), Pacing::Lockstep),
        ClientConfig {
            ack_policy: 0,
            ..ClientConfig::default()
        },
    );
    assert!(matches!(
        quiet.read(1, Memory::Ram, &reg::ID),
        Err(BusError::NotAnswered { id: 1, .. })
    ));
    // the servo itself stays silent on a read when its policy is 0 (the host that thinks
    // otherwise times out)
    assert!(matches!(
        c.read(1, Memory::Ram, &reg::ID),
        Err(BusError::NoReply {
            id: 1,
            attempts: 3,
            ..
        })
    ));
    assert!(c.stat(1).is_ok());
    // broadcast STAT: every servo answers, one after the other
    let port = c.port_mut();
    broadcast_stat(port);
    let mut bytes = Vec::new();
    while port.read(&mut bytes, Duration::from_millis(5)).unwrap() > 0 {}
    let mut d = Decoder::new();
    d.push(&bytes);
    let mut ids = Vec::new();
    while let Some(p) = d.decode().unwrap() {
        ids.push(p.id);
    }
    assert_eq!(ids, [1, 2, 3]);
}

#[test]
fn a_bad_bus_costs_retries_not_readings() {
    let mut c = lockstep(SimBusConfig {
        corrupt: 0.01,
        drop: 0.01,
        seed: 42,
        ..SimBusConfig::default()
    });
    let (mut ok, mut wrong, mut lost) = (0, 0, 0);
    for k in 0..3000u32 {
        let id = (k % 3) as u8 + 1;
        match c.read(id, Memory::Ram, &reg::CALIBRATED_POSITION) {
            Ok((pos, _)) if pos == CENTRE_COUNTS => ok += 1,
            // the checksum ignores bit 0 of the XOR, so a flipped bit 0 can pass
            Ok(_) => wrong += 1,
            Err(BusError::NoReply { .. }) => lost += 1,
            Err(e) => panic!("{e}"),
        }
    }
    let s = c.stats();
    let b = c.port().bus().stats();
    println!(
        "3000 reads at 1 % corruption + 1 % drops: {ok} good, {wrong} wrong, {lost} lost; client {s:?}; bus {b:?}"
    );
    // A corrupted size byte makes the servos wait for bytes that are not part of the packet,
    // swallowing the retries behind it: losses cascade beyond 1 - (1 - p)^22 per attempt.
    assert!(ok >= 2850, "{ok} good readings");
    assert!(wrong <= 30, "{wrong} wrong readings");
    assert!(s.retries > 0 && s.frame_errors > 0 && b.corrupted > 0 && b.dropped > 0);
}

#[test]
fn garbage_before_a_request_is_skipped_and_flagged() {
    let mut c = lockstep(SimBusConfig::default());
    c.port_mut().write_all(&[0x00, 0x13, 0xFF, 0x42]).unwrap();
    assert_eq!(c.read(2, Memory::Ram, &reg::ID).unwrap().0, 2);
    let s = c.stat(2).unwrap();
    assert!(s.detail.contains(StatusDetail::GARBAGE), "{s:?}");
    assert!(s.error.contains(StatusError::INVALID_PACKET), "{s:?}");
}

#[test]
fn replies_later_than_the_bounded_wait_are_timeouts() {
    // 20 ms late: beyond all three attempts of the default wait (3 x 3.9 ms)
    let slow = SimBusConfig {
        extra_latency: 0.020,
        ..SimBusConfig::default()
    };
    let mut c = lockstep(slow.clone());
    assert!(matches!(
        c.read(1, Memory::Ram, &reg::ID),
        Err(BusError::NoReply { attempts: 3, .. })
    ));
    let mut patient = Client::new(
        SimPort::new(bus(slow), Pacing::Lockstep),
        ClientConfig {
            margin: Duration::from_millis(25),
            ..ClientConfig::default()
        },
    );
    assert_eq!(patient.read(1, Memory::Ram, &reg::ID).unwrap().0, 1);
    assert_eq!(patient.stats().retries, 0);
    // the late replies of the failed read are discarded, not taken for the next answer
    c.wait(0.1);
    c.port_mut().bus_mut().servo_mut(1).unwrap();
    let before = c.stats().stale_bytes;
    assert!(c.read(1, Memory::Ram, &reg::ID).is_err());
    assert!(c.stats().stale_bytes > before, "{:?}", c.stats());
}

#[test]
fn bad_bus_settings_are_refused_by_name() {
    let joints: Vec<JointServo> = (1..=3).map(JointServo::direct).collect();
    for (config, needle) in [
        (
            SimBusConfig {
                baud: 0,
                ..SimBusConfig::default()
            },
            "baud = 0",
        ),
        (
            SimBusConfig {
                corrupt: 1.5,
                ..SimBusConfig::default()
            },
            "corrupt = 1.5",
        ),
        (
            SimBusConfig {
                physics_hz: 100.0,
                ..SimBusConfig::default()
            },
            "physics_hz = 100",
        ),
    ] {
        let e = SimBus::new(paper_arm(), joints.clone(), &[0.0; 3], config).unwrap_err();
        assert!(e.to_string().contains(needle), "{e}");
    }
    let e = SimBus::new(
        paper_arm(),
        joints.clone(),
        &[0.0; 3],
        SimBusConfig {
            ids: Some(vec![1, 2]),
            ..SimBusConfig::default()
        },
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("ids: 2 servos named for 3 joints"),
        "{e}"
    );
    let e = SimBus::new(
        paper_arm(),
        joints[..2].to_vec(),
        &[0.0; 3],
        SimBusConfig::default(),
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("2 servos for a model of 3 joints"),
        "{e}"
    );
}

#[test]
fn replies_from_other_servos_are_counted_and_skipped() {
    let mut c = lockstep(SimBusConfig::default());
    // a broadcast STAT sets all three servos answering; the client then asks servo 3 alone
    broadcast_stat(c.port_mut());
    let s = c.stat(3).unwrap();
    assert!(s.error.is_empty());
    assert_eq!(c.stats().unexpected, 2, "{:?}", c.stats());
    assert_eq!(c.stats().failures, 0);
}

/// Send a broadcast STAT (every servo answers) without waiting.
fn broadcast_stat(port: &mut impl Port) {
    let bytes = Request::Stat
        .to_packet(BROADCAST)
        .unwrap()
        .to_bytes()
        .unwrap();
    port.write_all(&bytes).unwrap();
}

#[test]
fn the_bus_records_when_each_servo_leaves_torque_on_in_its_own_time() {
    let mut c = lockstep(SimBusConfig::default());
    let on = u16::from(reg::torque::ON);
    c.write(1, Memory::Ram, &reg::TORQUE_CONTROL, on).unwrap();
    c.write(3, Memory::Ram, &reg::TORQUE_CONTROL, on).unwrap();
    c.wait(0.01);
    assert_eq!(c.port().bus().releases().count(), 0);
    // the host brakes servo 1: recorded when the request's last byte arrived
    let before = c.port().now();
    c.write(
        1,
        Memory::Ram,
        &reg::TORQUE_CONTROL,
        u16::from(reg::torque::BRAKE),
    )
    .unwrap();
    // the request's wire time
    let after = before + 12.0 * c.port().byte_time();
    // servo 3's torque policy releases it on an overload
    c.wait(0.005);
    let injected = c.port().now();
    c.port_mut()
        .bus_mut()
        .servo_mut(3)
        .unwrap()
        .inject(Fault::Overload);
    c.wait(0.005);
    let r: Vec<_> = c.port().bus().releases().copied().collect();
    assert_eq!(r.len(), 2, "{r:?}");
    assert_eq!((r[0].id, r[0].to), (1, reg::torque::BRAKE));
    assert!(
        before < r[0].at_s && r[0].at_s <= after,
        "{r:?} in {before}..{after}"
    );
    // lockstep: no wall clock, no Unix time
    assert_eq!(r[0].unix_ns, None);
    assert_eq!((r[1].id, r[1].to), (3, reg::torque::FREE));
    // within the physics step after the injection
    assert!(
        r[1].at_s > injected && r[1].at_s <= injected + 0.0011,
        "{r:?}"
    );
}

#[test]
fn paced_by_the_wall_clock_releases_carry_their_unix_time() {
    let unix = |t: std::time::SystemTime| {
        t.duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as u64
    };
    let start = unix(std::time::SystemTime::now());
    let mut c = Client::new(
        SimPort::new(bus(SimBusConfig::default()), Pacing::WallClock),
        ClientConfig::default(),
    );
    let on = u16::from(reg::torque::ON);
    c.write(2, Memory::Ram, &reg::TORQUE_CONTROL, on).unwrap();
    c.wait(0.003);
    c.write(2, Memory::Ram, &reg::TORQUE_CONTROL, 0).unwrap();
    c.wait(0.003);
    let end = unix(std::time::SystemTime::now());
    let r: Vec<_> = c.port().bus().releases().copied().collect();
    assert_eq!(r.len(), 1, "{r:?}");
    let ns = r[0].unix_ns.expect("a Unix time");
    assert!(start <= ns && ns <= end, "{start} <= {ns} <= {end}");
    // bus time and Unix time agree (the bus runs ahead of the wall clock by at most a packet)
    assert!(
        (ns - start) as f64 * 1e-9 - r[0].at_s < 0.001,
        "{r:?} from {start}"
    );
}

#[test]
fn an_ftdi_adapter_hands_replies_over_at_its_latency_timer_or_a_full_packet() {
    use tellegen_sim_bus::FTDI_PACKET_DATA;
    for latency_ms in [1u8, 16] {
        let latency = f64::from(latency_ms) * 1e-3;
        let config = SimBusConfig::from_query([
            ("baud", "666666"),
            ("ftdi_latency_ms", &latency_ms.to_string()),
        ])
        .unwrap();
        let mut c = Client::new(
            SimPort::new(bus(config), Pacing::Lockstep),
            ClientConfig::through_adapter(666_666, latency),
        );
        // a position read: its 13-byte reply waits in the chip for the timer
        for _ in 0..5 {
            let t0 = c.port().now();
            c.read(1, Memory::Ram, &reg::CALIBRATED_POSITION).unwrap();
            let t = c.port().now();
            let wire = (9 + 13) as f64 * 10.0 / 666_666.0;
            assert!(t - t0 >= wire, "{latency_ms} ms: {} s", t - t0);
            let ticks = t / latency;
            assert!(
                (ticks - ticks.round()).abs() < 1e-6,
                "{latency_ms} ms: reply handed over at {t} s, not on the timer's grid"
            );
            assert!(
                t - t0 <= wire + latency + 1e-9,
                "{latency_ms} ms: {} s",
                t - t0
            );
        }
        assert_eq!(c.stats().timeouts, 0, "{:?}", c.stats());
    }
    // a reply longer than a packet: its first 62 bytes go at the USB frame after they filled,
    // before the 16 ms timer expires; the rest at the timer
    let config = SimBusConfig::from_query([("baud", "115200"), ("ftdi_latency_ms", "16")]).unwrap();
    let mut port = SimPort::new(bus(config), Pacing::Lockstep);
    let read_all = Request::Read {
        memory: Memory::Ram,
        addr: 0,
        len: 74,
    };
    let mut bytes = Vec::new();
    read_all.to_packet(1).unwrap().encode(&mut bytes).unwrap();
    let t0 = port.now();
    port.write_all(&bytes).unwrap();
    let mut got = Vec::new();
    let mut arrivals = Vec::new();
    while port.now() < t0 + 0.05 {
        let before = got.len();
        port.read(&mut got, Duration::from_millis(50)).unwrap();
        if got.len() > before {
            arrivals.push((port.now(), got.len() - before));
        }
    }
    let reply = 7 + 2 + 74 + 2;
    assert_eq!(got.len(), reply, "{arrivals:?}");
    let (first_at, first_n) = arrivals[0];
    assert_eq!(first_n, FTDI_PACKET_DATA, "{arrivals:?}");
    let sixty_second = t0 + (bytes.len() + FTDI_PACKET_DATA) as f64 * 10.0 / 115_200.0;
    assert!(
        first_at >= sixty_second && first_at < sixty_second + 1e-3 + 1e-9,
        "{arrivals:?}: the 62nd byte at {sixty_second}"
    );
    let (last_at, _) = arrivals[arrivals.len() - 1];
    assert!(
        ((last_at / 16e-3) - (last_at / 16e-3).round()).abs() < 1e-6,
        "{arrivals:?}"
    );
}

#[test]
fn a_baud_rate_written_to_eep_takes_effect_at_reboot_and_the_old_rate_goes_unanswered() {
    let mut c = lockstep(SimBusConfig::default());
    let code = tellegen_herkulex::units::code_from_baud(666_666).unwrap();
    c.write(1, Memory::Eep, &reg::BAUD_RATE, u16::from(code))
        .unwrap();
    // written, not yet in effect: the servo answers at the old rate
    assert_eq!(
        c.read(1, Memory::Eep, &reg::BAUD_RATE).unwrap().0,
        u16::from(code)
    );
    c.transact(1, &Request::Reboot).unwrap();
    c.wait(0.1);
    assert!(
        c.without_retries(|c| c.stat(1)).is_err(),
        "answered at the old rate"
    );
    // the others stay at the old rate; servo 1 answers at the new one
    c.stat(2).unwrap();
    c.port_mut().bus_mut().set_host_baud(666_666);
    c.stat(1).unwrap();
    assert!(c.without_retries(|c| c.stat(2)).is_err());
    assert_eq!(
        c.port()
            .bus()
            .servos()
            .iter()
            .map(|s| s.baud())
            .collect::<Vec<_>>(),
        [666_666, 117_647, 117_647]
    );
}

#[test]
fn servos_at_one_id_answer_together_and_their_replies_collide() {
    // two new servos at the factory id, their shafts at different angles, beside servo 3
    let config = SimBusConfig {
        ids: Some(vec![253, 253, 3]),
        ..SimBusConfig::default()
    };
    let joints = (1..=3).map(JointServo::direct).collect();
    let bus = SimBus::new(paper_arm(), joints, &[0.3, -0.4, 0.0], config).unwrap();
    let mut c = Client::new(SimPort::new(bus, Pacing::Lockstep), ClientConfig::default());
    // identical replies (a STAT of two servos in the same state) lie on each other unchanged
    assert!(c.stat(253).is_ok());
    // their positions differ: the bits of both, ANDed, fail the checksum
    let read = c.without_retries(|c| c.read(253, Memory::Ram, &reg::CALIBRATED_POSITION));
    assert!(read.is_err(), "{read:?}");
    assert!(c.stats().frame_errors > 0, "{:?}", c.stats());
    assert!(c.read(3, Memory::Ram, &reg::CALIBRATED_POSITION).is_ok());
    assert_eq!(c.port().bus().stats().collisions, 2);
}
