//! The bridge's servo cycle ([`Servos`]) on the simulated bus in lockstep: start-up checks, the
//! safe state, per-servo counters, a fault set in the bus URL.

use std::path::Path;

use tellegen_drive::JointServo;
use tellegen_dynamics::{Model, Validation, load_model};
use tellegen_herkulex::registers::{self as reg, Memory};
use tellegen_port::{Client, ClientConfig, Port};
use tellegen_servo_bridge::actuators::{Actuation, Actuators, Reading, ServoSettings, Servos};
use tellegen_servo_bridge::{Bus, BusArm, OpenBus, open_bus};
use tellegen_sim_bus::{Fault, Pacing, SimBus, SimBusConfig, SimPort};

fn paper_arm() -> Model {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/paper-arm.toml");
    load_model(&path, Validation::default()).unwrap()
}

/// The simulated bus as the bridge opens it: servos `joints` driving the paper arm at rest at 0.
fn open(config: SimBusConfig, joints: &[JointServo]) -> tellegen_servo_bridge::Result<SimBus> {
    open_of(&paper_arm(), config, joints)
}

/// [`open`] with servos driving `model`.
fn open_of(
    model: &Model,
    config: SimBusConfig,
    joints: &[JointServo],
) -> tellegen_servo_bridge::Result<SimBus> {
    let arm = BusArm {
        model,
        joints,
        q0: &[0.0; 3],
        physics_hz: config.physics_hz,
        brake_damping: 0.0,
    };
    match open_bus(&Bus::Sim(config), &arm)? {
        OpenBus::Sim(bus) => Ok(*bus),
        other => panic!("a sim:// bus opened as {other:?}"),
    }
}

/// Servos 1, 2, 3 driving joints 1, 2, 3 directly.
fn bus(config: SimBusConfig) -> SimBus {
    open(config, &ServoSettings::direct(3).joints).unwrap()
}

fn start(
    bus: SimBus,
    settings: ServoSettings,
) -> Result<Servos<SimPort>, tellegen_servo_bridge::Error> {
    let client = Client::new(SimPort::new(bus, Pacing::Lockstep), ClientConfig::default());
    Servos::start(client, settings, paper_arm())
}

#[test]
fn start_up_refuses_standing_errors_unless_told_and_leaves_the_servos_braked() {
    let mut b = bus(SimBusConfig::default());
    b.servo_mut(2).unwrap().inject(Fault::DriverFault);
    b.advance_to(0.01).unwrap();
    b.servo_mut(2).unwrap().clear_fault(Fault::DriverFault);
    let e = start(b, ServoSettings::direct(3)).unwrap_err();
    assert!(
        e.to_string()
            .contains("servo 2: status error DRIVER_FAULT at start-up"),
        "{e}"
    );
    let mut b = bus(SimBusConfig::default());
    b.servo_mut(2).unwrap().inject(Fault::DriverFault);
    b.advance_to(0.01).unwrap();
    b.servo_mut(2).unwrap().clear_fault(Fault::DriverFault);
    let told = ServoSettings {
        clear_errors: true,
        ..ServoSettings::direct(3)
    };
    let mut s = start(b, told).unwrap();
    let c = s.client_mut();
    let t = c.port().now() + 0.002;
    c.port_mut().idle_until(t).unwrap();
    for id in 1..=3 {
        assert!(c.stat(id).unwrap().error.is_empty());
        assert_eq!(
            c.read(id, Memory::Ram, &reg::TORQUE_CONTROL).unwrap().0,
            u16::from(reg::torque::BRAKE)
        );
    }
}

#[test]
fn start_up_refuses_joint_limits_beyond_the_servo_range_and_a_wrong_ack_policy() {
    // a gear of 2 maps the joints' +-pi/2 to +-pi at the servo: beyond its 21..=1002 counts
    let geared: Vec<JointServo> = (1..=3)
        .map(|id| JointServo {
            gear: 2.0,
            ..JointServo::direct(id)
        })
        .collect();
    let b = open(SimBusConfig::default(), &geared).unwrap();
    let e = start(
        b,
        ServoSettings {
            joints: geared,
            ..ServoSettings::direct(3)
        },
    )
    .unwrap_err();
    assert!(
        e.to_string()
            .contains("servo 1: joint 0 limits -1.571..=1.571 reach -42..=1066 counts, beyond the servo's position range 21..=1002"),
        "{e}"
    );
    let mut c = Client::new(
        SimPort::new(bus(SimBusConfig::default()), Pacing::Lockstep),
        ClientConfig::default(),
    );
    c.write(3, Memory::Ram, &reg::ACK_POLICY, 2).unwrap();
    let e = start(c.into_port().into_bus(), ServoSettings::direct(3)).unwrap_err();
    assert!(e.to_string().contains("servo 3: ACK policy 2"), "{e}");
}

