//! The arm live in Foxglove: `tellegen foxglove` beside a running case-study set serves it over
//! the Foxglove WebSocket protocol, and a client that is not ours (`websockets`, `protobuf` and
//! Foxglove's `mcap-ros2-support` in Python: dashboards/tests/foxglove_client.py) connects late,
//! is advertised every channel with its schema, subscribes, and decodes each message from the
//! advertised schemas alone: the transforms as `foxglove.FrameTransforms` (the same poses the
//! forward kinematics give for the joint states sent with them), the URDF the 3D panel loads,
//! joint states with their torques, reactions and diagnostics. A second client gets the URDF
//! again. SKIPPED without the Python packages, unless `TELLEGEN_REQUIRE_PYTHON`.

use std::time::Duration;

use tellegen_dynamics::{Data, Validation, forward_kinematics};
use tellegen_e2e::{Binary, case_study_toml, python_has, python_json, signal, temp_dir};
use tellegen_ros2::frames::Links;
use tellegen_ros2::msg::{TfMessage, Time};

fn tellegen() -> Binary {
    Binary::new(env!("CARGO_BIN_EXE_tellegen"))
}

/// One run of the Python client against `url`: its summary.
fn client(url: &str) -> serde_json::Value {
    python_json("dashboards/tests/foxglove_client.py", &[url.as_ref()])
}

