//! Nothing allocates in a control loop once it runs: the torque process's loop and the bridge's
//! actuator loop (the simulated servo bus included, which runs on that thread), in one process on
//! loopback, as `configs/sim.toml` sets them up, following a 14 s task. A counting allocator
//! counts what those two threads allocate from cycle 1 000 to cycle 6 000 (2 s to 12 s at
//! 500 Hz), on the Zenoh transport and on iceoryx2 shared memory.

use std::time::Duration;

use tellegen_alloc_count::{
    CountingAllocator, Slot, is_active, this_thread, threads_named, unwatch, watch,
};
use tellegen_launch::SetConfig;
use tellegen_msgs::{JointState, Task, TaskRequest, TaskState, TaskStatus, TorqueCommand, keys};
use tellegen_transport::{Local, Node, ShmScope, Source, TransportConfig, free_tcp_endpoint};

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

const FROM: u64 = 1_000;
const TO: u64 = 6_000;
const WAIT: Duration = Duration::from_secs(30);

#[test]
fn the_control_loops_allocate_nothing_from_cycle_1000_to_6000() {
    // the instrument works: installed, and it counts a watched thread's allocation
    assert!(is_active(), "the counting allocator is not installed");
    let me = watch(this_thread()).expect("a free slot");
    drop(std::hint::black_box(vec![1u8; 64]));
    assert!(
        me.count() >= 1,
        "an allocation of a watched thread was not counted"
    );
    let first = me.first().expect("the first allocation's backtrace");
    assert!(
        first.contains("the_control_loops_allocate_nothing"),
        "the backtrace does not name the allocating function:\n{first}"
    );
    unwatch(me);
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    for local in [Local::Zenoh, Local::Iceoryx2] {
        let [torque, bridge] = rt.block_on(case(local));
        println!(
            "{}: allocations from cycle {FROM} to {TO}: torque loop {}, bridge actuator loop {}",
            local.as_str(),
            torque.0,
            bridge.0
        );
        for ((count, first), what) in [(torque, "the torque loop"), (bridge, "the bridge's loop")] {
            assert_eq!(
                count,
                0,
                "{}: {what} allocated; the first allocation:\n{}",
                local.as_str(),
                first.unwrap_or_default()
            );
        }
    }
}

/// The id of the one thread of this process named `prefix` (once it runs: a process is live
/// before its loop's thread starts).
async fn find_thread(prefix: &str) -> i32 {
    let deadline = tokio::time::Instant::now() + WAIT;
    loop {
        match threads_named(prefix).as_slice() {
            [tid] => return *tid,
            [] if tokio::time::Instant::now() < deadline => {
                tokio::time::sleep(Duration::from_millis(10)).await
            }
            tids => panic!("threads named {prefix}: {tids:?}"),
        }
    }
}

