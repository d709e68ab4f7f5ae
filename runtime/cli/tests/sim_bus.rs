//! `tellegen sim-bus --pty` as its own process, driven from this one through the real serial
//! backend: the emulated servos answer at the set's initial pose, turn torque on and move.

use std::time::Duration;

use tellegen_e2e::{Binary, signal};
use tellegen_herkulex::registers::{self as reg, Memory};
use tellegen_herkulex::units::{counts_from_rad, rad_from_counts};
use tellegen_herkulex::{BROADCAST, Jog, Request, Set, StatusDetail};
use tellegen_launch::SetConfig;
use tellegen_port::{BusError, Client, ClientConfig, SerialPort};

#[test]
fn a_serial_client_drives_the_simulated_servos_through_a_pty() {
    let tellegen = Binary::new(env!("CARGO_BIN_EXE_tellegen"));
    let (mut sim, path) = tellegen_e2e::sim_bus_pty(&tellegen, &["--bus", "sim://?baud=115200"]);
    let port =
        SerialPort::open(&path, 115_200).unwrap_or_else(|e| sim.fail(&format!("{path}: {e}")));
    let mut c = Client::new(
        port,
        ClientConfig {
            margin: Duration::from_millis(100),
            ..ClientConfig::default()
        },
    );
    // the servos stand at the set's initial pose (the case study's start)
    let set = SetConfig::sim().unwrap();
    for (j, q0) in set.joints().iter().zip(&set.q0) {
        let (counts, status) = c
            .read(j.id, Memory::Ram, &reg::CALIBRATED_POSITION)
            .unwrap();
        assert!(
            (rad_from_counts(counts) - q0).abs() <= tellegen_herkulex::units::RAD_PER_COUNT,
            "servo {}: {counts} counts for q0 {q0}",
            j.id
        );
        assert!(status.error.is_empty(), "{status:?}");
    }
    c.write(
        1,
        Memory::Ram,
        &reg::TORQUE_CONTROL,
        u16::from(reg::torque::ON),
    )
    .unwrap();
    let goal = counts_from_rad(set.q0[0] + 0.3).unwrap();
    c.transact(
        BROADCAST,
        &Request::s_jog(40, &[Jog::position(1, goal, Set::GREEN).unwrap()]).unwrap(),
    )
    .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let (pos, status) = c.read(1, Memory::Ram, &reg::CALIBRATED_POSITION).unwrap();
    assert!(pos.abs_diff(goal) <= 3, "at {pos}, goal {goal}");
    assert!(
        status
            .detail
            .contains(StatusDetail::MOTOR_ON | StatusDetail::INPOSITION),
        "{status:?}"
    );
    assert_eq!(c.stats().failures, 0, "{:?}", c.stats());
    signal(sim.pid(), "-TERM");
    let (status, log) = sim.finish(Duration::from_secs(10));
    assert!(status.success(), "{log}");
    assert!(
        log.contains("requests") && log.contains("0 frame errors"),
        "{log}"
    );
    // the port vanished under the client: an error, not a panic or a hang
    match c.read(1, Memory::Ram, &reg::CALIBRATED_POSITION) {
        Err(BusError::Io(e)) => println!("after the bus vanished: {e}"),
        other => panic!("expected an IO error, got {other:?}"),
    }
}

/// One running set at a time: on two cores, sets at once make each other's loops late, and
/// these tests judge the loop (a poisoned lock is a failed test before, not a reason to stop).
fn one_set() -> std::sync::MutexGuard<'static, ()> {
    static ONE_SET: std::sync::Mutex<()> = std::sync::Mutex::new(());
    ONE_SET.lock().unwrap_or_else(|e| e.into_inner())
}

/// The set on `serial://` to a `sim-bus --pty` of its own process, the real path: the servos
/// outlive the bridge there, and the bus can vanish under it. The sim-bus and the set file, at
/// 115 200 baud (three servos' cycle at up to 133 Hz: the bridge runs at 100 Hz).
fn set_on_pty(
    tellegen: &Binary,
    robot: &str,
    transport: &str,
) -> (tellegen_e2e::Running, std::path::PathBuf) {
    set_on_pty_at(
        tellegen,
        robot,
        transport,
        115_200,
        "rate_hz = 100\ncommand_timeout_ms = 12",
    )
}

/// [`set_on_pty`] at `baud`, with these `[bridge]` lines.
fn set_on_pty_at(
    tellegen: &Binary,
    robot: &str,
    transport: &str,
    baud: u32,
    bridge: &str,
) -> (tellegen_e2e::Running, std::path::PathBuf) {
    let url = format!("sim://?baud={baud}");
    let (sim, path) = tellegen_e2e::sim_bus_pty(tellegen, &["--bus", &url]);
    let body = format!(
        "{}[bridge]\nbus = \"serial://{path}?baud={baud}\"\n{bridge}\n",
        tellegen_e2e::case_study_toml(robot, transport)
    );
    let file = std::env::temp_dir().join(format!("tellegen-{}-{robot}.toml", std::process::id()));
    std::fs::write(&file, body).unwrap();
    (sim, file)
}

