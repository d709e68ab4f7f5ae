//! Several Zenoh sessions in one process on loopback (multicast scouting off): typed round trips,
//! garbage payloads counted and dropped, liveliness loss noticed.

use std::time::Duration;

use tellegen_msgs::{ControlMode, JointState, TorqueCommand, keys};
use tellegen_transport::{
    Local, Node, PeerEvent, RobotId, ShmScope, Source, TransportConfig, ZenohConfig,
    free_tcp_endpoint,
};

const WAIT: Duration = Duration::from_secs(10);

/// Held by the tests that open iceoryx2 nodes in iceoryx2's default, host-wide scope: opening one
/// there removes dead processes' leftovers, and concurrent removals race (iceoryx2#1578).
static SHARED_MEMORY: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

async fn pair() -> (Node, Node) {
    pair_with("arm1", Local::Zenoh).await
}

/// A bridge and a torque node, joined over loopback Zenoh, with `local` for the control loop.
/// iceoryx2 services are host-wide: tests that use them pick a robot id of their own.
async fn pair_with(robot: &str, local: Local) -> (Node, Node) {
    let robot = RobotId::new(robot).unwrap();
    let a_ep = free_tcp_endpoint().unwrap();
    let a = Node::open(
        &TransportConfig::peer(&a_ep, &[]).with_local(local),
        robot.clone(),
        Source::Bridge,
        0,
    )
    .await
    .unwrap();
    let b_ep = free_tcp_endpoint().unwrap();
    let b = Node::open(
        &TransportConfig::peer(&b_ep, &[a_ep]).with_local(local),
        robot,
        Source::Torque,
        0,
    )
    .await
    .unwrap();
    (a, b)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn typed_round_trip_and_garbage_is_counted() {
    let (bridge, torque) = pair().await;
    let watch = bridge.watchdog().await.unwrap();
    watch.wait_alive("torque/0", WAIT).await.unwrap();
    let key = keys::joint_state(bridge.robot());
    let sub = torque.subscriber::<JointState>(&key).await.unwrap();
    let publisher = bridge.publisher(&key).await.unwrap();
    // the subscriber's declaration must reach the publisher's session: publish until it arrives
    let msg = JointState {
        header: bridge.header(publisher.next_seq()),
        measured_ns: 42,
        q: vec![0.1, 0.2, 0.3],
        qd: vec![0.0; 3],
        stale: vec![],
    };
    let got = tokio::time::timeout(WAIT, async {
        loop {
            publisher.put(&msg).await.unwrap();
            if let Ok(Ok(m)) = tokio::time::timeout(Duration::from_millis(50), sub.recv()).await {
                return m;
            }
        }
    })
    .await
    .expect("joint state delivered");
    assert_eq!(got.q, msg.q);
    // garbage and a wrong type on the same key are dropped and counted, then a good one passes
    bridge
        .session()
        .put(key.as_str(), vec![0xde, 0xad])
        .await
        .unwrap();
    let wrong = tellegen_msgs::encode(&TorqueCommand {
        header: bridge.header(0),
        mode: ControlMode::Hold,
        state_seq: 0,
        lease: 0,
        tau: vec![],
        q_d: vec![],
        qd_d: vec![],
    });
    bridge.session().put(key.as_str(), wrong).await.unwrap();
    let mut good = msg.clone();
    good.measured_ns = 43;
    publisher.put(&good).await.unwrap();
    let next = tokio::time::timeout(WAIT, async {
        loop {
            let m = sub.recv().await.unwrap();
            if m.measured_ns == 43 {
                return m;
            }
        }
    })
    .await
    .unwrap();
    assert_eq!(next.measured_ns, 43);
    assert_eq!(sub.stats().rejected, 2);
    torque.close().await.unwrap();
    bridge.close().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_lost_peer_is_noticed() {
    let (bridge, torque) = pair().await;
    let watch = bridge.watchdog().await.unwrap();
    watch.wait_alive("torque/0", WAIT).await.unwrap();
    torque.close().await.unwrap();
    let lost = tokio::time::timeout(WAIT, async {
        loop {
            if let PeerEvent::Lost(k) = watch.next().await.unwrap() {
                return k;
            }
        }
    })
    .await
    .expect("loss reported");
    assert_eq!(lost, "tellegen/arm1/ctl/alive/torque/0");
    bridge.close().await.unwrap();
}

#[test]
fn bad_endpoints_are_refused() {
    for (ep, why) in [
        ("tcp/not-an-endpoint", "tcp/<host>:<port>"),
        ("udp/127.0.0.1:7447", "not built in"),
        ("tcp/127.0.0.1:99999", "tcp/<host>:<port>"),
        ("nonsense", "nonsense"),
    ] {
        let e = ZenohConfig::peer(ep, &[])
            .to_zenoh()
            .unwrap_err()
            .to_string();
        assert!(e.contains(ep) && e.contains(why), "{ep}: {e}");
    }
    assert!(
        ZenohConfig::peer("tcp/localhost:7447", &["unixsock-stream/tmp/x.sock".into()])
            .to_zenoh()
            .is_ok()
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn requests_are_answered_and_garbage_requests_get_an_error() {
    use tellegen_msgs::{Task, TaskRequest, TaskState, TaskStatus};
    let (planner, cli) = pair().await;
    let key = keys::task(planner.robot());
    let q = planner
        .queryable::<TaskRequest, TaskStatus>(&key)
        .await
        .unwrap();
    let server = tokio::spawn(async move {
        let req = q.recv().await.unwrap();
        let id = req.body().id;
        let status = TaskStatus {
            header: tellegen_msgs::Header {
                robot: "arm1".into(),
                source: Source::Planner,
                instance: 0,
                seq: 0,
                stamp_ns: 0,
            },
            id,
            state: TaskState::Completed,
        };
        req.reply(&status).await.unwrap();
        q
    });
    let watch = cli.watchdog().await.unwrap();
    watch.wait_alive("bridge/0", WAIT).await.unwrap();
    let req = TaskRequest {
        header: cli.header(0),
        id: 77,
        task: Task::Stop,
    };
    // the queryable's declaration travels to the other session: retry until answered
    let status: TaskStatus = tokio::time::timeout(WAIT, async {
        loop {
            if let Ok(s) = cli.request(&key, &req, Duration::from_millis(200)).await {
                return s;
            }
        }
    })
    .await
    .expect("an answer");
    assert_eq!((status.id, status.state), (77, TaskState::Completed));
    let q = server.await.unwrap();
    let garbage = cli
        .session()
        .get(key.as_str())
        .payload(vec![9u8, 9, 9])
        .timeout(Duration::from_secs(5))
        .await
        .unwrap();
    let reply = tokio::time::timeout(WAIT, async {
        loop {
            // the queryable answers errors while it is polled
            let _ = q.try_recv();
            if let Ok(r) = garbage.try_recv()
                && let Some(r) = r
            {
                return r;
            }
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
    })
    .await
    .unwrap();
    let err = reply.into_result().unwrap_err();
    assert!(String::from_utf8_lossy(&err.payload().to_bytes()).contains("not a TaskRequest"));
    assert_eq!(q.rejected(), 1);
    drop(q);
    let none = cli
        .request::<TaskRequest, TaskStatus>(
            &keys::task(&RobotId::new("nobody").unwrap()),
            &req,
            Duration::from_millis(200),
        )
        .await;
    assert!(none.is_err());
}

/// Publish `n` joint states on `key` until the first arrives, then `n` more; return what arrived.
async fn stream_joint_states(
    bridge: &Node,
    torque: &Node,
    n: usize,
) -> (Vec<JointState>, tellegen_transport::SubscriberStats) {
    let key = keys::joint_state(bridge.robot());
    let sub = torque.subscriber::<JointState>(&key).await.unwrap();
    let publisher = bridge.publisher(&key).await.unwrap();
    let msg = |seq: u64| JointState {
        header: bridge.header(seq),
        measured_ns: seq,
        q: vec![seq as f64; 3],
        qd: vec![0.0; 3],
        stale: vec![],
    };
    // connect: both transports discover the subscriber lazily
    tokio::time::timeout(WAIT, async {
        loop {
            publisher.put(&msg(publisher.next_seq())).await.unwrap();
            if let Ok(Ok(_)) = tokio::time::timeout(Duration::from_millis(50), sub.recv()).await {
                return;
            }
        }
    })
    .await
    .expect("first joint state delivered");
    // let stragglers of the connection phase arrive, then count only the measured stream
    tokio::time::sleep(Duration::from_millis(100)).await;
    while sub.try_recv().is_some() {}
    let before = sub.stats();
    let first = publisher.next_seq();
    let mut got = Vec::new();
    for i in 0..n as u64 {
        publisher.put(&msg(first + i)).await.unwrap();
        got.push(
            tokio::time::timeout(WAIT, sub.recv())
                .await
                .unwrap()
                .unwrap(),
        );
    }
    // a second copy (auto mode) would come right behind: give it the time to show up
    tokio::time::sleep(Duration::from_millis(100)).await;
    assert!(sub.try_recv().is_none(), "a message was delivered twice");
    let after = sub.stats();
    let delta = tellegen_transport::SubscriberStats {
        via_zenoh: after.via_zenoh - before.via_zenoh,
        via_local: after.via_local - before.via_local,
        rejected: after.rejected - before.rejected,
        dropped: after.dropped - before.dropped,
        duplicates: after.duplicates - before.duplicates,
    };
    (got, delta)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn control_loop_topics_go_over_shared_memory() {
    let _shm = SHARED_MEMORY.lock().await;
    let (bridge, torque) = pair_with("shm-only", Local::Iceoryx2).await;
    let (got, stats) = stream_joint_states(&bridge, &torque, 200).await;
    let seqs: Vec<u64> = got.iter().map(|m| m.measured_ns).collect();
    assert!(
        seqs.windows(2).all(|w| w[1] == w[0] + 1),
        "in order, none lost: {seqs:?}"
    );
    assert_eq!(
        (stats.via_local, stats.via_zenoh, stats.duplicates),
        (200, 0, 0),
        "{stats:?}"
    );
    // non-control topics stay on Zenoh even in iceoryx2 mode
    let status_key = keys::heartbeat(bridge.robot(), Source::Bridge);
    let sub = torque
        .subscriber::<tellegen_msgs::Heartbeat>(&status_key)
        .await
        .unwrap();
    let hb = bridge.publisher(&status_key).await.unwrap();
    let got = tokio::time::timeout(WAIT, async {
        loop {
            hb.put(&tellegen_msgs::Heartbeat {
                header: bridge.header(hb.next_seq()),
                rate_hz: 500.0,
                overruns: 0,
                loop_p99_us: 1.0,
            })
            .await
            .unwrap();
            if let Ok(Ok(m)) = tokio::time::timeout(Duration::from_millis(50), sub.recv()).await {
                return m;
            }
        }
    })
    .await
    .expect("heartbeat over zenoh");
    assert_eq!(got.rate_hz, 500.0);
    assert!(sub.stats().via_zenoh >= 1 && sub.stats().via_local == 0);
}

/// This process's iceoryx2 reader threads (named `iox2 <service>`): tid, scheduling policy
/// (0 normal, 1 `SCHED_FIFO`) and real-time priority, from `/proc/self/task/*/stat`.
fn iox2_readers() -> Vec<(u32, u32, u32)> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir("/proc/self/task").unwrap().flatten() {
        let Ok(stat) = std::fs::read_to_string(entry.path().join("stat")) else {
            continue; // the thread has ended
        };
        // `tid (comm) state ...`: comm may hold spaces, the fields after it do not
        let Some((head, rest)) = stat.rsplit_once(") ") else {
            continue;
        };
        if !head.contains("(iox2 ") {
            continue;
        }
        // fields 40 (rt_priority) and 41 (policy), counted from 1; `rest` starts at field 3
        let fields: Vec<&str> = rest.split_whitespace().collect();
        let tid = entry.file_name().to_string_lossy().parse().unwrap();
        found.push((
            tid,
            fields[41 - 3].parse().unwrap(),
            fields[40 - 3].parse().unwrap(),
        ));
    }
    found
}

/// The reader thread that appears, within a second, beside those in `before`, once it has set
/// its scheduling (it does so first thing, so a second look at a new thread sees its policy).
async fn new_reader(before: &[(u32, u32, u32)]) -> (u32, u32, u32) {
    let deadline = std::time::Instant::now() + Duration::from_secs(1);
    loop {
        let new: Vec<_> = iox2_readers()
            .into_iter()
            .filter(|r| !before.iter().any(|b| b.0 == r.0))
            .collect();
        if let [r] = new[..] {
            tokio::time::sleep(Duration::from_millis(50)).await;
            return iox2_readers().into_iter().find(|x| x.0 == r.0).unwrap();
        }
        assert!(std::time::Instant::now() < deadline, "new readers: {new:?}");
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_readers_of_a_real_time_node_run_under_sched_fifo() {
    use tellegen_transport::realtime::{LOOP_PRIORITY, promote_current_thread};
    let _shm = SHARED_MEMORY.lock().await;
    let permitted = std::thread::spawn(|| promote_current_thread(LOOP_PRIORITY).is_ok())
        .join()
        .unwrap();
    let (bridge, torque) = pair_with("rt-readers", Local::Iceoryx2).await;
    let torque = torque.with_realtime_readers(true);
    let before = iox2_readers();
    let _states = torque
        .subscriber::<JointState>(&keys::joint_state(torque.robot()))
        .await
        .unwrap();
    let (_, policy, priority) = new_reader(&before).await;
    if permitted {
        assert_eq!((policy, priority), (1, u32::from(LOOP_PRIORITY)));
    } else {
        // without CAP_SYS_NICE the reader runs on at normal priority (and says so at debug)
        println!("NOT CHECKED: SCHED_FIFO is not permitted here");
        assert_eq!(policy, 0);
    }
    // a node that did not ask for it keeps its readers at normal priority
    let before = iox2_readers();
    let _commands = bridge
        .subscriber::<TorqueCommand>(&keys::torque_command(bridge.robot()))
        .await
        .unwrap();
    assert_eq!(new_reader(&before).await.1, 0);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn auto_takes_the_first_copy_and_drops_the_second() {
    let _shm = SHARED_MEMORY.lock().await;
    let (bridge, torque) = pair_with("shm-auto", Local::Auto).await;
    let (got, stats) = stream_joint_states(&bridge, &torque, 200).await;
    let seqs: Vec<u64> = got.iter().map(|m| m.measured_ns).collect();
    assert!(
        seqs.windows(2).all(|w| w[1] == w[0] + 1),
        "each message once, in order: {seqs:?}"
    );
    assert_eq!(stats.via_local + stats.via_zenoh, 200, "{stats:?}");
    // Control-loop topics are best effort on both paths (Zenoh drops under congestion rather
    // than delay the loop), so a second copy can be missing: a CI run under load lost 10 of 200
    // Zenoh copies. What must hold is that second copies that do arrive are dropped here.
    assert!(
        stats.duplicates > 0 && stats.duplicates <= 200,
        "second copies dropped: {stats:?}"
    );
    // both paths deliver; which copy wins a race is the scheduler's business (on an idle machine
    // shared memory wins about 19 in 20, under load less), so only that both take part is asserted
    assert!(stats.via_local > 0, "{stats:?}");
}

/// A shared-memory scope of this test process's own, as a set's runtime directory holds one.
fn scope(name: &str, prefix: &str, clean_stale: bool) -> ShmScope {
    let root = std::env::temp_dir().join(format!("tellegen-shm-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&root).unwrap();
    ShmScope {
        root,
        prefix: prefix.to_owned(),
        clean_stale,
        held: None,
    }
}

/// Remove a test scope: its directory and segments (once its nodes' reader threads are gone).
fn remove_scope(scope: &ShmScope) {
    std::thread::sleep(Duration::from_millis(100));
    let _ = std::fs::remove_dir_all(&scope.root);
    for e in std::fs::read_dir("/dev/shm").unwrap().flatten() {
        if e.file_name().to_string_lossy().starts_with(&scope.prefix) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// The entries of `/dev/shm` that a scope's `prefix` names, but iceoryx2's management segment
/// (one per prefix, kept until the scope is renewed).
fn segments(prefix: &str) -> usize {
    std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(prefix) && !n.ends_with(".global_mgmt"))
        .count()
}

/// The child half of `stale_shared_memory_of_a_killed_process_is_removed`: holds an iceoryx2
/// publisher in the scope `TELLEGEN_TEST_CHILD_SCOPE` (root, prefix) until it is killed.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn child_holding_shared_memory() {
    let Ok(at) = std::env::var("TELLEGEN_TEST_CHILD_SCOPE") else {
        return; // only runs as the child
    };
    let (root, prefix) = at.split_once(' ').unwrap();
    let mut config =
        TransportConfig::peer(&free_tcp_endpoint().unwrap(), &[]).with_local(Local::Iceoryx2);
    config.shm = Some(ShmScope {
        root: root.into(),
        prefix: prefix.into(),
        clean_stale: false,
        held: None,
    });
    let node = Node::open(
        &config,
        RobotId::new("shm-stale").unwrap(),
        Source::Bridge,
        7,
    )
    .await
    .unwrap();
    let _p = node
        .publisher(&keys::joint_state(node.robot()))
        .await
        .unwrap();
    println!("READY");
    tokio::time::sleep(Duration::from_secs(60)).await;
}

#[test]
fn stale_shared_memory_of_a_killed_process_is_removed() {
    use std::io::BufRead;
    let scope = scope("stale", "t5a1e00000001_", true);
    let mut child = std::process::Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "child_holding_shared_memory", "--nocapture"])
        .env(
            "TELLEGEN_TEST_CHILD_SCOPE",
            format!("{} {}", scope.root.display(), scope.prefix),
        )
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let out = std::io::BufReader::new(child.stdout.take().unwrap());
    let ready = out
        .lines()
        .map_while(Result::ok)
        .any(|l| l.contains("READY"));
    assert!(ready, "child never became ready");
    // its segments carry the scope's prefix, its files live in the scope's directory
    assert!(
        segments(&scope.prefix) > 0,
        "no segment named {}",
        scope.prefix
    );
    child.kill().unwrap(); // SIGKILL: no destructor runs
    child.wait().unwrap();
    let cleaned = tellegen_transport::remove_stale_resources(Some(&scope)).unwrap();
    assert!(cleaned >= 1, "the killed child's node was not found dead");
    assert_eq!(
        tellegen_transport::remove_stale_resources(Some(&scope)).unwrap(),
        0
    );
    assert_eq!(segments(&scope.prefix), 0, "segments left behind");
    remove_scope(&scope);
}

/// Two sets of the same robot on one host, each in its scope: neither hears the other's
/// control loop (without scopes they met through iceoryx2's host-wide service names).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sets_in_their_own_scopes_do_not_meet() {
    let robot = RobotId::new("two-sets").unwrap();
    let open = |scope: ShmScope| {
        let robot = robot.clone();
        async move {
            let mut config = TransportConfig::peer(&free_tcp_endpoint().unwrap(), &[])
                .with_local(Local::Iceoryx2);
            config.shm = Some(scope);
            Node::open(&config, robot, Source::Torque, 0).await.unwrap()
        }
    };
    let (a, b) = (
        scope("a", "t00000000000a_", true),
        scope("b", "t00000000000b_", true),
    );
    let (scopes, key) = ([a.clone(), b.clone()], keys::joint_state(&robot));
    let (a, b) = (open(a).await, open(b).await);
    let publisher = a.publisher(&key).await.unwrap();
    let mine = a.subscriber::<JointState>(&key).await.unwrap();
    let theirs = b.subscriber::<JointState>(&key).await.unwrap();
    let state = |seq| JointState {
        header: a.header(seq),
        measured_ns: seq,
        q: vec![0.0; 3],
        qd: vec![0.0; 3],
        stale: vec![],
    };
    let got = tokio::time::timeout(WAIT, async {
        loop {
            publisher.put(&state(publisher.next_seq())).await.unwrap();
            if let Ok(Ok(m)) = tokio::time::timeout(Duration::from_millis(20), mine.recv()).await {
                return m;
            }
        }
    })
    .await
    .expect("the set's own subscriber hears it");
    assert_eq!(got.q.len(), 3);
    for _ in 0..20 {
        publisher.put(&state(publisher.next_seq())).await.unwrap();
    }
    tokio::time::sleep(Duration::from_millis(200)).await;
    assert_eq!(theirs.stats().via_local + theirs.stats().via_zenoh, 0);
    drop((publisher, mine, theirs, a, b));
    scopes.iter().for_each(remove_scope);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn clients_meet_through_a_router() {
    use tellegen_transport::Mode;
    let robot = RobotId::new("routed").unwrap();
    let router_ep = free_tcp_endpoint().unwrap();
    let cfg = |mode: Mode, listen: Vec<String>, connect: Vec<String>| TransportConfig {
        local: Local::Zenoh,
        zenoh: ZenohConfig {
            mode,
            connect,
            listen,
            ..ZenohConfig::default()
        },
        shm: None,
    };
    // the router is a session of its own (what `zenohd` would be), the processes are clients
    let router = Node::open(
        &cfg(Mode::Router, vec![router_ep.clone()], vec![]),
        robot.clone(),
        Source::Monitor,
        9,
    )
    .await
    .unwrap();
    let bridge = Node::open(
        &cfg(Mode::Client, vec![], vec![router_ep.clone()]),
        robot.clone(),
        Source::Bridge,
        0,
    )
    .await
    .unwrap();
    let torque = Node::open(
        &cfg(Mode::Client, vec![], vec![router_ep]),
        robot,
        Source::Torque,
        0,
    )
    .await
    .unwrap();
    bridge
        .watchdog()
        .await
        .unwrap()
        .wait_alive("torque/0", WAIT)
        .await
        .expect("liveliness through the router");
    let (got, stats) = stream_joint_states(&bridge, &torque, 50).await;
    assert_eq!(got.len(), 50);
    assert_eq!(stats.via_zenoh, 50);
    for n in [torque, bridge, router] {
        n.close().await.unwrap();
    }
}