#[test]
fn per_servo_frame_errors_and_failures_are_counted_in_the_readings() {
    // 2 % of the bytes corrupted fails 4 in 10 attempts, and the losses come in runs: a request
    // whose size byte was corrupted leaves a servo deaf until its Packet Garbage Check Period
    // (202 ms) drops it, so the start-up waits that out between its rounds (before, it failed
    // with 15 lost replies in a row on 4 of the seeds 7..=13)
    let b = bus(SimBusConfig {
        corrupt: 0.02,
        seed: 8,
        ..SimBusConfig::default()
    });
    let mut s = start(
        b,
        ServoSettings {
            lost_after: 1000,
            ..ServoSettings::direct(3)
        },
    )
    .unwrap();
    let (f0, lost0) = (s.client().stats().frame_errors, s.client().stats().failures);
    let mut r = Reading::default();
    for _ in 0..500 {
        s.cycle(Actuation::torque(&[0.0; 3]), 2e-3, &mut r).unwrap();
    }
    let frame: u32 = r.servos.iter().map(|x| x.frame_errors).sum();
    let failures: u32 = r.servos.iter().map(|x| x.failures).sum();
    // the position reads' share of the client's count (status reads see some too)
    let total = s.client().stats().frame_errors - f0;
    assert!(
        frame > 0 && u64::from(frame) <= total,
        "{frame} of {total}: {:?}",
        r.servos
    );
    assert_eq!(
        u64::from(failures),
        s.client().stats().failures - lost0,
        "{:?}",
        s.client().stats()
    );
}

#[test]
fn a_fault_set_in_the_bus_url_releases_torque_and_the_bridge_reports_it_and_goes_safe() {
    let Bus::Sim(config) = "sim://?baud=666666&fault=2:overload@0.05"
        .parse::<Bus>()
        .unwrap()
    else {
        panic!("a sim bus")
    };
    assert_eq!(config.faults, [(2, Fault::Overload, 0.05)]);
    let mut s = start(bus(config), ServoSettings::direct(3)).unwrap();
    let mut first_fault = None;
    let mut r = Reading::default();
    for k in 0..100 {
        s.cycle(Actuation::torque(&[0.0; 3]), 2e-3, &mut r).unwrap();
        if let (None, Some(f)) = (&first_fault, r.fault) {
            first_fault = Some((k, f.to_string()));
        }
    }
    let (k, why) = first_fault.expect("the fault was reported");
    assert!(why.contains("servo 2: OVERLOAD: torque released"), "{why}");
    let t = s.client().port().bus().now();
    println!("fault at 0.05 s reported at cycle {k} (bus time now {t:.3} s): {why}");
    // the round robin of condition reads reads each servo's Torque Control back: servo 2 was
    // released by its policy, the others braked by the bridge; none has its torque on
    let every = u64::from(tellegen_servo_bridge::actuators::STATUS_EVERY);
    for _ in 0..3 * every {
        s.cycle(Actuation::Safe, 2e-3, &mut r).unwrap();
    }
    let read: Vec<_> = r
        .servos
        .iter()
        .map(|v| (v.id, v.torque_control, v.torque_on))
        .collect();
    let (free, brake) = (Some(reg::torque::FREE), Some(reg::torque::BRAKE));
    assert_eq!(
        read,
        [(1, brake, false), (2, free, false), (3, brake, false)]
    );
    let c = s.client_mut();
    assert_eq!(
        c.read(2, Memory::Ram, &reg::TORQUE_CONTROL).unwrap().0,
        u16::from(reg::torque::FREE)
    );
    for id in [1, 3] {
        assert_eq!(
            c.read(id, Memory::Ram, &reg::TORQUE_CONTROL).unwrap().0,
            u16::from(reg::torque::BRAKE)
        );
    }
    for (url, needle) in [
        ("sim://?fault=2:melt@1", "unknown fault \"melt\""),
        ("sim://?fault=2@1", "expected ID:KIND@SECONDS"),
        ("sim://?fault=2:overload@-1", "expected ID:KIND@SECONDS"),
    ] {
        let e = url.parse::<Bus>().unwrap_err();
        assert!(e.to_string().contains(needle), "{url}: {e}");
    }
    let Bus::Sim(config) = "sim://?fault=9:overheat@1".parse::<Bus>().unwrap() else {
        panic!("a sim bus")
    };
    let e = open(config, &ServoSettings::direct(3).joints).unwrap_err();
    assert!(
        e.to_string().contains("servo 9, which is not on the bus"),
        "{e}"
    );
}