#[test]
fn the_case_study_closes_its_loop_through_the_serial_backend_at_both_baud_rates() {
    let _one = one_set();
    let tellegen = Binary::new(env!("CARGO_BIN_EXE_tellegen"));
    for (robot, baud, bridge) in [
        ("e2e-pty-fast", 666_666, "rate_hz = 500"),
        (
            "e2e-pty-slow",
            115_200,
            "rate_hz = 100\ncommand_timeout_ms = 12",
        ),
    ] {
        let (mut sim, file) = set_on_pty_at(&tellegen, robot, "auto", baud, bridge);
        let mut up = tellegen.spawn(&["up", "--once", "--config", file.to_str().unwrap()]);
        let (status, log) = up.finish(Duration::from_secs(60));
        signal(sim.pid(), "-TERM");
        let (_, sim_log) = sim.finish(Duration::from_secs(10));
        let (miss, end) = tellegen_e2e::gripper_miss(&log);
        let tracking = tellegen_e2e::tracking_error(&log);
        println!("{baud} baud: tracking {tracking} rad; {end}; {sim_log}");
        assert!(status.success(), "{log}");
        // the in-process figures, through a pty and the serial backend: tracking within 0.01
        // rad, the gripper within what the servos resolve
        assert!(tracking <= 0.01, "{tracking} rad: {log}");
        assert!(miss < tellegen_e2e::RESOLVED_MM, "{end}: {log}");
        std::fs::remove_file(&file).unwrap();
    }
}

#[test]
fn a_joint_in_position_mode_beside_joints_in_torque_mode_through_the_serial_backend() {
    let _one = one_set();
    let tellegen = Binary::new(env!("CARGO_BIN_EXE_tellegen"));
    // the servos mapped by the model's joint names, out of order; the wrist (a gripper's place)
    // on its servo's own position controller, to the setpoint the torques track
    let bridge = "rate_hz = 500
[[bridge.servo]]
joint = \"joint3\"
id = 3
mode = \"position\"
[[bridge.servo]]
joint = \"joint1\"
id = 1
[[bridge.servo]]
joint = \"joint2\"
id = 2";
    let (mut sim, file) = set_on_pty_at(&tellegen, "e2e-pty-mixed", "auto", 666_666, bridge);
    let mut up = tellegen.spawn(&["up", "--once", "--config", file.to_str().unwrap()]);
    let (status, log) = up.finish(Duration::from_secs(60));
    signal(sim.pid(), "-TERM");
    let (_, sim_log) = sim.finish(Duration::from_secs(10));
    std::fs::remove_file(&file).unwrap();
    let (miss, end) = tellegen_e2e::gripper_miss(&log);
    let tracking = tellegen_e2e::tracking_error(&log);
    println!("mixed: tracking {tracking} rad; {end}; {sim_log}");
    assert!(status.success(), "{log}");
    assert!(
        log.contains("in position mode on their servos' own controllers, to the setpoint the torques track: joint3"),
        "{log}"
    );
    assert!(log.contains("up: servo status errors: none"), "{log}");
    // the position joint lags as its servo's controller does (all three in position mode:
    // 0.031 rad in-process, BENCHMARKS.md), the torque joints as computed torque does
    assert!(tracking <= 0.04, "{tracking} rad: {log}");
    assert!(miss < tellegen_e2e::RESOLVED_MM, "{end}: {log}");
}

/// The paper arm on a wall (gravity along -y, so that it loads the joints; the links hang at
/// q1 = -pi/2), its masses `heavier` times the paper's, as a model file in `dir`.
fn arm_on_a_wall(dir: &std::path::Path, heavier: f64) -> std::path::PathBuf {
    arm_on_a_wall_with(dir, heavier, 1.0)
}

/// [`arm_on_a_wall`], its links' inertias about their centres `inertia` times the paper's too.
fn arm_on_a_wall_with(dir: &std::path::Path, heavier: f64, inertia: f64) -> std::path::PathBuf {
    let paper = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/paper-arm.toml"
    ))
    .unwrap();
    let wall = paper.replace("gravity = [0.0, 0.0, -9.81]", "gravity = [0.0, -9.81, 0.0]");
    assert_ne!(wall, paper);
    let body: Vec<String> = wall
        .lines()
        .map(|l| {
            if let Some(m) = l.strip_prefix("mass = ") {
                return format!("mass = {}", m.parse::<f64>().unwrap() * heavier);
            }
            match l.strip_prefix("inertia = ") {
                Some(tensor) => {
                    let scaled: String = tensor
                        .split_inclusive(|c: char| "[], ".contains(c))
                        .map(|part| {
                            let number = part.trim_end_matches(|c: char| "[], ".contains(c));
                            match number.parse::<f64>() {
                                Ok(x) => part.replacen(number, &(x * inertia).to_string(), 1),
                                Err(_) => part.to_owned(),
                            }
                        })
                        .collect();
                    format!("inertia = {scaled}")
                }
                None => l.to_owned(),
            }
        })
        .collect();
    let file = dir.join(format!("wall-{heavier}-{inertia}.toml"));
    std::fs::write(&file, body.join("\n")).unwrap();
    file
}

