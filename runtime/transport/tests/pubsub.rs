//! Several Zenoh sessions in one process on loopback (multicast scouting off): typed round trips,
//! garbage payloads counted and dropped, liveliness loss noticed.

use std::time::Duration;

use tellegen_msgs::{ControlMode, JointState, TorqueCommand, keys};
use tellegen_transport::{Node, PeerEvent, RobotId, Source, ZenohConfig, free_tcp_endpoint};

const WAIT: Duration = Duration::from_secs(10);

async fn pair() -> (Node, Node) {
    let robot = RobotId::new("arm1").unwrap();
    let a_ep = free_tcp_endpoint().unwrap();
    let a = Node::open(
        &ZenohConfig::peer(&a_ep, &[]),
        robot.clone(),
        Source::Bridge,
        0,
    )
    .await
    .unwrap();
    let b_ep = free_tcp_endpoint().unwrap();
    let b = Node::open(&ZenohConfig::peer(&b_ep, &[a_ep]), robot, Source::Torque, 0)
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
    let sub = torque.subscriber::<JointState>(key.as_str()).await.unwrap();
    let publisher = bridge.publisher(&key).await.unwrap();
    // the subscriber's declaration must reach the publisher's session: publish until it arrives
    let msg = JointState {
        header: bridge.header(publisher.next_seq()),
        measured_ns: 42,
        q: vec![0.1, 0.2, 0.3],
        qd: vec![0.0; 3],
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
        tau: vec![],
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
    assert_eq!(sub.rejected(), 2);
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
