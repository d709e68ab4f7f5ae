//! The daemon set across hosts: network namespaces on one machine stand for an arm computer
//! (the bridge and its simulated bus), a control computer (a Zenoh router, the torque process and
//! the planner) and a monitor computer, on a private subnet through a switch ([`Hosts`]). Each
//! host's launcher starts its part of the set (`up --only`); every process finds the others by
//! its set file's `[zenoh] connect` (the router) alone. Skipped, with the reason, where
//! namespaces cannot be made, unless `TELLEGEN_REQUIRE_NAMESPACES` is set (CI).

use std::time::Duration;

use tellegen_e2e::hosts::Hosts;
use tellegen_e2e::{Binary, Running, temp_dir};

fn tellegen() -> Binary {
    Binary::new(env!("CARGO_BIN_EXE_tellegen"))
}

/// One set at a time: two 500 Hz sets on two cores would measure the machine.
static ONE_SET: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The three hosts, or `None` (the test is skipped) where they cannot be made.
fn cell(tag: &str) -> Option<Hosts> {
    match Hosts::create(tag, &["arm", "control", "monitor"]) {
        Ok(h) => Some(h),
        Err(e) if std::env::var_os("TELLEGEN_REQUIRE_NAMESPACES").is_some() => {
            panic!("network namespaces cannot be made here ({e}), and CI requires them")
        }
        Err(e) => {
            eprintln!("SKIPPED: network namespaces cannot be made here ({e})");
            None
        }
    }
}

/// The router's endpoint on the control host.
fn router_endpoint(hosts: &Hosts) -> String {
    format!("tcp/{}:7447", hosts.addr("control"))
}

/// The case-study set of `robot`, its processes clients of the router on the control host;
/// written to `dir`.
fn set_file(dir: &std::path::Path, hosts: &Hosts, robot: &str) -> String {
    let body = format!(
        "robot = \"{robot}\"\ntransport = \"auto\"\n[zenoh]\nmode = \"client\"\nconnect = [\"{}\"]\n\
         [task]\nstart = [233.0, -172.0]\nto = [269.0, 155.0]\ntime_s = 2.0\n",
        router_endpoint(hosts)
    );
    let path = dir.join("set.toml");
    std::fs::write(&path, body).unwrap();
    path.to_str().unwrap().to_owned()
}

/// The router on the control host, listening.
fn router(hosts: &Hosts, set: &str) -> Running {
    let listen = router_endpoint(hosts);
    let mut r = hosts.spawn(
        "control",
        &tellegen(),
        &["router", "--config", set, "--listen", &listen],
    );
    r.wait_for(Duration::from_secs(20), |l| {
        l.starts_with("router: listening")
    });
    r
}

/// Every process's log, for a failure message.
fn logs(all: &mut [&mut Running]) -> String {
    all.iter_mut()
        .map(|r| r.log_so_far())
        .collect::<Vec<_>>()
        .join("\n\n")
}

/// The monitor host records everything, through the router. (Over TLS links the same set
/// crashed in 2 runs of 5, in Zenoh's TLS link: see docs/deployment.md.)
#[test]
fn the_case_study_runs_across_three_hosts_through_a_router() {
    let _one = ONE_SET.lock().unwrap_or_else(|p| p.into_inner());
    let Some(hosts) = cell("cs") else { return };
    let dir = temp_dir("hosts-cs");
    let set = set_file(&dir, &hosts, "e2e-hosts");
    let mut router = router(&hosts, &set);
    let up = |host: &str, only: &str| {
        hosts.spawn(
            host,
            &tellegen(),
            &["up", "--once", "--config", &set, "--only", only],
        )
    };
    let mut control = up("control", "torque,planner");
    let mut arm = up("arm", "bridge");
    let file = dir.join("run.mcap");
    let mut recorder = hosts.spawn(
        "monitor",
        &tellegen(),
        &["record", "--config", &set, "-o", file.to_str().unwrap()],
    );
    recorder.wait_for(Duration::from_secs(20), |l| l.starts_with("recording "));
    let ended = control
        .try_finish(Duration::from_secs(60))
        .zip(arm.try_finish(Duration::from_secs(20)));
    let Some(((_, control_log), (_, arm_log))) =
        ended.filter(|((c, _), (a, _))| c.success() && a.success())
    else {
        let all = logs(&mut [&mut control, &mut arm, &mut router, &mut recorder]);
        panic!("the set failed:\n{all}");
    };
    for line in arm_log.lines().filter(|l| l.starts_with("up: ")) {
        println!("arm host: {line}");
    }
    for log in [&control_log, &arm_log] {
        assert!(log.contains("[up] all 3 processes live"), "{log}");
        assert!(log.contains("task 1: Completed"), "{log}");
    }
    assert!(
        arm_log.contains("waiting for the torque of another host"),
        "{arm_log}"
    );
    assert!(
        control_log.contains("waiting for the bridge of another host"),
        "{control_log}"
    );
    tellegen_e2e::signal(recorder.pid(), "-INT");
    recorder.finish(Duration::from_secs(20));
    let rec = tellegen_dashboards::recording::read(&file).unwrap();
    let count = |topic: &str| {
        let topic = format!("tellegen/e2e-hosts/{topic}");
        rec.messages.iter().filter(|m| m.topic == topic).count()
    };
    let seen: Vec<(&str, usize)> = [
        "state/joints",
        "cmd/torque",
        "setpoint",
        "reactions",
        "task/status",
    ]
    .into_iter()
    .map(|t| (t, count(t)))
    .collect();
    println!("monitor host recorded {seen:?}");
    // every kind of message, and of the control loop's (500 Hz over the 2 s motion: 1000 each)
    // at least half
    for (topic, n) in &seen {
        let least = if topic.starts_with("task") { 1 } else { 500 };
        assert!(*n >= least, "{topic}: {n} recorded, of {seen:?}");
    }
}

