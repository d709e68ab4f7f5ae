//! Control round trip against a raw ping-pong, over Zenoh and over iceoryx2 shared memory.
//!
//! `cargo bench -p tellegen-torque --bench round_trip [-- CYCLES]` (default 10 000 per case).
//! The bridge side publishes a joint state and waits for the torque command that answers it
//! (`state_seq`); the torque side answers each state as it arrives:
//! - raw: a fixed torque command of the same size, nothing computed;
//! - control: what the torque process does per cycle: computed torque on the graph-dynamics
//!   model, the command, then the joint reactions.
//!
//! Both sides are Zenoh sessions of their own in one process, joined over loopback TCP; with
//! iceoryx2 the loop goes through shared memory as between processes.

use std::time::{Duration, Instant};

use tellegen_dynamics::{Validation, load_model};
use tellegen_msgs::{ControlMode, JointReactions, JointState, TorqueCommand, keys};
use tellegen_torque::{Controller, Gains};
use tellegen_transport::{Local, Node, RobotId, Source, TransportConfig, free_tcp_endpoint};

async fn answer(node: &Node, compute: bool, stop: tokio::sync::watch::Receiver<bool>) {
    let robot = node.robot().clone();
    let model = load_model(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/paper-arm.toml"),
        Validation::default(),
    )
    .unwrap();
    let gains = Gains::critically_damped(3, 30.0);
    let mut controller = Controller::new(model, gains, ControlMode::ComputedTorque).unwrap();
    let states = node
        .subscriber::<JointState>(&keys::joint_state(&robot))
        .await
        .unwrap();
    let cmd = node.publisher(&keys::torque_command(&robot)).await.unwrap();
    let reactions = node.publisher(&keys::reactions(&robot)).await.unwrap();
    let (qd_d, qdd_d) = ([0.1, -0.2, 0.3], [1.0, 0.5, -0.5]);
    while !*stop.borrow() {
        let Ok(Ok(s)) = tokio::time::timeout(Duration::from_millis(100), states.recv()).await
        else {
            continue;
        };
        let tau = if compute {
            controller
                .command(&s.q, &s.qd, &s.q, &qd_d, &qdd_d)
                .unwrap()
                .to_vec()
        } else {
            vec![0.25; 3]
        };
        let c = TorqueCommand {
            header: node.header(cmd.next_seq()),
            mode: ControlMode::ComputedTorque,
            state_seq: s.header.seq,
            tau,
        };
        cmd.put(&c).await.unwrap();
        if compute {
            reactions
                .put(&JointReactions {
                    header: node.header(reactions.next_seq()),
                    state_seq: s.header.seq,
                    wrenches: controller.reactions().to_vec(),
                })
                .await
                .unwrap();
        }
    }
}

/// Round-trip times [us] of `cycles` states (after a warm-up).
async fn measure(bridge: &Node, torque: &Node, compute: bool, cycles: usize) -> Vec<f64> {
    let robot = bridge.robot().clone();
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let answering = answer(torque, compute, stop_rx);
    let asking = async {
        let state = bridge.publisher(&keys::joint_state(&robot)).await.unwrap();
        let cmds = bridge
            .subscriber::<TorqueCommand>(&keys::torque_command(&robot))
            .await
            .unwrap();
        let mut times = Vec::with_capacity(cycles);
        let warmup = 500;
        for i in 0..cycles + warmup {
            let seq = state.next_seq();
            let msg = JointState {
                header: bridge.header(seq),
                measured_ns: 0,
                q: vec![0.1 + 1e-6 * i as f64, -0.4, 0.3],
                qd: vec![0.2, 0.0, -0.1],
            };
            let t0 = Instant::now();
            state.put(&msg).await.unwrap();
            loop {
                match tokio::time::timeout(Duration::from_millis(200), cmds.recv()).await {
                    Ok(Ok(c)) if c.state_seq == seq => break,
                    Ok(Ok(_)) => {}
                    _ => state.put(&msg).await.unwrap(), // not connected yet
                }
            }
            if i >= warmup {
                times.push(t0.elapsed().as_secs_f64() * 1e6);
            }
        }
        stop_tx.send(true).unwrap();
        times
    };
    let ((), times) = tokio::join!(answering, asking);
    times
}

fn median_p99(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    let at = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    (at(0.5), at(0.99))
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() {
    let cycles: usize = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(10_000);
    println!("round trip over {cycles} cycles [us]: median / p99");
    for (name, local) in [("zenoh", Local::Zenoh), ("iceoryx2", Local::Iceoryx2)] {
        let robot = RobotId::new(&format!("bench-{name}-{}", std::process::id())).unwrap();
        let hub = free_tcp_endpoint().unwrap();
        let bridge_cfg = TransportConfig::peer(&hub, &[]).with_local(local);
        let bridge = Node::open(&bridge_cfg, robot.clone(), Source::Bridge, 0)
            .await
            .unwrap();
        let torque_cfg =
            TransportConfig::peer(&free_tcp_endpoint().unwrap(), std::slice::from_ref(&hub))
                .with_local(local);
        let torque = Node::open(&torque_cfg, robot, Source::Torque, 0)
            .await
            .unwrap();
        let raw = median_p99(measure(&bridge, &torque, false, cycles).await);
        let control = median_p99(measure(&bridge, &torque, true, cycles).await);
        println!(
            "{name:>9}: raw ping-pong {:.1} / {:.1}, control {:.1} / {:.1}, ratio median {:.2} p99 {:.2}",
            raw.0,
            raw.1,
            control.0,
            control.1,
            control.0 / raw.0,
            control.1 / raw.1
        );
        torque.close().await.unwrap();
        bridge.close().await.unwrap();
    }
}
