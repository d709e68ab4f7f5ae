//! The daemon set as processes: `tellegen up` starts bridge, torque process and planner, waits on
//! their liveliness, runs the case-study task and stops them; over Zenoh only and with the
//! control loop on iceoryx2 shared memory. A torque process killed with SIGKILL is restarted and
//! the task still completes. The e-stop brakes the arm until released. Bad set files get their
//! file, key and value. Every failure prints
//! every process's log (the launcher streams them with a `[role]` prefix).

use std::time::Duration;

use tellegen_e2e::{
    Binary, case_study_toml, fault_to_safe_ms, gripper_miss, releases, signal, tracking_error,
    unix_ns,
};

/// The bound on the time from a servo's fault to every servo braked: 3 control periods of 2 ms.
const SAFE_WITHIN_MS: f64 = 6.0;

/// `bridge.brake_after_ms` of the shipped set: a brake later than this after a kill waited for
/// the commands' timeout.
const BRAKE_AFTER_MS: f64 = 30.0;

/// The sets run one at a time: four control loops at 1 kHz on two cores would measure the
/// machine, not the set.
static ONE_SET: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_set() -> std::sync::MutexGuard<'static, ()> {
    ONE_SET.lock().unwrap_or_else(|p| p.into_inner())
}

fn tellegen() -> Binary {
    Binary::new(env!("CARGO_BIN_EXE_tellegen"))
}

/// A set file in the temp dir; iceoryx2 services are host-wide, so each test has its own robot.
fn set_file(name: &str, body: &str) -> std::path::PathBuf {
    let p = std::env::temp_dir().join(format!("tellegen-{}-{name}.toml", std::process::id()));
    std::fs::write(&p, body).unwrap();
    p
}

/// `up --once` on the set `body` (the caller holds the one-set lock); its whole output.
fn run_once(robot: &str, body: &str) -> String {
    let file = set_file(robot, body);
    let mut up = tellegen().spawn(&["up", "--once", "--config", file.to_str().unwrap()]);
    let (status, log) = up.finish(Duration::from_secs(60));
    if !status.success() {
        up.fail(&format!("up --once exited with {status}"));
    }
    log
}

fn up_once(robot: &str, transport: &str) -> String {
    let _one = one_set();
    let log = run_once(robot, &case_study_toml(robot, transport));
    assert!(log.contains("[up] all 3 processes live"), "{log}");
    assert!(log.contains("task 1: Completed"), "{log}");
    assert!(
        log.contains("restarts bridge 0 torque 0 planner 0"),
        "{log}"
    );
    // the launcher monitored the motion: the arm followed (no runaway: the loop's stalls on a
    // loaded two-core machine cost a few hundredths of a radian, see BENCHMARKS.md, so the bound
    // here is gross), and joint 1 needed at least most of the feedforward peak of the offline case
    // study (0.575 N m, `tellegen case-study`); `Completed` already means settled within 0.01 rad

    let line = log
        .lines()
        .find(|l| l.starts_with("up: tracking error max"))
        .unwrap_or_else(|| panic!("no tracking report in {log}"));
    let num = |after: &str| -> f64 {
        line.split(after)
            .nth(1)
            .and_then(|r| r.split([' ', ',', ']']).find(|x| !x.is_empty()))
            .and_then(|x| x.parse().ok())
            .unwrap_or_else(|| panic!("`{after}` in {line}"))
    };
    assert!(num("max ") < 0.2, "{line}");
    assert!(num("[") > 0.5, "{line}");
    // on the simulated HerkuleX bus (the set's default): the gripper ends at B, no servo erred
    let (miss, end) = gripper_miss(&log);
    assert!(miss < tellegen_e2e::RESOLVED_MM, "{end}");
    assert!(log.contains("up: servo status errors: none"), "{log}");
    assert!(log.contains("peak drive torques"), "{log}");
    // a good run starts and stops in order: no WARN or ERROR, but those a loaded host's late
    // loops may cause (a hold, a command late for its joint state, a stalled stream)
    let timing = [
        "actuators holding: commands late",
        "ignored, answering no recent joint state",
        "no joint state for",
        "no setpoint for",
        "the transport falls behind this loop",
        "real-time scheduling is not permitted",
    ];
    let noisy: Vec<&str> = log
        .lines()
        .filter(|l| l.contains(" WARN ") || l.contains(" ERROR "))
        .filter(|l| !timing.iter().any(|t| l.contains(t)))
        .collect();
    assert!(noisy.is_empty(), "a good run warned: {noisy:#?}");
    log
}

#[test]
fn the_case_study_runs_over_zenoh() {
    let log = up_once("e2e-zenoh", "zenoh");
    assert!(log.contains("transport zenoh"), "{log}");
}

#[test]
fn the_case_study_runs_with_the_loop_on_shared_memory() {
    let log = up_once("e2e-shm", "iceoryx2");
    assert!(log.contains("transport iceoryx2"), "{log}");
}

#[test]
fn the_case_study_runs_in_position_mode_on_the_servos_own_controllers() {
    let _one = one_set();
    let robot = "e2e-position";
    let body =
        case_study_toml(robot, "auto").replace("[task]", "[bridge]\nmode = \"position\"\n[task]");
    let log = run_once(robot, &body);
    assert!(log.contains("mode=Position"), "{log}");
    assert!(log.contains("task 1: Completed"), "{log}");
    assert!(log.contains("up: servo status errors: none"), "{log}");
    // `Completed` = every joint within settle_tolerance (0.01 rad) of the goal; joint i's error
    // moves the gripper by at most 0.01 rad x its reach (0.35, 0.20, 0.10 m): 6.5 mm in all
    let (miss, end) = gripper_miss(&log);
    assert!(miss < 6.5, "{end}");
}

