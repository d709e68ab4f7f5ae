//! The torque process in one tokio runtime with a fake bridge and planner on loopback Zenoh.

use std::time::{Duration, Instant};

use tellegen_dynamics::{Validation, load_model};
use tellegen_msgs::{ControlMode, JointState, Setpoint, TorqueCommand, keys};
use tellegen_torque::{ControlLaw, Controller, Gains, TorqueConfig, TorqueSettings, run};
use tellegen_transport::{
    Grantor, Holder, Node, RobotId, Source, TransportConfig, free_tcp_endpoint,
};

fn paper_arm() -> tellegen_dynamics::Model {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/paper-arm.toml");
    load_model(&p, Validation::default()).unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn commands_follow_the_control_law_hold_without_setpoints_and_stop_on_stale_state() {
    let robot = RobotId::new("arm1").unwrap();
    let hub = free_tcp_endpoint().unwrap();
    let bridge = Node::open(
        &TransportConfig::peer(&hub, &[]),
        robot.clone(),
        Source::Bridge,
        0,
    )
    .await
    .unwrap();
    // the fake bridge grants the lease, as the bridge does
    let grantor = Grantor::serve(&bridge, &keys::torque_lease(&robot))
        .await
        .unwrap();
    let gains = Gains::critically_damped(3, 20.0);
    let stale = Duration::from_millis(30);
    let config = TorqueConfig {
        robot: robot.clone(),
        instance: 0,
        model: paper_arm(),
        settings: TorqueSettings {
            rate_hz: 200.0,
            mode: ControlLaw::ComputedTorque,
            omega: 20.0,
            stale_after_ms: stale.as_secs_f64() * 1e3,
            realtime: false,
        },
        transport: TransportConfig::peer(&free_tcp_endpoint().unwrap(), std::slice::from_ref(&hub)),
        run_dir: None,
        grants_setpoint_lease: true,
    };
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let process = tokio::spawn(run(config.clone(), async move {
        let _ = stop_rx.await;
    }));
    let state_pub = bridge.publisher(&keys::joint_state(&robot)).await.unwrap();
    let sp_pub = bridge.publisher(&keys::setpoint(&robot)).await.unwrap();
    let cmds = bridge
        .subscriber::<TorqueCommand>(&keys::torque_command(&robot))
        .await
        .unwrap();
    let watch = bridge.watchdog().await.unwrap();
    watch
        .wait_alive("torque/0", Duration::from_secs(10))
        .await
        .expect("torque process alive");
    let (q, qd) = (vec![0.1, -0.4, 0.3], vec![0.2, 0.0, -0.1]);
    // the fake planner holds the setpoint lease the torque process grants
    let planner = Holder::acquire(&bridge, &keys::setpoint_lease(&robot));
    let token = planner.token();
    let leased = tokio::time::timeout(Duration::from_secs(10), async {
        loop {
            let t = token.load(std::sync::atomic::Ordering::Acquire);
            if t != 0 {
                return t;
            }
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
    })
    .await
    .expect("the torque process grants the setpoint lease");
    let mut sp = Setpoint {
        header: bridge.header(0),
        task: 1,
        t_ns: 0,
        lease: leased ^ 1,
        q: vec![0.2, -0.3, 0.2],
        qd: vec![0.1; 3],
        qdd: vec![1.0, -0.5, 0.2],
    };
    // a joint state, then 2 ms
    let put_state = || async {
        state_pub
            .put(&JointState {
                header: bridge.header(state_pub.next_seq()),
                measured_ns: 0,
                q: q.clone(),
                qd: qd.clone(),
                stale: vec![],
            })
            .await
            .unwrap();
        tokio::time::sleep(Duration::from_millis(2)).await;
    };
    // setpoints of another lease (a second planner) are not followed: the process holds
    for _ in 0..50 {
        put_state().await;
        sp_pub.put(&sp).await.unwrap();
    }
    tokio::time::sleep(Duration::from_millis(20)).await;
    let mut modes = Vec::new();
    while let Some(c) = cmds.try_recv() {
        modes.push(c.mode);
    }
    assert!(
        !modes.is_empty() && modes.iter().all(|m| *m == ControlMode::Hold),
        "{modes:?}"
    );
    sp.lease = leased;
    // state (and the setpoint) at 500 Hz until a computed-torque command comes back
    let got = tokio::time::timeout(Duration::from_secs(10), async {
        loop {
            put_state().await;
            sp_pub.put(&sp).await.unwrap();
            if let Some(c) = cmds.try_recv()
                && c.mode == ControlMode::ComputedTorque
            {
                return c;
            }
        }
    })
    .await
    .expect("a torque command");
    let lease = grantor.view().current();
    assert!(lease != 0 && got.lease == lease, "{} vs {lease}", got.lease);
    // a second torque process for the robot is refused, naming the one that holds the lease
    let second = run(
        TorqueConfig {
            instance: 1,
            transport: TransportConfig::peer(
                &free_tcp_endpoint().unwrap(),
                std::slice::from_ref(&hub),
            ),
            ..config.clone()
        },
        std::future::pending(),
    );
    let e = tokio::time::timeout(Duration::from_secs(10), second)
        .await
        .expect("the second torque process ends")
        .unwrap_err()
        .to_string();
    assert!(e.contains("is held by torque/0 (renewed"), "{e}");
    let mut reference = Controller::new(paper_arm(), gains, ControlLaw::ComputedTorque).unwrap();
    // the law's torques, saturated at the joints' effort limits (the DRS-0101's 1.18 N m): here
    // all three are beyond it
    let effort = |tau: &[f64]| -> Vec<f64> { tau.iter().map(|t| t.clamp(-1.18, 1.18)).collect() };
    let law = reference.command(&q, &qd, &sp.q, &sp.qd, &sp.qdd).unwrap();
    assert!(law.iter().all(|t| t.abs() > 1.18), "{law:?}");
    let want = effort(law);
    for (a, b) in got.tau.iter().zip(&want) {
        assert!((a - b).abs() < 1e-12, "{:?} vs {want:?}", got.tau);
    }
    // the setpoints stop (the planner is lost), the states go on: the process holds the pose
    // measured then, and follows the setpoints again when they return
    let held = tokio::time::timeout(Duration::from_secs(5), async {
        loop {
            put_state().await;
            if let Some(c) = cmds.try_recv()
                && c.mode == ControlMode::Hold
            {
                return c;
            }
        }
    })
    .await
    .expect("a hold command once the setpoints stopped");
    let want = effort(
        reference
            .command(&q, &qd, &q, &[0.0; 3], &[0.0; 3])
            .unwrap(),
    );
    for (a, b) in held.tau.iter().zip(&want) {
        assert!((a - b).abs() < 1e-12, "{:?} vs {want:?}", held.tau);
    }
    tokio::time::timeout(Duration::from_secs(5), async {
        loop {
            put_state().await;
            sp_pub.put(&sp).await.unwrap();
            if cmds
                .try_recv()
                .is_some_and(|c| c.mode == ControlMode::ComputedTorque)
            {
                return;
            }
        }
    })
    .await
    .expect("following the setpoints again");
    // stop the state stream: commands must cease within stale_after plus two periods
    let last_state = Instant::now();
    let mut last_cmd = last_state;
    let deadline = last_state + Duration::from_millis(300);
    while Instant::now() < deadline {
        if cmds.try_recv().is_some() {
            last_cmd = Instant::now();
        }
        tokio::time::sleep(Duration::from_millis(1)).await;
    }
    let silent_after = last_cmd.duration_since(last_state);
    assert!(
        silent_after <= stale + Duration::from_millis(10) + Duration::from_millis(40),
        "commands continued {silent_after:?} after the last state"
    );
    stop_tx.send(()).unwrap();
    let stats = process.await.unwrap().unwrap();
    assert!(stats.commands > 0 && stats.stale_cycles > 0, "{stats:?}");
    assert!(
        stats.saturated > 0 && stats.saturated <= stats.commands,
        "{stats:?}"
    );
    drop(grantor);
    bridge.close().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_configurations_are_refused() {
    let robot = RobotId::new("arm1").unwrap();
    let config = TorqueConfig {
        robot,
        instance: 0,
        model: paper_arm(),
        settings: TorqueSettings {
            rate_hz: 0.0,
            realtime: false,
            ..TorqueSettings::default()
        },
        transport: TransportConfig::peer(&free_tcp_endpoint().unwrap(), &[]),
        run_dir: None,
        grants_setpoint_lease: true,
    };
    let e = run(config, async {}).await.unwrap_err().to_string();
    assert!(e.contains("`torque.rate_hz`: 0 is out of range"), "{e}");
    let law = ControlLaw::ComputedTorque;
    let e = Controller::new(
        paper_arm(),
        Gains {
            kp: vec![1.0; 2],
            kd: vec![1.0; 3],
        },
        law,
    )
    .unwrap_err();
    assert!(e.to_string().contains("2 / 3 joints"), "{e}");
    let mut gains = Gains::critically_damped(3, 20.0);
    gains.kd[1] = f64::NAN;
    let e = Controller::new(paper_arm(), gains, law).unwrap_err();
    assert!(e.to_string().contains("NaN"), "{e}");
}
