//! The bridge process in one tokio runtime on the ideal bus, with a test node standing in for the
//! torque process: which torque commands it applies (those with its lease that answer a recent
//! joint state), which it ignores and counts, and how it saturates what the drives cannot give.

use std::path::Path;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use tellegen_dynamics::{Validation, load_model};
use tellegen_msgs::{ActuatorState, ControlMode, JointState, TorqueCommand, keys};
use tellegen_servo_bridge::{BridgeConfig, BridgeSettings, Bus, StaleHold, run};
use tellegen_transport::{Holder, Node, RobotId, Source, TransportConfig, free_tcp_endpoint};

/// One bridge at a time: on two cores, three starting at once starve each other's start-up, and
/// an arm gravity loads falls, braked, until its first command.
static ONE_BRIDGE: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

/// A bridge on the ideal bus for `robot` with `settings`, and a node of the torque process's
/// role on its hub (the hub's endpoint): the bridge's task and the sender that stops it.
async fn bridge(
    robot: &RobotId,
    settings: BridgeSettings,
) -> (
    Node,
    String,
    tokio::task::JoinHandle<tellegen_servo_bridge::Result<tellegen_servo_bridge::BridgeStats>>,
    tokio::sync::oneshot::Sender<()>,
) {
    bridge_of(robot, settings, paper_arm()).await
}

fn paper_arm() -> tellegen_dynamics::Model {
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/paper-arm.toml");
    load_model(&model, Validation::default()).unwrap()
}

/// [`bridge`] of `model`.
async fn bridge_of(
    robot: &RobotId,
    settings: BridgeSettings,
    model: tellegen_dynamics::Model,
) -> (
    Node,
    String,
    tokio::task::JoinHandle<tellegen_servo_bridge::Result<tellegen_servo_bridge::BridgeStats>>,
    tokio::sync::oneshot::Sender<()>,
) {
    let hub = free_tcp_endpoint().unwrap();
    let node = Node::open(
        &TransportConfig::peer(&hub, &[]),
        robot.clone(),
        Source::Torque,
        0,
    )
    .await
    .unwrap();
    let config = BridgeConfig {
        robot: robot.clone(),
        instance: 0,
        model,
        settings: BridgeSettings {
            realtime: false,
            ..settings
        },
        q0: vec![0.0; 3],
        transport: TransportConfig::peer(&free_tcp_endpoint().unwrap(), std::slice::from_ref(&hub)),
        run_dir: None,
    };
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let bridge = tokio::spawn(run(config, async move {
        let _ = stop_rx.await;
    }));
    (node, hub, bridge, stop_tx)
}

/// A commander on `node`: the joint states it answers, and the bridge's lease, granted.
async fn commander_on(node: &Node) -> (tellegen_transport::Subscriber<JointState>, Holder) {
    let robot = node.robot().clone();
    let states = node
        .subscriber::<JointState>(&keys::joint_state(&robot))
        .await
        .unwrap();
    let lease = Holder::acquire(node, &keys::torque_lease(&robot));
    granted(&lease).await;
    (states, lease)
}

