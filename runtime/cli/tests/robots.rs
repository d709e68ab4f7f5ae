//! Several robots on one network: two simulated arms, each with its own bridge and torque process
//! (`up --robot ID --only bridge,torque`), one planner process driving both (`planner --robot A
//! --robot B`), and a monitor recording both with wildcard keys. Each arm reaches its own goal
//! and every message under a robot's keys comes from that robot: no cross-talk.

use std::time::Duration;

use tellegen_e2e::{Binary, free_port, signal, temp_dir};

fn tellegen() -> Binary {
    Binary::new(env!("CARGO_BIN_EXE_tellegen"))
}

/// The two arms, each with its joint goal.
const ARMS: [(&str, &str); 2] = [
    ("e2e-arm-a", "0.3,0.2,-0.1"),
    ("e2e-arm-b", "-0.2,0.15,0.1"),
];

#[test]
fn one_planner_drives_two_arms_and_a_wildcard_monitor_sees_both_without_cross_talk() {
    let dir = temp_dir("robots");
    let set = dir.join("set.toml");
    // no task: the arms start at q = 0 and get theirs from the command line
    std::fs::write(&set, "robot = \"unused\"\ntransport = \"auto\"\n").unwrap();
    let set = set.to_str().unwrap();
    let hubs: Vec<String> = ARMS
        .iter()
        .map(|_| format!("tcp/127.0.0.1:{}", free_port()))
        .collect();
    let mut ups: Vec<_> = ARMS
        .iter()
        .zip(&hubs)
        .map(|((robot, _), hub)| {
            tellegen().spawn(&[
                "up",
                "--config",
                set,
                "--robot",
                robot,
                "--only",
                "bridge,torque",
                "--listen",
                hub,
            ])
        })
        .collect();
    // the planner once both launchers have set their scopes up: a process that opens its
    // iceoryx2 node while a launcher removes a dead node's resources in the same scope can hang
    // (seen 2 in 6 full runs; open in issue 18's note), which this test is not about
    for up in &mut ups {
        up.wait_for(Duration::from_secs(30), |l| {
            l.contains("[up] waiting for the planner of another host")
        });
    }
    let planner_listen = format!("tcp/127.0.0.1:{}", free_port());
    let mut planner_args = vec!["planner", "--config", set, "--listen", &planner_listen];
    for ((robot, _), hub) in ARMS.iter().zip(&hubs) {
        planner_args.extend(["--robot", robot, "--connect", hub]);
    }
    let mut planner = tellegen().spawn(&planner_args);
    for up in &mut ups {
        up.wait_for(Duration::from_secs(30), |l| {
            l.contains("[up] all 3 processes live")
        });
    }
    // the monitor: every robot's control loop, by wildcard
    let file = dir.join("both.mcap");
    let mut record_args = vec!["record", "--config", set, "-o", file.to_str().unwrap()];
    for hub in &hubs {
        record_args.extend(["--connect", hub]);
    }
    record_args.extend([
        "tellegen/*/state/joints",
        "tellegen/*/cmd/torque",
        "tellegen/*/setpoint",
    ]);
    let mut recorder = tellegen().spawn(&record_args);
    recorder.wait_for(Duration::from_secs(20), |l| l.starts_with("recording "));
    // both tasks at once
    let mut moves: Vec<_> = ARMS
        .iter()
        .zip(&hubs)
        .map(|((robot, goal), hub)| {
            tellegen().spawn(&[
                "move",
                "--config",
                set,
                "--robot",
                robot,
                "--connect",
                hub,
                "--joints",
                goal,
                "--in",
                "3.5s",
                "--wait",
                "--id",
                "5",
            ])
        })
        .collect();
    for (m, (robot, _)) in moves.iter_mut().zip(ARMS) {
        let (status, log) = m.finish(Duration::from_secs(30));
        if !status.success() || !log.contains("task 5: Completed") {
            let all: Vec<String> = ups.iter_mut().map(|u| u.log_so_far()).collect();
            panic!(
                "{robot}: {log}\n{}\n{}",
                planner.log_so_far(),
                all.join("\n")
            );
        }
    }
    signal(recorder.pid(), "-INT");
    recorder.finish(Duration::from_secs(20));
    for r in ups.iter().chain([&planner]) {
        signal(r.pid(), "-TERM");
    }
    let rec = tellegen_dashboards::recording::read(&file).unwrap();
    for (robot, goal) in ARMS {
        let goal: Vec<f64> = goal.split(',').map(|v| v.parse().unwrap()).collect();
        let prefix = format!("tellegen/{robot}/");
        let mine: Vec<serde_json::Value> = rec
            .messages
            .iter()
            .filter(|m| m.topic.starts_with(&prefix))
            .map(|m| serde_json::from_slice(&m.data).unwrap())
            .collect();
        let senders: std::collections::BTreeSet<&str> = mine
            .iter()
            .map(|m| m["header"]["robot"].as_str().unwrap_or("?"))
            .collect();
        assert_eq!(senders, [robot].into(), "who published under {prefix}");
        let last_q: Vec<f64> = rec
            .messages
            .iter()
            .rev()
            .find(|m| m.topic == format!("{prefix}state/joints"))
            .map(|m| serde_json::from_slice::<serde_json::Value>(&m.data).unwrap())
            .and_then(|v| serde_json::from_value(v["q"].clone()).ok())
            .unwrap_or_else(|| panic!("no joint state of {robot}"));
        let miss = last_q
            .iter()
            .zip(&goal)
            .map(|(q, g)| (q - g).abs())
            .fold(0.0, f64::max);
        println!(
            "{robot}: {} messages recorded, ends {miss:.4} rad from its own goal",
            mine.len()
        );
        assert!(mine.len() > 1000, "{robot}: {} messages", mine.len());
        assert!(miss < 0.02, "{robot} ended at {last_q:?}, goal {goal:?}");
    }
}