#[test]
fn a_foxglove_client_decodes_the_arm_from_the_advertised_schemas() {
    if !["websockets", "google.protobuf", "mcap_ros2"]
        .iter()
        .zip(["websockets", "protobuf", "mcap-ros2-support"])
        .all(|(module, package)| python_has(module, package))
    {
        return;
    }
    let tmp = temp_dir("foxglove");
    let set = tmp.join("set.toml");
    let text = case_study_toml("e2e-foxglove", "auto").replace("time_s = 2.0", "time_s = 4.0");
    std::fs::write(&set, text).unwrap();
    let set = set.to_str().unwrap();
    let mut up = tellegen().spawn(&["up", "--config", set]);
    let line = up.wait_for(Duration::from_secs(30), |l| {
        l.contains("joining the set: --connect")
    });
    let endpoint = line.rsplit(' ').next().unwrap().to_owned();
    up.wait_for(Duration::from_secs(30), |l| {
        l.contains("all 3 processes live")
    });
    let mut server = tellegen().spawn(&[
        "foxglove",
        "--config",
        set,
        "--connect",
        &endpoint,
        "--listen",
        "127.0.0.1:0",
    ]);
    let line = server.wait_for(Duration::from_secs(20), |l| l.starts_with("foxglove: "));
    assert!(
        line.contains("every user of this host can read it"),
        "{line}"
    );
    let url = line
        .split_whitespace()
        .find(|w| w.starts_with("ws://127.0.0.1:"))
        .unwrap_or_else(|| panic!("no address in {line}"))
        .to_owned();
    let first = client(&url);
    let second = client(&url);
    signal(server.pid(), "-INT");
    let (status, log) = server.finish(Duration::from_secs(20));
    assert!(status.success(), "{log}");
    signal(up.pid(), "-INT");
    let _ = up.finish(Duration::from_secs(60));

    assert_eq!(first["subprotocol"], "foxglove.sdk.v1");
    assert_eq!(first["server"]["name"], "tellegen e2e-foxglove");
    // read-only: the server takes no messages from clients
    let capabilities = first["server"]["capabilities"].to_string();
    assert!(!capabilities.contains("clientPublish"), "{capabilities}");
    let mut topics = vec![
        ("/tf", "protobuf", "foxglove.FrameTransforms", "protobuf"),
        (
            "/tf_static",
            "protobuf",
            "foxglove.FrameTransforms",
            "protobuf",
        ),
        (
            "/robot_description",
            "cdr",
            "std_msgs/msg/String",
            "ros2msg",
        ),
        (
            "/joint_states",
            "cdr",
            "sensor_msgs/msg/JointState",
            "ros2msg",
        ),
        (
            "/diagnostics",
            "cdr",
            "diagnostic_msgs/msg/DiagnosticArray",
            "ros2msg",
        ),
    ];
    let reactions: Vec<String> = (1..=3)
        .map(|j| format!("/tellegen/e2e_foxglove/reactions/joint{j}"))
        .collect();
    for topic in &reactions {
        topics.push((topic, "cdr", "geometry_msgs/msg/WrenchStamped", "ros2msg"));
    }
    for (topic, encoding, schema, schema_encoding) in &topics {
        assert_eq!(
            first["channels"][topic],
            serde_json::json!([encoding, schema, schema_encoding]),
            "{topic}: {}",
            first["channels"]
        );
        assert!(
            first["counts"][topic].as_u64().unwrap_or(0) >= 1,
            "{topic}: {}",
            first["counts"]
        );
    }
    assert_eq!(first["channels"].as_object().unwrap().len(), topics.len());
    // the latched two to each client as it subscribes, once
    for c in [&first, &second] {
        assert_eq!(c["counts"]["/robot_description"], 1, "{}", c["counts"]);
        assert_eq!(c["counts"]["/tf_static"], 1, "{}", c["counts"]);
        let urdf = c["first"]["/robot_description"].as_str().unwrap();
        assert!(urdf.contains("<robot name=\"paper-arm\">"), "{urdf}");
    }
    let joints = &first["first"]["/joint_states"];
    assert_eq!(
        joints["name"],
        serde_json::json!(["joint1", "joint2", "joint3"])
    );
    // the commanded torques, within the drive's 1.18 N m
    let effort = joints["effort"].as_array().unwrap();
    assert_eq!(effort.len(), 3, "{joints}");
    assert!(
        effort.iter().all(|t| t.as_f64().unwrap().abs() <= 1.18),
        "{joints}"
    );
    for topic in &reactions {
        let joint = topic.rsplit('/').next().unwrap();
        assert_eq!(first["first"][topic]["frame"], format!("{joint}_link"));
    }
    let diagnostics = first["first"]["/diagnostics"].to_string();
    assert!(
        diagnostics.contains("tellegen/e2e-foxglove"),
        "{diagnostics}"
    );

    // each transform sent with a joint state is the forward kinematics of its q
    let model = tellegen_dynamics::load::builtin("paper-arm", Validation::default()).unwrap();
    let links = Links::of(&model);
    let mut data = Data::new(&model);
    let pairs = first["pairs"].as_array().unwrap();
    assert!(
        pairs.len() >= 3,
        "{} joint states paired with /tf",
        pairs.len()
    );
    for pair in pairs {
        let q: Vec<f64> = serde_json::from_value(pair[0].clone()).unwrap();
        forward_kinematics(&model, &mut data, &q).unwrap();
        let mut expected = TfMessage::default();
        links.moving_into(&model, &data, Time::default(), &mut expected);
        let got = pair[1].as_array().unwrap();
        assert_eq!(got.len(), expected.transforms.len());
        for (g, e) in got.iter().zip(&expected.transforms) {
            assert_eq!(g[0], e.header.frame_id.as_str());
            assert_eq!(g[1], e.child_frame_id.as_str());
            let t = &e.transform;
            let want = [
                t.translation.x,
                t.translation.y,
                t.translation.z,
                t.rotation.x,
                t.rotation.y,
                t.rotation.z,
                t.rotation.w,
            ];
            let have: Vec<f64> = g[2]
                .as_array()
                .unwrap()
                .iter()
                .chain(g[3].as_array().unwrap())
                .map(|x| x.as_f64().unwrap())
                .collect();
            for (h, w) in have.iter().zip(want) {
                assert!((h - w).abs() < 1e-12, "{g} against {want:?} at q = {q:?}");
            }
        }
    }
    let report = log
        .lines()
        .find(|l| l.starts_with("foxglove: ") && l.contains("joint states received"))
        .unwrap_or_else(|| panic!("no report:\n{log}"));
    assert!(
        report.contains(" 0 set messages that did not decode"),
        "{report}"
    );
}
