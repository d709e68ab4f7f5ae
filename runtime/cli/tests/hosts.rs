//! The daemon set across hosts: network namespaces on one machine stand for an arm computer
//! (the bridge and its simulated bus), a control computer (a Zenoh router, the torque process and
//! the planner) and a monitor computer, on a private subnet through a switch ([`Hosts`]). Each
//! host's launcher starts its part of the set (`up --only`); every process finds the others by
//! its set file's `[zenoh] connect` (the router) alone. Skipped, with the reason, where
//! namespaces cannot be made, unless `TELLEGEN_REQUIRE_NAMESPACES` is set (CI).

use std::path::Path;

use std::time::Duration;

use tellegen_e2e::hosts::Hosts;
use tellegen_e2e::{Binary, Running, root, temp_dir};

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

/// The bridge's `command_timeout_ms` across hosts on the simulated bus at 666 666 baud and 500 Hz.
/// With the one-host 3 ms the bridge went to the safe state 90-190 times in a 2 s case study
/// across these hosts (commands 3-5 ms apart); with 8 ms, 2-35 times. (`configs/cell.toml`, on a
/// real bus at 115 200 baud and 100 Hz, needs 12 ms: its bus cycle is 9.55 ms.)
const COMMAND_TIMEOUT_MS: f64 = 8.0;

/// How the hosts' links are made.
#[derive(Clone, Copy)]
enum Links {
    /// Plain TCP.
    Tcp,
    /// QUIC with mutual TLS and the shipped access control, certificates made by `tellegen
    /// certs` for the router's address.
    Secured,
}

/// The router's endpoint on the control host.
fn router_endpoint(hosts: &Hosts, links: Links) -> String {
    let proto = match links {
        Links::Tcp => "tcp",
        Links::Secured => "quic",
    };
    format!("{proto}/{}:7447", hosts.addr("control"))
}

/// The case-study set of `robot`, its processes clients of the router on the control host;
/// written to `dir` (with the cell's certificates and access control when secured).
fn set_file(dir: &Path, hosts: &Hosts, robot: &str, links: Links) -> String {
    // co-located processes meet over shared memory too, but in a secured cell, whose control
    // loop stays under the access control (over Zenoh: the default there)
    let local = match links {
        Links::Tcp => "transport = \"auto\"\n",
        Links::Secured => "",
    };
    let mut body = format!(
        "robot = \"{robot}\"\n{local}[zenoh]\nmode = \"client\"\nconnect = [\"{}\"]\n",
        router_endpoint(hosts, links)
    );
    if let Links::Secured = links {
        let pki = dir.join("pki");
        let host = hosts.addr("control");
        tellegen().run_ok(&["certs", "--out", pki.to_str().unwrap(), "--host", &host]);
        let acl = "access-control.json5";
        std::fs::copy(root().join("configs").join(acl), dir.join(acl)).unwrap();
        body.push_str(&format!(
            "access_control = \"{acl}\"\n[zenoh.tls]\ndir = \"pki\"\n"
        ));
    }
    // the bridge's command timeout of a cell across hosts
    body.push_str(&format!(
        "[bridge]\ncommand_timeout_ms = {COMMAND_TIMEOUT_MS}\n"
    ));
    // across hosts through a router the joint states stall for 20 ms at times (the torque
    // process stops commanding meanwhile: 0.11 rad tracking error once on this VM); the tests
    // here report the tracking error, and `up` judges it against this wider tolerance
    body.push_str(
        "[task]\nstart = [233.0, -172.0]\nto = [269.0, 155.0]\ntime_s = 2.0\n\
         tolerance = { tracking_rad = 0.5 }\n",
    );
    let path = dir.join("set.toml");
    std::fs::write(&path, body).unwrap();
    path.to_str().unwrap().to_owned()
}