#[test]
fn start_up_brakes_every_servo_with_its_first_request() {
    // servos left running by a bridge that died: torque on
    let mut c = Client::new(
        SimPort::new(bus(SimBusConfig::default()), Pacing::Lockstep),
        ClientConfig::default(),
    );
    for id in 1..=3 {
        let on = u16::from(reg::torque::ON);
        c.write(id, Memory::Ram, &reg::TORQUE_CONTROL, on).unwrap();
    }
    // the writes have left (they are not acknowledged: the client returns before)
    let t = c.port().now() + 0.01;
    c.port_mut().idle_until(t).unwrap();
    let taken_over = c.port().now();
    let byte = c.port().byte_time();
    let s = start(c.into_port().into_bus(), ServoSettings::direct(3)).unwrap();
    let braked: Vec<_> = s
        .client()
        .port()
        .bus()
        .releases()
        .filter(|r| r.at_s > taken_over)
        .copied()
        .collect();
    // one broadcast RAM_WRITE of Torque Control (10 bytes) reached all three at once, before any
    // other request (the start-up checks read 2 registers or more of each servo after it)
    let first: Vec<(u8, u8)> = braked.iter().take(3).map(|r| (r.id, r.to)).collect();
    assert_eq!(
        first,
        [1, 2, 3].map(|id| (id, reg::torque::BRAKE)),
        "{braked:?}"
    );
    for r in &braked[..3] {
        assert!(
            r.at_s <= taken_over + 10.0 * byte + 1e-9,
            "servo {} braked {} s after the take-over: not the first request",
            r.id,
            r.at_s - taken_over
        );
    }
}

#[test]
fn a_servo_that_missed_the_torque_on_broadcast_is_turned_on_again_from_its_read_back() {
    let mut s = start(bus(SimBusConfig::default()), ServoSettings::direct(3)).unwrap();
    let mut r = Reading::default();
    s.cycle(Actuation::torque(&[0.0; 3]), 2e-3, &mut r).unwrap();
    // the broadcast did not reach servo 2 (a corrupted packet): it stays braked
    s.client_mut()
        .write(
            2,
            Memory::Ram,
            &reg::TORQUE_CONTROL,
            u16::from(reg::torque::BRAKE),
        )
        .unwrap();
    let every = u64::from(tellegen_servo_bridge::actuators::STATUS_EVERY);
    let mut seen = Vec::new();
    for _ in 0..6 * every {
        s.cycle(Actuation::torque(&[0.0; 3]), 2e-3, &mut r).unwrap();
        if let Some(k) = r.condition_read {
            seen.push((r.servos[k].id, r.servos[k].torque_on));
        }
    }
    // read back braked once, then on again after the next broadcast
    let servo2: Vec<bool> = seen
        .iter()
        .filter(|(id, _)| *id == 2)
        .map(|(_, on)| *on)
        .collect();
    assert_eq!(servo2.first(), Some(&false), "{seen:?}");
    assert_eq!(servo2.last(), Some(&true), "{seen:?}");
    let c = s.client_mut();
    assert_eq!(
        c.read(2, Memory::Ram, &reg::TORQUE_CONTROL).unwrap().0,
        u16::from(reg::torque::ON)
    );
}

/// Servo `id`'s RAM register `r`, read through the bridge's client.
fn ram(s: &mut Servos<SimPort>, id: u8, r: &reg::Register) -> u16 {
    s.client_mut().read(id, Memory::Ram, r).unwrap().0
}

#[test]
fn start_up_sets_every_servo_to_keep_its_envelope_and_reads_it_back() {
    let model = paper_arm();
    let mut s = start(bus(SimBusConfig::default()), ServoSettings::direct(3)).unwrap();
    let counts = |q: f64| (q / tellegen_herkulex::units::RAD_PER_COUNT + 512.0).round() as u16;
    for (k, j) in model.joints.iter().enumerate() {
        let id = k as u8 + 1;
        // the joint limits widened by bridge.servo_margin (0.2 rad)
        assert_eq!(
            (
                ram(&mut s, id, &reg::MIN_POSITION),
                ram(&mut s, id, &reg::MAX_POSITION)
            ),
            (counts(j.limits.lower - 0.2), counts(j.limits.upper + 0.2))
        );
        // the paper arm's effort limit is the stall torque: full duty
        assert_eq!(ram(&mut s, id, &reg::MAX_PWM), 1023);
        // every joint of the paper arm turns about the vertical: a drive beyond its position
        // limits is freed (POSITION_LIMIT added to the factory 0x35)
        assert_eq!(ram(&mut s, id, &reg::TORQUE_POLICY), 0x37);
    }
    // a joint that would fall keeps its drive; an effort limit below the stall torque caps the
    // duty
    let mut half = paper_arm();
    half.joints[1].limits.effort = Some(0.59);
    let client = Client::new(
        SimPort::new(bus(SimBusConfig::default()), Pacing::Lockstep),
        ClientConfig::default(),
    );
    let settings = ServoSettings {
        release_at_position_limit: Some(vec![true, false, true]),
        ..ServoSettings::direct(3)
    };
    let mut s = Servos::start(client, settings, half).unwrap();
    assert_eq!(ram(&mut s, 2, &reg::TORQUE_POLICY), 0x35);
    assert_eq!(ram(&mut s, 2, &reg::MAX_PWM), 512);
}

