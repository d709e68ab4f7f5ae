//! Control round trip against a raw ping-pong, over Zenoh and over iceoryx2 shared memory.
//!
//! `cargo bench -p tellegen-torque --bench round_trip [-- CYCLES] [--hosts]` (default 10 000
//! cycles per case).
//! The bridge side publishes a joint state and waits for the torque command that answers it
//! (`state_seq`); the torque side answers each state as it arrives, alternately (by the parity
//! of the sequence number, so that both cases see the same moments of the machine):
//! - raw (even): a fixed torque command of the same size, nothing computed;
//! - control (odd): what the torque process does per cycle: computed torque on the
//!   graph-dynamics model, the command, then the joint reactions.
//!
//! The two sides are separate processes (the bench re-runs itself as the torque side), joined
//! over loopback TCP; with iceoryx2 the loop goes through shared memory.
//!
//! `--hosts` (root, iproute2): the two sides on two hosts, network namespaces joined by a switch
//! (`tellegen_e2e::hosts`), the bridge side on the arm host and the torque side on the control
//! host, over Zenoh alone: peer to peer and through a router on the control host (`tellegen
//! router`'s), on TCP and on QUIC (mutual TLS), and with the arm host's QUIC link through a relay
//! that adds a one-way delay (`tellegen_e2e::impair`, for want of `tc netem` here).

use std::process::{Child, Command};
use std::time::{Duration, Instant};

use tellegen_dynamics::{Validation, load_model};
use tellegen_msgs::{ControlMode, JointReactions, JointState, TorqueCommand, keys};
use tellegen_torque::{ControlLaw, Controller, Gains};
use tellegen_transport::{
    Local, Node, RobotId, Source, TransportConfig, ZenohConfig, free_tcp_endpoint, router,
};

