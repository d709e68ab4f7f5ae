//! A node on the ROS domain as another Zenoh implementation sees it: the Python binding
//! (`eclipse-zenoh`, Zenoh's own, over its Rust core but not this crate's code) finds the node's
//! and the publisher's liveliness tokens, receives the samples on rmw_zenoh's key with their
//! attachments, and `rosbags` decodes them.

use std::io::Read;
use std::process::{Command, Stdio};
use std::time::Duration;

use tellegen_ros2::domain::Domain;
use tellegen_ros2::interface::JOINT_STATE;
use tellegen_ros2::msg::{Header, JointState, Time};
use tellegen_ros2::wire::{self, Distro, Entity, Qos};
use tellegen_transport::{ZenohConfig, free_tcp_endpoint};

const SUBSCRIBER: &str = r#"
import json, sys, time
import zenoh
from rosbags.typesys import Stores, get_typestore
endpoint, key = sys.argv[1], sys.argv[2]
conf = zenoh.Config()
conf.insert_json5("mode", '"peer"')
conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
conf.insert_json5("scouting/multicast/enabled", "false")
session = zenoh.open(conf)
ts = get_typestore(Stores.ROS2_JAZZY)
samples = []
sub = session.declare_subscriber(key)
tokens = []
deadline = time.time() + 10
while time.time() < deadline and len(tokens) < 2:
    tokens = sorted(str(r.ok.key_expr) for r in session.liveliness().get("@ros2_lv/0/**") if r.ok)
    time.sleep(0.05)
while time.time() < deadline and len(samples) < 5:
    s = sub.try_recv()
    if s is None:
        time.sleep(0.005)
        continue
    m = ts.deserialize_cdr(s.payload.to_bytes(), "sensor_msgs/msg/JointState")
    samples.append({
        "key": str(s.key_expr),
        "attachment": s.attachment.to_bytes().hex() if s.attachment is not None else None,
        "name": list(m.name),
        "position": m.position.tolist(),
        "sec": m.header.stamp.sec,
    })
print(json.dumps({"tokens": tokens, "samples": samples}))
session.close()
"#;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn another_zenoh_sees_the_node_its_publisher_and_the_samples_as_rmw_zenoh_writes_them() {
    if !tellegen_e2e::python_has("zenoh", "eclipse-zenoh")
        || !tellegen_e2e::python_has("rosbags", "rosbags")
    {
        return;
    }
    let endpoint = free_tcp_endpoint().unwrap();
    let config = ZenohConfig::peer(&endpoint, &[]).to_zenoh().unwrap();
    let mut domain = Domain::open(config, 0, Distro::Jazzy, "/", "tellegen_arm1")
        .await
        .unwrap();
    let mut joints = domain
        .publisher::<JointState>("/joint_states", Qos::SENSOR_DATA)
        .await
        .unwrap();
    let key = wire::topic_key(0, "/joint_states", &JOINT_STATE, Distro::Jazzy);
    let mut child = Command::new("python3")
        .args(["-c", SUBSCRIBER, &endpoint, &key])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut state = JointState {
        header: Header {
            stamp: Time::from_unix_ns(1_766_000_000_000_000_000),
            frame_id: String::new(),
        },
        name: vec!["joint1".into(), "joint2".into(), "joint3".into()],
        position: vec![0.0; 3],
        velocity: vec![0.0; 3],
        effort: vec![0.0; 3],
    };
    // publish until the subscriber has what it waits for (it exits), at most 15 s
    for k in 0..1500i32 {
        state.position[0] = f64::from(k) * 1e-3;
        joints
            .put(&state, 1_766_000_000_000_000_000 + i64::from(k))
            .await
            .unwrap();
        if child.try_wait().unwrap().is_some() {
            break;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let out = child.wait_with_output().unwrap();
    let mut stderr = String::new();
    out.stderr.as_slice().read_to_string(&mut stderr).unwrap();
    assert!(
        out.status.success(),
        "the Python subscriber failed: {stderr}"
    );
    let seen: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    println!("{seen:#}");
    let node = domain.node().clone();
    let tokens: Vec<&str> = seen["tokens"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_str().unwrap())
        .collect();
    let publisher = node.entity_token(
        1,
        Entity::Publisher,
        "/joint_states",
        &JOINT_STATE,
        Qos::SENSOR_DATA,
    );
    assert_eq!(tokens, [node.token().as_str(), publisher.as_str()]);
    assert!(
        node.token()
            .starts_with(&format!("@ros2_lv/0/{}/0/0/NN/%/%/tellegen_arm1", node.zid)),
        "{}",
        node.token()
    );
    let samples = seen["samples"].as_array().unwrap();
    assert_eq!(samples.len(), 5, "{seen}");
    let gid: String = joints.gid().iter().map(|b| format!("{b:02x}")).collect();
    let mut last = 0;
    for s in samples {
        assert_eq!(s["key"], key.as_str());
        assert_eq!(s["name"], serde_json::json!(["joint1", "joint2", "joint3"]));
        assert_eq!(s["sec"], 1_766_000_000);
        // sequence (i64 LE), source timestamp (i64 LE), GID length 16, GID
        let a = hex(s["attachment"].as_str().unwrap());
        assert_eq!(a.len(), wire::ATTACHMENT_LEN);
        let sequence = i64::from_le_bytes(a[..8].try_into().unwrap());
        let stamp = i64::from_le_bytes(a[8..16].try_into().unwrap());
        assert!(sequence > last, "{sequence} after {last}");
        last = sequence;
        assert_eq!(stamp - 1_766_000_000_000_000_000, sequence - 1);
        let position = s["position"][0].as_f64().unwrap();
        assert!((position - (sequence - 1) as f64 * 1e-3).abs() < 1e-12);
        assert_eq!(a[16], 16);
        let theirs: String = a[17..].iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(theirs, gid);
    }
    domain.close().await.unwrap();
}

fn hex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}