/// Drive at rest, then servo 1's drive sticks at full duty and the bridge stops transacting (it
/// is gone: no brake, no reads) for 1.5 s of bus time. Returns joint 0's position and speed
/// when it crossed its servo's Max Position and at the end, and servo 1's Torque Control then.
fn runaway_with_the_bridge_gone(release: bool) -> ((f64, f64), (f64, f64), u16) {
    let settings = ServoSettings {
        release_at_position_limit: Some(vec![release; 3]),
        ..ServoSettings::direct(3)
    };
    let mut s = start(bus(SimBusConfig::default()), settings).unwrap();
    let mut r = Reading::default();
    for _ in 0..50 {
        s.cycle(Actuation::torque(&[0.0; 3]), 2e-3, &mut r).unwrap();
    }
    let max = ram(&mut s, 1, &reg::MAX_POSITION);
    let max_q = tellegen_herkulex::units::rad_from_counts(max);
    let port = s.client_mut().port_mut();
    port.bus_mut().servo_mut(1).unwrap().inject(Fault::Runaway);
    let mut crossed = None;
    let t0 = port.now();
    while port.now() < t0 + 1.5 {
        let t = port.now() + 1e-3;
        port.idle_until(t).unwrap();
        let arm = port.bus().arm();
        let (q, qd) = (arm.q()[0], arm.qd()[0]);
        if crossed.is_none() && q > max_q {
            crossed = Some((q, qd));
        }
    }
    let arm = port.bus().arm();
    let end = (arm.q()[0], arm.qd()[0]);
    let torque = port
        .bus()
        .servos()
        .iter()
        .find(|v| v.id() == 1)
        .unwrap()
        .ram_value(&reg::TORQUE_CONTROL);
    (
        crossed.expect("the runaway never reached Max Position"),
        end,
        torque,
    )
}

#[test]
fn with_the_bridge_gone_a_runaway_drive_is_freed_at_its_servos_own_position_limit() {
    // the policy the bridge wrote: the servo frees its drive as it crosses Max Position, so
    // the joint goes on no faster than it crossed (the simulated gear has no friction: it
    // coasts, where a real gearbox would stop it)
    let (crossed, end, torque) = runaway_with_the_bridge_gone(true);
    println!("released: crossed Max Position at {crossed:?}, ended at {end:?}");
    assert_eq!(torque, u16::from(reg::torque::FREE));
    assert!(
        end.1 <= crossed.1 + 0.05,
        "driven on: {crossed:?} -> {end:?}"
    );
    // without it the drive pushes on to the end of its travel at full speed
    let (crossed, end, torque) = runaway_with_the_bridge_gone(false);
    println!("kept: crossed Max Position at {crossed:?}, ended at {end:?}");
    assert_eq!(torque, u16::from(reg::torque::ON));
    assert!(end.0 > crossed.0 + 1.0, "{crossed:?} -> {end:?}");
}

