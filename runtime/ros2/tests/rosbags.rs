//! The ROS 2 wire against an implementation that is not ours: the Python `rosbags` package
//! (pure Python; its type store carries the Jazzy message definitions) computes every type's
//! RIHS01 hash from its own definitions and decodes every payload we encode.

use std::io::Write;
use std::process::{Command, Stdio};

use tellegen_ros2::cdr;
use tellegen_ros2::interface::ALL;
use tellegen_ros2::msg::*;

/// Runs `script` with `input` on its standard input; its standard output.
fn python(script: &str, input: &str) -> String {
    let mut child = Command::new("python3")
        .args(["-c", script])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python3 starts");
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "python3 failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn rosbags() -> bool {
    tellegen_e2e::python_has("rosbags", "rosbags")
}

#[test]
fn every_type_hash_is_the_one_rosbags_computes_from_the_jazzy_definitions() {
    if !rosbags() {
        return;
    }
    let names: Vec<&str> = ALL.iter().map(|i| i.name).collect();
    let theirs = python(
        "import sys
from rosbags.typesys import Stores, get_typestore
ts = get_typestore(Stores.ROS2_JAZZY)
for name in sys.stdin.read().split():
    print(name, ts.hash_rihs01(name))
",
        &names.join("\n"),
    );
    let mut checked = 0;
    for (line, interface) in theirs.lines().zip(ALL) {
        assert_eq!(
            line,
            format!("{} {}", interface.name, interface.rihs01()),
            "rosbags and this crate disagree"
        );
        checked += 1;
    }
    assert_eq!(checked, ALL.len());
}

/// Encodes `message`, has rosbags decode it as `name` and print `fields` (a Python expression
/// of `m`), and returns what it printed.
fn decoded_by_rosbags<M: RosMessage>(message: &M, fields: &str) -> String {
    let mut payload = Vec::new();
    cdr::encode(message, &mut payload).unwrap();
    let hex: String = payload.iter().map(|b| format!("{b:02x}")).collect();
    python(
        &format!(
            "import sys\n\
             from rosbags.typesys import Stores, get_typestore\n\
             ts = get_typestore(Stores.ROS2_JAZZY)\n\
             m = ts.deserialize_cdr(bytes.fromhex(sys.stdin.read()), '{}')\n\
             print(repr({fields}))\n",
            M::INTERFACE.name
        ),
        &hex,
    )
    .trim()
    .to_owned()
}

fn header(frame: &str) -> Header {
    Header {
        stamp: Time::from_unix_ns(1_766_000_000_123_456_789),
        frame_id: frame.to_owned(),
    }
}