/// The router on the control host, listening.
fn router(hosts: &Hosts, set: &str, links: Links) -> Running {
    let listen = router_endpoint(hosts, links);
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

/// The launchers of the control host (torque process and planner) and the arm host (bridge),
/// each stopping when the task ends; `arm_set` is the arm host's set file.
fn launchers(hosts: &Hosts, set: &str, arm_set: &str) -> (Running, Running) {
    let up = |host: &str, set: &str, only: &str| {
        hosts.spawn(
            host,
            &tellegen(),
            &["up", "--once", "--config", set, "--only", only],
        )
    };
    (
        up("control", set, "torque,planner"),
        up("arm", arm_set, "bridge"),
    )
}

/// The logs of the control and arm hosts' launchers once both have ended successfully; else a
/// panic with theirs and `others`' logs.
fn both_succeed(
    control: &mut Running,
    arm: &mut Running,
    others: &mut [&mut Running],
) -> (String, String) {
    let ended = control
        .try_finish(Duration::from_secs(60))
        .zip(arm.try_finish(Duration::from_secs(20)));
    match ended {
        Some(((c, control_log), (a, arm_log))) if c.success() && a.success() => {
            (control_log, arm_log)
        }
        _ => {
            let mut all = vec![control.log_so_far(), arm.log_so_far()];
            all.extend(others.iter_mut().map(|r| r.log_so_far()));
            panic!("the set failed:\n{}", all.join("\n\n"));
        }
    }
}

/// Every process's log, for a failure message.
fn logs(all: &mut [&mut Running]) -> String {
    all.iter_mut()
        .map(|r| r.log_so_far())
        .collect::<Vec<_>>()
        .join("\n\n")
}

/// Secured over QUIC: the monitor host records everything, through the router, and its e-stop
/// is refused by the router, which logs it. (Over Zenoh's TLS links the same set crashed in 2
/// runs of 5: see docs/deployment.md.)
#[test]
fn the_case_study_runs_across_three_hosts_through_a_router_and_the_monitor_cannot_command() {
    let _one = ONE_SET.lock().unwrap_or_else(|p| p.into_inner());
    let Some(hosts) = cell("cs") else { return };
    let dir = temp_dir("hosts-cs");
    let set = set_file(&dir, &hosts, "e2e-hosts", Links::Secured);
    let mut router = router(&hosts, &set, Links::Secured);
    let (mut control, mut arm) = launchers(&hosts, &set, &set);
    let file = dir.join("run.mcap");
    let mut recorder = hosts.spawn(
        "monitor",
        &tellegen(),
        &["record", "--config", &set, "-o", file.to_str().unwrap()],
    );
    recorder.wait_for(Duration::from_secs(20), |l| l.starts_with("recording "));
    // mid-motion, the monitor host engages the e-stop under its own identity
    control.wait_for(Duration::from_secs(30), |l| l.contains("Accepted"));
    let estop = hosts.run(
        "monitor",
        &tellegen(),
        &[
            "estop",
            "--config",
            &set,
            "--identity",
            "monitor",
            "--reason",
            "not mine to give",
        ],
    );
    let err = String::from_utf8_lossy(&estop.stderr);
    assert!(
        !estop.status.success() && err.contains("the e-stop was sent but not engaged"),
        "{err}"
    );
    let (control_log, arm_log) =
        both_succeed(&mut control, &mut arm, &mut [&mut router, &mut recorder]);
    // refused where it entered: at the router, on the monitor's link, which names its
    // certificate (had it been delivered, the arm would have braked and the task not completed)
    tellegen_e2e::signal(router.pid(), "-INT");
    let (_, router_log) = router.finish(Duration::from_secs(20));
    let refusal = router_log
        .lines()
        .find(|l| l.contains("access control refused") && l.contains("e2e-hosts/ctl/estop"))
        .unwrap_or_else(|| panic!("no refusal logged by the router:\n{router_log}"));
    assert!(refusal.contains("CertCommonName(monitor)"), "{refusal}");
    println!("router: {refusal}");
    assert!(
        !control_log.contains("not mine to give") && !arm_log.contains("not mine to give"),
        "the e-stop was delivered"
    );
    for line in arm_log.lines().filter(|l| l.starts_with("up: ")) {
        println!("arm host: {line}");
    }
    let run = Run::of(&control_log, &arm_log);
    println!(
        "{}; tracking error {:.4} rad\n  {}\n  {}",
        run.task, run.tracking_error_rad, run.torque, run.bridge
    );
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

/// Peers instead of clients, no router: each host's launcher is its host's hub at the host's
/// address, its processes listen there too, and the arm host's launcher connects to the control
/// host's. Zenoh's gossip then links the processes of the two hosts directly.
#[test]
fn the_case_study_runs_across_hosts_as_peers_without_a_router() {
    let _one = ONE_SET.lock().unwrap_or_else(|p| p.into_inner());
    let Some(hosts) = cell("peer") else { return };
    let dir = temp_dir("hosts-peer");
    let hub = |host: &str| format!("tcp/{}:7451", hosts.addr(host));
    let write = |host: &str, connect: &[String]| {
        let body = format!(
            "robot = \"e2e-peers\"\ntransport = \"auto\"\n[zenoh]\nlisten = [\"{}\"]\nconnect = {connect:?}\n\
             [bridge]\ncommand_timeout_ms = {COMMAND_TIMEOUT_MS}\n\
             [task]\nstart = [233.0, -172.0]\nto = [269.0, 155.0]\ntime_s = 2.0\n",
            hub(host)
        );
        let path = dir.join(format!("{host}.toml"));
        std::fs::write(&path, body).unwrap();
        path.to_str().unwrap().to_owned()
    };
    let control_set = write("control", &[]);
    let arm_set = write("arm", &[hub("control")]);
    let (mut control, mut arm) = launchers(&hosts, &control_set, &arm_set);
    let (control_log, arm_log) = both_succeed(&mut control, &mut arm, &mut []);
    for log in [&control_log, &arm_log] {
        assert!(log.contains("[up] all 3 processes live"), "{log}");
        assert!(log.contains("task 1: Completed"), "{log}");
    }
    let run = Run::of(&control_log, &arm_log);
    println!(
        "peers: {}; tracking error {:.4} rad\n  {}\n  {}",
        run.task, run.tracking_error_rad, run.torque, run.bridge
    );
}

/// A torque loop on time: period jitter p99 within half a period [us] (as in daemon.rs).
const HOST_ON_TIME_P99_US: f64 = 1000.0;

/// The figures of one run, from the processes' final reports.
#[derive(Debug)]
struct Run {
    /// The control host's launcher: `[up] task 1: <state>`.
    task: String,
    /// The arm host's launcher: joint states against the setpoints it receives.
    tracking_error_rad: f64,
    /// The torque process's loop report, and its period jitter p99 from it [us].
    torque: String,
    torque_jitter_p99_us: f64,
    /// The bridge's report (safe actions among it) and its longest stale-to-action delay.
    bridge: String,
    stale_to_brake_us: f64,
}

impl Run {
    fn of(control_log: &str, arm_log: &str) -> Run {
        let line = |log: &str, has: &str| {
            log.lines()
                .find(|l| l.contains(has))
                .unwrap_or_else(|| panic!("no `{has}` in:\n{log}"))
                .to_owned()
        };
        let number_after = |l: &str, after: &str| -> f64 {
            l.split(after)
                .nth(1)
                .and_then(|r| r.split([' ', ')']).next()?.parse().ok())
                .unwrap_or_else(|| panic!("no number after `{after}` in {l}"))
        };
        let bridge = line(arm_log, "] bridge: ");
        let torque = line(control_log, "period jitter");
        Run {
            task: line(control_log, "[up] task 1: "),
            tracking_error_rad: number_after(&line(arm_log, "up: tracking error max "), "max "),
            torque_jitter_p99_us: number_after(
                torque.split("period jitter").nth(1).unwrap_or_default(),
                "p99 ",
            ),
            torque,
            stale_to_brake_us: number_after(&bridge, "stale-to-action "),
            bridge,
        }
    }
}

/// The arm computer's link to the router impaired: a relay on the control host
/// ([`Hosts::impaired_link`], a user-space stand-in for `tc netem`, which this machine's kernel
/// lacks) adds a one-way delay and drops datagrams at random, both ways, on the arm host's QUIC
/// link. The control and monitor hosts reach the router directly. Asserted: the relay did what
/// it was asked, the task ends (completed, or aborted if it did not settle), and whenever the
/// commands stopped the bridge braked within its bound. Reported: the tracking error and the
/// loops' timing.
#[test]
fn the_case_study_over_an_impaired_link_between_arm_and_control() {
    use tellegen_e2e::impair::Impairment;
    let _one = ONE_SET.lock().unwrap_or_else(|p| p.into_inner());
    let Some(hosts) = cell("imp") else { return };
    for (i, (delay_ms, loss)) in [(0.0, 0.0), (2.0, 0.0), (2.0, 0.01)]
        .into_iter()
        .enumerate()
    {
        let dir = temp_dir(&format!("hosts-imp{i}"));
        let robot = format!("e2e-imp{i}");
        let set = set_file(&dir, &hosts, &robot, Links::Secured);
        // the arm host dials the relay, on the router's host
        let arm_set = dir.join("arm.toml");
        let via_relay = std::fs::read_to_string(&set)
            .unwrap()
            .replace(":7447", ":7450");
        std::fs::write(&arm_set, via_relay).unwrap();
        let link = hosts.impaired_link(
            "control",
            7450,
            7447,
            Impairment {
                delay: Duration::from_secs_f64(delay_ms * 1e-3),
                loss,
                seed: i as u64,
            },
        );
        let mut router = router(&hosts, &set, Links::Secured);
        let (mut control, mut arm) = launchers(&hosts, &set, arm_set.to_str().unwrap());
        let ended = control
            .try_finish(Duration::from_secs(60))
            .zip(arm.try_finish(Duration::from_secs(20)));
        let Some(((_, control_log), (_, arm_log))) = ended else {
            let all = logs(&mut [&mut control, &mut arm, &mut router]);
            panic!("{delay_ms} ms, loss {loss}: the set did not end:\n{all}");
        };
        let relay = link.stats();
        let run = Run::of(&control_log, &arm_log);
        println!(
            "one-way delay {delay_ms} ms, loss {loss}: {}; tracking error {:.4} rad\n  {}\n  {}\n  relay: {relay:?}",
            run.task, run.tracking_error_rad, run.torque, run.bridge
        );
        let all = || format!("{control_log}\n\n{arm_log}");
        for d in [relay.to_target, relay.to_dialler] {
            let dropped = d.dropped as f64 / (d.passed + d.dropped).max(1) as f64;
            assert!(d.passed > 1000, "{relay:?}");
            assert!(
                (dropped - loss).abs() <= 0.5 * loss + 0.001,
                "dropped {dropped} for {loss}: {relay:?}"
            );
        }
        // a lost packet can hold the joint states back longer than the planner's state timeout
        // (100 ms): the task is then aborted, not completed on old states
        assert!(
            run.task.ends_with("Completed") || run.task.contains("Aborted {"),
            "{delay_ms} ms, loss {loss}: {run:?}\n{}",
            all()
        );
        // a run where the host woke the loops late (as in the corrupting-bus test of
        // daemon.rs) measures the machine: the bound is then not checked, and said so (CI once:
        // torque jitter p99 2.05 ms, the relay 9.4 ms late, braked 3.6 ms after the deadline)
        if run.torque_jitter_p99_us > HOST_ON_TIME_P99_US {
            println!(
                "NOT CHECKED: braked within 3 ms of the stale deadline ({} us): the host ran the \
                 torque loop late (period jitter p99 {} us)",
                run.stale_to_brake_us, run.torque_jitter_p99_us
            );
        } else {
            assert!(
                run.stale_to_brake_us <= 3000.0,
                "{delay_ms} ms, loss {loss}: braked {} us after the commands went stale\n{}",
                run.stale_to_brake_us,
                all()
            );
        }
    }
}

/// The bound of the bridge on the time from the last command to every servo braked when its
/// commander is cut off (not ended: its lease and liveliness token outlive a cut link for a
/// while): `bridge.brake_after_ms` (30 ms, the shipped default; the command is held from
/// `command_timeout_ms` on) and 1.5 control periods of 2 ms (RELIABILITY.md).
const SAFE_WITHIN_MS: f64 = 30.0 + 3.0;

#[test]
fn cutting_the_arm_computers_link_mid_motion_brakes_the_servos_and_the_set_recovers() {
    let _one = ONE_SET.lock().unwrap_or_else(|p| p.into_inner());
    let Some(hosts) = cell("cut") else { return };
    let dir = temp_dir("hosts-cut");
    let set = set_file(&dir, &hosts, "e2e-hosts-cut", Links::Tcp);
    let mut router = router(&hosts, &set, Links::Tcp);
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
    // the planner aborted the task on joint states that stopped arriving (it does not complete
    // a task on the last state it got), during the cut; the torque process saw them come back
    let ended = control.wait_for(Duration::from_secs(20), |l| l.starts_with("[up] task 1: "));
    println!("after a 1 s cut mid-motion: {ended}");
    assert!(ended.contains("joint states stopped arriving"), "{ended}");
    control.wait_for(Duration::from_secs(20), |l| {
        l.contains("joint state fresh again: commanding")
    });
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