#[test]
fn the_watchdog_relay_holds_while_the_bridge_cycles_and_drops_when_it_hangs() {
    use tellegen_port::ModemLine;
    use tellegen_servo_bridge::actuators::Fault as ServoFault;
    // the servos' supply through a relay on DTR that drops 30 ms after the line last changed
    // (a few of the bridge's longest cycles: 7.6 ms on the wire at 115 200 baud, more with a
    // reply lost)
    let b = bus(SimBusConfig {
        watchdog: Some((ModemLine::Dtr, 0.030)),
        ..SimBusConfig::default()
    });
    let settings = ServoSettings {
        watchdog: Some(ModemLine::Dtr),
        ..ServoSettings::direct(3)
    };
    let mut s = start(b, settings).unwrap();
    let mut r = Reading::default();
    // every cycle toggles the line as it begins: the relay holds for 500 of them
    let mut last = 0.0;
    for _ in 0..500 {
        last = s.client().port().now();
        s.cycle(Actuation::torque(&[0.0; 3]), 2e-3, &mut r).unwrap();
        assert!(s.client().port().bus().powered());
        assert_eq!(r.fault, None);
    }
    // the bridge hangs: no cycle for 60 ms; the relay drops 30 ms after the last change (the
    // last cycle's start, within a physics step), every servo loses its torque at that moment
    let port = s.client_mut().port_mut();
    let hung = port.now();
    port.idle_until(hung + 0.060).unwrap();
    assert!(!port.bus().powered());
    let dropped: Vec<_> = port
        .bus()
        .releases()
        .filter(|r| r.at_s > last)
        .map(|r| (r.id, r.at_s - last))
        .collect();
    println!("relay dropped: {dropped:?} s after the last cycle began");
    assert_eq!(dropped.len(), 3, "{dropped:?}");
    for (id, after) in &dropped {
        assert!((0.030..=0.0306).contains(after), "servo {id}: {after} s");
    }
    // the bridge goes on: the relay closes again, but the servos came back as from a power-up
    // (factory position limits): the bridge finds that out and will not drive them
    let mut reset = None;
    for _ in 0..1000 {
        s.cycle(Actuation::torque(&[0.0; 3]), 2e-3, &mut r).unwrap();
        if let Some(f @ ServoFault::Reset { .. }) = r.fault {
            reset = Some(f);
            break;
        }
    }
    assert!(s.client().port().bus().powered());
    let reset = reset.expect("the servos' reset goes unnoticed");
    println!("then: {reset}");
    // held: the servos stay braked
    for _ in 0..10 {
        s.cycle(Actuation::torque(&[0.0; 3]), 2e-3, &mut r).unwrap();
        assert_eq!(r.fault, Some(reset));
    }
    for id in 1..=3 {
        assert_ne!(
            ram(&mut s, id, &reg::TORQUE_CONTROL),
            u16::from(reg::torque::ON),
            "servo {id}"
        );
    }
}

#[test]
fn torque_is_as_commanded_whatever_the_supply_voltage() {
    let motor = tellegen_drive::Motor::DRS_0101;
    for volts in [6.8, 7.4, 8.4] {
        let b = bus(SimBusConfig {
            supply_v: volts,
            ..SimBusConfig::default()
        });
        let mut s = start(b, ServoSettings::direct(3)).unwrap();
        let mut r = Reading::default();
        // joint 0 at rest: 0.3 N m; the others none
        let tau = [0.3, 0.0, 0.0];
        s.cycle(Actuation::torque(&tau), 2e-3, &mut r).unwrap();
        // (the S_JOG takes 1.7 ms on the wire at 115 200 baud)
        let port = s.client_mut().port_mut();
        let t = port.now() + 4e-3;
        port.idle_until(t).unwrap();
        let bus = port.bus();
        // what the drive gave over the last step, against the command less the back-EMF of the
        // speed the joint has gained since (it was commanded at rest)
        let omega = bus.arm().qd()[0];
        let want = tau[0] - motor.stall_torque * omega / motor.no_load_speed;
        let got = bus.joint_torques()[0];
        // a nominal conversion would give 0.3 N m times volts / 7.4 (13 % more at 8.4 V)
        println!("{volts} V: {got:.4} N m applied, {want:.4} wanted");
        assert!((got - want).abs() < 0.003, "{volts} V: {got} vs {want}");
    }
}

#[test]
fn a_joint_that_moved_between_start_up_and_the_first_cycle_is_believed_where_it_is() {
    // the paper arm on its side, braked: gravity pulls it down while the bridge is busy between
    // its start-up reads and its first cycle (opening its transport, on a loaded host)
    let mut model = paper_arm();
    model.gravity = nalgebra::Vector3::new(0.0, -9.81, 0.0);
    let settings = ServoSettings::direct(3);
    let bus = open_of(&model, SimBusConfig::default(), &settings.joints).unwrap();
    let client = Client::new(SimPort::new(bus, Pacing::Lockstep), ClientConfig::default());
    let mut s = Servos::start(client, settings, model).unwrap();
    let port = s.client_mut().port_mut();
    let t = port.now() + 0.3;
    port.idle_until(t).unwrap();
    let mut r = Reading::default();
    // the first cycle after the pause, at the loop's period
    s.cycle(Actuation::Safe, 2e-3, &mut r).unwrap();
    let fallen = s.client().port().bus().arm().q()[0];
    let falling = s.client().port().bus().arm().qd()[0];
    println!(
        "fallen to {fallen:.4} rad at {falling:.3} rad/s, read {:.4} rad, {:.3} rad/s: {:?}",
        r.q[0], r.qd[0], r.servos[0]
    );
    assert!(fallen < -0.1, "the arm did not fall: {fallen}");
    // read where it is (the cycle's later reads take bus time the arm falls on), not refuted
    // as a jump the drive cannot make in one period; falling as fast as it falls (the servo's
    // Differential Position, read with the position after the gap: the mean speed over the
    // gap, 0.46 rad in 0.3 s, is 1.5 rad/s), within the register's 0.51 rad/s per count
    assert!((r.q[0] - fallen).abs() < 0.05, "{} vs {fallen}", r.q[0]);
    assert!((r.qd[0] - falling).abs() < 0.3, "{} vs {falling}", r.qd[0]);
    assert_eq!(r.servos[0].frame_errors, 0, "{:?}", r.servos[0]);
    assert_eq!(r.fault, None);
}

