//! Malformed or inconsistent model files give a typed error naming the file, the field and the
//! value; nothing panics. Table-driven: (file name, contents, fragments the message must contain).

use tellegen_dynamics::{Error, Validation, load_model};

const LINK_OK: &str = r#"
[[links]]
type = "revolute"
a_prev = 0.1
mass = 1.0
com = [0.05, 0.0, 0.0]
inertia = [[0.01, 0.0, 0.0], [0.0, 0.02, 0.0], [0.0, 0.0, 0.02]]
"#;

fn dh(link_body: &str) -> String {
    format!(
        "convention = \"modified\"\ngravity = [0.0, 0.0, -9.81]\n{LINK_OK}\n[[links]]\n{link_body}"
    )
}

const BODY: &str = "mass = 1.0\ncom = [0.0, 0.0, 0.0]\ninertia = [[0.01, 0.0, 0.0], [0.0, 0.02, 0.0], [0.0, 0.0, 0.02]]\n";

fn json_joint(over: &str) -> String {
    let base = serde_json::json!({
        "index": 0, "name": "j0", "type": "revolute", "axis": [0.0, 0.0, 1.0], "parent": -1,
        "placement": {"rotation": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], "translation": [0.0, 0.0, 0.0]},
        "limits": {"lower": -1.0, "upper": 1.0},
        "body": {"mass": 1.0, "com": [0.0, 0.0, 0.0], "inertia_com": [[0.01, 0.0, 0.0], [0.0, 0.02, 0.0], [0.0, 0.0, 0.02]]}
    });
    let mut j = base;
    let patch: serde_json::Value = serde_json::from_str(over).unwrap();
    for (k, v) in patch.as_object().unwrap() {
        j[k] = v.clone();
    }
    serde_json::json!({"gravity": [0.0, 0.0, -9.81], "joints": [j]}).to_string()
}

fn urdf(joints: &str) -> String {
    format!(
        r#"<robot name="r"><link name="a"/><link name="b"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link><link name="c"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>{joints}</robot>"#
    )
}