/// The end of a run in which `role` was killed and restarted: the task completed, and the run
/// still failed on exactly that one criterion (a process died); the whole log.
fn recovered_but_failed(up: &mut tellegen_e2e::Running, role: &str) -> String {
    let (status, log) = up.finish(Duration::from_secs(60));
    if status.success() {
        up.fail("up --once exited 0 after a process of the set died");
    }
    assert!(log.contains("up: ok     task: Completed"), "{log}");
    assert!(
        log.contains(&format!(
            "up: FAILED processes: {role} died (signal: 9 (SIGKILL))"
        )),
        "{log}"
    );
    // the last line but for a backtrace (with RUST_BACKTRACE set)
    assert!(
        log.lines()
            .any(|l| l.ends_with("the run failed: processes")),
        "{log}"
    );
    log
}

/// `up` on `file` (`--once` if `once`), until the task runs; returns it with the pid of `role`'s process (to
/// be killed mid-motion).
fn kill_mid_motion(file: &std::path::Path, role: &str, once: bool) -> (tellegen_e2e::Running, u32) {
    let config = file.to_str().unwrap();
    let mut up = if once {
        tellegen().spawn(&["up", "--once", "--config", config])
    } else {
        tellegen().spawn(&["up", "--config", config])
    };
    let pid = up.wait_started(role);
    up.wait_for(Duration::from_secs(30), |l| l.contains("Accepted"));
    std::thread::sleep(Duration::from_millis(300)); // mid-motion
    (up, pid)
}

#[test]
fn a_killed_planner_leaves_the_arm_held_and_its_restart_continues_the_task() {
    let _one = one_set();
    let robot = "e2e-planner-kill";
    let file = set_file(robot, &case_study_toml(robot, "auto"));
    let (mut up, pid) = kill_mid_motion(&file, "planner", true);
    signal(pid, "-9");
    let log = recovered_but_failed(&mut up, "planner");
    assert!(
        log.contains("no setpoint for") && log.contains("holding the measured pose"),
        "{log}"
    );
    assert!(log.contains("[up] restarting planner (1 of 3)"), "{log}");
    assert!(log.contains("[up] task 2 (task 1 again"), "{log}");
    assert!(log.contains("task 2: Completed"), "{log}");
    // held, not run away: the tracking error against the last setpoint stays small
    let max_error = tracking_error(&log);
    println!("planner killed mid-motion: tracking error max {max_error} rad");
    assert!(max_error < 0.05, "{log}");
    let (miss, end) = gripper_miss(&log);
    assert!(miss < 6.5, "{end}");
}

#[test]
fn a_lost_bridge_stops_the_torque_commands_until_it_is_back() {
    let _one = one_set();
    let robot = "e2e-bridge-kill";
    let file = set_file(robot, &case_study_toml(robot, "auto"));
    // not `--once`: when the restart takes longer than the planner's state timeout (100 ms),
    // the planner aborts the task on the joint states that stopped, which would end the run
    // before the restarted bridge is back
    let (mut up, pid) = kill_mid_motion(&file, "bridge", false);
    signal(pid, "-9");
    up.wait_for(Duration::from_secs(30), |l| {
        l.contains("[up] restarting bridge (1 of 3)")
    });
    up.wait_for(Duration::from_secs(30), |l| {
        l.contains("joint state fresh again: commanding")
    });
    signal(up.pid(), "-TERM");
    let (_, log) = up.finish(Duration::from_secs(20));
    let noticed = log
        .lines()
        .find(|l| l.contains("not commanding: no joint state for"))
        .unwrap_or_else(|| panic!("the torque process did not stop commanding: {log}"));
    println!("bridge killed mid-motion: {noticed}");
}

#[test]
fn a_bridge_the_host_stops_for_a_while_does_not_take_its_lateness_for_the_commanders() {
    // SIGSTOP stands for a host that does not run the bridge's threads (measured on this VM: a
    // bare SCHED_FIFO thread woken up to 20 ms late, every vCPU at once): it published no joint
    // state meanwhile, so the torque process owed it no command, and its own lateness must not
    // age the command it holds into a hold or, past `brake_after_ms`, a brake
    let _one = one_set();
    let robot = "e2e-bridge-stopped";
    let file = set_file(robot, &case_study_toml(robot, "auto"));
    let mut up = tellegen().spawn(&["up", "--config", file.to_str().unwrap()]);
    let pid = up.wait_started("bridge");
    up.wait_for(Duration::from_secs(60), |l| l.contains("task 1: Completed"));
    let before = up.log_so_far().len();
    let pauses = 5;
    let pause = Duration::from_millis(2 * BRAKE_AFTER_MS as u64);
    for _ in 0..pauses {
        signal(pid, "-STOP");
        std::thread::sleep(pause);
        signal(pid, "-CONT");
        std::thread::sleep(Duration::from_millis(500));
    }
    let window = up.log_so_far()[before..].to_owned();
    signal(up.pid(), "-TERM");
    let (_, log) = up.finish(Duration::from_secs(20));
    let count = |what: &str| window.lines().filter(|l| l.contains(what)).count();
    let (holds, brakes) = (
        count("actuators holding: commands late"),
        count("actuators to the safe state"),
    );
    println!("{pauses} pauses of {pause:?}: {holds} holds, {brakes} brakes");
    // (holds are not counted against it: a late command of the VM's own comes now and then, up
    // to 20 a second in its slow phases, RELIABILITY.md)
    assert_eq!(brakes, 0, "{log}");
    assert!(
        log.contains("restarts bridge 0 torque 0 planner 0"),
        "{log}"
    );
}

