//! The arm on a ROS 2 domain: `tellegen ros2` beside a running case-study set republishes it
//! as rmw_zenoh's nodes see a ROS 2 node. A Zenoh router stands for `rmw_zenohd` (no ROS install
//! is at hand), and a late-joining subscriber of another implementation (Zenoh's Python binding,
//! with `rosbags` decoding the CDR from its own message definitions) connects to it as an
//! rmw_zenoh node would: it finds the node's and the publishers' liveliness tokens, gets the
//! transient-local `/robot_description` it came too late for, and the joint states, transforms,
//! reactions and diagnostics as they stream. SKIPPED without the two Python packages, unless
//! `TELLEGEN_REQUIRE_PYTHON`.

use std::process::{Command, Stdio};
use std::time::Duration;

use tellegen_dynamics::Validation;
use tellegen_e2e::{Binary, RosSet, case_study_toml, free_port, python_has, signal, temp_dir};
use tellegen_ros2::interface::{self, Interface};
use tellegen_ros2::wire;
use tellegen_transport::ZenohConfig;

fn tellegen() -> Binary {
    Binary::new(env!("CARGO_BIN_EXE_tellegen"))
}

/// The late joiner: prints one JSON object with what it found.
const SUBSCRIBER: &str = r#"
import json, sys, time
import zenoh, zenoh.ext
from rosbags.typesys import Stores, get_typestore
router, keys = sys.argv[1], json.loads(sys.argv[2])
ts = get_typestore(Stores.ROS2_JAZZY)
conf = zenoh.Config()
conf.insert_json5("mode", '"peer"')
conf.insert_json5("connect/endpoints", json.dumps([router]))
conf.insert_json5("scouting/multicast/enabled", "false")
s = zenoh.open(conf)
latched = zenoh.ext.HistoryConfig(detect_late_publishers=True)
subs = {}
for topic, (key, typ, durable) in keys.items():
    if durable:
        subs[topic] = (zenoh.ext.declare_advanced_subscriber(s, key, history=latched), typ)
    else:
        subs[topic] = (s.declare_subscriber(key), typ)
# the graph as rmw_zenoh's graph cache follows it: a liveliness subscriber with history (the
# tokens already declared, then each new one and each one that goes)
graph, tokens = s.liveliness().declare_subscriber("@ros2_lv/0/**", history=True), set()
seen, attachments = {}, {}
deadline = time.time() + 30
while time.time() < deadline and (len(seen) < len(subs) or len(tokens) < 9):
    idle = True
    t = graph.try_recv()
    if t is not None:
        idle = False
        (tokens.add if t.kind == zenoh.SampleKind.PUT else tokens.discard)(str(t.key_expr))
    for topic, (sub, typ) in subs.items():
        x = sub.try_recv()
        if x is None or topic in seen:
            continue
        idle = False
        m = ts.deserialize_cdr(x.payload.to_bytes(), typ)
        attachments[topic] = x.attachment.to_bytes().hex()
        if typ == "sensor_msgs/msg/JointState":
            seen[topic] = {"name": list(m.name), "position": m.position.tolist(),
                           "velocity": m.velocity.tolist(), "effort": m.effort.tolist(),
                           "sec": m.header.stamp.sec}
        elif typ == "tf2_msgs/msg/TFMessage":
            seen[topic] = [(t.header.frame_id, t.child_frame_id) for t in m.transforms]
        elif typ == "std_msgs/msg/String":
            seen[topic] = m.data
        elif typ == "geometry_msgs/msg/WrenchStamped":
            seen[topic] = {"frame": m.header.frame_id, "fz": m.wrench.force.z}
        elif typ == "diagnostic_msgs/msg/DiagnosticArray":
            seen[topic] = [(st.level, st.name, st.message) for st in m.status]
    if idle:
        time.sleep(0.005)
print(json.dumps({"seen": seen, "tokens": sorted(tokens), "attachments": attachments}), flush=True)
try:
    s.close()
except zenoh.ZError:
    pass  # a close that times out on a loaded machine says nothing about the wire
"#;

