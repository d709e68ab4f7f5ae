//! The `tellegen` command from outside: `dynamics` against the reference vectors, `frames`, `graph`,
//! `closed-form` and `case-study`, plus bad input.

use serde_json::{Value, json};
use tellegen_e2e::{Binary, describe, root};

fn tellegen() -> Binary {
    Binary::new(env!("CARGO_BIN_EXE_tellegen"))
}

fn run(args: &[&str]) -> std::process::Output {
    tellegen().run(args)
}

fn run_ok(args: &[&str]) -> std::process::Output {
    tellegen().run_ok(args)
}

fn reference(name: &str) -> std::path::PathBuf {
    root().join("runtime/dynamics/tests/data").join(name)
}

fn nums(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(a) => a.iter().flat_map(nums).collect(),
        Value::Number(n) => vec![n.as_f64().unwrap()],
        _ => panic!("not numeric: {v}"),
    }
}

fn close(a: &Value, b: &Value, what: &str) {
    let (a, b) = (nums(a), nums(b));
    assert_eq!(a.len(), b.len(), "{what}");
    let scale = b.iter().fold(1.0f64, |m, x| m.max(x.abs()));
    for (x, y) in a.iter().zip(&b) {
        assert!((x - y).abs() / scale < 1e-9, "{what}: {x} vs {y}");
    }
}