/// Answers every joint state, until the process is killed.
async fn answer(node: &Node) {
    let robot = node.robot().clone();
    let model = load_model(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/paper-arm.toml"),
        Validation::default(),
    )
    .unwrap();
    let gains = Gains::critically_damped(3, 30.0);
    let mut controller = Controller::new(model, gains, ControlLaw::ComputedTorque).unwrap();
    let states = node
        .subscriber::<JointState>(&keys::joint_state(&robot))
        .await
        .unwrap();
    let cmd = node.publisher(&keys::torque_command(&robot)).await.unwrap();
    let reactions = node.publisher(&keys::reactions(&robot)).await.unwrap();
    let (qd_d, qdd_d) = ([0.1, -0.2, 0.3], [1.0, 0.5, -0.5]);
    loop {
        let Ok(s) = states.recv().await else { return };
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
            lease: 0,
            tau,
            q_d: s.q.clone(),
            qd_d: vec![0.0; 3],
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
                stale: vec![],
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

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap()
}

/// A Zenoh configuration given on the command line, as JSON, presenting `identity`.
fn zenoh_arg(json: &str, identity: &str) -> ZenohConfig {
    let z: ZenohConfig = serde_json::from_str(json).unwrap_or_else(|e| panic!("{json}: {e}"));
    z.with_identity(identity)
}

/// The torque side: `--answer ROBOT zenoh|iceoryx2 ZENOH_JSON`, until killed.
fn answer_process(args: &[String]) {
    let [robot, local, zenoh] = args else {
        panic!("--answer ROBOT zenoh|iceoryx2 ZENOH_JSON, got {args:?}");
    };
    let cfg = TransportConfig {
        local: local.parse().unwrap(),
        zenoh: zenoh_arg(zenoh, "torque"),
        shm: None,
    };
    let robot = RobotId::new(robot).unwrap();
    runtime().block_on(async {
        let node = Node::open(&cfg, robot, Source::Torque, 0).await.unwrap();
        answer(&node).await;
    });
}

/// The bridge side on its own (`--hosts`): `--measure ROBOT ZENOH_JSON CYCLES`; prints
/// `RESULT raw_median raw_p99 control_median control_p99` [us].
fn measure_process(args: &[String]) {
    let [robot, zenoh, cycles] = args else {
        panic!("--measure ROBOT ZENOH_JSON CYCLES, got {args:?}");
    };
    let cfg = TransportConfig {
        local: Local::Zenoh,
        zenoh: zenoh_arg(zenoh, "bridge"),
        shm: None,
    };
    let robot = RobotId::new(robot).unwrap();
    let (raw, control) = runtime().block_on(async {
        let bridge = Node::open(&cfg, robot, Source::Bridge, 0).await.unwrap();
        measure(&bridge, cycles.parse().unwrap()).await
    });
    let (raw, control) = (median_p99(raw), median_p99(control));
    println!("RESULT {} {} {} {}", raw.0, raw.1, control.0, control.1);
}

/// A router (`--router ZENOH_JSON`), until killed; prints `ROUTER READY`.
fn router_process(args: &[String]) {
    let [zenoh] = args else {
        panic!("--router ZENOH_JSON, got {args:?}");
    };
    let cfg = zenoh_arg(zenoh, router::IDENTITY);
    runtime().block_on(async {
        router::run(&cfg, |_| println!("ROUTER READY"), std::future::pending())
            .await
            .unwrap()
    });
}

fn spawn_answer(hub: &str, robot: &RobotId, local: &str) -> Child {
    let zenoh = serde_json::json!({"listen": [free_tcp_endpoint().unwrap()], "connect": [hub]});
    Command::new(std::env::current_exe().unwrap())
        .args(["--answer", robot.as_str(), local, &zenoh.to_string()])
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
    let after = |flag: &str| {
        let i = args.iter().position(|a| a == flag)?;
        Some(&args[i + 1..])
    };
    if let Some(a) = after("--answer") {
        return answer_process(a);
    }
    if let Some(a) = after("--measure") {
        return measure_process(a);
    }
    if let Some(a) = after("--router") {
        return router_process(a);
    }
    let cycles: usize = args
        .iter()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(10_000);
    if args.iter().any(|a| a == "--hosts") {
        return hosts::run(cycles);
    }
    let rt = runtime();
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
        let _ = child.kill();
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

/// `--hosts`: the round trip between two hosts.
mod hosts {
    use std::time::Duration;

    use serde_json::{Value, json};
    use tellegen_e2e::Binary;
    use tellegen_e2e::hosts::Hosts;
    use tellegen_e2e::impair::Impairment;
    use tellegen_transport::pki;

    /// How the bridge side (arm host) reaches the torque side (control host).
    struct Case {
        name: &'static str,
        proto: &'static str,
        router: bool,
        /// One-way delay added to the arm host's link [ms] (`None`: no relay).
        delay_ms: Option<f64>,
    }

    const CASES: [Case; 7] = [
        Case {
            name: "TCP, peer to peer",
            proto: "tcp",
            router: false,
            delay_ms: None,
        },
        Case {
            name: "TCP, through the router",
            proto: "tcp",
            router: true,
            delay_ms: None,
        },
        Case {
            name: "QUIC, peer to peer",
            proto: "quic",
            router: false,
            delay_ms: None,
        },
        Case {
            name: "QUIC, through the router",
            proto: "quic",
            router: true,
            delay_ms: None,
        },
        Case {
            name: "QUIC, router, relay +0 ms",
            proto: "quic",
            router: true,
            delay_ms: Some(0.0),
        },
        Case {
            name: "QUIC, router, relay +1 ms",
            proto: "quic",
            router: true,
            delay_ms: Some(1.0),
        },
        Case {
            name: "QUIC, router, relay +2 ms",
            proto: "quic",
            router: true,
            delay_ms: Some(2.0),
        },
    ];

    pub fn run(cycles: usize) {
        let hosts = Hosts::create("rt", &["arm", "control"])
            .unwrap_or_else(|e| panic!("--hosts needs network namespaces: {e}"));
        let (arm, control) = (hosts.addr("arm"), hosts.addr("control"));
        let pki = tellegen_e2e::temp_dir("round-trip-pki");
        let ids = ["bridge", "torque", "router"].map(String::from);
        pki::issue(&pki, &ids, &[arm.clone(), control.clone()], 1).unwrap();
        let me = Binary::new(std::env::current_exe().unwrap().to_str().unwrap());
        println!(
            "round trip over {cycles} cycles [us] between two hosts (network namespaces), over Zenoh: median / p99"
        );
        for (i, case) in CASES.iter().enumerate() {
            let robot = format!("bench-hosts-{i}");
            let with_tls = |mut z: Value| {
                if case.proto == "quic" {
                    z["tls"] = json!({"dir": pki});
                }
                z
            };
            let at = |host: &str, port: u16| format!("{}/{host}:{port}", case.proto);
            // the relay listens on 7450 of the host being dialled and passes to its 7447
            let dialled = |host: &str| match case.delay_ms {
                Some(_) => at(host, 7450),
                None => at(host, 7447),
            };
            let _relay = case.delay_ms.map(|ms| {
                let host = if case.router { "control" } else { "arm" };
                let delay = Duration::from_secs_f64(ms * 1e-3);
                hosts.impaired_link(
                    host,
                    7450,
                    7447,
                    Impairment {
                        delay,
                        loss: 0.0,
                        seed: 0,
                    },
                )
            });
            // the router lives to the end of the case
            let (answer_z, measure_z, _router) = if case.router {
                let z = with_tls(json!({"listen": [at(&control, 7447)]}));
                let mut r = hosts.spawn("control", &me, &["--router", &z.to_string()]);
                r.wait_for(Duration::from_secs(20), |l| l == "ROUTER READY");
                let client = |to: String| with_tls(json!({"mode": "client", "connect": [to]}));
                (
                    client(at(&control, 7447)),
                    client(dialled(&control)),
                    Some(r),
                )
            } else {
                (
                    with_tls(json!({"listen": [at(&control, 7448)], "connect": [dialled(&arm)]})),
                    with_tls(json!({"listen": [at(&arm, 7447)]})),
                    None,
                )
            };
            let _answer = hosts.spawn(
                "control",
                &me,
                &["--answer", &robot, "zenoh", &answer_z.to_string()],
            );
            let mut measure = hosts.spawn(
                "arm",
                &me,
                &[
                    "--measure",
                    &robot,
                    &measure_z.to_string(),
                    &cycles.to_string(),
                ],
            );
            let line = measure.wait_for(Duration::from_secs(600), |l| l.starts_with("RESULT "));
            let v: Vec<f64> = line
                .split_whitespace()
                .skip(1)
                .map(|x| x.parse().unwrap())
                .collect();
            println!(
                "{:<28} raw ping-pong {:.1} / {:.1}, control {:.1} / {:.1}",
                case.name, v[0], v[1], v[2], v[3]
            );
        }
        let _ = std::fs::remove_dir_all(&pki);
    }
}
