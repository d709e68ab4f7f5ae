//! Mutual TLS (over QUIC and over TLS links) and the shipped access control, in one process on
//! loopback: a bridge that enforces
//! `configs/access-control.json5` takes torque commands from the torque process and refuses, and
//! logs, those of a monitor (whose own session has no access control, as an intruder's would
//! not), while the monitor still receives what it may watch; a process whose certificate another
//! authority signed gets no link at all. Certificates are made here (`pki::issue`).

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use tellegen_msgs::{ControlMode, JointState, TorqueCommand, keys};
use tellegen_transport::{
    Local, Node, RobotId, Source, TlsConfig, TransportConfig, ZenohConfig, access_log,
    free_endpoint_like, pki,
};
use tracing_subscriber::layer::SubscriberExt;

const WAIT: Duration = Duration::from_secs(10);

fn fresh_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tellegen-security-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn acl_file() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/access-control.json5")
}

/// A TLS peer presenting `identity` from `dir`, enforcing the shipped access control if `acl`.
fn tls(dir: &Path, identity: &str, listen: &str, connect: &[String], acl: bool) -> TransportConfig {
    let zenoh = ZenohConfig {
        tls: Some(TlsConfig {
            dir: dir.to_owned(),
            mutual: true,
            verify_name: true,
        }),
        access_control: acl.then(acl_file),
        ..ZenohConfig::peer(listen, connect).with_identity(identity)
    };
    TransportConfig {
        local: Local::Zenoh,
        zenoh,
        shm: None,
    }
}

fn command(node: &Node, tau: f64) -> TorqueCommand {
    TorqueCommand {
        header: node.header(0),
        mode: ControlMode::ComputedTorque,
        state_seq: 0,
        lease: 0,
        tau: vec![tau; 3],
        q_d: vec![0.0; 3],
        qd_d: vec![0.0; 3],
    }
}

/// The access log's lines, as text, and Zenoh's own count of the messages it refused by cache on
/// the command key (read from its TRACE lines, independently of the log).
#[derive(Clone, Default)]
struct Captured {
    lines: Arc<Mutex<Vec<String>>>,
    zenoh_refused: Arc<Mutex<u64>>,
}

impl<S: tracing::Subscriber> tracing_subscriber::Layer<S> for Captured {
    fn on_event(&self, event: &tracing::Event<'_>, _: tracing_subscriber::layer::Context<'_, S>) {
        struct Text(String);
        impl tracing::field::Visit for Text {
            fn record_debug(&mut self, f: &tracing::field::Field, v: &dyn std::fmt::Debug) {
                self.0.push_str(&format!("{}={v:?} ", f.name()));
            }
        }
        let mut t = Text(String::new());
        event.record(&mut t);
        let target = event.metadata().target();
        if target == access_log::TARGET {
            self.lines.lock().unwrap().push(t.0);
        } else if target == access_log::ZENOH_ACL_TARGET
            && t.0.contains("Using cached result")
            && t.0
                .contains("is unauthorized to Put (ingress) on tellegen/")
            && t.0.contains("/cmd/torque")
        {
            *self.zenoh_refused.lock().unwrap() += 1;
        }
    }
}

/// Over both secured links: QUIC (the one to use) and TLS (see `check_endpoint` on why not).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn only_the_torque_process_commands_the_bridge_and_refusals_are_logged() {
    let log = Captured::default();
    tracing::subscriber::set_global_default(
        tracing_subscriber::registry()
            .with(access_log::refusals())
            .with(log.clone()),
    )
    .unwrap();
    for link in ["quic", "tls"] {
        *log.lines.lock().unwrap() = Vec::new();
        *log.zenoh_refused.lock().unwrap() = 0;
        commands_refused_over(link, &log).await;
    }
}