#[test]
fn position_mode_writes_the_velocity_feedforward_only_when_told() {
    let q = [0.1, 0.0, 0.0];
    let mut seen = Vec::new();
    for feedforward in [true, false] {
        let settings = ServoSettings {
            position_feedforward: feedforward,
            ..ServoSettings::direct(3)
        };
        let mut s = start(bus(SimBusConfig::default()), settings).unwrap();
        let factory = ram(&mut s, 1, &reg::POSITION_FF1);
        let mut r = Reading::default();
        for _ in 0..5 {
            s.cycle(
                Actuation::Position {
                    q: &q,
                    qd: &[0.0; 3],
                },
                2e-3,
                &mut r,
            )
            .unwrap();
        }
        seen.push((factory, ram(&mut s, 1, &reg::POSITION_FF1)));
    }
    println!(
        "FF1 (factory, after position cycles): written {:?}, left {:?}",
        seen[0], seen[1]
    );
    // written from the motor model, else the servo's own left as it was
    assert_ne!(seen[0].1, seen[0].0, "{seen:?}");
    assert_eq!(seen[1].1, seen[1].0, "{seen:?}");
}

#[test]
fn a_joint_in_position_mode_follows_the_setpoint_on_its_own_controller_beside_torque_joints() {
    use tellegen_servo_bridge::Mode;
    let settings = ServoSettings {
        modes: vec![Mode::Torque, Mode::Torque, Mode::Position],
        ..ServoSettings::direct(3)
    };
    let mut s = start(bus(SimBusConfig::default()), settings).unwrap();
    // joints 1 and 2 free of torque, joint 3 told to go to 0.3 rad at 0.5 rad/s
    let (tau, mut q) = ([0.0; 3], [0.0f64; 3]);
    let qd = [0.0, 0.0, 0.5];
    let mut r = Reading::default();
    for _ in 0..500 {
        q[2] = (q[2] + 0.5 * 2e-3).min(0.3);
        let qd = if q[2] < 0.3 { qd } else { [0.0; 3] };
        let act = Actuation::Torque {
            tau: &tau,
            q: &q,
            qd: &qd,
        };
        s.cycle(act, 2e-3, &mut r).unwrap();
    }
    let modes: Vec<u16> = (1..=3)
        .map(|id| ram(&mut s, id, &reg::CURRENT_CONTROL_MODE))
        .collect();
    println!("after 1 s: q {:?}, control modes {modes:?}", r.q);
    // the servos of joints 1 and 2 take PWM (continuous rotation, 1), joint 3's its goals (0)
    assert_eq!(modes, [1, 1, 0]);
    assert!((r.q[2] - 0.3).abs() < 0.01, "{:?}", r.q);
    // the PWM joints, at zero torque, move only as joint 3's reaction and gravity move them
    assert_eq!(r.fault, None);
    // a joint in position mode needs the setpoint: torques alone are refused, not guessed
    let e = s
        .cycle(Actuation::torque(&tau), 2e-3, &mut r)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("servo 3: joint 2 in position mode without a setpoint"),
        "{e}"
    );
}

/// The paper arm on a wall (gravity along -y: the links hang along it at q1 = -pi/2), its links
/// `heavier` times as heavy as the model says.
fn arm_on_a_wall(heavier: f64) -> Model {
    with_links(heavier, 1.0)
}

/// [`arm_on_a_wall`] with its links' masses and inertias (about their centres) scaled.
fn with_links(mass: f64, inertia: f64) -> Model {
    let m = paper_arm();
    let mut joints = m.joints.clone();
    for j in &mut joints {
        j.body.mass *= mass;
        j.body.inertia_com *= inertia;
    }
    // rebuilt: a model's caches are made from its joints
    let gravity = nalgebra::Vector3::new(0.0, -9.81, 0.0);
    Model::new(&m.name, joints, gravity, m.tool)
}