#[test]
fn every_bad_model_gets_a_clear_error() {
    let rev = "type = \"revolute\"\na_prev = 0.1\n";
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        (
            "missing-mass.toml",
            dh(&format!(
                "{rev}com = [0.0, 0.0, 0.0]\ninertia = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]\n"
            )),
            vec!["links[1]", "mass", "missing"],
        ),
        (
            "negative-mass.toml",
            dh(&format!(
                "{rev}{}",
                BODY.replace("mass = 1.0", "mass = -2.5")
            )),
            vec!["links[1].mass", "-2.5"],
        ),
        (
            "nan-mass.toml",
            dh(&format!(
                "{rev}{}",
                BODY.replace("mass = 1.0", "mass = nan")
            )),
            vec!["links[1].mass", "NaN"],
        ),
        (
            "inf-d.toml",
            dh(&format!("{rev}d = inf\n{BODY}")),
            vec!["links[1].d", "inf", "not finite"],
        ),
        (
            "asymmetric.toml",
            dh(&format!(
                "{rev}{}",
                BODY.replace("[[0.01, 0.0, 0.0]", "[[0.01, 0.005, 0.0]")
            )),
            vec!["links[1].inertia", "not symmetric"],
        ),
        (
            "indefinite.toml",
            dh(&format!(
                "{rev}{}",
                BODY.replace("[0.0, 0.0, 0.02]]", "[0.0, 0.0, -0.02]]")
            )),
            vec!["links[1].inertia", "positive semi-definite", "-0.02"],
        ),
        (
            "helical.toml",
            dh(&format!("type = \"helical\"\n{BODY}")),
            vec!["links[1].type", "helical", "revolute"],
        ),
        (
            "no-links.toml",
            "convention = \"modified\"\ngravity = [0.0, 0.0, 0.0]\nlinks = []\n".into(),
            vec!["no-links.toml", "joints", "n = 0"],
        ),
        (
            "short-com.toml",
            dh(&format!(
                "{rev}{}",
                BODY.replace("com = [0.0, 0.0, 0.0]", "com = [0.0, 0.0]")
            )),
            vec!["links[1].com", "length 2"],
        ),
        (
            "unknown-key.toml",
            dh(&format!("{rev}{BODY}stiffness = 3.0\n")),
            vec!["links[1]", "stiffness"],
        ),
        (
            "wrong-convention-key.toml",
            dh(&format!("type = \"revolute\"\nalpha = 0.5\n{BODY}")),
            vec!["links[1].alpha", "0.5", "alpha_prev"],
        ),
        (
            "bad-limits.toml",
            dh(&format!(
                "{rev}limits = {{ lower = 1.0, upper = -1.0 }}\n{BODY}"
            )),
            vec!["links[1].limits", "[1, -1]"],
        ),
        (
            "bad-velocity.toml",
            dh(&format!(
                "{rev}limits = {{ lower = -1.0, upper = 1.0, velocity = -3.0 }}\n{BODY}"
            )),
            vec!["links[1].limits.velocity", "-3"],
        ),
        (
            "wrong-type.toml",
            dh(&format!(
                "{rev}{}",
                BODY.replace("mass = 1.0", "mass = \"heavy\"")
            )),
            vec!["links[1].mass", "string"],
        ),
        (
            "syntax.toml",
            "convention = = 3".into(),
            vec!["syntax.toml", "TOML"],
        ),
        (
            "json-parent.json",
            json_joint(r#"{"parent": 3}"#),
            vec!["joints[0].parent", "3", "after its parent"],
        ),
        (
            "json-parent-negative.json",
            json_joint(r#"{"parent": -2}"#),
            vec!["joints[0].parent", "-2", "-1 (the base)"],
        ),
        (
            "json-axis.json",
            json_joint(r#"{"axis": [0.0, 0.0, 0.0]}"#),
            vec!["joints[0].axis", "zero vector"],
        ),
        (
            "json-axis-length.json",
            json_joint(r#"{"axis": [0.0, 1.0]}"#),
            vec!["joints[0].axis", "length 2"],
        ),
        (
            "json-rotation.json",
            json_joint(
                r#"{"placement": {"rotation": [[1.0, 0.2, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], "translation": [0.0, 0.0, 0.0]}}"#,
            ),
            vec!["joints[0].placement.rotation", "not a rotation"],
        ),
        (
            "json-type.json",
            json_joint(r#"{"type": "spherical"}"#),
            vec!["joints[0].type", "spherical"],
        ),
        (
            "json-mass.json",
            json_joint(
                r#"{"body": {"mass": -1.0, "com": [0.0, 0.0, 0.0], "inertia_com": [[0.01, 0.0, 0.0], [0.0, 0.02, 0.0], [0.0, 0.0, 0.02]]}}"#,
            ),
            vec!["joints[0].body.mass", "-1"],
        ),
        (
            "json-missing.json",
            r#"{"joints": [{"name": "j"}]}"#.into(),
            vec!["joints[0]", "missing field"],
        ),
        (
            "json-empty.json",
            r#"{"joints": []}"#.into(),
            vec!["json-empty.json", "n = 0"],
        ),
        (
            "json-garbage.json",
            "\u{0}\u{1}not json".into(),
            vec!["json-garbage.json", "JSON"],
        ),
        (
            "floating.urdf",
            urdf(
                r#"<joint name="j1" type="floating"><parent link="a"/><child link="b"/></joint><joint name="j2" type="fixed"><parent link="b"/><child link="c"/></joint>"#,
            ),
            vec!["joint 'j1' type", "floating"],
        ),
        (
            "no-moving.urdf",
            urdf(
                r#"<joint name="j1" type="fixed"><parent link="a"/><child link="b"/></joint><joint name="j2" type="fixed"><parent link="b"/><child link="c"/></joint>"#,
            ),
            vec!["n = 0"],
        ),
        (
            "missing-link.urdf",
            urdf(
                r#"<joint name="j1" type="revolute"><parent link="a"/><child link="zz"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>"#,
            ),
            vec!["joint 'j1'", "zz", "no such link"],
        ),
        (
            "broken.urdf",
            "<robot name=\"x\"><link name=".into(),
            vec!["broken.urdf", "URDF"],
        ),
        (
            "model.yaml",
            "joints: []".into(),
            vec!["model.yaml", "unknown model format"],
        ),
    ];
    let dir = std::env::temp_dir().join(format!("tellegen-bad-models-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (name, text, fragments) in &cases {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let result = std::panic::catch_unwind(|| load_model(&path, Validation::default()));
        let err = match result {
            Ok(Ok(_)) => panic!("{name}: accepted"),
            Ok(Err(e)) => e,
            Err(_) => panic!("{name}: panicked"),
        };
        let msg = err.to_string();
        assert!(
            msg.contains(name),
            "{name}: the message must name the file: {msg}"
        );
        for f in fragments {
            assert!(msg.contains(f), "{name}: message lacks `{f}`: {msg}");
        }
        if name.ends_with("indefinite.toml") {
            assert!(matches!(err, Error::Invalid { .. }));
        }
    }
    assert!(matches!(
        load_model(&dir.join("missing-file.toml"), Validation::default()),
        Err(Error::Io { .. })
    ));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A link without `<inertial>` is massless: the file loads (the inverse dynamics is defined), and
/// where that makes the mass matrix singular the forward dynamics and `A^-1` name the joint.
#[test]
fn a_massless_leaf_loads_and_forward_dynamics_names_its_joint() {
    let dir = std::env::temp_dir().join(format!("tellegen-massless-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("massless.urdf");
    std::fs::write(&path, urdf(r#"<joint name="j1" type="revolute"><parent link="b"/><child link="a"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint><joint name="j2" type="fixed"><parent link="c"/><child link="b"/></joint>"#)).unwrap();
    let model = load_model(&path, Validation { strict: true }).unwrap();
    assert_eq!(model.joints[0].body.mass, 0.0);
    let mut data = tellegen_dynamics::Data::new(&model);
    let tau = tellegen_dynamics::inverse_dynamics(&model, &mut data, &[0.3], &[1.0], &[2.0], None)
        .unwrap();
    assert_eq!(tau[0], 0.0);
    let err = tellegen_dynamics::forward_dynamics(&model, &mut data, &[0.3], &[1.0], &[0.1], None)
        .unwrap_err();
    assert!(
        matches!(&err, Error::Singular { joint: 0, name, .. } if name == "j1"),
        "{err}"
    );
    let err = tellegen_dynamics::inverse_mass_matrix(&model, &mut data, &[0.3]).unwrap_err();
    assert!(
        matches!(&err, Error::Singular { joint: 0, name, .. } if name == "j1"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bodies_as_users_have_them_load_and_what_is_no_rigid_body_warns_or_is_refused_under_strict() {
    let dir = std::env::temp_dir().join(format!("tellegen-degenerate-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("rotor.toml");
    let strict = Validation { strict: true };
    let body = |mass: &str, izz: &str| {
        dh(&format!(
            "type = \"revolute\"\nmass = {mass}\ncom = [0.0, 0.0, 0.0]\ninertia = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, {izz}]]\n"
        ))
    };
    // a massless link (no <inertial>): loads, nothing to warn about
    std::fs::write(&path, body("0.0", "0.0")).unwrap();
    let m = load_model(&path, strict).unwrap();
    assert!(m.warnings.is_empty(), "{:?}", m.warnings);
    // inertia about one axis only: no rigid body on its own; a warning naming file and field
    std::fs::write(&path, body("0.0", "0.3")).unwrap();
    let m = load_model(&path, Validation::default()).unwrap();
    assert!(
        m.warnings.len() == 1
            && m.warnings[0].contains("rotor.toml")
            && m.warnings[0].contains("links[1].inertia")
            && m.warnings[0].contains("triangle inequality"),
        "{:?}",
        m.warnings
    );
    let err = load_model(&path, strict).unwrap_err().to_string();
    assert!(
        err.contains("links[1].inertia") && err.contains("--strict"),
        "{err}"
    );
    // negative principal moments and negative masses are refused either way
    for (mass, izz, field) in [
        ("0.0", "-0.3", "links[1].inertia"),
        ("-1.0", "0.3", "links[1].mass"),
    ] {
        std::fs::write(&path, body(mass, izz)).unwrap();
        for v in [Validation::default(), strict] {
            let err = load_model(&path, v).unwrap_err().to_string();
            assert!(err.contains(field), "{err}");
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn algorithms_refuse_wrong_lengths_and_non_finite_inputs() {
    let model = tellegen_dynamics::sample::random_chain(3, 0.0, 1);
    let mut data = tellegen_dynamics::Data::new(&model);
    let e = tellegen_dynamics::inverse_dynamics(
        &model, &mut data, &[0.0; 2], &[0.0; 3], &[0.0; 3], None,
    )
    .unwrap_err();
    assert_eq!(
        e.to_string(),
        "argument `q` has length 2, the model has 3 degrees of freedom"
    );
    let e = tellegen_dynamics::forward_dynamics(
        &model,
        &mut data,
        &[0.0; 3],
        &[0.0, f64::NAN, 0.0],
        &[0.0; 3],
        None,
    )
    .unwrap_err();
    assert!(e.to_string().contains("`qd`[1] = NaN"));
}