/// Wait until `lease` holds a token.
async fn granted(lease: &Holder) {
    let token = lease.token();
    tokio::time::timeout(Duration::from_secs(10), async {
        while token.load(Ordering::Acquire) == 0 {
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    })
    .await
    .expect("the bridge grants the lease");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn only_the_lease_holders_recent_commands_are_applied_saturated_to_the_drives() {
    let _one = ONE_BRIDGE.lock().await;
    let robot = RobotId::new("bridge-lease").unwrap();
    // no command goes stale between two of the test's: every one counted is decided on
    let settings = BridgeSettings {
        bus: Bus::Ideal,
        command_timeout_ms: 50.0,
        brake_after_ms: 50.0,
        ..BridgeSettings::default()
    };
    let (node, _, bridge, stop_tx) = bridge(&robot, settings).await;
    let (states, lease) = commander_on(&node).await;
    let commands = node.publisher(&keys::torque_command(&robot)).await.unwrap();
    let token = lease.token();
    // for every joint state over 0.5 s: the holder's command (5 N m on joint 0, each sense in
    // turn: four times the drive's stall torque), one with another lease, one answering the
    // state 50 before
    let mut c = TorqueCommand {
        header: node.header(0),
        mode: ControlMode::ComputedTorque,
        state_seq: 0,
        lease: 0,
        tau: vec![0.0; 3],
        q_d: vec![0.0; 3],
        qd_d: vec![0.0; 3],
    };
    let (mut sent, mut foreign, mut late) = (0u64, 0u64, 0u64);
    let until = Instant::now() + Duration::from_millis(500);
    while Instant::now() < until {
        let s = tokio::time::timeout(Duration::from_secs(1), states.recv())
            .await
            .expect("joint states")
            .unwrap();
        let held = token.load(Ordering::Acquire);
        let sense = if s.header.seq % 2 == 0 { 1.0 } else { -1.0 };
        c.tau[0] = 5.0 * sense;
        let mut put = |state_seq: u64, lease: u64| {
            c.header = node.header(commands.next_seq());
            (c.state_seq, c.lease) = (state_seq, lease);
            c.clone()
        };
        commands.put(&put(s.header.seq, held)).await.unwrap();
        sent += 1;
        commands.put(&put(s.header.seq, held ^ 1)).await.unwrap();
        foreign += 1;
        if let Some(old) = s.header.seq.checked_sub(50) {
            commands.put(&put(old, held)).await.unwrap();
            late += 1;
        }
    }
    tokio::time::sleep(Duration::from_millis(100)).await;
    stop_tx.send(()).unwrap();
    let stats = bridge.await.unwrap().unwrap();
    println!("bridge: {stats}; sent {sent} leased, {foreign} foreign, {late} late");
    // each counted once (a subscriber's queue may drop some under load: it counts them itself)
    for (counted, put) in [(stats.foreign, foreign), (stats.late, late)] {
        assert!(counted <= put && counted >= put * 9 / 10, "{stats}");
    }
    assert_eq!(stats.rejected, 0, "{stats}");
    // every cycle after the first command applied one, each beyond the drive: saturated
    assert!(stats.commands >= sent * 9 / 10, "{stats}");
    assert_eq!(stats.saturated, stats.commands, "{stats}");
    assert_eq!(stats.safe_entries, 1, "only the start's: {stats}");
    drop(lease);
    node.close().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_leased_command_with_a_bad_value_is_refused_and_a_position_joints_goal_kept_in_limits() {
    let _one = ONE_BRIDGE.lock().await;
    let robot = RobotId::new("bridge-refuse").unwrap();
    let model = paper_arm();
    // joint 2 on its servo's own position controller, beside two joints in torque mode
    let table = |id: u8, mode| tellegen_servo_bridge::ServoTable {
        joint: None,
        mode,
        id,
        direction: 1.0,
        zero_counts: tellegen_drive::JointServo::direct(id).zero_counts,
        gear: 1.0,
    };
    let settings = BridgeSettings {
        servo: Some(vec![
            table(1, None),
            table(2, None),
            table(3, Some(tellegen_servo_bridge::Mode::Position)),
        ]),
        command_timeout_ms: 50.0,
        brake_after_ms: 50.0,
        ..BridgeSettings::default()
    };
    let (node, _, bridge, stop_tx) = bridge_of(&robot, settings, model.clone()).await;
    let actions = node
        .subscriber::<ActuatorState>(&keys::actuator_state(&robot))
        .await
        .unwrap();
    let (states, lease) = commander_on(&node).await;
    let commands = node.publisher(&keys::torque_command(&robot)).await.unwrap();
    let mut data = tellegen_dynamics::Data::new(&model);
    // over 0.5 s, answering the joint states in turn: a good command (gravity compensated at
    // the pose, joint 2 positioned at 0), then one of four others: three the bridge must refuse,
    // one it must not (a goal beyond the limits of a joint in torque mode: there it is no goal)
    let (mut sent, mut bad) = (0u64, 0u64);
    let until = Instant::now() + Duration::from_millis(500);
    while Instant::now() < until {
        let s = tokio::time::timeout(Duration::from_secs(1), states.recv())
            .await
            .expect("joint states")
            .unwrap();
        let g = tellegen_dynamics::gravity_torque(&model, &mut data, &s.q).unwrap();
        let mut c = TorqueCommand {
            header: node.header(commands.next_seq()),
            mode: ControlMode::Hold,
            state_seq: s.header.seq,
            lease: lease.token().load(Ordering::Acquire),
            tau: g.iter().copied().collect(),
            q_d: vec![0.0; 3],
            qd_d: vec![0.0; 3],
        };
        let refused = match (sent % 2, sent / 2 % 4) {
            (0, _) => false,
            (_, 0) => {
                c.q_d[2] = 2.0;
                true
            }
            (_, 1) => {
                c.q_d[0] = f64::NAN;
                true
            }
            (_, 2) => {
                c.qd_d.pop();
                true
            }
            _ => {
                c.q_d[0] = 2.0;
                false
            }
        };
        commands.put(&c).await.unwrap();
        sent += 1;
        bad += u64::from(refused);
    }
    tokio::time::sleep(Duration::from_millis(100)).await;
    stop_tx.send(()).unwrap();
    let stats = bridge.await.unwrap().unwrap();
    let mut reasons = std::collections::BTreeSet::new();
    let mut a = ActuatorState {
        header: node.header(0),
        safe: None,
        estop: None,
    };
    while actions.try_recv_into(&mut a).is_some() {
        reasons.extend(a.safe.clone());
    }
    println!("bridge: {stats}; {bad} of {sent} refusable; {reasons:?}");
    // each refused and counted once (a subscriber's queue may drop some under load)
    assert!(
        stats.rejected <= bad && stats.rejected >= bad * 9 / 10,
        "{stats}"
    );
    for why in [
        "command refused: joint 2: goal position 2 outside the limits",
        "command refused: joint 0: goal position NaN is not finite",
        "command refused: 2 goal velocity values for 3 joints",
    ] {
        assert!(
            reasons.iter().any(|r| r.starts_with(why)),
            "`{why}` not in {reasons:?}"
        );
    }
    // a refusal always says why (a valid command after it in the same cycle kept it)
    assert!(!reasons.contains("command refused: "), "{reasons:?}");
    drop(lease);
    node.close().await.unwrap();
}

/// Answer every joint state with a zero torque command under `lease` for `d`.
async fn command_for(
    node: &Node,
    states: &tellegen_transport::Subscriber<JointState>,
    lease: &Holder,
    d: Duration,
) -> Answered {
    let commands = node
        .publisher(&keys::torque_command(node.robot()))
        .await
        .unwrap();
    let mut answered = Answered::default();
    let until = Instant::now() + d;
    while Instant::now() < until {
        let s = tokio::time::timeout(Duration::from_secs(1), states.recv())
            .await
            .expect("joint states")
            .unwrap();
        let c = TorqueCommand {
            header: node.header(commands.next_seq()),
            mode: ControlMode::ComputedTorque,
            state_seq: s.header.seq,
            lease: lease.token().load(Ordering::Acquire),
            tau: vec![0.0; 3],
            q_d: s.q.clone(),
            qd_d: vec![0.0; 3],
        };
        commands.put(&c).await.unwrap();
        answered.first_ns.get_or_insert(s.header.stamp_ns);
        answered.last_ns = s.header.stamp_ns;
        answered.count += 1;
    }
    answered
}

/// The joint states [`command_for`] answered: how many, the first's and the last's send time
/// (the bridge's clock) \[ns\].
#[derive(Debug, Default)]
struct Answered {
    count: u64,
    first_ns: Option<u64>,
    last_ns: u64,
}

/// Commands a stopped commander sends after it gave its lease back.
const IN_FLIGHT: u64 = 3;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_late_command_is_held_then_braked_and_a_gone_commander_is_braked_at_once() {
    // (and a commander that stops in order gives its lease back: braked at once, said so)
    let _one = ONE_BRIDGE.lock().await;
    let robot = RobotId::new("bridge-stale").unwrap();
    // stages far apart, so that the test's own scheduling cannot blur them
    let settings = BridgeSettings {
        bus: Bus::Ideal,
        command_timeout_ms: 20.0,
        brake_after_ms: 300.0,
        ..BridgeSettings::default()
    };
    let (node, hub, bridge, stop_tx) = bridge(&robot, settings).await;
    let actions = node
        .subscriber::<ActuatorState>(&keys::actuator_state(&robot))
        .await
        .unwrap();
    // a commander on a node of its own, granted the lease: closing it is its process ending
    let open_commander = |instance| {
        let endpoint = free_tcp_endpoint().unwrap();
        let (robot, hub) = (robot.clone(), hub.clone());
        async move {
            let node = Node::open(
                &TransportConfig::peer(&endpoint, &[hub]),
                robot,
                Source::Torque,
                instance,
            )
            .await
            .unwrap();
            let (states, lease) = commander_on(&node).await;
            (node, states, lease)
        }
    };
    let (commander, states, lease) = open_commander(1).await;
    let follow = Duration::from_millis(200);
    command_for(&commander, &states, &lease, follow).await;
    // late by 100 ms: held, not braked
    tokio::time::sleep(Duration::from_millis(100)).await;
    command_for(&commander, &states, &lease, follow).await;
    // late by 600 ms: held, then braked
    tokio::time::sleep(Duration::from_millis(600)).await;
    command_for(&commander, &states, &lease, follow).await;
    // the commander's process ends: its liveliness token goes with it
    drop(lease);
    let gone = Instant::now();
    commander.close().await.unwrap();
    tokio::time::sleep(Duration::from_millis(300)).await;
    // the next commander stops in order: it gives its lease back, then its process ends
    let (commander, states, lease) = open_commander(2).await;
    command_for(&commander, &states, &lease, follow).await;
    let stopping = Instant::now();
    let given_back = lease.token().load(Ordering::Acquire);
    lease.release().await;
    // three of its commands still in flight after its lease went back
    let commands = commander
        .publisher(&keys::torque_command(&robot))
        .await
        .unwrap();
    for _ in 0..IN_FLIGHT {
        let s = states.recv().await.unwrap();
        let c = TorqueCommand {
            header: commander.header(commands.next_seq()),
            mode: ControlMode::ComputedTorque,
            state_seq: s.header.seq,
            lease: given_back,
            tau: vec![0.0; 3],
            q_d: s.q.clone(),
            qd_d: vec![0.0; 3],
        };
        commands.put(&c).await.unwrap();
    }
    commander.close().await.unwrap();
    tokio::time::sleep(Duration::from_millis(100)).await;
    stop_tx.send(()).unwrap();
    let stats = bridge.await.unwrap().unwrap();
    println!("bridge: {stats}");
    let mut seen = Vec::new();
    let (mut lost_after, mut released_after) = (None, None);
    let mut a = ActuatorState {
        header: node.header(0),
        safe: None,
        estop: None,
    };
    while let Some(at) = actions.try_recv_into(&mut a) {
        let doing = a.safe.clone().unwrap_or_else(|| "following".into());
        if doing.contains("commander is gone") && lost_after.is_none() {
            lost_after = Some(at.saturating_duration_since(gone));
        }
        if doing.contains("gave its lease back") && released_after.is_none() {
            released_after = Some(at.saturating_duration_since(stopping));
        }
        if seen.last() != Some(&doing) {
            seen.push(doing);
        }
    }
    println!(
        "actions: {seen:?}; commander gone -> braked after {lost_after:?}; lease given back -> \
         braked after {released_after:?}"
    );
    let want = [
        "no command received yet",
        "following",
        "commands late: holding",
        "following",
        "commands late: holding",
        "commands stopped",
        "following",
        "the commander is gone (its lease ended)",
        "following",
        "the commander stopped (it gave its lease back)",
    ];
    // in this order (a loaded host may make the test's own stream late now and then: a hold
    // more, never a brake more)
    let mut rest = seen.iter();
    for w in want {
        assert!(
            rest.any(|s| s == w),
            "{w:?} missing, or out of order, in {seen:?}"
        );
    }
    assert_eq!(
        seen.iter().filter(|s| *s == "commands stopped").count(),
        1,
        "{seen:?}"
    );
    // the holds, the brake after the second, the gone commander's brake, the stopped one's
    assert!(stats.holds >= 2, "{stats}");
    assert_eq!(stats.safe_entries, stats.holds + 3, "{stats}");
    // commands in flight as their sender gave the lease back are not foreign ones (the lost
    // commander's last command may be: it was not given back)
    assert!(stats.foreign < IN_FLIGHT, "{stats}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_late_command_on_an_arm_gravity_loads_is_held_at_its_pose_by_the_servos() {
    let _one = ONE_BRIDGE.lock().await;
    // the paper arm on its side, hanging at rest (its links along gravity, +x): it waits for its
    // first command unloaded however late that comes, is lifted into a pose gravity loads
    // every joint at, and held there
    let mut model = paper_arm();
    model.gravity = nalgebra::Vector3::new(9.81, 0.0, 0.0);
    let lifted = [0.8, 0.4, 0.2];
    let robot = RobotId::new("bridge-hold").unwrap();
    let settings = BridgeSettings {
        bus: Bus::Sim(tellegen_sim_bus::SimBusConfig {
            baud: 666_666,
            ..Default::default()
        }),
        stale_hold: StaleHold::Position,
        command_timeout_ms: 10.0,
        brake_after_ms: 600.0,
        ..BridgeSettings::default()
    };
    let (node, _, bridge, stop_tx) = bridge_of(&robot, settings, model.clone()).await;
    let actions = node
        .subscriber::<ActuatorState>(&keys::actuator_state(&robot))
        .await
        .unwrap();
    let (states, lease) = commander_on(&node).await;
    let commands = node.publisher(&keys::torque_command(&robot)).await.unwrap();
    let mut data = tellegen_dynamics::Data::new(&model);
    // gravity compensated, a PD law along a smooth 0.6 s lift, then at the pose until the arm
    // has stayed there for 300 ms (its velocity estimate from quantised readings is too noisy
    // to tell)
    const KP: f64 = 1.0; // [N m/rad]
    const KD: f64 = 0.3; // [N m s/rad]
    const LIFT_S: f64 = 0.6;
    const THERE: f64 = 0.02; // [rad]
    let mut lift = None;
    let give_up = Instant::now() + Duration::from_secs(10);
    let mut still_since = None;
    let mut q = Vec::new();
    while still_since.is_none_or(|t: Instant| t.elapsed() < Duration::from_millis(300)) {
        assert!(
            Instant::now() < give_up,
            "the arm never stayed at {lifted:?}: {q:?}"
        );
        let mut s = tokio::time::timeout(Duration::from_secs(1), states.recv())
            .await
            .expect("joint states")
            .unwrap();
        // the newest state answered: one a backlog holds is too old to be applied
        while let Some(newer) = states.try_recv() {
            s = newer;
        }
        let t = lift
            .get_or_insert_with(Instant::now)
            .elapsed()
            .as_secs_f64()
            / LIFT_S;
        let x = t.min(1.0);
        let along = x * x * (3.0 - 2.0 * x);
        let g = tellegen_dynamics::gravity_torque(&model, &mut data, &s.q).unwrap();
        let tau = (0..3)
            .map(|j| g[j] + KP * (along * lifted[j] - s.q[j]) - KD * s.qd[j])
            .collect();
        let c = TorqueCommand {
            header: node.header(commands.next_seq()),
            mode: ControlMode::Hold,
            state_seq: s.header.seq,
            lease: lease.token().load(Ordering::Acquire),
            tau,
            q_d: s.q.clone(),
            qd_d: vec![0.0; 3],
        };
        commands.put(&c).await.unwrap();
        match t >= 1.0 && s.q.iter().zip(lifted).all(|(q, l)| (q - l).abs() < THERE) {
            true => still_since = still_since.or(Some(Instant::now())),
            false => still_since = None,
        }
        q = s.q;
    }
    let loads = tellegen_dynamics::gravity_torque(&model, &mut data, &q).unwrap();
    // the commands stop: held by the servos' own controllers at the pose measured, then braked
    let stopped = Instant::now();
    let (mut held, mut braked) = (0.0f64, 0.0f64);
    while stopped.elapsed() < Duration::from_millis(1200) {
        let s = states.recv().await.unwrap();
        let off =
            s.q.iter()
                .zip(&q)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
        match stopped.elapsed() < Duration::from_millis(550) {
            true => held = held.max(off),
            false => braked = braked.max(off),
        }
    }
    stop_tx.send(()).unwrap();
    let stats = bridge.await.unwrap().unwrap();
    println!(
        "at {q:.3?} (gravity torques {:.3?} N m): held within {held:.4} rad for 0.55 s, braked: {braked:.4} rad; {stats}",
        loads.as_slice()
    );
    // what the bridge did after the commands stopped: held, then braked (a loaded host may make
    // the test's own stream late before, a hold more)
    let mut after = Vec::new();
    let mut a = ActuatorState {
        header: node.header(0),
        safe: None,
        estop: None,
    };
    while let Some(at) = actions.try_recv_into(&mut a) {
        let doing = a.safe.clone().unwrap_or_else(|| "following".into());
        if at > stopped && doing != "following" && after.last() != Some(&doing) {
            after.push(doing);
        }
    }
    let first: Vec<&str> = after.iter().take(2).map(String::as_str).collect();
    assert_eq!(
        first,
        ["commands late: holding", "commands stopped"],
        "{after:?}; {stats}"
    );
    assert!(stats.holds >= 1, "{stats}");
    // held against gravity by the servos' proportional position control (its droop under the
    // load, and the switch's transient), where the brake only damps the fall
    assert!(held < 0.25, "held within {held} rad");
    assert!(braked > 3.0 * held, "braked {braked} vs held {held}");
    drop(lease);
    node.close().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn commands_answered_at_once_do_not_make_the_bridge_cycle_faster_than_its_rate() {
    let _one = ONE_BRIDGE.lock().await;
    let robot = RobotId::new("bridge-rate").unwrap();
    // the defaults: 500 Hz, a command goes stale 3 ms after it came. A command answering a
    // joint state at once comes less than a millisecond after the bridge's deadline, so it
    // goes stale before the deadline after next: the bridge wakes early for it, and by then
    // the next command has come. Before, that early wake-up made a bus cycle (and a joint
    // state) every time: 720 a second where the bus allowed it.
    let settings = BridgeSettings {
        bus: Bus::Ideal,
        ..BridgeSettings::default()
    };
    let period_ns = 1e9 / settings.rate_hz;
    let (node, _, bridge, stop_tx) = bridge(&robot, settings).await;
    let (states, lease) = commander_on(&node).await;
    let answered = command_for(&node, &states, &lease, Duration::from_millis(1000)).await;
    stop_tx.send(()).unwrap();
    let stats = bridge.await.unwrap().unwrap();
    let (count, span) = (
        answered.count,
        (answered.last_ns - answered.first_ns.unwrap()) as f64,
    );
    println!(
        "bridge: {stats}; {count} joint states over {:.3} s",
        span * 1e-9
    );
    // one joint state per bus cycle, one bus cycle per deadline at most, and one more for each
    // safe action (a hold of a late command acts at once; a subscriber may miss some: only the
    // upper bound is the bridge's)
    assert!(
        count as f64 <= span / period_ns + 2.0 + stats.safe_entries as f64,
        "{count} joint states in {span} ns at {period_ns} ns a period: {stats}"
    );
    drop(lease);
    node.close().await.unwrap();
}