/// The bound of the bridge on the time from the last command to every servo braked: 3 control
/// periods of 2 ms (its `command_timeout_ms` is 3 ms, see RELIABILITY.md).
const SAFE_WITHIN_MS: f64 = 6.0;

#[test]
fn cutting_the_arm_computers_link_mid_motion_brakes_the_servos_and_the_set_recovers() {
    let _one = ONE_SET.lock().unwrap_or_else(|p| p.into_inner());
    let Some(hosts) = cell("cut") else { return };
    let dir = temp_dir("hosts-cut");
    let set = set_file(&dir, &hosts, "e2e-hosts-cut");
    let mut router = router(&hosts, &set);
    let up = |host: &str, only: &str| {
        hosts.spawn(host, &tellegen(), &["up", "--config", &set, "--only", only])
    };
    let mut control = up("control", "torque,planner");
    let mut arm = up("arm", "bridge");
    control.wait_for(Duration::from_secs(30), |l| l.contains("Accepted"));
    std::thread::sleep(Duration::from_millis(400)); // mid-motion
    let cut = hosts.plug("arm", false);
    std::thread::sleep(Duration::from_secs(1));
    let back = hosts.plug("arm", true);
    // the torque process saw the joint states stop, and come back
    control.wait_for(Duration::from_secs(20), |l| {
        l.contains("joint state fresh again: commanding")
    });
    let ended = control.wait_for(Duration::from_secs(20), |l| l.starts_with("[up] task 1: "));
    println!("after a 1 s cut mid-motion: {ended}");
    // recovered: the set takes the next task and completes it
    let out = hosts.run(
        "control",
        &tellegen(),
        &[
            "move", "--config", &set, "--to", "233,-172", "--in", "2s", "--wait", "--id", "7",
        ],
    );
    let moved = String::from_utf8_lossy(&out.stdout).into_owned();
    if !out.status.success() || !moved.contains("task 7: Completed") {
        let all = logs(&mut [&mut control, &mut arm, &mut router]);
        panic!(
            "no recovery: {moved}{}\n{all}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    for r in [&arm, &control] {
        tellegen_e2e::signal(r.pid(), "-TERM");
    }
    let (_, arm_log) = arm.finish(Duration::from_secs(20));
    control.finish(Duration::from_secs(20));
    // each servo's first release after the cable was pulled, before it was plugged back
    let braked: Vec<(u8, f64)> = tellegen_e2e::fault_to_safe_ms(&arm_log, cut.before_ns)
        .into_iter()
        .filter(|(_, ms)| *ms < (back.before_ns - cut.before_ns) as f64 * 1e-6)
        .collect();
    let window_ms = (cut.after_ns - cut.before_ns) as f64 * 1e-6;
    println!(
        "link cut to braked, per servo: {braked:?} ms after the cut's command was sent (it took \
         {window_ms:.2} ms)"
    );
    assert_eq!(braked.len(), 3, "every servo braked: {braked:?}\n{arm_log}");
    for (id, ms) in &braked {
        assert!(
            *ms <= SAFE_WITHIN_MS + window_ms,
            "servo {id} braked {ms:.2} ms after the cut:\n{arm_log}"
        );
    }
}