#[test]
fn servos_check_model_catches_an_arm_heavier_than_its_model_before_torque_mode() {
    let _one = one_set();
    let tellegen = Binary::new(env!("CARGO_BIN_EXE_tellegen"));
    let dir = std::env::temp_dir().join(format!("tellegen-check-model-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model = arm_on_a_wall(&dir, 1.0);
    let mut said = Vec::new();
    for heavier in [1.0, 1.25] {
        // the servos of an arm hanging at rest, its links `heavier` than the model's
        let arm = dir.join(format!("arm-{heavier}.toml"));
        let body = format!(
            "robot = \"check\"\nmodel = {:?}\n[bridge]\nq0 = [-1.55, 0.0, 0.0]\n",
            arm_on_a_wall(&dir, heavier)
        );
        std::fs::write(&arm, body).unwrap();
        let (mut sim, path) = tellegen_e2e::sim_bus_pty(
            &tellegen,
            &[
                "--config",
                arm.to_str().unwrap(),
                "--bus",
                "sim://?baud=666666",
            ],
        );
        let set = dir.join("set.toml");
        let body = format!(
            "robot = \"check\"\nmodel = {model:?}\n[bridge]\nbus = \"serial://{path}?baud=666666\"\n"
        );
        std::fs::write(&set, body).unwrap();
        let out = tellegen.run(&[
            "servos",
            "check-model",
            "--config",
            set.to_str().unwrap(),
            "--pose=-0.8,0,0",
            "--pose=-0.8,0,0.8",
            "--speed",
            "1",
        ]);
        signal(sim.pid(), "-TERM");
        let _ = sim.finish(Duration::from_secs(10));
        let text = format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        println!("links x{heavier}:\n{text}");
        said.push((out.status.success(), text));
    }
    let (right, heavy) = (&said[0], &said[1]);
    assert!(right.0, "{}", right.1);
    assert!(
        right
            .1
            .contains("the servos hold what the model says at every pose"),
        "{}",
        right.1
    );
    assert!(!right.1.contains("MISMATCH"), "{}", right.1);
    // joint 0 takes a quarter more than the model says at both poses, and the run fails
    assert!(!heavy.0, "{}", heavy.1);
    assert_eq!(heavy.1.matches("MISMATCH").count(), 2, "{}", heavy.1);
    assert!(
        heavy.1.contains("the model disagrees with the arm"),
        "{}",
        heavy.1
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn two_new_servos_at_one_id_are_found_colliding_and_neither_is_rewritten() {
    let _one = one_set();
    let tellegen = Binary::new(env!("CARGO_BIN_EXE_tellegen"));
    // two factory-new servos (id 253) on the bus with servo 3, their shafts apart
    let (mut sim, path) =
        tellegen_e2e::sim_bus_pty(&tellegen, &["--bus", "sim://?baud=115200&ids=253,253,3"]);
    let bus = format!("serial://{path}?baud=115200");
    let scan = || {
        let out = tellegen.run(&["servos", "scan", "--bus", &bus, "--baud", "115200"]);
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    let before = scan();
    let set_id = tellegen.run(&["servos", "set-id", "--bus", &bus, "--id", "253", "1"]);
    let set_baud = tellegen.run(&["servos", "set-baud", "--bus", &bus, "--id", "253", "666666"]);
    let after = scan();
    signal(sim.pid(), "-TERM");
    let (_, sim_log) = sim.finish(Duration::from_secs(10));
    println!("{before}{after}{sim_log}");
    let lines = |s: &str| s.lines().filter(|l| l.starts_with("id ")).count();
    assert_eq!(lines(&before), 2, "{before}");
    assert!(
        before.contains("id 253 at 115200 baud")
            && before.contains("REPLIES COLLIDE: several servos answer at id 253"),
        "{before}"
    );
    // servo 3, alone at its id, is not
    let three = before
        .lines()
        .find(|l| l.starts_with("id   3 "))
        .unwrap_or_default();
    assert!(!three.is_empty() && !three.contains("COLLIDE"), "{before}");
    for out in [&set_id, &set_baud] {
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{err}");
        assert!(err.contains("several servos answer at id 253"), "{err}");
        assert!(err.contains("connect one servo at a time"), "{err}");
    }
    // nothing was written: both still at 253, at 115 200 baud
    assert_eq!(before, after);
    assert!(sim_log.contains("ids [253, 253, 3]"), "{sim_log}");
}

#[test]
fn servos_calibrate_finds_each_joints_zero_and_direction_from_where_a_hand_puts_the_arm() {
    let _one = one_set();
    let tellegen = Binary::new(env!("CARGO_BIN_EXE_tellegen"));
    let dir = std::env::temp_dir().join(format!("tellegen-calibrate-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // the arm as built: servos 1 and 3 mounted the other way round, none at its centre
    let truth = [(1, -1.0, 400.0), (2, 1.0, 600.0), (3, -1.0, 530.0)];
    let mut built = "robot = \"calibrate\"\n[bridge]\nq0 = [0.4, -0.3, 0.5]\n".to_owned();
    for (id, direction, zero) in truth {
        built += &format!(
            "[[bridge.servo]]\nid = {id}\ndirection = {direction}\nzero_counts = {zero}\n"
        );
    }
    let built_file = dir.join("built.toml");
    std::fs::write(&built_file, built).unwrap();
    let (mut sim, path) = tellegen_e2e::sim_bus_pty(
        &tellegen,
        &[
            "--config",
            built_file.to_str().unwrap(),
            "--bus",
            "sim://?baud=666666",
        ],
    );
    // the user's set: the servos' ids, nothing calibrated yet
    let set = dir.join("set.toml");
    let mut mine = format!(
        "# my arm\nrobot = \"calibrate\"\n[bridge]\nbus = \"serial://{path}?baud=666666\"\n"
    );
    for id in 1..=3 {
        mine += &format!("[[bridge.servo]]\njoint = \"joint{id}\"\nid = {id}\n");
    }
    std::fs::write(&set, &mine).unwrap();
    let wait = Duration::from_secs(30);
    let place = |sim: &mut tellegen_e2e::Running, q: &str| {
        sim.say(&format!("place {q}"));
        sim.wait_for(wait, |l| l.starts_with("sim-bus: the arm placed at"));
    };
    // first the person watching says joint 0 went the wrong way: nothing is written
    for answer in ["n", "y"] {
        let mut cal = tellegen.spawn_talking(&[
            "servos",
            "calibrate",
            "--config",
            set.to_str().unwrap(),
            "--write",
            "--angle",
            "0.1",
        ]);
        cal.wait_for(wait, |l| {
            l.contains("reference pose") && l.ends_with("press Enter")
        });
        place(&mut sim, "0,0,0");
        cal.say("");
        cal.wait_for(wait, |l| l.contains("in its positive sense (the model's)"));
        place(&mut sim, "0.4,0.2,0.4");
        cal.say("");
        let asked = if answer == "y" { 3 } else { 1 };
        for _ in 0..asked {
            cal.wait_for(wait, |l| l.ends_with("in its positive sense? [y/n]"));
            cal.say(answer);
        }
        let (status, log) = cal.finish(Duration::from_secs(60));
        println!("answering {answer}:\n{log}");
        assert_eq!(status.success(), answer == "y", "{log}");
        if answer == "n" {
            assert!(
                log.contains("joint 0 did not move in its positive sense"),
                "{log}"
            );
            assert_eq!(std::fs::read_to_string(&set).unwrap(), mine);
        }
    }
    signal(sim.pid(), "-TERM");
    let _ = sim.finish(Duration::from_secs(10));
    // the tables as built, the rest of the file as it was
    let written = std::fs::read_to_string(&set).unwrap();
    println!("{written}");
    assert!(written.starts_with("# my arm\n"), "{written}");
    let doc: toml::Table = written.parse().unwrap();
    let tables = doc["bridge"]["servo"].as_array().unwrap();
    for (t, (id, direction, zero)) in tables.iter().zip(truth) {
        assert_eq!(t["id"].as_integer(), Some(id), "{written}");
        assert_eq!(t["direction"].as_float(), Some(direction), "{written}");
        let z = t["zero_counts"].as_float().unwrap();
        assert!((z - zero).abs() <= 0.5, "{z} for {zero}: {written}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn servos_identify_finds_the_drives_and_writes_them_into_the_set_file() {
    let _one = one_set();
    let tellegen = Binary::new(env!("CARGO_BIN_EXE_tellegen"));
    let dir = std::env::temp_dir().join(format!("tellegen-identify-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // the arm as built: its links' inertia 20 % above the model's, its drives 1.0 N m and 5.5
    // rad/s (the DRS-0101 is quoted at 1.18 N m and 6.31 rad/s)
    let built = dir.join("built.toml");
    let body = format!(
        "robot = \"identify\"\nmodel = {:?}\n[bridge]\nq0 = [-1.55, 0.0, 0.0]\n",
        arm_on_a_wall_with(&dir, 1.0, 1.2)
    );
    std::fs::write(&built, body).unwrap();
    let (mut sim, path) = tellegen_e2e::sim_bus_pty(
        &tellegen,
        &[
            "--config",
            built.to_str().unwrap(),
            "--bus",
            "sim://?baud=666666&stall_torque=1.0&no_load_speed=5.5",
        ],
    );
    let set = dir.join("set.toml");
    let mine = format!(
        "# my arm\nrobot = \"identify\"\nmodel = {:?}\n[bridge]\nbus = \"serial://{path}?baud=666666\"\n",
        arm_on_a_wall(&dir, 1.0)
    );
    std::fs::write(&set, &mine).unwrap();
    let out = tellegen.run(&[
        "servos",
        "identify",
        "--config",
        set.to_str().unwrap(),
        "--pose=-0.8,0,0.8",
        "--joint",
        "0",
        "--write",
    ]);
    signal(sim.pid(), "-TERM");
    let _ = sim.finish(Duration::from_secs(10));
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    println!("{text}{}", String::from_utf8_lossy(&out.stderr));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let fit = text
        .lines()
        .find(|l| l.starts_with("joint 0: "))
        .unwrap_or_default();
    let number = |after: &str| -> f64 {
        fit.split(after)
            .nth(1)
            .and_then(|r| r.split_whitespace().next())
            .and_then(|x| x.trim_end_matches([',', '%']).parse().ok())
            .unwrap_or_else(|| panic!("`{after}` in `{fit}`"))
    };
    // the drive as built, and the link inertia found above the model's (+16 % at joint 0)
    assert!((number("stall torque ") - 1.0).abs() < 0.03, "{fit}");
    assert!((number("no-load speed ") - 5.5).abs() < 0.4, "{fit}");
    assert!(
        number("the model says ") < 0.95 * number("inertia "),
        "{fit}"
    );
    let written: toml::Table = std::fs::read_to_string(&set).unwrap().parse().unwrap();
    let motor = &written["bridge"]["motor"];
    let stall = motor["stall_torque"].as_float().unwrap();
    let speed = motor["no_load_speed"].as_float().unwrap();
    assert!(
        (stall - 1.0).abs() < 0.03 && (speed - 5.5).abs() < 0.4,
        "{written:?}"
    );
    assert!(
        std::fs::read_to_string(&set)
            .unwrap()
            .starts_with("# my arm\n")
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_run_whose_bus_vanished_mid_task_exits_non_zero_and_says_why() {
    let _one = one_set();
    let tellegen = Binary::new(env!("CARGO_BIN_EXE_tellegen"));
    let (mut sim, file) = set_on_pty(&tellegen, "e2e-pty-gone", "auto");
    let mut up = tellegen.spawn(&["up", "--once", "--config", file.to_str().unwrap()]);
    up.wait_for(Duration::from_secs(30), |l| l.contains("Accepted"));
    std::thread::sleep(Duration::from_millis(500)); // mid-motion
    signal(sim.pid(), "-9");
    sim.finish(Duration::from_secs(10));
    let (status, log) = up.finish(Duration::from_secs(60));
    // the bridge fails on the vanished port, the planner aborts the task on joint states that
    // stopped arriving (not completed on the last one); the run failed, and says on what
    assert!(!status.success(), "{log}");
    assert!(!log.contains("task 1: Completed"), "{log}");
    assert!(log.contains("up: FAILED task: Aborted"), "{log}");
    assert!(
        log.contains("up: FAILED processes: bridge died (exit status: 1)"),
        "{log}"
    );
    assert!(
        log.contains("the run failed: task, goal, processes"),
        "{log}"
    );
}

#[test]
fn a_restarted_bridge_brakes_every_servo_within_half_a_second_of_a_kill() {
    let _one = one_set();
    let tellegen = Binary::new(env!("CARGO_BIN_EXE_tellegen"));
    // the loop over shared memory too: the killed bridge's leftovers there are the launcher's
    // to remove before the restart opens its node (it once found a service marked for
    // destruction when every process cleaned up at once)
    let (mut sim, file) = set_on_pty(&tellegen, "e2e-pty-kill", "auto");
    let mut up = tellegen.spawn(&["up", "--config", file.to_str().unwrap()]);
    let pid = up.wait_started("bridge");
    up.wait_for(Duration::from_secs(30), |l| l.contains("Accepted"));
    std::thread::sleep(Duration::from_millis(500)); // mid-motion: the servos are driven
    let killed_ns = tellegen_e2e::unix_ns();
    signal(pid, "-9");
    // the servos outlive the bridge on this bus: they run their last command until the
    // restarted bridge takes the bus over, braking them with its first request
    up.wait_for(Duration::from_secs(30), |l| {
        l.contains("[up] restarting bridge")
    });
    up.wait_for(Duration::from_secs(30), |l| l.contains("bridge running"));
    // and the loop closes again through the successor's shared memory
    up.wait_for(Duration::from_secs(30), |l| {
        l.starts_with("[torque]") && l.contains("joint state fresh again")
    });
    // and the successor follows commands (the torque process's next renewal gets its lease)
    up.wait_for(Duration::from_secs(30), |l| {
        l.starts_with("[bridge]") && l.contains("actuators following commands")
    });
    let braked = tellegen_e2e::fault_to_safe_ms(&sim.log_so_far(), killed_ns);
    println!("kill -9 of the bridge to every servo braked by its successor [ms]: {braked:?}");
    signal(up.pid(), "-TERM");
    let (_, log) = up.finish(Duration::from_secs(20));
    signal(sim.pid(), "-TERM");
    let (_, sim_log) = sim.finish(Duration::from_secs(10));
    assert_eq!(braked.len(), 3, "{sim_log}");
    // the successor ran on, one restart, on shared memory the launcher had cleaned for it
    assert!(!log.contains("restarting bridge (2 of"), "{log}");
    assert!(
        log.contains("removed the stale iceoryx2 resources of 1 dead node(s)"),
        "{log}"
    );
    assert!(!log.contains("iceoryx2:"), "{log}");
    let successor = log
        .lines()
        .rfind(|l| l.starts_with("[bridge] bridge: "))
        .unwrap();
    assert!(!successor.contains(" 0 commands applied"), "{successor}");
    for (id, ms) in braked {
        assert!(
            ms <= 500.0,
            "servo {id} braked {ms:.1} ms after the kill:\n{sim_log}"
        );
    }
}

#[test]
fn a_corrupting_serial_bus_costs_readings_never_the_loop() {
    let _one = one_set();
    // 1 % of the bytes corrupted (a corrupted position can pass HerkuleX's checksums, which skip
    // bit 0 of every byte, as a jump of up to 256 counts) and 1 % of the replies dropped, on the
    // wire between the serial port and the servos of another process
    let tellegen = Binary::new(env!("CARGO_BIN_EXE_tellegen"));
    let url = "sim://?baud=666666&corrupt=0.01&drop=0.01&seed=7";
    let (mut sim, path) = tellegen_e2e::sim_bus_pty(&tellegen, &["--bus", url]);
    let robot = "e2e-pty-corrupt";
    let body = format!(
        "{}[bridge]\nbus = \"serial://{path}?baud=666666\"\n",
        tellegen_e2e::case_study_toml(robot, "auto")
    );
    let file = std::env::temp_dir().join(format!("tellegen-{}-{robot}.toml", std::process::id()));
    std::fs::write(&file, body).unwrap();
    let mut up = tellegen.spawn(&["up", "--once", "--config", file.to_str().unwrap()]);
    let (status, log) = up.finish(Duration::from_secs(60));
    signal(sim.pid(), "-TERM");
    let (_, sim_log) = sim.finish(Duration::from_secs(10));
    std::fs::remove_file(&file).unwrap();
    let (miss, end) = tellegen_e2e::gripper_miss(&log);
    let tracking = tellegen_e2e::tracking_error(&log);
    let bus = sim_log.lines().last().unwrap_or_default();
    println!("tracking {tracking} rad; {end}; {bus}");
    // the bus corrupted and dropped, the bridge saw it, and went on
    assert!(
        bus.contains(" corrupted bytes") && !bus.contains(" 0 corrupted bytes"),
        "{sim_log}"
    );
    let refuted_or_lost = log
        .lines()
        .filter(|l| l.contains(" bus errors: ") && !l.contains(": 0 checksum, 0 timeouts"))
        .count();
    assert!(refuted_or_lost > 0, "{log}");
    // and marked the joints it predicted in the joint states, which the torque process counts
    assert!(
        log.contains("[torque]")
            && log.contains("a joint predicted by the bridge (its reading lost or refuted)"),
        "{log}"
    );
    assert!(status.success(), "{log}");
    assert!(
        !log.contains("NaN") && !log.contains("bridge died"),
        "{log}"
    );
    // `up`'s verdict (status) holds the run to the set's tolerances: tracking within 0.1 rad,
    // the gripper within 5 mm. Measured over 14 runs: 0.010-0.081 rad (the in-process
    // corrupting bus: within 0.05, daemon.rs); where the larger errors come from is open
    println!("1 % corrupt + 1 % dropped through the pty: tracking error max {tracking} rad");
    assert!(miss < 6.5, "{end}");
}

/// `sim-bus --pty` at `url` serving a new servo at the factory ID 0xFD beside servos 2 and 3
/// (`bridge`: lines of the set's `[bridge]` more): the process, the pty's path, the set file.
fn pty_with_a_new_servo(
    tellegen: &Binary,
    name: &str,
    bridge: &str,
    url: &str,
) -> (tellegen_e2e::Running, String, std::path::PathBuf) {
    let set = std::env::temp_dir().join(format!("tellegen-{}-{name}.toml", std::process::id()));
    std::fs::write(
        &set,
        format!(
            "robot = \"e2e-{name}\"\n[bridge]\n{bridge}[[bridge.servo]]\nid = 253\n\
             [[bridge.servo]]\nid = 2\n[[bridge.servo]]\nid = 3\n"
        ),
    )
    .unwrap();
    let (sim, path) =
        tellegen_e2e::sim_bus_pty(tellegen, &["--config", set.to_str().unwrap(), "--bus", url]);
    (sim, path, set)
}

#[test]
fn a_third_party_pyserial_client_gets_the_manuals_acks_from_the_pty() {
    if !tellegen_e2e::python_has("serial", "pyserial") {
        return;
    }
    // one servo at the factory-default ID 0xFD, standing 0.3 rad off centre
    let tellegen = Binary::new(env!("CARGO_BIN_EXE_tellegen"));
    let (mut sim, path, set) = pty_with_a_new_servo(
        &tellegen,
        "vectors",
        "q0 = [0.3, 0.0, 0.0]\n",
        "sim://?baud=115200",
    );
    let script =
        tellegen_e2e::root().join("servo-bridge/sim-bus/tests/python/replay_protocol_vectors.py");
    let out = std::process::Command::new("python3")
        .arg(&script)
        .args([&path, "115200"])
        .output()
        .expect("python3");
    signal(sim.pid(), "-TERM");
    let (_, log) = sim.finish(Duration::from_secs(10));
    std::fs::remove_file(&set).unwrap();
    let said = String::from_utf8_lossy(&out.stdout);
    println!("{said}");
    assert!(
        out.status.success(),
        "{}{said}\n{log}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        said.contains("start 565 counts, after the I_JOG 512"),
        "{said}"
    );
}

#[test]
fn the_shipped_real_arm_set_moves_the_arm_through_an_emulated_ftdi_adapter() {
    let _one = one_set();
    // configs/herkulex-arm.toml as shipped but its bus (a pty standing for an FTDI adapter at
    // 1 ms) and a task, in position mode through the servos' own controllers
    let tellegen = Binary::new(env!("CARGO_BIN_EXE_tellegen"));
    let shipped =
        std::fs::read_to_string(tellegen_e2e::root().join("configs/herkulex-arm.toml")).unwrap();
    let (mut sim, path) = tellegen_e2e::sim_bus_pty(
        &tellegen,
        &["--bus", "sim://?baud=666666&ftdi_latency_ms=1"],
    );
    let body = shipped
        .replace("robot = \"arm1\"", "robot = \"e2e-real-arm\"")
        .replace(
            "serial:///dev/ttyUSB0?baud=666666",
            &format!("serial://{path}?baud=666666&ftdi_latency_ms=1"),
        )
        + "\n[task]\nstart = [233.0, -172.0]\nto = [269.0, 155.0]\ntime_s = 2.0\n";
    assert!(
        body.contains(&path),
        "the shipped bus line moved: {shipped}"
    );
    let file = std::env::temp_dir().join(format!("tellegen-{}-real-arm.toml", std::process::id()));
    std::fs::write(&file, body).unwrap();
    let mut up = tellegen.spawn(&["up", "--once", "--config", file.to_str().unwrap()]);
    let (status, log) = up.finish(Duration::from_secs(60));
    signal(sim.pid(), "-TERM");
    sim.finish(Duration::from_secs(10));
    std::fs::remove_file(&file).unwrap();
    let (miss, end) = tellegen_e2e::gripper_miss(&log);
    let tracking = tellegen_e2e::tracking_error(&log);
    println!("position mode behind FTDI 1 ms: tracking {tracking} rad; {end}");
    assert!(status.success(), "{log}");
    assert!(log.contains("mode=Position"), "{log}");
    assert!(miss < 6.5, "{end}");
}

#[test]
fn servos_scan_finds_every_servo_at_the_rate_it_runs_at() {
    // three servos at 200 000 baud, one at the factory-default ID 0xFD: the scan tries every
    // rate, through the pty whose line settings say which one the client set
    let tellegen = Binary::new(env!("CARGO_BIN_EXE_tellegen"));
    let (mut sim, path, set) =
        pty_with_a_new_servo(&tellegen, "scan", "", "sim://?baud=200000&supply_v=8.2");
    let out = tellegen.run(&["servos", "scan", "--bus", &format!("serial://{path}")]);
    signal(sim.pid(), "-TERM");
    sim.finish(Duration::from_secs(10));
    std::fs::remove_file(&set).unwrap();
    let said = String::from_utf8_lossy(&out.stdout);
    println!("{said}");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let found: Vec<&str> = said.lines().filter(|l| l.starts_with("id ")).collect();
    assert_eq!(found.len(), 3, "{said}");
    for (l, id) in found.iter().zip(["2", "3", "253"]) {
        assert!(l.contains(&format!("{id} at 200000 baud: DRS-0101")), "{l}");
        assert!(l.contains("8.2") && l.contains("status error none"), "{l}");
    }
    assert!(
        said.contains("3 servo(s)") && said.contains("at 7 rate(s)"),
        "{said}"
    );
}

#[test]
fn one_servo_verbs_set_torque_and_led_read_every_register_and_clear_errors() {
    // servo 2 overloads 0.2 s after power-up, and stays overloaded (a forced condition)
    let tellegen = Binary::new(env!("CARGO_BIN_EXE_tellegen"));
    let (mut sim, path) = tellegen_e2e::sim_bus_pty(
        &tellegen,
        &["--bus", "sim://?baud=115200&fault=2:overload@0.2"],
    );
    let bus = format!("serial://{path}?baud=115200");
    let ok = |args: &[&str]| {
        let out = tellegen.run(args);
        let said = String::from_utf8_lossy(&out.stdout).into_owned();
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        said
    };
    let said = ok(&["servos", "torque", "--bus", &bus, "--id", "1", "on"]);
    assert!(said.contains("servo 1: torque control 0x60"), "{said}");
    let said = ok(&["servos", "led", "--bus", &bus, "--id", "1", "blue"]);
    assert!(said.contains("servo 1: LED 0x02"), "{said}");
    let map = ok(&["servos", "registers", "--bus", &bus, "--id", "1"]);
    let row = |name: &str| {
        map.lines()
            .find(|l| l.starts_with(name))
            .unwrap_or_else(|| panic!("{name} not in {map}"))
            .split_whitespace()
            .collect::<Vec<_>>()
            .join(" ")
    };
    assert_eq!(row("Torque Control"), "Torque Control - - 52 0x60 96");
    assert_eq!(row("LED Control"), "LED Control - - 53 0x02 2");
    assert_eq!(row("ID "), "ID 6 0x01 1 0 0x01 1");
    assert_eq!(
        map.lines().count(),
        1 + tellegen_herkulex::registers::ALL.len(),
        "{map}"
    );
    // an error whose cause persists is not cleared, and says so
    std::thread::sleep(Duration::from_millis(300));
    let out = tellegen.run(&["servos", "clear", "--bus", &bus, "--id", "2"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("servo 2: status error OVERLOAD again within 100ms"),
        "{err}"
    );
    // a servo that is not there: named
    let out = tellegen.run(&["servos", "torque", "--bus", &bus, "--id", "9", "on"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("servo 9"));
    assert!(!out.status.success());
    signal(sim.pid(), "-TERM");
    sim.finish(Duration::from_secs(10));
}

#[test]
fn a_new_servo_gets_its_id_and_baud_rate_written_rebooted_and_checked() {
    // a new servo at the factory ID 0xFD, beside servos 2 and 3, all at 115 200 baud
    let tellegen = Binary::new(env!("CARGO_BIN_EXE_tellegen"));
    let (mut sim, path, set) = pty_with_a_new_servo(&tellegen, "set-id", "", "sim://?baud=115200");
    let bus = format!("serial://{path}?baud=115200");
    let run = |args: &[&str]| {
        let out = tellegen.run(args);
        (
            out.status.success(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let (ok, said, err) = run(&["servos", "set-id", "--bus", &bus, "--id", "253", "1"]);
    assert!(
        ok && said.contains("servo 253 is servo 1 now"),
        "{said}{err}"
    );
    // an id that is taken is refused
    let (ok, _, err) = run(&["servos", "set-id", "--bus", &bus, "--id", "1", "2"]);
    assert!(!ok && err.contains("id 2 is taken"), "{err}");
    let (ok, said, err) = run(&["servos", "set-baud", "--bus", &bus, "--id", "1", "666666"]);
    assert!(
        ok && said.contains("servo 1 runs at 666666 baud now"),
        "{said}{err}"
    );
    let (ok, said, err) = run(&["servos", "scan", "--bus", &format!("serial://{path}")]);
    signal(sim.pid(), "-TERM");
    sim.finish(Duration::from_secs(10));
    std::fs::remove_file(&set).unwrap();
    assert!(ok, "{err}");
    let found: Vec<&str> = said
        .lines()
        .filter(|l| l.starts_with("id "))
        .map(|l| l.split(':').next().unwrap())
        .collect();
    assert_eq!(
        found,
        [
            "id   1 at 666666 baud",
            "id   2 at 115200 baud",
            "id   3 at 115200 baud"
        ],
        "{said}"
    );
}
