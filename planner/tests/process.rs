//! The planner process on loopback Zenoh with a bridge that tracks perfectly (it reports the last
//! setpoint as the measured state): tasks accepted, setpoints published, completion reported only
//! at the goal; infeasible tasks rejected with the minimum time; a task is aborted when the joints
//! do not settle, when their states stop arriving and when they are not finite.

use std::time::Duration;

use tellegen_dynamics::{Validation, load_model};
use tellegen_msgs::{JointState, Setpoint, Task, TaskRequest, TaskState, TaskStatus, keys};
use tellegen_planner::PlannerSettings;
use tellegen_planner::process::{PlannerConfig, run};
use tellegen_transport::{Grantor, Node, RobotId, Source, TransportConfig, free_tcp_endpoint};

const WAIT: Duration = Duration::from_secs(10);

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn tasks_run_to_completion_and_infeasible_ones_are_rejected() {
    let robot = RobotId::new("arm1").unwrap();
    let model = load_model(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/paper-arm.toml"),
        Validation::default(),
    )
    .unwrap();
    let hub = free_tcp_endpoint().unwrap();
    let bridge = Node::open(
        &TransportConfig::peer(&hub, &[]),
        robot.clone(),
        Source::Bridge,
        0,
    )
    .await
    .unwrap();
    // the setpoints' consumer grants the setpoint lease, as the torque process does
    let grantor = Grantor::serve(&bridge, &keys::setpoint_lease(&robot))
        .await
        .unwrap();
    let config = PlannerConfig {
        robot: robot.clone(),
        instance: 0,
        model,
        settings: PlannerSettings {
            rate_hz: 200.0,
            settle_tolerance: 1e-6,
            settle_time_s: 0.0,
            settle_timeout_s: 0.5,
            state_timeout_ms: 200.0,
        },
        transport: TransportConfig::peer(&free_tcp_endpoint().unwrap(), std::slice::from_ref(&hub)),
        run_dir: None,
    };
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let planner = tokio::spawn(run(config.clone(), async move {
        let _ = stop_rx.await;
    }));
    let watch = bridge.watchdog().await.unwrap();
    watch
        .wait_alive("planner/0", WAIT)
        .await
        .expect("planner alive");
    // the perfectly tracking bridge
    let state_pub = bridge.publisher(&keys::joint_state(&robot)).await.unwrap();
    let setpoints = bridge
        .subscriber::<Setpoint>(&keys::setpoint(&robot))
        .await
        .unwrap();
    let statuses = bridge
        .subscriber::<TaskStatus>(&keys::task_status(&robot))
        .await
        .unwrap();
    let start = vec![-0.9, 0.3, 0.4];
    let request = |id: u64, task: Task| TaskRequest {
        header: bridge.header(id),
        id,
        task,
    };
    // `request` resends until the planner's queryable is declared
    let ask = |req: TaskRequest| {
        let bridge = &bridge;
        async move {
            bridge
                .request::<TaskRequest, TaskStatus>(&keys::task(bridge.robot()), &req, WAIT)
                .await
                .expect("task answered")
        }
    };
    // before any joint state (the planner waits a moment for the first) it cannot plan
    let r = ask(request(
        1,
        Task::Joints {
            q: vec![0.0; 3],
            duration_s: 1.0,
        },
    ))
    .await;
    assert!(
        matches!(r.state, TaskState::Rejected { ref reason, .. } if reason.contains("no joint state")),
        "{r:?}"
    );
    state_pub
        .put(&JointState {
            header: bridge.header(0),
            measured_ns: 0,
            q: start.clone(),
            qd: vec![0.0; 3],
            stale: vec![],
        })
        .await
        .unwrap();
    tokio::time::sleep(Duration::from_millis(50)).await;
    // too short for the paper's limits: rejected with the minimum time
    let r = ask(request(
        2,
        Task::MoveTo {
            x: 0.269,
            y: 0.155,
            duration_s: 0.05,
        },
    ))
    .await;
    match r.state {
        TaskState::Rejected {
            minimum_time_s: Some(t),
            ref reason,
        } => assert!(
            t > 0.05 && reason.contains("minimum feasible time"),
            "{reason}"
        ),
        s => panic!("{s:?}"),
    }
    // a feasible move: accepted, setpoints stream, completed at the goal
    let r = ask(request(
        3,
        Task::MoveTo {
            x: 0.269,
            y: 0.155,
            duration_s: 1.2,
        },
    ))
    .await;
    assert!(
        matches!(r.state, TaskState::Accepted { duration_s } if (duration_s - 1.2).abs() < 1e-12),
        "{r:?}"
    );
    let completed = tokio::time::timeout(Duration::from_secs(5), async {
        let mut last_q = start.clone();
        loop {
            while let Some(sp) = setpoints.try_recv() {
                // every setpoint carries the lease
                let lease = grantor.view().current();
                assert!(lease != 0 && sp.lease == lease, "{} vs {lease}", sp.lease);
                last_q = sp.q.clone();
            }
            state_pub
                .put(&JointState {
                    header: bridge.header(1),
                    measured_ns: 0,
                    q: last_q.clone(),
                    qd: vec![0.0; 3],
                    stale: vec![],
                })
                .await
                .unwrap();
            while let Some(s) = statuses.try_recv() {
                if s.id == 3 && !matches!(s.state, TaskState::Running { .. }) {
                    return (s, last_q);
                }
            }
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
    })
    .await
    .expect("task 3 finished");
    assert_eq!(completed.0.state, TaskState::Completed);
    // the gripper is at B
    let arm = tellegen_planner::ik::Planar3R::from_model(
        &load_model(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/paper-arm.toml"),
            Validation::default(),
        )
        .unwrap(),
    )
    .unwrap();
    let p = arm.forward([completed.1[0], completed.1[1], completed.1[2]]);
    assert!(
        (p[0] - 0.269).abs() < 1e-9 && (p[1] - 0.155).abs() < 1e-9,
        "{p:?}"
    );
    // how a task ends when the bridge reports `q` every 5 ms (`None`: nothing at all)
    let ends = |id: u64, q: Option<Vec<f64>>| {
        let (state_pub, statuses) = (&state_pub, &statuses);
        let header = bridge.header(id);
        async move {
            tokio::time::timeout(Duration::from_secs(5), async {
                loop {
                    if let Some(q) = &q {
                        let qd = vec![0.0; q.len()];
                        let js = JointState {
                            header: header.clone(),
                            measured_ns: 0,
                            q: q.clone(),
                            qd,
                            stale: vec![],
                        };
                        state_pub.put(&js).await.unwrap();
                    }
                    while let Some(s) = statuses.try_recv() {
                        if s.id == id && !matches!(s.state, TaskState::Running { .. }) {
                            return s.state;
                        }
                    }
                    tokio::time::sleep(Duration::from_millis(5)).await;
                }
            })
            .await
            .unwrap_or_else(|_| panic!("task {id} did not end"))
        }
    };
    let aborted = |state: &TaskState, why: &str| {
        assert!(
            matches!(state, TaskState::Aborted { reason } if reason.contains(why)),
            "{state:?}, not aborted with `{why}`"
        );
    };
    let here = completed.1.clone();
    let joints = |id, dq: f64| {
        let q = vec![here[0] + dq, here[1], here[2] - dq];
        request(id, Task::Joints { q, duration_s: 0.5 })
    };
    // the joints stay where they are (the bridge stops tracking): aborted, not completed
    let r = ask(joints(4, 0.05)).await;
    assert!(matches!(r.state, TaskState::Accepted { .. }), "{r:?}");
    let end = ends(4, Some(here.clone())).await;
    aborted(&end, "did not settle");
    // the joint states stop arriving mid-task (a dead bridge): aborted within the state timeout,
    // not completed on the last state received, and no new task is planned on it
    let r = ask(joints(5, -0.05)).await;
    assert!(matches!(r.state, TaskState::Accepted { .. }), "{r:?}");
    aborted(&ends(5, None).await, "joint states stopped arriving");
    let r = ask(joints(6, 0.0)).await;
    assert!(
        matches!(r.state, TaskState::Rejected { ref reason, .. } if reason.contains("stopped arriving")),
        "{r:?}"
    );
    // joint states that are not finite: the running task is aborted, and nothing planned on them
    state_pub
        .put(&JointState {
            header: bridge.header(7),
            measured_ns: 0,
            q: here.clone(),
            qd: vec![0.0; 3],
            stale: vec![],
        })
        .await
        .unwrap();
    tokio::time::sleep(Duration::from_millis(50)).await;
    let r = ask(joints(7, 0.05)).await;
    assert!(matches!(r.state, TaskState::Accepted { .. }), "{r:?}");
    let nan = vec![here[0], f64::NAN, here[2]];
    let end = ends(7, Some(nan.clone())).await;
    aborted(&end, "not finite (q[1] = NaN)");
    let r = ask(joints(8, 0.0)).await;
    assert!(
        matches!(r.state, TaskState::Rejected { ref reason, .. } if reason.contains("not finite")),
        "{r:?}"
    );
    // a monitor that subscribes after the end still learns how the last task ended
    let late = bridge
        .subscriber::<TaskStatus>(&keys::task_status(&robot))
        .await
        .unwrap();
    let repeated = tokio::time::timeout(Duration::from_secs(3), late.recv())
        .await
        .expect("the final status repeated within a second or so")
        .unwrap();
    assert_eq!((repeated.id, repeated.state), (7, end));
    // a second planner for the robot is refused, naming the one that holds the setpoint lease
    let second = run(
        PlannerConfig {
            instance: 1,
            transport: TransportConfig::peer(
                &free_tcp_endpoint().unwrap(),
                std::slice::from_ref(&hub),
            ),
            ..config
        },
        std::future::pending(),
    );
    let e = tokio::time::timeout(WAIT, second)
        .await
        .expect("the second planner ends")
        .unwrap_err()
        .to_string();
    assert!(e.contains("is held by planner/0 (renewed"), "{e}");
    stop_tx.send(()).unwrap();
    planner.await.unwrap().unwrap();
    bridge.close().await.unwrap();
}