async fn commands_refused_over(link: &str, log: &Captured) {
    let like = format!("{link}/");
    let cell = fresh_dir(&format!("cell-{link}"));
    let ids: Vec<String> = ["bridge", "torque", "monitor"].map(String::from).to_vec();
    let hosts = ["127.0.0.1".to_owned()];
    pki::issue(&cell, &ids, &hosts, 1).unwrap();
    // a certificate of the right name from another authority, in a process that trusts the
    // cell's authority: mutual TLS refuses it
    let stranger = fresh_dir(&format!("stranger-{link}"));
    pki::issue(&stranger, &["torque".to_owned()], &hosts, 1).unwrap();
    std::fs::copy(cell.join("ca.pem"), stranger.join("ca.pem")).unwrap();

    let robot = RobotId::new(&format!("acl-{link}")).unwrap();
    let hub = free_endpoint_like(&like).unwrap();
    let bridge = Node::open(
        &tls(&cell, "bridge", &hub, &[], true),
        robot.clone(),
        Source::Bridge,
        0,
    )
    .await
    .unwrap();
    let join = |dir: &Path, id: &str, acl: bool| {
        tls(
            dir,
            id,
            &free_endpoint_like(&like).unwrap(),
            std::slice::from_ref(&hub),
            acl,
        )
    };
    let torque = Node::open(
        &join(&cell, "torque", true),
        robot.clone(),
        Source::Torque,
        0,
    )
    .await
    .unwrap();
    // the monitor runs without the access control: enforcement is the receiver's
    let monitor = Node::open(
        &join(&cell, "monitor", false),
        robot.clone(),
        Source::Monitor,
        0,
    )
    .await
    .unwrap();
    // the stranger's session opens (peers retry their endpoints) but no link comes up
    let intruder = Node::open(
        &join(&stranger, "torque", false),
        robot.clone(),
        Source::Torque,
        1,
    )
    .await
    .unwrap();

    let commands = bridge
        .subscriber::<TorqueCommand>(&keys::torque_command(&robot))
        .await
        .unwrap();
    let state_pub = bridge.publisher(&keys::joint_state(&robot)).await.unwrap();
    let watched = monitor
        .subscriber::<JointState>(&keys::joint_state(&robot))
        .await
        .unwrap();
    let legit = torque
        .publisher(&keys::torque_command(&robot))
        .await
        .unwrap();
    let rogue = monitor
        .publisher(&keys::torque_command(&robot))
        .await
        .unwrap();
    let foreign = intruder
        .publisher(&keys::torque_command(&robot))
        .await
        .unwrap();
    legit.wait_subscribed(WAIT).await.unwrap();
    rogue.wait_subscribed(WAIT).await.unwrap();

    // 1 s of all three publishing at 200 Hz, the bridge publishing its state
    let (mut from_torque, mut from_monitor, mut from_stranger, mut states) = (0, 0, 0, 0);
    for i in 0..200u64 {
        legit.put(&command(&torque, 1.0)).await.unwrap();
        rogue.put(&command(&monitor, 99.0)).await.unwrap();
        foreign.put(&command(&intruder, -99.0)).await.unwrap();
        state_pub
            .put(&JointState {
                header: bridge.header(i),
                measured_ns: i,
                q: vec![0.0; 3],
                qd: vec![0.0; 3],
                stale: vec![],
            })
            .await
            .unwrap();
        tokio::time::sleep(Duration::from_millis(5)).await;
        while let Some(c) = commands.try_recv() {
            match c.tau[0] {
                1.0 => from_torque += 1,
                99.0 => from_monitor += 1,
                _ => from_stranger += 1,
            }
        }
        while watched.try_recv().is_some() {
            states += 1;
        }
    }
    assert!(
        from_torque >= 150,
        "{from_torque} of 200 torque commands delivered"
    );
    assert_eq!(from_monitor, 0, "the monitor's commands reached the bridge");
    assert_eq!(
        from_stranger, 0,
        "the stranger's commands reached the bridge"
    );
    // the monitor's link is up and authenticated: it receives what it may watch
    assert!(
        states >= 150,
        "the monitor received {states} of 200 joint states"
    );
    // the last second's refusals are written when it ends
    tokio::time::sleep(Duration::from_millis(1100)).await;
    let lines = log.lines.lock().unwrap().clone();
    let zenoh_refused = *log.zenoh_refused.lock().unwrap();
    let refusals: Vec<&String> = lines
        .iter()
        .filter(|l| l.contains(&format!("Put (ingress) on tellegen/{robot}/cmd/torque")))
        .collect();
    assert!(
        !refusals.is_empty()
            && refusals
                .iter()
                .all(|l| l.contains("CertCommonName(monitor)")),
        "refusals of the command key, naming the monitor: {lines:#?}"
    );
    // every command of the monitor's that arrived counted, in at most one line a second (plus
    // the first): the flood is counted, not written out
    let counted: u64 = refusals
        .iter()
        .filter_map(|l| l.split("refused=").nth(1)?.trim().parse::<u64>().ok())
        .sum();
    assert!(
        zenoh_refused >= 150,
        "{zenoh_refused} of the monitor's 200 commands arrived"
    );
    // (this count is of Zenoh's cached results; the first message on the key may be decided
    // without the cache, and the log counts that decision too: 197 against 196 once)
    assert!(
        counted == zenoh_refused || counted == zenoh_refused + 1,
        "{counted} counted, {zenoh_refused} refused by Zenoh: {lines:#?}"
    );
    assert!(
        refusals.len() <= 4,
        "{} refusal lines: {lines:#?}",
        refusals.len()
    );
    eprintln!(
        "{link}: delivered of 200: torque {from_torque}, monitor {from_monitor}, stranger {from_stranger}; \
         the monitor watched {states}; refused {zenoh_refused}, logged in {} lines",
        refusals.len()
    );
    for n in [intruder, monitor, torque, bridge] {
        n.close().await.unwrap();
    }
    let _ = std::fs::remove_dir_all(&cell);
    let _ = std::fs::remove_dir_all(&stranger);
}
