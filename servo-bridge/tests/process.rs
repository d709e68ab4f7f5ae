//! The bridge process in one tokio runtime on the ideal bus, with a test node standing in for the
//! torque process: which torque commands it applies (those with its lease that answer a recent
//! joint state), which it ignores and counts, and how it saturates what the drives cannot give.

use std::path::Path;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use tellegen_dynamics::{Validation, load_model};
use tellegen_msgs::{ControlMode, JointState, TorqueCommand, keys};
use tellegen_servo_bridge::{BridgeConfig, BridgeSettings, Bus, run};
use tellegen_transport::{Holder, Node, RobotId, Source, TransportConfig, free_tcp_endpoint};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn only_the_lease_holders_recent_commands_are_applied_saturated_to_the_drives() {
    let robot = RobotId::new("bridge-lease").unwrap();
    let hub = free_tcp_endpoint().unwrap();
    let node = Node::open(
        &TransportConfig::peer(&hub, &[]),
        robot.clone(),
        Source::Torque,
        0,
    )
    .await
    .unwrap();
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/paper-arm.toml");
    let config = BridgeConfig {
        robot: robot.clone(),
        instance: 0,
        model: load_model(&model, Validation::default()).unwrap(),
        settings: BridgeSettings {
            bus: Bus::Ideal,
            realtime: false,
            // no command goes stale between two of the test's: every one counted is decided on
            command_timeout_ms: 50.0,
            ..BridgeSettings::default()
        },
        q0: vec![0.0; 3],
        transport: TransportConfig::peer(&free_tcp_endpoint().unwrap(), std::slice::from_ref(&hub)),
        run_dir: None,
    };
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let bridge = tokio::spawn(run(config, async move {
        let _ = stop_rx.await;
    }));
    let states = node
        .subscriber::<JointState>(&keys::joint_state(&robot))
        .await
        .unwrap();
    let commands = node.publisher(&keys::torque_command(&robot)).await.unwrap();
    let lease = Holder::acquire(&node, &keys::torque_lease(&robot));
    let token = lease.token();
    tokio::time::timeout(Duration::from_secs(10), async {
        while token.load(Ordering::Acquire) == 0 {
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    })
    .await
    .expect("the bridge grants the lease");
    // for every joint state over 0.5 s: the holder's command (5 N m on joint 0, each sense in
    // turn: four times the drive's stall torque), one with another lease, one answering the
    // state 50 before
    let mut c = TorqueCommand {
        header: node.header(0),
        mode: ControlMode::ComputedTorque,
        state_seq: 0,
        lease: 0,
        tau: vec![0.0; 3],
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