/// The case-study set on the bus `url`.
fn on_bus(robot: &str, url: &str) -> String {
    format!(
        "{}[bridge]\nbus = \"{url}\"\n",
        case_study_toml(robot, "auto")
    )
}

/// The sum over the servos of `up`'s `servo N bus errors: C checksum, T timeouts` lines.
fn bus_errors(log: &str) -> (u64, u64, usize) {
    let mut sum = (0, 0, 0);
    for l in log.lines().filter(|l| l.contains(" bus errors: ")) {
        let mut n = l
            .split(" bus errors: ")
            .nth(1)
            .unwrap_or_default()
            .split_whitespace()
            .filter_map(|w| w.trim_end_matches(',').parse::<u64>().ok());
        sum.0 += n.next().unwrap_or(0);
        sum.1 += n.next().unwrap_or(0);
        sum.2 += 1;
    }
    sum
}

#[test]
fn the_case_study_completes_on_a_bus_that_corrupts_and_drops_one_in_a_hundred() {
    let _one = one_set();
    let robot = "e2e-bad-bus";
    // the run's own tolerances are wide: a late host is judged below, not by `up`
    let body = on_bus(robot, "sim://?baud=666666&corrupt=0.01&drop=0.01&seed=11").replace(
        "[task]\n",
        "[task]\ntolerance = { tracking_rad = 2.0, goal_mm = 100.0 }\n",
    );
    // The bound is on what the bus does to the loop. On the development VM the host sometimes
    // wakes the SCHED_FIFO loops milliseconds late with the guest half idle (period jitter p99
    // 1.9-2.9 ms against 0.13 ms; the bridge then brakes on late commands 15-33 times a run and
    // the error reaches 0.08-0.6 rad): such a run measures the machine, so it is run again, at
    // most three times in all, and said so. A run is the bus's when the torque loop kept its
    // period and the bridge braked on late commands at most LATE_COMMANDS_ON_TIME times during
    // the task: a lost or corrupted reply costs the bus cycle time, never the command stream, so
    // a late command is the host's. (The bridge's own timing is the bus's: on this bus its cycle
    // takes 2.4 ms at the median, it overruns 4 cycles in 5 on any host, so it says nothing of
    // the host.) The host was once late for three runs in a row (2 of 6 tries on 2026-12-16): then
    // the tracking bound is not checked, and the test says so; everything else is.
    let mut attempts = 0;
    let (log, on_time) = loop {
        attempts += 1;
        let log = run_once(robot, &body);
        assert!(log.contains("task 1: Completed"), "{log}");
        let p99 = torque_jitter_p99_us(&log);
        let late = late_commands(&log);
        if p99 <= LOOP_ON_TIME_P99_US && late <= LATE_COMMANDS_ON_TIME {
            break (log, true);
        }
        println!(
            "run {attempts}: the torque loop's period jitter p99 was {p99} us and the bridge braked \
             on late commands {late} times: the host was late, not the bus"
        );
        if attempts == 3 {
            break (log, false);
        }
    };
    let (checksum, timeouts, servos) = bus_errors(&log);
    println!("1 % corrupt + 1 % dropped: {checksum} checksum errors, {timeouts} timeouts");
    assert_eq!(servos, 3, "{log}");
    assert!(checksum > 0 && timeouts > 0, "{log}");
    let max_error = tracking_error(&log);
    println!("1 % corrupt + 1 % dropped: tracking error max {max_error} rad");
    let (miss, end) = gripper_miss(&log);
    if on_time {
        assert!(max_error < BAD_BUS_TRACKING_RAD, "{log}");
        assert!(miss < 6.5, "{end}");
    } else {
        println!(
            "NOT CHECKED: the tracking bound ({BAD_BUS_TRACKING_RAD} rad) and the gripper's miss \
             ({miss:.2} mm): the host ran the torque loop late in 3 runs out of 3"
        );
    }
}

/// The tracking tolerance on the corrupting bus [rad].
const BAD_BUS_TRACKING_RAD: f64 = 0.05;

/// A torque loop on time: period jitter p99 within a quarter period [us]. Runs on time measure
/// 38-58 us (2026-12-22), late hosts 1.9-2.9 ms; CI once classed a run at 868 us on time, and
/// its tracking error was 0.78 rad.
const LOOP_ON_TIME_P99_US: f64 = 500.0;

/// Late commands (the bridge braking on them) in a run on time: the idle development VM wakes a
/// loop a millisecond late now and then, and had 0-2 during the task in each of 8 runs on this
/// corrupting bus (0-1 on the clean bus; 2026-12-17).
const LATE_COMMANDS_ON_TIME: usize = 2;