/// The set's bridge, torque process and planner on `local`, a task that lasts past cycle
/// 6 000; the allocations of the two loop threads between cycles 1 000 and 6 000, each with the
/// backtrace of its first.
async fn case(local: Local) -> [(u64, Option<String>); 2] {
    let set = SetConfig::sim().unwrap();
    let robot = set.robot.clone();
    let hub = free_tcp_endpoint().unwrap();
    // shared memory in a scope of the test's own, as a set has: nothing another run left in
    // iceoryx2's host-wide defaults reaches it
    let root = std::env::temp_dir().join(format!("tellegen-alloc-{}", std::process::id()));
    std::fs::create_dir_all(&root).unwrap();
    let scope = ShmScope {
        root: root.clone(),
        prefix: format!("a{}_", std::process::id()),
        clean_stale: true,
        held: None,
    };
    let peer = |local: Local| {
        let mut t =
            TransportConfig::peer(&free_tcp_endpoint().unwrap(), std::slice::from_ref(&hub))
                .with_local(local);
        t.shm = Some(scope.clone());
        t
    };
    let monitor = Node::open(
        &TransportConfig::peer(&hub, &[]),
        robot.clone(),
        Source::Monitor,
        0,
    )
    .await
    .unwrap();
    let watchdog = monitor.watchdog().await.unwrap();
    let states = monitor
        .subscriber::<JointState>(&keys::joint_state(&robot))
        .await
        .unwrap();
    let commands = monitor
        .subscriber::<TorqueCommand>(&keys::torque_command(&robot))
        .await
        .unwrap();
    let statuses = monitor
        .subscriber::<TaskStatus>(&keys::task_status(&robot))
        .await
        .unwrap();
    let (stop_tx, stop) = tokio::sync::watch::channel(false);
    let stopped = |mut rx: tokio::sync::watch::Receiver<bool>| async move {
        let _ = rx.wait_for(|s| *s).await;
    };
    let bridge = tokio::spawn(tellegen_servo_bridge::run(
        set.bridge_config(peer(local)),
        stopped(stop.clone()),
    ));
    watchdog.wait_alive("bridge/0", WAIT).await.unwrap();
    let torque = tokio::spawn(tellegen_torque::run(
        set.torque_config(peer(local)),
        stopped(stop.clone()),
    ));
    let planner = tokio::spawn(tellegen_planner::process::run(
        set.planner_config(peer(local)),
        stopped(stop.clone()),
    ));
    for who in ["torque/0", "planner/0"] {
        watchdog.wait_alive(who, WAIT).await.unwrap();
    }
    let to = set.task.as_ref().unwrap().to;
    let request = TaskRequest {
        header: monitor.header(0),
        id: 1,
        task: Task::MoveTo {
            x: to[0] * 1e-3,
            y: to[1] * 1e-3,
            duration_s: 14.0,
        },
    };
    let reply: TaskStatus = monitor
        .request(&keys::task(&robot), &request, WAIT)
        .await
        .unwrap();
    assert!(
        matches!(reply.state, TaskState::Accepted { .. }),
        "{reply:?}"
    );
    let threads = [
        find_thread("torque-loop").await,
        find_thread("bridge-actuat").await,
    ];
    // the window: watched once both loops are past cycle FROM, read once past TO (each
    // publishes once per cycle)
    let mut watched: Option<[Slot; 2]> = None;
    let (mut state_seq, mut command_seq) = (0, 0);
    let slots = tokio::time::timeout(Duration::from_secs(60), async {
        loop {
            tokio::select! {
                s = states.recv() => state_seq = s.unwrap().header.seq,
                c = commands.recv() => command_seq = c.unwrap().header.seq,
            }
            let cycle = state_seq.min(command_seq);
            match watched {
                None if cycle >= FROM => {
                    watched = Some(threads.map(|t| watch(t).expect("a free slot")))
                }
                Some(slots) if cycle >= TO => return slots,
                _ => {}
            }
        }
    })
    .await
    .unwrap_or_else(|_| panic!("the loops did not reach cycle {TO}: {state_seq} / {command_seq}"));
    let counted = slots.map(|s| (s.count(), s.first()));
    for s in slots {
        unwatch(s);
    }
    // the task was still running: the loops were following it, not holding a pose
    while let Some(s) = statuses.try_recv() {
        assert!(
            matches!(s.state, TaskState::Running { .. }),
            "the task ended inside the window: {s:?}"
        );
    }
    stop_tx.send(true).unwrap();
    planner.await.unwrap().unwrap();
    let torque = torque.await.unwrap().unwrap();
    let bridge = bridge.await.unwrap().unwrap();
    println!("{}: torque {torque}", local.as_str());
    println!("{}: bridge {bridge}", local.as_str());
    monitor.close().await.unwrap();
    let _ = std::fs::remove_dir_all(&root);
    for e in std::fs::read_dir("/dev/shm").unwrap().flatten() {
        if e.file_name().to_string_lossy().starts_with(&scope.prefix) {
            let _ = std::fs::remove_file(e.path());
        }
    }
    counted
}