/// Servos 1..=3 started (in lockstep) on the arm on a wall hanging at rest, its links `heavier`
/// than [`arm_on_a_wall`]`(1.0)`, which they are told it is.
fn hanging_on_a_wall(heavier: f64) -> Servos<SimPort> {
    let settings = ServoSettings::direct(3);
    let arm = BusArm {
        model: &arm_on_a_wall(heavier),
        joints: &settings.joints,
        q0: &[-1.55, 0.0, 0.0],
        physics_hz: 1000.0,
        brake_damping: 0.0,
    };
    let OpenBus::Sim(bus) = open_bus(&Bus::Sim(SimBusConfig::default()), &arm).unwrap() else {
        panic!("a sim:// bus")
    };
    let client = Client::new(
        SimPort::new(*bus, Pacing::Lockstep),
        ClientConfig::default(),
    );
    Servos::start(client, settings, arm_on_a_wall(1.0)).unwrap()
}

/// `tellegen servos check-model` in lockstep: the servos of an arm whose links are `heavier`
/// than the model's hold it at three poses.
fn check_the_model_of(heavier: f64) -> tellegen_servo_bridge::model_check::ModelCheck {
    use tellegen_servo_bridge::model_check::{CheckConfig, check_model};
    let model = arm_on_a_wall(1.0);
    let settings = ServoSettings::direct(3);
    let mut s = hanging_on_a_wall(heavier);
    let config = CheckConfig {
        poses: vec![
            vec![-0.8, 0.0, 0.0],
            vec![-0.8, 0.0, 0.8],
            vec![-1.2, 0.0, -0.6],
        ],
        ..CheckConfig::of(&model)
    };
    check_model(&mut s, &model, &settings.joints, &settings.motor, &config).unwrap()
}

#[test]
fn the_model_check_passes_the_right_model_and_catches_links_a_quarter_heavier() {
    let right = check_the_model_of(1.0);
    let wrong = check_the_model_of(1.25);
    for p in &right.poses {
        println!("right model: {p}");
    }
    for p in &wrong.poses {
        println!("links 25 % heavier: {p}");
    }
    assert!(right.passed());
    assert!(!wrong.passed());
    // the servos hold what the model says to within the controller's quantisation: one count
    // of error is Kp / 16 = 27.5 PWM, 0.032 N m
    for p in &right.poses {
        for (h, g) in p.held.iter().zip(&p.model) {
            assert!((h - g).abs() < 0.04, "{p}");
        }
    }
    // the heavier arm takes a quarter more: beyond the tolerance (0.05 N m + 15 %) where the
    // load is large, at joint 0 in the two most loaded poses
    assert!(
        !wrong.poses[0].pass[0] && !wrong.poses[1].pass[0],
        "{wrong:?}"
    );
    // the paper's arm, its joint axes along gravity: nothing to compare, said before it moves
    use tellegen_servo_bridge::model_check::{CheckConfig, check_model};
    let settings = ServoSettings::direct(3);
    let mut s = start(bus(SimBusConfig::default()), settings.clone()).unwrap();
    let model = paper_arm();
    let config = CheckConfig::of(&model);
    let asked = s.client().stats().requests;
    let e = check_model(&mut s, &model, &settings.joints, &settings.motor, &config)
        .unwrap_err()
        .to_string();
    assert!(e.contains("nothing to compare"), "{e}");
    assert_eq!(s.client().stats().requests, asked, "the servos were driven");
}