#[test]
fn dynamics_command_reproduces_the_reference_vectors() {
    let dir = std::env::temp_dir().join(format!("tellegen-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for file in ["planar3r_gravity.json", "puma560.json"] {
        let doc: Value =
            serde_json::from_str(&std::fs::read_to_string(reference(file)).unwrap()).unwrap();
        let samples = doc["samples"].as_array().unwrap();
        let states: Vec<Value> = samples
            .iter()
            .map(|s| json!({"q": s["q"], "qd": s["qd"], "qdd": s["qdd"], "tau": s["tau_aba_in"]}))
            .collect();
        let states_path = dir.join(format!("states-{file}"));
        std::fs::write(&states_path, serde_json::to_string(&states).unwrap()).unwrap();
        let model = reference(file);
        let args = [
            "dynamics",
            "--model",
            model.to_str().unwrap(),
            "--states",
            states_path.to_str().unwrap(),
        ];
        let out = run_ok(&args);
        let got: Value = serde_json::from_slice(&out.stdout)
            .unwrap_or_else(|e| panic!("{e}\n{}", describe(&args, &out)));
        assert_eq!(
            got["joint_names"].as_array().unwrap().len(),
            doc["nv"].as_u64().unwrap() as usize,
            "{file}: joint_names"
        );
        for (k, (g, s)) in got["states"]
            .as_array()
            .unwrap()
            .iter()
            .zip(samples)
            .enumerate()
        {
            close(&g["tau"], &s["tau_rnea"], &format!("{file}[{k}].tau"));
            close(
                &g["mass_matrix"],
                &s["mass_matrix"],
                &format!("{file}[{k}].mass_matrix"),
            );
            close(&g["bias"], &s["nle"], &format!("{file}[{k}].bias"));
            close(&g["qdd"], &s["qdd_aba"], &format!("{file}[{k}].qdd"));
            close(
                &g["reactions"],
                &s["joint_wrench_local"],
                &format!("{file}[{k}].reactions"),
            );
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The paper arm's URDF: its links and fixed joints are named frames; the tool point sits where
/// the link lengths put it, and its Jacobian column for joint 1 is `z x (p - o_1)`.
#[test]
fn frames_command_prints_placements_and_jacobians_of_named_frames() {
    let urdf = root().join("models/paper-arm.urdf");
    let urdf = urdf.to_str().unwrap();
    let half_pi = std::f64::consts::FRAC_PI_2.to_string();
    let q = format!("--q={half_pi},0,0");
    let args = [
        "frames", "--model", urdf, &q, "--frame", "tool", "--frame", "link2",
    ];
    let out = run_ok(&args);
    let got: Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{e}\n{}", describe(&args, &out)));
    assert_eq!(got["joint_names"], json!(["joint1", "joint2", "joint3"]));
    let tool = &got["frames"][0];
    assert_eq!(tool["name"], "tool");
    assert_eq!(tool["joint"], "joint3");
    close(
        &tool["translation"],
        &json!([0.0, 0.35, 0.15]),
        "tool position",
    );
    // rows [vx, vy, vz, wx, wy, wz], column 0: joint 1 about z through (0, 0, 0.15)
    let column0: Vec<Value> = tool["jacobian"]
        .as_array()
        .unwrap()
        .iter()
        .map(|row| row[0].clone())
        .collect();
    close(
        &Value::Array(column0),
        &json!([-0.35, 0.0, 0.0, 0.0, 0.0, 1.0]),
        "tool Jacobian, joint 1",
    );
    assert_eq!(got["frames"][1]["name"], "link2");
    // bad input is named: an unknown frame lists the frames, a short q names the joints
    let out = run(&["frames", "--model", urdf, "--frame", "nosuch"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("nosuch") && err.contains("gripper_mount"),
        "{err}"
    );
    let out = run(&["frames", "--model", urdf, "--q", "0.1"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("joint1, joint2, joint3"),
        "{err}"
    );
    // a body that is no rigid body on its own loads with a warning on standard error
    let puma = reference("puma560.json");
    let out = run_ok(&["frames", "--model", puma.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("warning") && err.contains("joints[0].body.inertia_com"),
        "{err}"
    );
    let out = run(&["frames", "--strict", "--model", puma.to_str().unwrap()]);
    assert!(!out.status.success());
}

#[test]
fn dynamics_command_names_bad_input() {
    let dir = std::env::temp_dir().join(format!("tellegen-cli-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model = reference("planar3r_gravity.json");
    let cases = [
        (
            "short.json",
            r#"[{"q": [0, 0], "qd": [0, 0, 0], "qdd": [0, 0, 0], "tau": [0, 0, 0]}]"#,
            "`q` has length 2",
        ),
        (
            "missing.json",
            r#"[{"q": [0, 0, 0], "qd": [0, 0, 0], "qdd": [0, 0, 0]}]"#,
            "missing field `tau`",
        ),
        (
            "type.json",
            r#"[{"q": [0, "x", 0], "qd": [0, 0, 0], "qdd": [0, 0, 0], "tau": [0, 0, 0]}]"#,
            "[0].q[1]",
        ),
        ("garbage.json", "\u{1}\u{2}", "garbage.json"),
    ];
    for (name, text, fragment) in cases {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        let args = [
            "dynamics",
            "--model",
            model.to_str().unwrap(),
            "--states",
            p.to_str().unwrap(),
        ];
        let out = run(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && err.contains(fragment) && !err.contains("panicked"),
            "{name}: {}",
            describe(&args, &out)
        );
    }
    let out = run(&["dynamics", "--model", "nope.toml", "--states", "x.json"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("nope.toml"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `--mimic coupled`: the Panda's second finger follows the first, so the dynamics has 8
/// coordinates and the reactions stay 9, one per joint.
#[test]
fn dynamics_command_couples_mimic_joints_on_request() {
    let dir = std::env::temp_dir().join(format!("tellegen-mimic-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let panda = root().join("models/panda.urdf");
    let state = |n: usize| json!([{"q": vec![0.1; n], "qd": vec![0.2; n], "qdd": vec![0.3; n], "tau": vec![0.0; n]}]);
    for (mode, n) in [("independent", 9), ("coupled", 8)] {
        let states = dir.join(format!("{mode}.json"));
        std::fs::write(&states, state(n).to_string()).unwrap();
        let args = [
            "dynamics",
            "--model",
            panda.to_str().unwrap(),
            "--mimic",
            mode,
            "--states",
            states.to_str().unwrap(),
        ];
        let out = run_ok(&args);
        let got: Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(got["joint_names"].as_array().unwrap().len(), n, "{mode}");
        assert_eq!(
            got["reaction_joints"].as_array().unwrap().len(),
            9,
            "{mode}"
        );
        let s = &got["states"][0];
        assert_eq!(s["tau"].as_array().unwrap().len(), n, "{mode}");
        assert_eq!(s["reactions"].as_array().unwrap().len(), 9, "{mode}");
        // a state of the other size is refused by name
        let other = if n == 9 { 8 } else { 9 };
        std::fs::write(&states, state(other).to_string()).unwrap();
        let out = run(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains("state [0]"), "{err}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn graph_command_prints_figure8_and_writes_dot() {
    let dot = std::env::temp_dir().join(format!("tellegen-graph-{}.dot", std::process::id()));
    let out = run_ok(&["graph", "--joints", "3", "--dot", dot.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("7 vertices, 14 edges"), "{text}");
    let row = text
        .lines()
        .find(|l| l.trim_start().starts_with("C2,3"))
        .unwrap();
    assert_eq!(
        row.split_whitespace().skip(1).collect::<Vec<_>>(),
        [
            "0", "0", "0", "0", "-1", "0", "0", "0", "0", "-1", "-1", "0", "0", "0"
        ]
    );
    assert!(
        std::fs::read_to_string(&dot)
            .unwrap()
            .starts_with("digraph energy_graph")
    );
    std::fs::remove_file(dot).unwrap();
    let out = run(&["graph", "--joints", "0"]);
    assert!(!out.status.success());
}

/// A vendor's tree: the Panda's graph hangs both fingers' contact points from the hand (body 7).
#[test]
fn graph_command_prints_a_trees_graph() {
    let panda = root().join("models/panda.urdf");
    let out = run_ok(&["graph", "--model", panda.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("a 9-joint tree (1 on the base): 19 vertices, 44 edges (18 branches, 17 reaction chords, 9 external chords)"),
        "{text}"
    );
    assert!(text.contains("9 panda_finger_joint2 (on 7)"), "{text}");
    let row = |label: &str| -> Vec<String> {
        let line = text
            .lines()
            .find(|l| l.split_whitespace().next() == Some(label))
            .unwrap_or_else(|| panic!("no row {label}: {text}"));
        line.split_whitespace().skip(1).map(str::to_owned).collect()
    };
    // C7 leaves its own chord (31), joint 8's parent side (32) and joint 9's (34)
    let c7 = row("C7");
    let leaving: Vec<usize> = (0..c7.len())
        .filter(|&c| c7[c] == "1")
        .map(|c| c + 1)
        .collect();
    assert_eq!(leaving, [31, 32, 34]);
    let c79 = row("C7,9");
    let entering: Vec<usize> = (0..c79.len())
        .filter(|&c| c79[c] == "-1")
        .map(|c| c + 1)
        .collect();
    assert_eq!(entering, [17, 34, 35]);
}

#[test]
fn closed_form_command_prints_the_paper_arm_and_refuses_bad_options() {
    let out = run_ok(&["closed-form", "--symbolic-params"]);
    let text = String::from_utf8_lossy(&out.stdout);
    // the paper's a33 as corrected: d3^2 M3 + I3
    assert!(text.contains("a33 = (Izz3 + m3 cx3^2)"), "{text}");
    assert!(
        text.contains("c23"),
        "angle sums in the paper's notation: {text}"
    );
    let out = run_ok(&["closed-form", "--format", "c", "--prefix", "arm_"]);
    let c = String::from_utf8_lossy(&out.stdout);
    assert!(c.contains("void arm_inverse_dynamics("), "{c}");
    let out = run(&["closed-form", "--symbolic-params=mass,lengths"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("`lengths` is not a parameter class"), "{err}");
    // a 31-joint chain: the limit, not a hang
    let joints: Vec<Value> = (0..31i64)
        .map(|i| {
            json!({
                "name": format!("j{i}"), "type": "revolute", "axis": [0.0, 0.0, 1.0],
                "parent": i - 1, "limits": {"lower": -3.0, "upper": 3.0},
                "placement": {"rotation": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                              "translation": [0.1, 0.0, 0.0]},
                "body": {"mass": 1.0, "com": [0.05, 0.0, 0.0],
                         "inertia_com": [[0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.0, 0.0, 0.01]]}
            })
        })
        .collect();
    let file = std::env::temp_dir().join(format!("tellegen-cf-{}.json", std::process::id()));
    std::fs::write(&file, json!({ "joints": joints }).to_string()).unwrap();
    let out = run(&["closed-form", "--model", file.to_str().unwrap()]);
    std::fs::remove_file(&file).unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("at most 30"), "{err}");
}

#[test]
fn case_study_reaches_b_within_the_limits_and_writes_its_figures() {
    let dir = std::env::temp_dir().join(format!("tellegen-case-{}", std::process::id()));
    let out = run_ok(&["case-study", "--out", dir.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("gripper at the end: (269.000, 155.000) mm"),
        "{text}"
    );
    let residual: f64 = text
        .lines()
        .find_map(|l| {
            l.strip_prefix("orthogonality (power balance) residual along the motion: max ")
        })
        .and_then(|l| l.split_whitespace().next())
        .unwrap()
        .parse()
        .unwrap();
    assert!(residual < 1e-10, "{text}");
    for f in [
        "figure9.png",
        "figure9.svg",
        "figure10.png",
        "figure10.svg",
        "reactions.png",
        "trajectory.csv",
        "report.txt",
    ] {
        let m = std::fs::metadata(dir.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(m.len() > 1000, "{f} is too small");
    }
    // the CSV's torque columns respect nothing but physics; check the velocity limits of the model
    let csv = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    let limits = [1.4137, 0.0698, 1.8850];
    for line in csv.lines().skip(1) {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        for i in 0..3 {
            assert!(
                v[4 + i].abs() <= limits[i] * (1.0 + 1e-9),
                "q'_{} = {}",
                i + 1,
                v[4 + i]
            );
            assert!(v[1 + i].abs() <= std::f64::consts::FRAC_PI_2 + 1e-12);
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
    // bad arguments are refused with the reason
    let out = run(&["case-study", "--no-files", "--time", "0.5"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("minimum feasible time"),
        "{err}"
    );
    let out = run(&["case-study", "--no-files", "--to", "900,0"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("out of reach"));
    let out = run(&["case-study", "--no-files", "--gravity", "0,x,0"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a number"));
}
