//! Control round trip against a raw ping-pong, over Zenoh and over iceoryx2 shared memory.
//!
//! `cargo bench -p tellegen-torque --bench round_trip [-- CYCLES]` (default 10 000 per case).
//! The bridge side publishes a joint state and waits for the torque command that answers it
//! (`state_seq`); the torque side answers each state as it arrives, alternately (by the parity
//! of the sequence number, so that both cases see the same moments of the machine):
//! - raw (even): a fixed torque command of the same size, nothing computed;
//! - control (odd): what the torque process does per cycle: computed torque on the
//!   graph-dynamics model, the command, then the joint reactions.
//!
//! The two sides are separate processes (the bench re-runs itself as the torque side), joined
//! over loopback TCP; with iceoryx2 the loop goes through shared memory.

use std::io::Read;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use tellegen_dynamics::{Validation, load_model};
use tellegen_msgs::{ControlMode, JointReactions, JointState, TorqueCommand, keys};
use tellegen_torque::{Controller, Gains};
use tellegen_transport::{Local, Node, RobotId, Source, TransportConfig, free_tcp_endpoint};

async fn answer(node: &Node, stop: tokio::sync::watch::Receiver<bool>) {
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
        let compute = s.header.seq % 2 == 1;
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

/// Round-trip times [us] of `cycles` states (after a warm-up) against the answering process:
/// (raw, control).
async fn measure(bridge: &Node, cycles: usize) -> (Vec<f64>, Vec<f64>) {
    let robot = bridge.robot().clone();
    {
        let state = bridge.publisher(&keys::joint_state(&robot)).await.unwrap();
        let cmds = bridge
            .subscriber::<TorqueCommand>(&keys::torque_command(&robot))
            .await
            .unwrap();
        let (mut raw, mut control) = (Vec::with_capacity(cycles), Vec::with_capacity(cycles));
        let warmup = 500;
        let total = 2 * cycles + warmup;
        // on a terminal only (hidden when the output is a pipe)
        let bar = indicatif::ProgressBar::new(total as u64).with_style(
            indicatif::ProgressStyle::with_template("{msg} {bar:40} {pos}/{len} round trips")
                .unwrap(),
        );
        bar.set_message(format!("{bridge:?}"));
        for i in 0..total {
            bar.inc(1);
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
                let us = t0.elapsed().as_secs_f64() * 1e6;
                if seq % 2 == 1 { &mut control } else { &mut raw }.push(us);
            }
        }
        bar.finish_and_clear();
        (raw, control)
    }
}

/// The torque side: `--answer HUB ROBOT zenoh|iceoryx2`, until its stdin closes.
fn answer_process(args: &[String]) {
    let [hub, robot, local] = args else {
        panic!("--answer HUB ROBOT zenoh|iceoryx2, got {args:?}");
    };
    let local = if local == "iceoryx2" {
        Local::Iceoryx2
    } else {
        Local::Zenoh
    };
    let robot = RobotId::new(robot).unwrap();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async {
        let cfg = TransportConfig::peer(&free_tcp_endpoint().unwrap(), std::slice::from_ref(hub))
            .with_local(local);
        let node = Node::open(&cfg, robot, Source::Torque, 0).await.unwrap();
        let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
        std::thread::spawn(move || {
            let _ = std::io::stdin().read_to_end(&mut Vec::new());
            let _ = stop_tx.send(true);
        });
        answer(&node, stop_rx).await;
        node.close().await.unwrap();
    });
}

fn spawn_answer(hub: &str, robot: &RobotId, local: &str) -> Child {
    Command::new(std::env::current_exe().unwrap())
        .args(["--answer", hub, robot.as_str(), local])
        .stdin(Stdio::piped())
        .spawn()
        .unwrap()
}

fn median_p99(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    let at = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    (at(0.5), at(0.99))
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--answer") {
        return answer_process(&args[i + 1..]);
    }
    let cycles: usize = args
        .iter()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(10_000);
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    println!(
        "round trip over {cycles} cycles [us], bridge side and torque side in two processes: median / p99"
    );
    for (name, local) in [("zenoh", Local::Zenoh), ("iceoryx2", Local::Iceoryx2)] {
        let robot = RobotId::new(&format!("bench-{name}-{}", std::process::id())).unwrap();
        let hub = free_tcp_endpoint().unwrap();
        let mut child = spawn_answer(&hub, &robot, name);
        let (raw, control) = rt.block_on(async {
            let cfg = TransportConfig::peer(&hub, &[]).with_local(local);
            let bridge = Node::open(&cfg, robot, Source::Bridge, 0).await.unwrap();
            let times = measure(&bridge, cycles).await;
            bridge.close().await.unwrap();
            times
        });
        drop(child.stdin.take()); // the answering process stops
        child.wait().unwrap();
        let (raw, control) = (median_p99(raw), median_p99(control));
        println!(
            "{name:>9}: raw ping-pong {:.1} / {:.1}, control {:.1} / {:.1}, ratio median {:.2} p99 {:.2}",
            raw.0,
            raw.1,
            control.0,
            control.1,
            control.0 / raw.0,
            control.1 / raw.1
        );
    }
}