#[test]
fn a_scan_finds_each_servo_at_its_baud_rate_with_its_model_and_supply() {
    use tellegen_servo_bridge::bringup::{SERVO_BAUDS, scan};
    // servos 1, 2, 3 at 115 200 baud, two of them mapped as 7 and 9: the host tries every rate
    let joints = [
        JointServo::direct(7),
        JointServo::direct(2),
        JointServo::direct(9),
    ];
    let config = SimBusConfig {
        supply_v: 8.1,
        ..SimBusConfig::default()
    };
    let found = scan(
        |baud| {
            let mut bus = open(config.clone(), &joints).unwrap();
            bus.set_host_baud(baud);
            Ok(SimPort::new(bus, Pacing::Lockstep))
        },
        &SERVO_BAUDS,
        0..=253,
    )
    .unwrap();
    for f in &found {
        println!("{f}");
    }
    let at: Vec<(u32, u8)> = found.iter().map(|f| (f.baud, f.id)).collect();
    assert_eq!(at, [(115_200, 2), (115_200, 7), (115_200, 9)]);
    for f in &found {
        assert_eq!(f.model.0, 0x01, "{f}");
        assert!((f.volts - 8.1).abs() < 0.1, "{f}");
        assert!(f.status.error.is_empty(), "{f}");
    }
}
#[test]
fn identify_finds_the_drives_as_they_are_and_an_inertia_a_fifth_above_the_models() {
    use tellegen_drive::Motor;
    use tellegen_servo_bridge::identify::{IdentifyConfig, identify};
    // the arm as built: its links' inertia 20 % above the model's (their masses as weighed),
    // its drives weaker and slower than the DRS-0101's quoted 1.18 N m and 6.31 rad/s
    let built = with_links(1.0, 1.2);
    let drive = Motor {
        stall_torque: 1.0,
        no_load_speed: 5.5,
        ..Motor::DRS_0101
    };
    let model = arm_on_a_wall(1.0);
    let settings = ServoSettings::direct(3);
    let arm = BusArm {
        model: &built,
        joints: &settings.joints,
        q0: &[-1.55, 0.0, 0.0],
        physics_hz: 1000.0,
        brake_damping: 0.0,
    };
    let config = SimBusConfig {
        motor: drive,
        ..SimBusConfig::default()
    };
    let OpenBus::Sim(bus) = open_bus(&Bus::Sim(config), &arm).unwrap() else {
        panic!("a sim:// bus")
    };
    let client = Client::new(
        SimPort::new(*bus, Pacing::Lockstep),
        ClientConfig::default(),
    );
    let mut s = Servos::start(client, settings.clone(), model.clone()).unwrap();
    // about a pose gravity loads joints 0 and 2 (joint 1's velocity limit, 0.07 rad/s, leaves
    // it too little motion to fit)
    let pose = vec![-0.8, 0.0, 0.8];
    let config = IdentifyConfig {
        joints: vec![0, 2],
        ..IdentifyConfig::about(&model, pose.clone())
    };
    let fits = identify(&mut s, &model, &settings.joints, &config).unwrap();
    let mut data = tellegen_dynamics::Data::new(&built);
    let truth = tellegen_dynamics::mass_matrix(&built, &mut data, &pose)
        .unwrap()
        .clone();
    for f in &fits {
        let i = f.joint;
        println!("{f}; built: inertia {:.4}", truth[(i, i)]);
        // (measured: 1.001 N m, 5.39 rad/s, inertia within 2.5 %)
        assert!(
            (f.stall_torque / drive.stall_torque - 1.0).abs() < 0.03,
            "{f}"
        );
        assert!(
            (f.no_load_speed / drive.no_load_speed - 1.0).abs() < 0.05,
            "{f}"
        );
        assert!(f.friction.abs() < 0.01, "{f}");
        assert!((f.inertia / truth[(i, i)] - 1.0).abs() < 0.05, "{f}");
        assert!(f.inertia > 1.12 * f.model_inertia, "{f}");
        assert!(f.residual < 0.01, "{f}");
    }
}

#[test]
fn a_calibration_check_refuses_joints_whose_limits_leave_no_room_from_zero() {
    use tellegen_servo_bridge::calibrate::check_calibration;
    let arm = paper_arm();
    let mut joints = arm.joints.clone();
    joints[1].limits.lower = 0.1;
    let model = Model::new(&arm.name, joints, arm.gravity, arm.tool);
    let mut s = start(bus(SimBusConfig::default()), ServoSettings::direct(3)).unwrap();
    let asked = s.client().stats().requests;
    let e = check_calibration(&mut s, &model, 0.2, 0.2, 50.0, |_, _| true)
        .unwrap_err()
        .to_string();
    assert!(e.contains("joint 1: its limits 0.1..="), "{e}");
    assert_eq!(s.client().stats().requests, asked, "the servos were driven");
}

#[test]
fn a_gravity_loaded_joint_held_in_position_mode_is_reported_where_it_is() {
    // the arm on a wall held by its servos' own controllers at a pose gravity loads (0.54 N m
    // at joint 0): the bridge does not know their torques, and predicting the arm's fall as if
    // there were none biased its tracked position by 0.044 rad
    let mut s = hanging_on_a_wall(1.0);
    let mut r = Reading::default();
    let goal = [-0.8, 0.0, 0.0];
    let mut t = s.client().port().now();
    let mut worst = 0.0f64;
    for k in 0..600 {
        s.client_mut().port_mut().idle_until(t).unwrap();
        let hold = Actuation::Position {
            q: &goal,
            qd: &[0.0; 3],
        };
        s.cycle(hold, 0.01, &mut r).unwrap();
        t += 0.01;
        // at rest after 2 s
        if k >= 200 {
            let truth = s.client().port().bus().arm().q();
            let off = r.q.iter().zip(truth).map(|(a, b)| (a - b).abs());
            worst = off.fold(worst, f64::max);
        }
    }
    println!("held at {:?}: tracked up to {worst:.4} rad off", r.q);
    // within the readings' quantisation (5.7 mrad a count) and the tracker's jitter
    assert!(worst < 0.008, "{worst} rad");
}