#[test]
fn a_late_ros_node_sees_the_arm_through_a_router() {
    if !python_has("zenoh", "eclipse-zenoh") || !python_has("rosbags", "rosbags") {
        return;
    }
    // a slow motion, so that the arm moves while the subscriber watches
    let mut set = RosSet::start(&tellegen(), &temp_dir("ros2"), "e2e-ros2", "zenoh", 8.0);
    assert!(
        set.started.contains("/tellegen_e2e_ros2 on ROS domain 0"),
        "{}",
        set.started
    );

    let topics: [(&str, &Interface, bool); 7] = [
        ("/joint_states", &interface::JOINT_STATE, false),
        ("/tf", &interface::TF_MESSAGE, false),
        ("/tf_static", &interface::TF_MESSAGE, true),
        ("/robot_description", &interface::STRING, true),
        ("/diagnostics", &interface::DIAGNOSTIC_ARRAY, false),
        (
            "/tellegen/e2e_ros2/reactions/joint2",
            &interface::WRENCH_STAMPED,
            false,
        ),
        (
            "/tellegen/e2e_ros2/reactions/joint1",
            &interface::WRENCH_STAMPED,
            false,
        ),
    ];
    let keys: serde_json::Map<String, serde_json::Value> = topics
        .iter()
        .map(|(topic, i, durable)| {
            let key = wire::topic_key(0, topic, i, wire::Distro::Jazzy);
            (topic.to_string(), serde_json::json!([key, i.name, durable]))
        })
        .collect();
    let python = Command::new("python3")
        .args([
            "-c",
            SUBSCRIBER,
            &set.router_endpoint,
            &serde_json::Value::Object(keys).to_string(),
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let out = python.wait_with_output().unwrap();
    if !out.status.success() {
        set.ros2.fail(&format!(
            "the Python subscriber failed: {}",
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    let found: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let seen = &found["seen"];
    for (topic, ..) in &topics {
        if seen.get(*topic).is_none() {
            set.ros2.fail(&format!("nothing on {topic}: {found:#}"));
        }
    }
    // the model's URDF, as a late joiner gets it from the publisher's cache: the paper arm has
    // none, so it is generated, and it loads back as a 3-joint arm
    let urdf = seen["/robot_description"].as_str().unwrap();
    let model =
        tellegen_dynamics::load::urdf::from_str(urdf, "robot_description", Validation::default())
            .unwrap();
    assert_eq!(model.nv(), 3);
    // no link is fixed to the paper arm's base: an empty static transform, delivered all the same
    assert_eq!(seen["/tf_static"], serde_json::json!([]));
    let joints = &seen["/joint_states"];
    assert_eq!(
        joints["name"],
        serde_json::json!(["joint1", "joint2", "joint3"])
    );
    for field in ["position", "velocity", "effort"] {
        let v = joints[field].as_array().unwrap();
        assert_eq!(v.len(), 3, "{field}: {joints}");
        assert!(
            v.iter().all(|x| x.as_f64().is_some_and(f64::is_finite)),
            "{joints}"
        );
    }
    assert!(
        joints["sec"].as_i64().unwrap() > 1_700_000_000,
        "a wall-clock stamp: {joints}"
    );
    assert_eq!(
        seen["/tf"],
        serde_json::json!([
            ["base", "joint1_link"],
            ["base", "joint2_link"],
            ["base", "joint3_link"],
            ["base", "tool"]
        ])
    );
    assert_eq!(
        seen["/tellegen/e2e_ros2/reactions/joint2"]["frame"],
        "joint2_link"
    );
    let diagnostics = seen["/diagnostics"].to_string();
    for name in ["tellegen/e2e-ros2: servo 1", "tellegen/e2e-ros2: actuators"] {
        assert!(diagnostics.contains(name), "{diagnostics}");
    }
    // every sample carries rmw_zenoh's attachment: 8 + 8 + 1 + 16 bytes, the GID's length 16
    for (topic, a) in found["attachments"].as_object().unwrap() {
        let a = a.as_str().unwrap();
        assert_eq!(a.len(), 2 * wire::ATTACHMENT_LEN, "{topic}: {a}");
        assert_eq!(&a[32..34], "10", "{topic}: {a}");
    }
    // the node and its 8 publishers (5 topics, a reaction per joint), as `ros2 node list` and
    // `ros2 topic list` would read them
    let tokens: Vec<&str> = found["tokens"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_str().unwrap())
        .collect();
    assert_eq!(tokens.len(), 9, "{tokens:#?}");
    assert!(
        tokens
            .iter()
            .any(|t| t.ends_with("/NN/%/%/tellegen_e2e_ros2")),
        "{tokens:#?}"
    );
    assert!(
        tokens.iter().any(|t| t.contains(
            "/MP/%/%/tellegen_e2e_ros2/%robot_description/std_msgs::msg::dds_::String_/"
        ) && t.ends_with("/:1:,1:,:,:,,")),
        "{tokens:#?}"
    );

    let (status, log) = set.stop();
    assert!(status.success(), "{log}");
    assert!(log.contains("joint states received"), "{log}");
}

#[test]
fn a_set_with_a_ros2_section_runs_the_role_as_one_of_its_processes() {
    let tmp = temp_dir("ros2-section");
    let router_port = free_port();
    let router_ep = format!("tcp/127.0.0.1:{router_port}");
    let set = tmp.join("set.toml");
    let text = format!(
        "{}[ros2]\nconnect = [\"{router_ep}\"]\nrate_hz = 100.0\n",
        case_study_toml("e2e-ros2s", "auto")
    );
    std::fs::write(&set, text).unwrap();
    let set = set.to_str().unwrap();
    let mut router = tellegen().spawn(&["router", "--listen", &router_ep]);
    router.wait_for(Duration::from_secs(20), |l| {
        l.starts_with("router: listening")
    });
    // a ROS-side subscriber through the router, as a node would be
    let rt = tokio::runtime::Runtime::new().unwrap();
    let session = rt.block_on(async {
        let peer = ZenohConfig {
            connect: vec![router_ep.clone()],
            ..ZenohConfig::default()
        };
        zenoh::open(peer.to_zenoh().unwrap()).await.unwrap()
    });
    let key = wire::topic_key(
        0,
        "/joint_states",
        &interface::JOINT_STATE,
        wire::Distro::Jazzy,
    );
    let joints = rt.block_on(async { session.declare_subscriber(key).await.unwrap() });
    let mut up = tellegen().spawn(&["up", "--once", "--config", set]);
    let started = up.wait_for(Duration::from_secs(60), |l| l.starts_with("[up] ros2:"));
    assert!(
        started.contains(&format!("ROS domain 0 through {router_ep}")),
        "{started}"
    );
    up.wait_for(Duration::from_secs(20), |l| {
        l.starts_with("[ros2] ros2: node")
    });
    let sample = rt.block_on(async {
        tokio::time::timeout(Duration::from_secs(20), joints.recv_async()).await
    });
    if sample.is_err() {
        up.fail("no joint state on the ROS domain");
    }
    let (status, log) = up.finish(Duration::from_secs(60));
    assert!(status.success(), "{log}");
    // stopped with the set, first, in order: its report
    let report = log
        .lines()
        .find(|l| l.starts_with("[ros2] ros2: ") && l.contains("joint states received"))
        .unwrap_or_else(|| panic!("no report of the role:\n{log}"));
    let published: u64 = report
        .split(", ")
        .nth(1)
        .and_then(|p| p.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{report}"));
    // at most 100 a second (`rate_hz`), the case study running for a few seconds
    assert!(published > 50, "{report}");
    assert!(log.contains("up: ok     processes: none died"), "{log}");
    rt.block_on(async { session.close().await.unwrap() });
    signal(router.pid(), "-TERM");
    let _ = router.finish(Duration::from_secs(10));
}

#[test]
fn a_killed_launcher_takes_its_ros2_role_with_it() {
    let tmp = temp_dir("ros2-orphan");
    let router_ep = format!("tcp/127.0.0.1:{}", free_port());
    let set = tmp.join("set.toml");
    let text = format!(
        "{}[ros2]\nconnect = [\"{router_ep}\"]\n",
        case_study_toml("e2e-ros2k", "auto")
    );
    std::fs::write(&set, text).unwrap();
    let mut router = tellegen().spawn(&["router", "--listen", &router_ep]);
    router.wait_for(Duration::from_secs(20), |l| {
        l.starts_with("router: listening")
    });
    let mut up = tellegen().spawn(&["up", "--config", set.to_str().unwrap()]);
    up.wait_for(Duration::from_secs(60), |l| {
        l.starts_with("[ros2] ros2: node")
    });
    // every process of the set, by the pid the launcher logged
    let log = up.log_so_far();
    let pids: Vec<(String, u32)> = log
        .lines()
        .filter_map(|l| {
            let role = l.split("started role=\"").nth(1)?.split('"').next()?;
            let pid = l.split(" pid=").nth(1)?.trim().parse().ok()?;
            Some((role.to_owned(), pid))
        })
        .collect();
    assert!(pids.iter().any(|(r, _)| r == "ros2"), "{log}");
    assert_eq!(pids.len(), 4, "{pids:?}\n{log}");
    signal(up.pid(), "-KILL");
    let _ = up.finish(Duration::from_secs(10));
    let deadline = std::time::Instant::now() + Duration::from_secs(10);
    // a zombie has ended (nobody may reap it here)
    let alive = |pid: u32| {
        std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| {
            s.rsplit(')')
                .next()
                .is_some_and(|r| !r.trim_start().starts_with('Z'))
        })
    };
    while pids.iter().any(|&(_, p)| alive(p)) && std::time::Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(50));
    }
    let left: Vec<_> = pids.iter().filter(|&&(_, p)| alive(p)).collect();
    for (_, p) in &left {
        signal(*p, "-KILL");
    }
    assert!(left.is_empty(), "outlived the killed launcher: {left:?}");
    signal(router.pid(), "-TERM");
    let _ = router.finish(Duration::from_secs(10));
}

/// The ROS 2 node of another implementation (`tests/ros2-peer`, ZettaScale's hiroz), if built.
fn ros2_peer() -> Option<std::path::PathBuf> {
    let peer = tellegen_e2e::root().join("tests/ros2-peer/target/release/tellegen-ros2-peer");
    if peer.exists() {
        return Some(peer);
    }
    let why = "tests/ros2-peer is not built (cargo build --release --manifest-path \
               tests/ros2-peer/Cargo.toml)";
    assert!(
        std::env::var_os("TELLEGEN_REQUIRE_ROS2_PEER").is_none(),
        "TELLEGEN_REQUIRE_ROS2_PEER is set but {why}"
    );
    eprintln!("SKIPPED: {why}; the check that needs it did not run");
    None
}

#[test]
fn a_ros2_node_of_another_implementation_hears_the_arm() {
    let Some(peer) = ros2_peer() else { return };
    let mut set = RosSet::start(
        &tellegen(),
        &temp_dir("ros2-peer"),
        "e2e-ros2p",
        "auto",
        2.0,
    );
    let out = Command::new(&peer)
        .args([set.router_endpoint.as_str(), "5"])
        .output()
        .unwrap();
    if !out.status.success() {
        set.ros2.fail(&format!(
            "the hiroz node failed: {}",
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 5, "{lines:?}");
    for m in &lines {
        // its own message definitions and type hash matched ours, and its CDR decoder read ours
        assert_eq!(
            m["name"],
            serde_json::json!(["joint1", "joint2", "joint3"]),
            "{m}"
        );
        for field in ["position", "velocity", "effort"] {
            let v = m[field].as_array().unwrap();
            assert_eq!(v.len(), 3, "{m}");
            assert!(
                v.iter().all(|x| x.as_f64().is_some_and(f64::is_finite)),
                "{m}"
            );
        }
        assert!(m["sec"].as_i64().unwrap() > 1_700_000_000, "{m}");
    }
    let (status, log) = set.stop();
    assert!(status.success(), "{log}");
}

/// A ROS 2 commander of another implementation: a Zenoh peer of the secured domain, as an
/// rmw_zenoh node is, presenting the certificate of `identity` and listening on TLS only (a
/// peer listens on plain TCP by default, and the role's link to that listener would carry no
/// certificate: no subject of the access control, nothing allowed), which reads the arm's pose from /joint_states, sends
/// `trajectory` (joint names; per point the offsets from the measured pose and the time from
/// start) encoded by `rosbags` from its own definitions, on the key `rosbags`' hash names, then
/// watches /joint_states for `watch` seconds and prints the pose it started from, the last
/// point's target and the last pose measured.
const COMMANDER: &str = r#"
import json, sys, time
import numpy as np
import zenoh
from rosbags.typesys import Stores, get_typestore
router, pki, identity, robot, spec, watch = sys.argv[1:7]
spec, watch = json.loads(spec), float(watch)
ts = get_typestore(Stores.ROS2_JAZZY)
conf = zenoh.Config()
conf.insert_json5("mode", '"peer"')
conf.insert_json5("listen/endpoints", '["tls/127.0.0.1:0"]')
conf.insert_json5("connect/endpoints", json.dumps([router]))
conf.insert_json5("scouting/multicast/enabled", "false")
tls = "transport/link/tls/"
conf.insert_json5(tls + "root_ca_certificate", json.dumps(f"{pki}/ca.pem"))
for side in ("connect", "listen"):
    conf.insert_json5(tls + side + "_certificate", json.dumps(f"{pki}/{identity}.pem"))
    conf.insert_json5(tls + side + "_private_key", json.dumps(f"{pki}/{identity}.key"))
conf.insert_json5(tls + "enable_mtls", "true")
s = zenoh.open(conf)
def key(topic, typ):
    return f"0/{topic}/{typ.replace('/', '::').replace('::msg::', '::msg::dds_::')}_/{ts.hash_rihs01(typ)}"
states = s.declare_subscriber(key("joint_states", "sensor_msgs/msg/JointState"))
x, deadline = None, time.time() + 20
while x is None and time.time() < deadline:
    x = states.try_recv() or time.sleep(0.01)
if x is None:
    sys.exit(f"{identity}: no joint state on the domain in 20 s")
first = ts.deserialize_cdr(x.payload.to_bytes(), "sensor_msgs/msg/JointState")
q0 = dict(zip(first.name, first.position.tolist()))
T = ts.types
Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
Duration, Point = T["builtin_interfaces/msg/Duration"], T["trajectory_msgs/msg/JointTrajectoryPoint"]
empty = np.array([], dtype=np.float64)
points, target = [], None
for offsets, t in spec["points"]:
    target = [q0.get(n, 0.0) + d for n, d in zip(spec["names"], offsets)]
    points.append(Point(positions=np.array(target), velocities=empty, accelerations=empty,
                        effort=empty, time_from_start=Duration(sec=int(t), nanosec=int(t % 1 * 1e9))))
msg = T["trajectory_msgs/msg/JointTrajectory"](
    header=Header(stamp=Time(sec=0, nanosec=0), frame_id=""), joint_names=spec["names"], points=points)
topic = f"tellegen/{robot}/joint_trajectory"
# the role's subscription token first: then the put reaches it
deadline = time.time() + 10
while time.time() < deadline and not [r for r in s.liveliness().get(f"@ros2_lv/0/**/MS/**/%{topic.replace('/', '%')}/**") if r.ok]:
    time.sleep(0.1)
s.put(key(topic, "trajectory_msgs/msg/JointTrajectory"), bytes(ts.serialize_cdr(msg, "trajectory_msgs/msg/JointTrajectory")))
last = first
end = time.time() + watch
while time.time() < end:
    x = states.try_recv()
    if x is None:
        time.sleep(0.01)
        continue
    last = ts.deserialize_cdr(x.payload.to_bytes(), "sensor_msgs/msg/JointState")
print(json.dumps({"start": [q0.get(n, 0.0) for n in spec["names"]], "target": target,
                  "last": dict(zip(last.name, last.position.tolist()))}), flush=True)
try:
    s.close()
except zenoh.ZError:
    pass
"#;

/// hiroz's action client of `FollowJointTrajectory` (its own types and hashes from
/// control_msgs' definitions) sends its three goals as `operator` (`tests/ros2-peer`'s `action`
/// mode), and each ends as it should: two points reached within their goal tolerance with
/// feedback on the way, a goal naming a joint the arm lacks refused, a slow goal canceled with
/// the arm stopped where it was.
fn follow_joint_trajectory(peer: &std::path::Path, router: &str, pki: &str) {
    let r = secured_peer(peer, "action", router, pki);
    println!("hiroz's goals: {r}");
    let f = |v: &serde_json::Value| v.as_f64().unwrap();
    let goal = &r["goal"];
    // SUCCESSFUL, STATUS_SUCCEEDED
    assert_eq!(
        (goal["error_code"].as_i64(), goal["status"].as_i64()),
        (Some(0), Some(4)),
        "{r}"
    );
    // 3 s of motion at 10 Hz
    assert!(goal["feedbacks"].as_i64().unwrap() >= 15, "{r}");
    assert!(f(&goal["last_error"]).abs() < 0.05, "{r}");
    for (want, q) in goal["target"]
        .as_array()
        .unwrap()
        .iter()
        .zip(goal["last"].as_array().unwrap())
    {
        assert!(
            (f(want) - f(q)).abs() < 0.02,
            "the goal's last point {want}, the arm at {q}: {r}"
        );
    }
    assert_eq!(r["refused"], serde_json::json!(true), "{r}");
    let cancel = &r["cancel"];
    // ERROR_NONE with the goal in goals_canceling; its result SUCCESSFUL, STATUS_CANCELED
    assert_eq!(
        (cancel["return_code"].as_i64(), cancel["canceling"].as_i64()),
        (Some(0), Some(1)),
        "{r}"
    );
    assert_eq!(
        (cancel["error_code"].as_i64(), cancel["status"].as_i64()),
        (Some(0), Some(5)),
        "{r}"
    );
    let (far, after, later) = (
        f(&cancel["far"][0]),
        f(&cancel["after"][0]),
        f(&cancel["later"][0]),
    );
    assert!((far - after).abs() > 0.2, "the canceled goal ran on: {r}");
    // still, to two encoder counts (0.0057 rad each) of settling; running on at the goal's
    // speed it would move about 0.07 rad
    assert!(
        (later - after).abs() < 0.012,
        "the arm did not stop at the cancel: {r}"
    );
}

/// The hiroz node in `mode` (`command`, `action`) on the secured domain as `operator`, commanding
/// robot `e2e_ros2c`: what it printed, a line of JSON.
fn secured_peer(peer: &std::path::Path, mode: &str, router: &str, pki: &str) -> serde_json::Value {
    json_of(
        Command::new(peer).args([router, mode, pki, "operator", "e2e_ros2c"]),
        &format!("the hiroz node ({mode})"),
    )
}

/// What `cmd` (a client that prints one line of JSON) printed, run to its end with no input; it
/// must succeed, else its stderr, as `what`'s.
fn json_of(cmd: &mut Command, what: &str) -> serde_json::Value {
    let out = cmd.stdin(Stdio::null()).output().unwrap();
    assert!(
        out.status.success(),
        "{what}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// The domain's access control: every node of the domain (a certificate of its authority) may
/// join the graph and publish the arm's topics (the action's feedback and status among them);
/// only `operator` (and the role itself) may put a joint trajectory or call the
/// `FollowJointTrajectory` action's services.
const DOMAIN_ACL: &str = r#"{
  access_control: {
    enabled: true,
    default_permission: "deny",
    rules: [
      { id: "graph", permission: "allow", flows: ["egress", "ingress"],
        messages: ["declare_subscriber", "declare_queryable", "liveliness_token",
                   "liveliness_query", "declare_liveliness_subscriber"],
        key_exprs: ["**", "@ros2_lv/**"] },
      { id: "arm", permission: "allow", flows: ["egress", "ingress"],
        messages: ["put", "query", "reply"],
        key_exprs: ["*/joint_states/**", "*/tf/**", "*/tf_static/**", "*/robot_description/**",
                    "*/diagnostics/**", "*/tellegen/*/reactions/**",
                    "*/tellegen/*/follow_joint_trajectory/_action/feedback/**",
                    "*/tellegen/*/follow_joint_trajectory/_action/status/**"] },
      { id: "commands", permission: "allow", flows: ["egress", "ingress"], messages: ["put"],
        key_exprs: ["*/tellegen/*/joint_trajectory/**"] },
      { id: "goals", permission: "allow", flows: ["egress", "ingress"], messages: ["query", "reply"],
        key_exprs: ["*/tellegen/*/follow_joint_trajectory/_action/send_goal/**",
                    "*/tellegen/*/follow_joint_trajectory/_action/cancel_goal/**",
                    "*/tellegen/*/follow_joint_trajectory/_action/get_result/**"] },
    ],
    subjects: [
      { id: "nodes", cert_common_names: ["ros2", "router", "operator", "viewer"] },
      { id: "commanders", cert_common_names: ["ros2", "router", "operator"] },
    ],
    policies: [
      { rules: ["graph", "arm"], subjects: ["nodes"] },
      { rules: ["commands", "goals"], subjects: ["commanders"] },
    ],
  },
}
"#;

#[test]
fn a_ros2_commander_on_a_secured_domain_moves_the_arm_and_no_one_else_does() {
    if !python_has("zenoh", "eclipse-zenoh") || !python_has("rosbags", "rosbags") {
        return;
    }
    let tmp = temp_dir("ros2-commands");
    let pki = tmp.join("pki");
    let pki_str = pki.to_str().unwrap();
    tellegen().run_ok(&[
        "certs", "--out", pki_str, "ros2", "router", "operator", "viewer",
    ]);
    std::fs::write(tmp.join("domain-acl.json5"), DOMAIN_ACL).unwrap();
    let router_ep = format!("tls/127.0.0.1:{}", free_port());
    // the domain's router (standing for rmw_zenohd under rmw_zenoh's security configuration)
    let domain = tmp.join("domain.toml");
    std::fs::write(
        &domain,
        "robot = \"domain\"\n[zenoh]\naccess_control = \"domain-acl.json5\"\n[zenoh.tls]\ndir = \"pki\"\n",
    )
    .unwrap();
    let mut router = tellegen().spawn(&[
        "router",
        "--config",
        domain.to_str().unwrap(),
        "--listen",
        &router_ep,
    ]);
    router.wait_for(Duration::from_secs(20), |l| {
        l.starts_with("router: listening")
    });
    // a plain TCP domain takes no commands
    let open = tmp.join("open.toml");
    std::fs::write(
        &open,
        format!(
            "{}[ros2]\ncommands = true\n",
            case_study_toml("e2e-ros2o", "auto")
        ),
    )
    .unwrap();
    let refused = tellegen().run(&["up", "--once", "--config", open.to_str().unwrap()]);
    assert!(!refused.status.success());
    let why = String::from_utf8_lossy(&refused.stderr);
    assert!(
        why.contains("ros2.commands") && why.contains("secured domain"),
        "{why}"
    );

    let set = tmp.join("set.toml");
    let text = format!(
        "{}[ros2]\ncommands = true\nconnect = [\"{router_ep}\"]\nlisten = [\"tls/127.0.0.1:0\"]\n\
         access_control = \"domain-acl.json5\"\n[ros2.tls]\ndir = \"pki\"\n",
        case_study_toml("e2e-ros2c", "auto")
    );
    std::fs::write(&set, text).unwrap();
    let mut up = tellegen().spawn(&["up", "--config", set.to_str().unwrap()]);
    let node = up.wait_for(Duration::from_secs(60), |l| {
        l.starts_with("[ros2] ros2: node")
    });
    assert!(node.contains("taking joint trajectories"), "{node}");
    up.wait_for(Duration::from_secs(30), |l| l.contains("task 1: Completed"));

    let command = |identity: &str, spec: serde_json::Value, watch: f64| {
        json_of(
            Command::new("python3").args([
                "-c",
                COMMANDER,
                &router_ep,
                pki_str,
                identity,
                "e2e_ros2c",
                &spec.to_string(),
                &watch.to_string(),
            ]),
            &format!("the commander {identity}"),
        )
    };
    let names = ["joint1", "joint2", "joint3"];
    let offsets = |a: f64, c: f64| serde_json::json!([a, 0.0, c]);
    // the largest motion of a joint named first in the trajectory, from its start
    let moved = |r: &serde_json::Value| {
        let (a, b) = (r["last"]["joint1"].as_f64(), r["start"][0].as_f64());
        (a.unwrap() - b.unwrap()).abs()
    };
    // a node of the domain that may watch but not command: its trajectory never arrives
    let viewer = command(
        "viewer",
        serde_json::json!({"names": names, "points": [[offsets(0.3, -0.3), 1.5]]}),
        3.0,
    );
    assert!(moved(&viewer) < 0.01, "the viewer moved the arm: {viewer}");
    // the operator's trajectory that names a joint the arm does not have: refused
    let bad = command(
        "operator",
        serde_json::json!({"names": ["joint1", "joint2", "elbow"], "points": [[offsets(0.3, -0.3), 1.5]]}),
        2.0,
    );
    assert!(
        moved(&bad) < 0.01,
        "a refused trajectory moved the arm: {bad}"
    );
    // the operator's two points, in a different joint order than the model's
    let good = command(
        "operator",
        serde_json::json!({
            "names": ["joint3", "joint1", "joint2"],
            "points": [[[-0.1, 0.1, 0.0], 1.5], [[-0.2, 0.15, 0.0], 3.0]],
        }),
        6.0,
    );
    println!("the operator's trajectory: {good}");
    let target = good["target"].as_array().unwrap();
    for (k, name) in ["joint3", "joint1", "joint2"].iter().enumerate() {
        let (q, want) = (
            good["last"][name].as_f64().unwrap(),
            target[k].as_f64().unwrap(),
        );
        assert!(
            (q - want).abs() < 0.02,
            "{name}: at {q}, sent to {want}: {good}"
        );
    }
    // and a ROS 2 node of another implementation (hiroz, its own message types, hash and CDR)
    // sends one point, as `operator`
    let (mut trajectories, mut goals) = (2, false);
    if let Some(peer) = ros2_peer() {
        let hiroz = secured_peer(&peer, "command", &router_ep, pki_str);
        println!("hiroz's trajectory: {hiroz}");
        let (target, last) = (
            hiroz["target"].as_array().unwrap(),
            hiroz["last"].as_array().unwrap(),
        );
        for (want, q) in target.iter().zip(last) {
            let (want, q) = (want.as_f64().unwrap(), q.as_f64().unwrap());
            assert!(
                (q - want).abs() < 0.02,
                "hiroz sent the arm to {want}, it is at {q}: {hiroz}"
            );
        }
        trajectories += 1;
        follow_joint_trajectory(&peer, &router_ep, pki_str);
        goals = true;
    }
    signal(up.pid(), "-INT");
    let (_, log) = up.finish(Duration::from_secs(60));
    assert!(
        log.contains("joint trajectory refused: joint `elbow` is none of the model's joints"),
        "{log}"
    );
    let report = log
        .lines()
        .find(|l| l.starts_with("[ros2] ros2: ") && l.contains("; commands: "))
        .unwrap_or_else(|| panic!("no commands report:\n{log}"));
    // the operator's two points, hiroz's one, and the goal's two
    let points = trajectories + if goals { 2 } else { 0 };
    assert!(
        report.contains(&format!(
            "{trajectories} trajectories received, 1 refused; {points} points completed, 0 failed"
        )),
        "{report}"
    );
    if goals {
        assert!(
            report.contains("; 3 goals received, 1 refused, 1 succeeded, 1 canceled, 0 aborted"),
            "{report}"
        );
        assert!(
            log.contains("refused: joint `elbow` is none of the model's joints"),
            "{log}"
        );
    }
    signal(router.pid(), "-TERM");
    let _ = router.finish(Duration::from_secs(10));
}