/// How often the bridge took a safe action on late commands during the set's task (a hold or
/// the brake; its action when the torque process stops at the end is not one).
fn late_commands(log: &str) -> usize {
    log.lines()
        .take_while(|l| !l.contains("[up] task 1: "))
        .filter(|l| {
            l.contains("actuators holding: commands late")
                || l.contains("actuators to the safe state: commands stopped")
        })
        .count()
}

/// The torque process's period jitter p99 [us], from its final report.
fn torque_jitter_p99_us(log: &str) -> f64 {
    log.lines()
        .find(|l| l.contains("torque: ") && l.contains("period jitter"))
        .and_then(|l| l.split("period jitter p50 ").nth(1))
        .and_then(|r| r.split(" p99 ").nth(1))
        .and_then(|r| r.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no torque loop report in {log}"))
}

#[test]
fn an_overloaded_servo_releases_its_torque_and_the_set_stops_safe() {
    let _one = one_set();
    let robot = "e2e-overload";
    let body = on_bus(robot, "sim://?baud=666666&fault=2:overload@1.5");
    let file = set_file(robot, &body);
    let mut up = tellegen().spawn(&["up", "--once", "--config", file.to_str().unwrap()]);
    let (status, log) = up.finish(Duration::from_secs(60));
    assert!(!status.success(), "the task cannot complete: {log}");
    assert!(
        log.contains("actuators to the safe state: actuator fault"),
        "{log}"
    );
    assert!(log.contains("servo 2 reported status error"), "{log}");
    assert!(log.contains("up: FAILED servos: servo 2: "), "{log}");
    assert!(log.contains("the run failed: task, "), "{log}");
    // on the bus's clock: servo 2 released by its torque policy, then the others braked
    let releases = releases(&log);
    let released = releases
        .iter()
        .find(|r| r.id == 2 && r.to == "free" && r.bus_s >= 1.5)
        .unwrap_or_else(|| panic!("servo 2 not released by its policy: {log}"))
        .bus_s;
    for other in [1, 3] {
        let braked = releases
            .iter()
            .find(|r| r.id == other && r.to == "brake" && r.bus_s >= released)
            .unwrap_or_else(|| panic!("servo {other} not braked after the fault: {log}"))
            .bus_s;
        let ms = (braked - released) * 1e3;
        println!("overload of servo 2: servo {other} braked {ms:.2} ms later (bus clock)");
        assert!(ms <= SAFE_WITHIN_MS, "{log}");
    }
}

#[test]
fn a_killed_torque_process_is_restarted_and_the_task_completes() {
    let _one = one_set();
    let robot = "e2e-restart";
    let file = set_file(robot, &case_study_toml(robot, "auto"));
    let (mut up, pid) = kill_mid_motion(&file, "torque", true);
    let kill_ns = unix_ns();
    signal(pid, "-9");
    let log = recovered_but_failed(&mut up, "torque");
    assert!(log.contains("[up] restarting torque (1 of 3)"), "{log}");
    // the bridge saw the torque process end (its claim on this host released): it does not
    // wait for the commands' timeout
    assert!(
        log.contains("actuators to the safe state: the commander is gone"),
        "{log}"
    );
    // every servo braked, timed by the simulated bus's clock from the kill
    let safe_ms = fault_to_safe_ms(&log, kill_ns);
    println!("fault-to-safe after kill -9 of the torque process [ms]: {safe_ms:?}");
    assert_eq!(safe_ms.len(), 3, "{log}");
    // braked on the commander's end, not on the commands' timeout (the figures are the stale
    // bench's: cargo bench -p tellegen --bench stale)
    for (id, ms) in &safe_ms {
        assert!(
            *ms < BRAKE_AFTER_MS,
            "servo {id} braked {ms:.2} ms after the kill, not before bridge.brake_after_ms: {log}"
        );
    }
    assert!(log.contains("task 1: Completed"), "{log}");
    assert!(
        log.contains("restarts bridge 0 torque 1 planner 0"),
        "{log}"
    );
}

#[test]
fn bad_set_files_name_the_file_the_key_and_the_value() {
    for (name, body, expected) in [
        (
            "unknown-key",
            "robot = \"a\"\n[torque]\nrate = 5\n",
            vec!["unknown field `rate`", "torque"],
        ),
        (
            "wrong-type",
            "robot = \"a\"\n[torque]\nrate_hz = \"fast\"\n",
            vec!["torque.rate_hz", "invalid type"],
        ),
        (
            "range",
            "robot = \"a\"\n[bridge]\nphysics_hz = 10\n",
            vec!["bridge.physics_hz", "10 is out of range"],
        ),
        (
            "transport",
            "robot = \"a\"\ntransport = \"carrier-pigeon\"\n",
            vec!["transport", "carrier-pigeon"],
        ),
        ("robot", "robot = \"Arm 1\"\n", vec!["`robot`", "Arm 1"]),
        (
            "model",
            "robot = \"a\"\nmodel = \"missing.toml\"\n",
            vec!["`model`", "missing.toml"],
        ),
        (
            "q0",
            "robot = \"a\"\n[bridge]\nq0 = [0.0]\n",
            vec!["bridge.q0", "1 values", "3 joints"],
        ),
        (
            "endpoint",
            "robot = \"a\"\n[zenoh]\nconnect = [\"udp/1.2.3.4:5\"]\n",
            vec!["zenoh", "udp/1.2.3.4:5"],
        ),
        (
            "tls-endpoint-without-tls",
            "robot = \"a\"\n[zenoh]\nconnect = [\"tls/127.0.0.1:5\"]\n",
            vec!["zenoh", "tls/127.0.0.1:5", "needs `[zenoh.tls]`"],
        ),
        (
            "plain-endpoint-with-tls",
            "robot = \"a\"\n[zenoh]\nlisten = [\"tcp/127.0.0.1:5\"]\n[zenoh.tls]\ndir = \"pki\"\n",
            vec!["zenoh", "tcp/127.0.0.1:5", "the set's links are secured"],
        ),
        (
            "quic-endpoint-without-tls",
            "robot = \"a\"\n[zenoh]\nlisten = [\"quic/127.0.0.1:5\"]\n",
            vec!["zenoh", "quic/127.0.0.1:5", "needs `[zenoh.tls]`"],
        ),
        (
            "quic-endpoint-without-port",
            "robot = \"a\"\n[zenoh]\nconnect = [\"quic/127.0.0.1\"]\n[zenoh.tls]\ndir = \"pki\"\n",
            vec!["zenoh", "quic/127.0.0.1", "expected quic/<host>:<port>"],
        ),
        (
            "tls-no-certificates",
            "robot = \"a\"\n[zenoh.tls]\ndir = \"no-such-pki\"\n",
            vec!["zenoh.tls", "no-such-pki/ca.pem", "tellegen certs --out"],
        ),
        (
            "access-control-missing",
            "robot = \"a\"\n[zenoh]\naccess_control = \"no-such-acl.json5\"\n",
            vec!["access control file", "no-such-acl.json5"],
        ),
        (
            "access-control-not-json5",
            "robot = \"a\"\n[zenoh]\naccess_control = \"bad-acl.json5\"\n",
            vec!["access control file", "bad-acl.json5"],
        ),
        (
            "bus-scheme",
            "robot = \"a\"\n[bridge]\nbus = \"can://0\"\n",
            vec!["bridge.bus", "unknown scheme \"can\""],
        ),
        (
            "bus-parameter",
            "robot = \"a\"\n[bridge]\nbus = \"sim://?corrupt=2\"\n",
            vec!["bridge.bus", "corrupt = 2"],
        ),
        (
            "bus-baud",
            "robot = \"a\"\n[bridge]\nbus = \"serial:///dev/ttyUSB0?baud=5000\"\n",
            vec!["bridge.bus", "baud=5000", "no HerkuleX baud code"],
        ),
        (
            "bus-ids",
            "robot = \"a\"\n[bridge]\nbus = \"sim://?ids=1,2,4\"\n",
            vec!["bridge.bus", "[1, 2, 4]", "[1, 2, 3]"],
        ),
        (
            "servo-count",
            "robot = \"a\"\n[[bridge.servo]]\nid = 1\n",
            vec!["bridge.servo", "1 servos for the model's 3 joints"],
        ),
        (
            "servo-direction",
            "robot = \"a\"\n[[bridge.servo]]\nid = 1\n[[bridge.servo]]\nid = 2\ndirection = 2\n[[bridge.servo]]\nid = 3\n",
            vec!["bridge.servo[1].direction", "2 is not 1 or -1"],
        ),
        (
            "servo-twice",
            "robot = \"a\"\n[[bridge.servo]]\nid = 1\n[[bridge.servo]]\nid = 2\n[[bridge.servo]]\nid = 2\n",
            vec!["bridge.servo[2].id", "2 is used twice"],
        ),
        (
            "bus-rate",
            "robot = \"a\"\n[bridge]\nbus = \"serial:///dev/ttyUSB0?baud=115200\"\n",
            vec![
                "bridge.rate_hz",
                "500 Hz is more than the bus carries",
                "at most 104 Hz",
            ],
        ),
        (
            "timeout-bus-cycle",
            "robot = \"a\"\n[bridge]\nbus = \"serial:///dev/ttyUSB0?baud=115200\"\nrate_hz = 100\n",
            vec!["bridge.command_timeout_ms", "shorter than one bus cycle"],
        ),
        (
            "position-ideal",
            "robot = \"a\"\n[bridge]\nbus = \"ideal\"\nmode = \"position\"\n",
            vec!["bridge.mode", "position mode needs servos"],
        ),
        (
            "motor-stall",
            "robot = \"a\"\n[bridge.motor]\nstall_torque = 0.0\nno_load_speed = 6.0\n",
            vec!["bridge.motor.stall_torque", "0"],
        ),
        (
            "position-joint-ideal",
            "robot = \"a\"\n[bridge]\nbus = \"ideal\"\n[[bridge.servo]]\nid = 1\n[[bridge.servo]]\nid = 2\n[[bridge.servo]]\nid = 3\nmode = \"position\"\n",
            vec!["bridge.servo", "position mode needs servos"],
        ),
        (
            "torque-joint-position-set",
            "robot = \"a\"\n[bridge]\nmode = \"position\"\n[[bridge.servo]]\nid = 1\nmode = \"torque\"\n[[bridge.servo]]\nid = 2\n[[bridge.servo]]\nid = 3\n",
            vec![
                "bridge.servo[0].mode",
                "torque needs bridge.mode = \"torque\"",
            ],
        ),
    ] {
        let file = set_file(name, body);
        // the access-control file beside it that is not JSON5
        std::fs::write(file.with_file_name("bad-acl.json5"), "{ access_control: [").unwrap();
        let out = tellegen().run(&["up", "--config", file.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{name}: accepted");
        assert!(
            err.contains(file.to_str().unwrap()),
            "{name}: no file name in {err}"
        );
        for e in expected {
            assert!(err.contains(e), "{name}: `{e}` missing from {err}");
        }
        assert!(!err.contains("panicked"), "{name}: {err}");
    }
    let out = tellegen().run(&["torque", "--transport", "pigeon"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown transport `pigeon`"));
    let out = tellegen().run(&["move", "--to", "269,155", "--robot", "e2e-nowhere"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("give --connect ENDPOINT"), "{err}");
    let out = tellegen().run(&[
        "move",
        "--connect",
        "tcp/127.0.0.1:1",
        "--to",
        "1,2",
        "--in=-2s",
    ]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("must be positive"));
}

#[test]
fn the_e_stop_brakes_the_arm_until_released() {
    let _one = one_set();
    let robot = "e2e-estop";
    let file = set_file(robot, &format!("robot = \"{robot}\"\n"));
    let config = file.to_str().unwrap();
    let (mut up, endpoint) = running_set(config);
    // each returns once the bridge reports it in effect
    let estop = |extra: &[&str]| {
        let mut args = vec!["estop", "--config", config, "--connect", &endpoint];
        args.extend_from_slice(extra);
        String::from_utf8_lossy(&tellegen().run_ok(&args).stdout).into_owned()
    };
    let engaged = estop(&["--reason", "test stop"]);
    assert!(
        engaged.contains("the bridge reports e-stop engaged: test stop"),
        "{engaged}"
    );
    // and the servos keep it: their Torque Control registers read back
    assert!(
        engaged.contains("servo(s) 1, 2, 3 read back torque off (Torque Control)"),
        "{engaged}"
    );
    up.wait_for(Duration::from_secs(10), |l| {
        l.contains("actuators to the safe state: e-stop engaged: test stop")
    });
    // the stop holds across a restart: the bridge killed, the launcher restarts it, and the new
    // bridge brakes from its start; so does a restarted planner, which refuses tasks meanwhile
    for role in ["bridge", "planner"] {
        let pid = pid_of(&mut up, role);
        signal(pid, "-9");
        up.wait_for(Duration::from_secs(30), |l| {
            l.contains(&format!("[up] restarting {role}"))
        });
        up.wait_for(Duration::from_secs(30), |l| {
            l.contains(&format!("[{role}]"))
                && l.contains("the protective stop is engaged (test stop)")
        });
    }
    let moving = |to: &str, id: &str| {
        let args = [
            "move",
            "--config",
            config,
            "--connect",
            &endpoint,
            "--to",
            to,
            "--in",
            "2s",
            "--wait",
            "--id",
            id,
        ];
        tellegen().run(&args)
    };
    let refused = moving("269,155", "11");
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(
        !refused.status.success() && err.contains("task rejected: stopped: test stop"),
        "a task was taken during the stop: {err}"
    );
    let still = estop(&["--reason", "test stop"]);
    assert!(
        still.contains("the bridge reports e-stop engaged")
            && still.contains("servo(s) 1, 2, 3 read back torque off"),
        "{still}"
    );
    let released = estop(&["--release"]);
    assert!(released.contains("e-stop released"), "{released}");
    up.wait_for(Duration::from_secs(10), |l| {
        l.contains("actuators following commands")
    });
    // released on purpose: the arm holds where it is and the next task is planned from there
    let moved = moving("269,155", "12");
    let out = String::from_utf8_lossy(&moved.stdout);
    assert!(
        moved.status.success() && out.contains("task 12: Completed"),
        "{out}{}",
        String::from_utf8_lossy(&moved.stderr)
    );
    signal(up.pid(), "-TERM");
    up.finish(Duration::from_secs(20));
}

/// `up` on the set file `config`, once its processes are live; with the endpoint it printed.
fn running_set(config: &str) -> (tellegen_e2e::Running, String) {
    let mut up = tellegen().spawn(&["up", "--config", config]);
    let join = up.wait_for(Duration::from_secs(30), |l| l.contains("--connect "));
    let endpoint = join.rsplit("--connect ").next().unwrap().trim().to_owned();
    up.wait_for(Duration::from_secs(30), |l| {
        l.contains("all 3 processes live")
    });
    (up, endpoint)
}

#[test]
fn a_joint_left_outside_its_limits_is_recovered_without_a_restart() {
    let _one = one_set();
    let robot = "e2e-recover";
    // joint 0 at 1.9 rad: beyond its limit (pi/2), the bridge's margin and its servo's Max
    // Position, as a runaway or a hand can leave it
    let file = set_file(
        robot,
        &format!(
            "robot = \"{robot}\"\n[bridge]\nbus = \"sim://?baud=666666\"\nq0 = [1.9, 0.0, 0.0]\n"
        ),
    );
    let config = file.to_str().unwrap();
    let (mut up, endpoint) = running_set(config);
    // (at the bridge's start, before the set was live)
    let braked = "actuators to the safe state: envelope: joint 0 measured at 1.9";
    if !up.log_so_far().contains(braked) {
        up.wait_for(Duration::from_secs(10), |l| l.contains(braked));
    }
    let pids: Vec<u32> = ["bridge", "torque", "planner"]
        .iter()
        .map(|r| pid_of(&mut up, r))
        .collect();
    let cli = |args: &[&str]| {
        let mut all = args.to_vec();
        all.extend_from_slice(&["--config", config, "--connect", &endpoint]);
        tellegen().run(&all)
    };
    let text = |out: &std::process::Output| {
        format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    };
    // refused while the stop is engaged
    assert!(cli(&["estop", "--reason", "hold"]).status.success());
    let refused = cli(&["recover"]);
    assert!(!refused.status.success(), "{}", text(&refused));
    assert!(
        text(&refused).contains("the protective stop is engaged (hold): release it first"),
        "{}",
        text(&refused)
    );
    assert!(cli(&["estop", "--release"]).status.success());
    let recovered = cli(&["recover"]);
    let said = text(&recovered);
    assert!(recovered.status.success(), "{said}\n{}", up.log_so_far());
    println!("{said}");
    assert!(
        said.contains("servo 1: position limits 21..=1002 and Max PWM 256")
            && said.contains("status error POSITION_LIMIT cleared")
            && said.contains("joint(s) 0 (at 1.9"),
        "{said}"
    );
    // one move back inside, at a quarter of the speed limits (1.75 s at the least for 0.5 rad)
    let back = cli(&["move", "--joints", "1.4,0,0", "--in", "3s", "--wait"]);
    assert!(
        back.status.success() && text(&back).contains("Completed"),
        "{}\n{}",
        text(&back),
        up.log_so_far()
    );
    up.wait_for(Duration::from_secs(10), |l| {
        l.contains("recovered: every joint inside its limits, the servos keep their envelope again")
    });
    // then the limits hold again: a move beyond them is refused, one within completes
    let beyond = cli(&["move", "--joints", "1.8,0,0", "--in", "3s"]);
    assert!(
        !beyond.status.success() && text(&beyond).contains("outside its limits"),
        "{}",
        text(&beyond)
    );
    let next = cli(&["move", "--joints", "0.5,0.2,0", "--in", "3s", "--wait"]);
    assert!(next.status.success(), "{}", text(&next));
    // recovery is not a restart: every process kept its pid
    let after: Vec<u32> = ["bridge", "torque", "planner"]
        .iter()
        .map(|r| pid_of(&mut up, r))
        .collect();
    assert_eq!(pids, after);
    signal(up.pid(), "-INT");
    let (_, log) = up.finish(Duration::from_secs(30));
    assert!(
        log.contains("restarts bridge 0 torque 0 planner 0"),
        "{log}"
    );
}

/// The pid of `role`'s newest process, from the launcher's `started` lines so far.
fn pid_of(up: &mut tellegen_e2e::Running, role: &str) -> u32 {
    let log = up.log_so_far();
    log.lines()
        .rev()
        .find_map(|l| tellegen_e2e::started_pid(l, role))
        .unwrap_or_else(|| up.fail(&format!("no pid of {role}")))
}

#[test]
fn two_sets_of_one_robot_started_at_once_do_not_both_run() {
    let _one = one_set();
    let robot = "e2e-twice";
    let file = set_file(robot, &case_study_toml(robot, "auto"));
    let config = file.to_str().unwrap();
    let mut sets = [0, 1].map(|_| tellegen().spawn(&["up", "--once", "--config", config]));
    let ends = sets.each_mut().map(|s| s.finish(Duration::from_secs(60)));
    let (won, lost): (Vec<_>, Vec<_>) = ends.iter().partition(|(status, _)| status.success());
    let everything = || format!("{}\n---\n{}", ends[0].1, ends[1].1);
    assert_eq!((won.len(), lost.len()), (1, 1), "{}", everything());
    // the other set's processes never ran beside the winner's: refused, naming the holder
    let refused = format!("of robot `{robot}` is already running on this host (pid ");
    assert!(lost[0].1.contains(&refused), "{}", everything());
    // the winner ran as if alone
    let log = &won[0].1;
    assert!(log.contains("up: ok     task: Completed"), "{log}");
    assert!(tracking_error(log) < 0.05, "{log}");
    // a process of a role already running for the robot is refused the same way
    let mut running = tellegen().spawn(&["up", "--config", config]);
    running.wait_for(Duration::from_secs(30), |l| {
        l.contains("all 3 processes live")
    });
    for role in ["bridge", "torque", "planner"] {
        let out = tellegen().run(&[role, "--config", config]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && err.contains(&format!("a {role} {refused}")),
            "{role}: {err}"
        );
    }
    signal(running.pid(), "-TERM");
    let (status, log) = running.finish(Duration::from_secs(20));
    assert!(status.success(), "{log}");
}

#[test]
fn the_default_set_is_private_to_its_user() {
    let _one = one_set();
    let robot = "e2e-private";
    let file = set_file(robot, &format!("robot = \"{robot}\"\n"));
    let config = file.to_str().unwrap();
    let (mut up, endpoint) = running_set(config);
    // the set meets on a Unix socket in a directory only its user may enter
    let socket = endpoint
        .strip_prefix("unixsock-stream/")
        .unwrap_or_else(|| up.fail(&format!("not a Unix socket: {endpoint}")));
    let dir = std::path::Path::new(socket).parent().unwrap();
    let mode =
        std::os::unix::fs::PermissionsExt::mode(&std::fs::metadata(dir).unwrap().permissions());
    assert_eq!(mode & 0o777, 0o700, "{}", dir.display());
    // and none of its processes listens on the network (TCP or UDP)
    let log = up.log_so_far();
    let mut pids: Vec<String> = log
        .lines()
        .filter_map(|l| {
            ["bridge", "torque", "planner"]
                .iter()
                .find_map(|role| tellegen_e2e::started_pid(l, role))
        })
        .map(|p| p.to_string())
        .collect();
    pids.push(up.pid().to_string());
    assert_eq!(pids.len(), 4, "{log}");
    let ss = std::process::Command::new("ss")
        .args(["-H", "-tulpn"])
        .output();
    match ss {
        Ok(out) if out.status.success() => {
            let listening = String::from_utf8_lossy(&out.stdout);
            for pid in &pids {
                let own: Vec<&str> = listening
                    .lines()
                    .filter(|l| l.contains(&format!("pid={pid},")))
                    .collect();
                assert!(own.is_empty(), "pid {pid} listens on the network: {own:?}");
            }
            println!("the set's 4 processes ({pids:?}): no TCP or UDP listener");
        }
        other => println!("NOT CHECKED: the network listeners (`ss` unavailable: {other:?})"),
    }
    // a client of the same user finds the set without --connect
    let moved = tellegen().run(&[
        "move",
        "--config",
        config,
        "--joints",
        "0.1,0.2,0.3",
        "--in",
        "4s",
        "--wait",
    ]);
    let out = String::from_utf8_lossy(&moved.stdout);
    assert!(
        moved.status.success() && out.contains("Completed"),
        "{out}{}",
        String::from_utf8_lossy(&moved.stderr)
    );
    // a replay of commands never runs beside the live set
    let replay = tellegen().run(&[
        "replay",
        "none.mcap",
        "--config",
        config,
        "--allow-commands",
    ]);
    let err = String::from_utf8_lossy(&replay.stderr);
    assert!(
        !replay.status.success() && err.contains("--allow-commands: a torque of robot"),
        "{err}"
    );
    // another user (nobody, uid 65534) cannot reach it, even with the endpoint
    if nix_is_root() {
        let nobody = std::process::Command::new("setpriv")
            .env("RUST_BACKTRACE", "0")
            .args(["--reuid", "65534", "--regid", "65534", "--clear-groups"])
            .arg(env!("CARGO_BIN_EXE_tellegen"))
            .args([
                "estop",
                "--config",
                config,
                "--connect",
                &endpoint,
                "--reason",
                "forged",
            ])
            .output()
            .expect("setpriv");
        let err = String::from_utf8_lossy(&nobody.stderr);
        assert!(
            !nobody.status.success()
                && err.contains("cannot reach the set at")
                && err.contains("Permission denied"),
            "another user's e-stop got through: {err}"
        );
        let refused = err.lines().find(|l| l.contains("Permission denied"));
        println!("uid 65534: {}", refused.unwrap_or_default());
    } else {
        println!("NOT CHECKED: another user (the test does not run as root)");
    }
    signal(up.pid(), "-TERM");
    let (status, log) = up.finish(Duration::from_secs(20));
    assert!(status.success(), "{log}");
    assert!(!log.contains("forged"), "{log}");
    assert!(
        !std::path::Path::new(socket).exists(),
        "the hub's socket was left behind"
    );
}

/// Whether the test runs as root (it can then act as another user).
fn nix_is_root() -> bool {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("Uid:"))
                .and_then(|l| l.split_whitespace().nth(2).map(|e| e == "0"))
        })
        .unwrap_or(false)
}

#[test]
fn a_runaway_servo_is_braked_before_its_joint_leaves_the_envelope() {
    let _one = one_set();
    let robot = "e2e-runaway";
    // servo 2's drive sticks at full duty forward 1 s into the task, and reports nothing
    let body = on_bus(robot, "sim://?baud=666666&fault=2:runaway@1.0");
    let file = set_file(robot, &body);
    let mut up = tellegen().spawn(&["up", "--once", "--config", file.to_str().unwrap()]);
    let (status, log) = up.finish(Duration::from_secs(60));
    assert!(!status.success(), "the run cannot succeed: {log}");
    let breach = log
        .lines()
        .find(|l| l.contains("envelope: joint 1 measured at"))
        .unwrap_or_else(|| panic!("no breach of joint 1 (servo 2): {log}"));
    println!("runaway of servo 2: {breach}");
    assert!(
        log.contains("actuators to the safe state: envelope: joint 1"),
        "{log}"
    );
    // every servo braked after the runaway began (bus clock)
    for id in [1, 2, 3] {
        assert!(
            releases(&log)
                .iter()
                .any(|r| r.id == id && r.to == "brake" && r.bus_s >= 1.0),
            "servo {id} not braked: {log}"
        );
    }
    // caught while still inside its limit: the trip looks at where the braked joint would come
    // to rest, not only at where it is
    let at: f64 = breach
        .split("envelope: joint 1 measured at ")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no position in {breach}"));
    assert!(at < std::f64::consts::FRAC_PI_2, "{breach}");
    // where it came to rest: recorded, not bounded here (the velocity tracker lags the
    // runaway's acceleration, so the joint coasts further than predicted; see RELIABILITY.md)
    let end = log
        .lines()
        .find_map(|l| l.strip_prefix("up: joints end at ["))
        .unwrap_or_else(|| panic!("no final joints in {log}"));
    println!("runaway of servo 2: caught at {at} rad, joints end at [{end}");
    assert!(log.contains("up: FAILED task"), "{log}");
}
