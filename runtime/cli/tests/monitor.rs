//! Monitoring a running set: `tellegen top --once` shows its processes and joints while the
//! arm moves; `tellegen mirror` republishes the topics as JSON at its rate limit; `tellegen
//! record` joins the case-study set read-only and writes an MCAP file, which an independent
//! reader (the Python `mcap` package; SKIPPED without it, unless `TELLEGEN_REQUIRE_PYTHON`) reads; `tellegen plot` draws it; a recorder killed with
//! SIGKILL mid-motion leaves a file that reads up to its last flushed chunk, with the damage
//! located.

use std::time::Duration;

use tellegen_dashboards::recording::read;
use tellegen_e2e::{Binary, case_study_toml, free_port, python_json, signal, temp_dir};

fn tellegen() -> Binary {
    Binary::new(env!("CARGO_BIN_EXE_tellegen"))
}

#[test]
fn a_recording_of_the_case_study_reads_everywhere_and_survives_sigkill() {
    let tmp = temp_dir("record");
    // the case-study path in 6 s instead of 2: three recorders and the mirror join before the
    // terminal monitor takes its frame, and on a loaded 2-core CI machine that took longer than
    // the 2 s motion once (the frame showed the servos off and the task completed)
    let text = case_study_toml("e2e-record", "zenoh").replace("time_s = 2.0", "time_s = 6.0");
    assert!(text.contains("time_s = 6.0"), "{text}");
    let set = tmp.join("set.toml");
    std::fs::write(&set, text).unwrap();
    let set = set.to_str().unwrap();
    let mut up = tellegen().spawn(&["up", "--once", "--config", set]);
    let line = up.wait_for(Duration::from_secs(30), |l| {
        l.contains("joining the set: --connect")
    });
    let endpoint = line.rsplit(' ').next().unwrap().to_owned();
    let file = tmp.join("run.mcap");
    let killed = tmp.join("killed.mcap");
    // a recorder connected to `ep`, writing `out`, with `more` arguments, once it records
    let record = |ep: &str, out: &std::path::Path, more: &[&str]| {
        let mut args = vec!["record", "--config", set, "--connect", ep, "-o"];
        args.push(out.to_str().unwrap());
        args.extend_from_slice(more);
        let mut r = tellegen().spawn(&args);
        r.wait_for(Duration::from_secs(20), |l| l.starts_with("recording "));
        r
    };
    let mut whole = record(&endpoint, &file, &["--flush-ms", "200"]);
    // the same run as a ROS 2 bag
    let bag = tmp.join("ros2.mcap");
    let mut ros2 = record(&endpoint, &bag, &["--profile", "ros2"]);
    let mut victim = record(&endpoint, &killed, &["--flush-ms", "100"]);
    // the JSON mirror at 20 Hz per key, and a recorder of what it publishes
    let mut mirror = tellegen().spawn(&[
        "mirror",
        "--config",
        set,
        "--connect",
        &endpoint,
        "--rate",
        "20",
    ]);
    mirror.wait_for(Duration::from_secs(20), |l| l.starts_with("mirroring "));
    let mirrored = tmp.join("mirror.mcap");
    let mut json_rec = record(&endpoint, &mirrored, &["tellegen-json/**"]);
    let mirror_start = std::time::Instant::now();
    up.wait_for(Duration::from_secs(30), |l| {
        l.contains("all 3 processes live")
    });
    // the terminal monitor, one frame as text, while the arm moves
    let top = || {
        let out = tellegen().run_ok(&[
            "top",
            "--config",
            set,
            "--connect",
            &endpoint,
            "--once",
            "1.0",
            "--height",
            "14",
        ]);
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    let mut frame = top();
    assert!(frame.contains("e2e-record  live"), "{frame}");
    for process in ["bridge-0", "planner-0", "torque-0"] {
        assert!(frame.contains(process), "{process} in {frame}");
    }
    assert!(frame.contains("T cmd"), "{frame}");
    // a servo's status comes every 50 bridge cycles, round robin: one published during a brake
    // on a late command (the flicker of issue 18) shows it off; the next frame, a second later,
    // shows it on again
    for _ in 0..2 {
        if frame.contains("id 3 on") {
            break;
        }
        println!("servo 3 shown off (a brake on a late command): another frame");
        frame = top();
    }
    assert!(frame.contains("id 3 on"), "{frame}");
    std::thread::sleep(Duration::from_millis(500));
    signal(victim.pid(), "-KILL");
    let (status, log) = up.finish(Duration::from_secs(60));
    assert!(
        status.success() && log.contains("task 1: Completed"),
        "{log}"
    );
    signal(whole.pid(), "-INT");
    signal(ros2.pid(), "-INT");
    signal(json_rec.pid(), "-INT");
    let mirror_secs = mirror_start.elapsed().as_secs_f64();
    signal(mirror.pid(), "-INT");
    let (status, mirror_log) = mirror.finish(Duration::from_secs(20));
    assert!(status.success(), "{mirror_log}");
    json_rec.finish(Duration::from_secs(20));
    let json = read(&mirrored).unwrap();
    let states: Vec<serde_json::Value> = json
        .messages
        .iter()
        .filter(|m| m.topic == "tellegen-json/e2e-record/state/joints")
        .map(|m| serde_json::from_slice(&m.data).unwrap())
        .collect();
    let topics: std::collections::BTreeSet<&str> =
        json.messages.iter().map(|m| m.topic.as_str()).collect();
    assert!(
        states.len() >= 10,
        "{} mirrored states ({} messages on {topics:?}, damage {:?}): {mirror_log}",
        states.len(),
        json.messages.len(),
        json.damage
    );
    assert!(
        (states.len() as f64) <= 20.0 * mirror_secs + 5.0,
        "{} mirrored states in {mirror_secs:.1} s at 20 Hz",
        states.len()
    );
    assert_eq!(states[0]["q"].as_array().unwrap().len(), 3);
    assert!(json.messages.iter().all(|m| !m.topic.contains("/cmd/")));
    let (status, rec_log) = whole.finish(Duration::from_secs(20));
    assert!(status.success(), "{rec_log}");
    victim.finish(Duration::from_secs(5));

    // our reader: complete, every kind of monitoring message, and torque commands
    let rec = read(&file).unwrap();
    assert_eq!(rec.damage, None);
    let count = |schema: &str| rec.messages.iter().filter(|m| m.schema == schema).count();
    for (schema, at_least) in [
        ("tellegen.JointState", 500),
        ("tellegen.Setpoint", 500),
        ("tellegen.TorqueCommand", 500),
        ("tellegen.JointReactions", 100),
        ("tellegen.Heartbeat", 3),
        ("tellegen.ServoStatus", 3),
        ("tellegen.ActuatorState", 10),
        ("tellegen.TaskStatus", 1),
    ] {
        assert!(
            count(schema) >= at_least,
            "{schema}: {} in {rec_log}",
            count(schema)
        );
    }
    assert!(rec.messages.iter().all(|m| m.payload().is_some()));

    // an independent reader
    if tellegen_e2e::python_has("mcap", "mcap") {
        let py = python_json("dashboards/tests/read_mcap.py", &[file.as_os_str()]);
        assert_eq!(
            py["counts"]["tellegen.JointState"],
            count("tellegen.JointState")
        );
        assert_eq!(py["summary_messages"], rec.messages.len());
        assert_eq!(
            py["encodings"]["tellegen.TorqueCommand"],
            serde_json::json!(["jsonschema", "json"])
        );
        assert_eq!(
            py["first"]["tellegen.JointState"]["q"]
                .as_array()
                .unwrap()
                .len(),
            3
        );
    }
    let (status, bag_log) = ros2.finish(Duration::from_secs(20));
    assert!(status.success(), "{bag_log}");
    ros2_bag_reads_as_ros2_tools_read_it(&bag, &rec);

    // the killed recorder's file: what it flushed, and where it stops
    let cut = read(&killed).unwrap();
    let damage = cut
        .damage
        .clone()
        .expect("a killed recorder leaves no footer");
    assert!(damage.offset <= damage.len, "{damage}");
    let states = cut
        .messages
        .iter()
        .filter(|m| m.schema == "tellegen.JointState")
        .count();
    assert!(states > 100, "{states} joint states before {damage}");

    // plots
    let plots = tmp.join("plots");
    let out = tellegen().run_ok(&[
        "plot",
        file.to_str().unwrap(),
        "--out",
        plots.to_str().unwrap(),
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    for stem in [
        "e2e-record-motion",
        "e2e-record-torques",
        "e2e-record-reactions",
    ] {
        for ext in ["png", "svg"] {
            let f = plots.join(format!("{stem}.{ext}"));
            assert!(
                std::fs::metadata(&f).is_ok_and(|m| m.len() > 1000),
                "{}: {text}",
                f.display()
            );
        }
    }
    // a damaged file plots what it has and says where it stops
    let out = tellegen().run_ok(&[
        "plot",
        killed.to_str().unwrap(),
        "--out",
        plots.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("damaged:") && err.contains("at byte"), "{err}");

    // replay at 4x into a network of its own, to a recorder: every monitoring message arrives,
    // no command, and not sooner than the scaled time
    let replay_ep = format!("tcp/127.0.0.1:{}", free_port());
    let mut replay = tellegen().spawn(&[
        "replay",
        file.to_str().unwrap(),
        "--config",
        set,
        "--listen",
        &replay_ep,
        "--speed",
        "4",
        "--wait",
        "20",
    ]);
    let replayed = tmp.join("replayed.mcap");
    let mut recorder = record(&replay_ep, &replayed, &[]);
    let (status, replay_log) = replay.finish(Duration::from_secs(60));
    assert!(status.success(), "{replay_log}");
    let commands = count("tellegen.TorqueCommand");
    assert!(
        replay_log.contains(&format!(
            "published {} messages, left out {commands} command messages, 0 did not encode",
            rec.messages.len() - commands
        )),
        "{replay_log}"
    );
    assert!(
        !replay_log.contains("no subscriber matched"),
        "{replay_log}"
    );
    std::thread::sleep(Duration::from_millis(500));
    signal(recorder.pid(), "-INT");
    let (status, log) = recorder.finish(Duration::from_secs(20));
    assert!(status.success(), "{log}");
    let again = read(&replayed).unwrap();
    let again_count = |schema: &str| again.messages.iter().filter(|m| m.schema == schema).count();
    for schema in [
        "tellegen.JointState",
        "tellegen.Setpoint",
        "tellegen.JointReactions",
        "tellegen.ServoStatus",
    ] {
        assert_eq!(again_count(schema), count(schema), "{schema}: {log}");
    }
    assert_eq!(again_count("tellegen.TorqueCommand"), 0);
    let span = |r: &tellegen_dashboards::recording::Recording| {
        let t =
            |m: Option<&tellegen_dashboards::recording::Recorded>| m.map_or(0, |m| m.log_time_ns);
        (t(r.messages.last()) - t(r.messages.first())) as f64 * 1e-9
    };
    assert!(
        span(&again) >= span(&rec) / 4.0 * 0.95,
        "replayed in {:.2} s, recorded over {:.2} s",
        span(&again),
        span(&rec)
    );
    std::fs::remove_dir_all(&tmp).unwrap();
}

/// The ROS 2 recording of the same run, read by Foxglove's ROS 2 decoder for MCAP from the
/// schemas in the file: every topic with its type and QoS, and the joint states those of the
/// JSON recording `rec`, value for value.
fn ros2_bag_reads_as_ros2_tools_read_it(
    bag: &std::path::Path,
    rec: &tellegen_dashboards::recording::Recording,
) {
    if !tellegen_e2e::python_has("mcap_ros2", "mcap-ros2-support") {
        return;
    }
    let py = python_json("dashboards/tests/read_ros2_bag.py", &[bag.as_os_str()]);
    assert_eq!(py["profile"], "ros2");
    assert_eq!(py["metadata"]["rosbag2"]["ros_distro"], "jazzy");
    let count = |topic: &str| py["counts"][topic].as_u64().unwrap_or(0);
    let joint_states = count("/joint_states");
    assert!(joint_states > 500, "{}", py["counts"]);
    assert_eq!(count("/tf"), joint_states, "{}", py["counts"]);
    assert_eq!(count("/robot_description"), 1);
    assert_eq!(count("/tf_static"), 1);
    assert!(count("/diagnostics") >= 2, "{}", py["counts"]);
    for joint in ["joint1", "joint2", "joint3"] {
        let topic = format!("/tellegen/e2e_record/reactions/{joint}");
        assert!(count(&topic) > 100, "{topic}: {}", py["counts"]);
        assert_eq!(py["reactions"][&topic], format!("{joint}_link"));
    }
    for (topic, ty) in [
        ("/joint_states", "sensor_msgs/msg/JointState"),
        ("/tf", "tf2_msgs/msg/TFMessage"),
        ("/tf_static", "tf2_msgs/msg/TFMessage"),
        ("/robot_description", "std_msgs/msg/String"),
        ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray"),
    ] {
        assert_eq!(
            py["types"][topic],
            serde_json::json!([ty, "ros2msg", "cdr"])
        );
    }
    let durability = |topic: &str| {
        let offer = py["qos"][topic].as_str().unwrap_or_default();
        offer
            .lines()
            .find_map(|l| l.trim().strip_prefix("durability: "))
            .map(str::to_owned)
    };
    assert_eq!(
        durability("/robot_description").as_deref(),
        Some("transient_local")
    );
    assert_eq!(durability("/tf_static").as_deref(), Some("transient_local"));
    assert_eq!(durability("/joint_states").as_deref(), Some("volatile"));
    assert!(
        py["description"]
            .as_str()
            .is_some_and(|d| d.contains("<robot") && d.contains("joint3")),
        "{}",
        py["description"]
    );
    let links: Vec<&str> = py["tf"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t[1].as_str().unwrap())
        .collect();
    assert_eq!(links, ["joint1_link", "joint2_link", "joint3_link", "tool"]);
    // efforts once the torque commands flow
    assert!(py["joint_states_with_effort"].as_u64().unwrap() > joint_states / 2);
    // the servos and the processes in the diagnostics
    let names = py["diagnostics"]
        .as_array()
        .unwrap()
        .last()
        .unwrap()
        .to_string();
    assert!(
        names.contains("servo 3") && names.contains("bridge"),
        "{names}"
    );
    // value for value the joint states the JSON recording holds (both recorders ran from before
    // the motion to after it; a handful may fall on either side of a recorder's start or stop)
    let measured: std::collections::HashSet<Vec<u64>> = rec
        .messages
        .iter()
        .filter(|m| m.schema == "tellegen.JointState")
        .filter_map(|m| m.json())
        .map(|j| bits(&j["q"]))
        .collect();
    let positions = py["positions"].as_array().unwrap();
    let unmatched = positions
        .iter()
        .filter(|p| !measured.contains(&bits(p)))
        .count();
    assert!(
        unmatched <= 20,
        "{unmatched} of {} ROS joint states are not in the JSON recording",
        positions.len()
    );
}

/// A JSON array of numbers as their bits: equal exactly when the numbers are.
fn bits(numbers: &serde_json::Value) -> Vec<u64> {
    numbers
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap().to_bits())
        .collect()
}