#[test]
fn every_payload_decodes_in_rosbags_to_what_was_encoded() {
    if !rosbags() {
        return;
    }
    // odd lengths everywhere, so that every alignment rule is exercised
    let joints = JointState {
        header: header(""),
        name: vec!["joint1".into(), "j2".into(), "the_third".into()],
        position: vec![0.5, -1.25, 2.0],
        velocity: vec![0.125, 0.0, -3.5],
        effort: vec![1.0, 0.25, -0.75],
    };
    assert_eq!(
        decoded_by_rosbags(
            &joints,
            "(m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id, m.name, \
             m.position.tolist(), m.velocity.tolist(), m.effort.tolist())"
        ),
        "(1766000000, 123456789, '', ['joint1', 'j2', 'the_third'], [0.5, -1.25, 2.0], \
         [0.125, 0.0, -3.5], [1.0, 0.25, -0.75])"
    );
    let tf = TfMessage {
        transforms: vec![
            TransformStamped {
                header: header("base"),
                child_frame_id: "link1".into(),
                transform: Transform {
                    translation: Vector3 {
                        x: 0.1,
                        y: 0.0,
                        z: 0.25,
                    },
                    rotation: Quaternion {
                        x: 0.0,
                        y: 0.0,
                        z: 0.5,
                        w: 0.75,
                    },
                },
            },
            TransformStamped {
                header: header("link1"),
                child_frame_id: "gripper".into(),
                transform: Transform::default(),
            },
        ],
    };
    assert_eq!(
        decoded_by_rosbags(
            &tf,
            "[(t.header.frame_id, t.child_frame_id, t.transform.translation.x, \
             t.transform.translation.z, t.transform.rotation.z, t.transform.rotation.w) \
             for t in m.transforms]"
        ),
        "[('base', 'link1', 0.1, 0.25, 0.5, 0.75), ('link1', 'gripper', 0.0, 0.0, 0.0, 1.0)]"
    );
    let wrench = WrenchStamped {
        header: header("link2"),
        wrench: Wrench {
            force: Vector3 {
                x: 1.5,
                y: -2.0,
                z: 9.81,
            },
            torque: Vector3 {
                x: 0.0,
                y: 0.5,
                z: -0.125,
            },
        },
    };
    assert_eq!(
        decoded_by_rosbags(
            &wrench,
            "(m.header.frame_id, m.wrench.force.x, m.wrench.force.y, m.wrench.force.z, \
             m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z)"
        ),
        "('link2', 1.5, -2.0, 9.81, 0.0, 0.5, -0.125)"
    );
    let diagnostics = DiagnosticArray {
        header: header(""),
        status: vec![
            DiagnosticStatus {
                level: DiagnosticStatus::WARN,
                name: "tellegen: bridge".into(),
                message: "3 overruns".into(),
                hardware_id: "arm1".into(),
                values: vec![
                    KeyValue {
                        key: "cycles".into(),
                        value: "1131".into(),
                    },
                    KeyValue {
                        key: "overruns".into(),
                        value: "3".into(),
                    },
                ],
            },
            DiagnosticStatus {
                level: DiagnosticStatus::OK,
                name: "servo 1".into(),
                ..DiagnosticStatus::default()
            },
        ],
    };
    assert_eq!(
        decoded_by_rosbags(
            &diagnostics,
            "[(s.level, s.name, s.message, s.hardware_id, [(v.key, v.value) for v in s.values]) \
             for s in m.status]"
        ),
        "[(1, 'tellegen: bridge', '3 overruns', 'arm1', [('cycles', '1131'), ('overruns', '3')]), \
         (0, 'servo 1', '', '', [])]"
    );
    let description = StringMsg {
        data: "<robot name=\"arm\"/>".into(),
    };
    assert_eq!(
        decoded_by_rosbags(&description, "m.data"),
        "'<robot name=\"arm\"/>'"
    );
}

#[test]
fn a_payload_decodes_back_and_a_foreign_header_is_named() {
    let joints = JointState {
        header: header(""),
        name: vec!["a".into()],
        position: vec![1.0],
        velocity: vec![],
        effort: vec![],
    };
    let mut payload = Vec::new();
    cdr::encode(&joints, &mut payload).unwrap();
    assert_eq!(cdr::decode::<JointState>(&payload).unwrap(), joints);
    payload[1] = 0x00; // CDR_BE
    let e = cdr::decode::<JointState>(&payload).unwrap_err().to_string();
    assert!(e.contains("encapsulation header [00, 00, 00, 00]"), "{e}");
    let e = cdr::decode::<JointState>(&payload[..2])
        .unwrap_err()
        .to_string();
    assert!(e.contains("2 bytes"), "{e}");
}

#[test]
fn every_definition_parses_in_rosbags_to_the_type_its_hash_names() {
    if !rosbags() {
        return;
    }
    // each interface's `ros2msg` text (what a ROS 2 recording carries as its schema), parsed
    // section by section into an empty type store: the type it defines hashes as the Jazzy
    // store's does
    let input: Vec<serde_json::Value> = ALL
        .iter()
        .map(|i| serde_json::json!([i.name, i.definition()]))
        .collect();
    let theirs = python(
        r#"import json, re, sys
from rosbags.typesys import Stores, get_typestore, get_types_from_msg
jazzy = get_typestore(Stores.ROS2_JAZZY)
for name, text in json.load(sys.stdin):
    store = get_typestore(Stores.EMPTY)
    types = {}
    for i, section in enumerate(re.split(r"^={80}$", text, flags=re.M)):
        section = section.strip("\n")
        this = name
        if i > 0:
            first, section = section.split("\n", 1)
            assert first.startswith("MSG: "), first
            pkg, msg = first[5:].split("/")
            this = f"{pkg}/msg/{msg}"
        types.update(get_types_from_msg(section, this))
    store.register(types)
    print(name, store.hash_rihs01(name), jazzy.hash_rihs01(name))
"#,
        &serde_json::Value::Array(input).to_string(),
    );
    let mut checked = 0;
    for (line, interface) in theirs.lines().zip(ALL) {
        let hash = interface.rihs01();
        assert_eq!(
            line,
            format!("{} {hash} {hash}", interface.name),
            "{}",
            interface.definition()
        );
        checked += 1;
    }
    assert_eq!(checked, ALL.len());
}
