//! The three model formats load into the same model: the paper arm as modified-DH TOML, as URDF
//! (with fixed joints merged) and as the reference joint-frame JSON; the PUMA 560 as standard-DH
//! TOML and as JSON. "Same" is checked on what matters: the dynamics at random states.

mod common;

use std::path::PathBuf;
use tellegen_dynamics::sample::random_state;
use tellegen_dynamics::{
    Data, Model, Validation, inverse_dynamics, joint_reactions, load_model, mass_matrix, tool_pose,
};

fn models_dir(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../models")
        .join(name)
}

fn same_dynamics(a: &Model, b: &Model, what: &str) {
    assert_eq!(a.nv(), b.nv());
    let n = a.nv();
    let (mut da, mut db) = (Data::new(a), Data::new(b));
    for seed in 0..10 {
        let (q, qd, qdd) = random_state(n, seed);
        let ta = inverse_dynamics(a, &mut da, &q, &qd, &qdd, None)
            .unwrap()
            .clone();
        let tb = inverse_dynamics(b, &mut db, &q, &qd, &qdd, None).unwrap();
        assert!(
            common::rel_err(ta.as_slice(), tb.as_slice(), 1.0) < 1e-12,
            "{what}: tau"
        );
        let ra: Vec<f64> = joint_reactions(a, &mut da, &q, &qd, &qdd, None)
            .unwrap()
            .iter()
            .flat_map(|w| w.to_array())
            .collect();
        let rb: Vec<f64> = joint_reactions(b, &mut db, &q, &qd, &qdd, None)
            .unwrap()
            .iter()
            .flat_map(|w| w.to_array())
            .collect();
        assert!(common::rel_err(&ra, &rb, 1.0) < 1e-12, "{what}: reactions");
        let ma = mass_matrix(a, &mut da, &q).unwrap().clone();
        let mb = mass_matrix(b, &mut db, &q).unwrap();
        assert!(
            common::rel_err(ma.as_slice(), mb.as_slice(), 1.0) < 1e-12,
            "{what}: A"
        );
        let (ra, pa) = tool_pose(a, &da);
        let (rb, pb) = tool_pose(b, &db);
        assert!(
            (pa - pb).norm() < 1e-12 && (ra - rb).norm() < 1e-12,
            "{what}: tool pose"
        );
    }
}

#[test]
fn paper_arm_in_all_three_formats() {
    let strict = Validation::default();
    let toml = load_model(&models_dir("paper-arm.toml"), strict).unwrap();
    let urdf = load_model(&models_dir("paper-arm.urdf"), strict).unwrap();
    let json = load_model(&common::data("planar3r_nogravity.json"), strict).unwrap();
    assert_eq!(toml.name, "paper-arm");
    // the JSON reference has no gravity; the TOML's gravity lies along the joint axes
    let json = json.with_gravity(toml.gravity);
    // the JSON file has no tool frame: give it the TOML's to compare tool poses too
    let json = Model::new(&json.name, json.joints.clone(), json.gravity, toml.tool);
    same_dynamics(&toml, &json, "TOML vs JSON");
    same_dynamics(
        &toml,
        &urdf.clone().with_gravity(toml.gravity),
        "TOML vs URDF",
    );
    assert!(
        (urdf.joints[2].body.mass - 0.17).abs() < 1e-15,
        "gripper merged into link 3"
    );
    assert!((urdf.tool.translation.vector - toml.tool.translation.vector).norm() < 1e-15);
}

#[test]
fn puma_standard_dh_matches_the_joint_frame_json() {
    let lenient = Validation::default();
    let toml = load_model(&models_dir("puma560.toml"), lenient).unwrap();
    let json = load_model(&common::data("puma560.json"), lenient).unwrap();
    // the JSON has no tool frame; the DH table's last X_6 is the flange: compare without it
    let toml_no_tool = Model::new("p", toml.joints.clone(), toml.gravity, json.tool);
    same_dynamics(&toml_no_tool, &json, "PUMA TOML vs JSON");
}

/// A URDF as vendors write them: a fixed `base` frame on the root, a massive sensor fixed
/// *beside* the chain on link 1, a mimic joint, a massless `tool0` leaf. The sensor's mass joins
/// link 1's body at its place, every link and joint is a frame, the mimic joint is a joint of its
/// own (Pinocchio's default), and the one leaf fixed to the last body is the tool.
#[test]
fn side_frames_merge_into_the_body_that_carries_them() {
    let inertial = |m: f64, x: f64| {
        format!(
            r#"<inertial><origin xyz="{x} 0 0"/><mass value="{m}"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>"#
        )
    };
    let urdf = format!(
        r#"<robot name="side">
<link name="world"/><link name="base"/><link name="l1">{}</link><link name="sensor">{}</link>
<link name="l2">{}</link><link name="tool0"/>
<joint name="world_base" type="fixed"><parent link="world"/><child link="base"/><origin xyz="0 0 0.1"/></joint>
<joint name="j1" type="revolute"><parent link="world"/><child link="l1"/><origin xyz="0 0 0.2"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/><dynamics damping="0.3" friction="0.05"/></joint>
<joint name="sensor_mount" type="fixed"><parent link="l1"/><child link="sensor"/><origin xyz="0 0.1 0"/></joint>
<joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.3 0 0"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/><mimic joint="j1" multiplier="2"/></joint>
<joint name="tool_mount" type="fixed"><parent link="l2"/><child link="tool0"/><origin xyz="0.25 0 0"/></joint>
</robot>"#,
        inertial(1.0, 0.1),
        inertial(0.5, 0.0),
        inertial(0.8, 0.1),
    );
    let model =
        tellegen_dynamics::load::urdf::from_str(&urdf, "side.urdf", Validation::default()).unwrap();
    assert_eq!(model.joint_names().collect::<Vec<_>>(), ["j1", "j2"]);
    let body = &model.joints[0].body;
    assert!((body.mass - 1.5).abs() < 1e-15);
    // centre of mass of 1 kg at (0.1, 0, 0) and 0.5 kg at (0, 0.1, 0)
    assert!((body.com - nalgebra::Vector3::new(0.1 / 1.5, 0.05 / 1.5, 0.0)).norm() < 1e-15);
    assert_eq!(model.joints[0].drive.damping, 0.3);
    assert_eq!(model.joints[0].drive.friction, 0.05);
    for name in [
        "world",
        "base",
        "world_base",
        "j1",
        "l1",
        "sensor_mount",
        "sensor",
        "j2",
        "l2",
        "tool_mount",
        "tool0",
    ] {
        assert!(model.frame(name).is_some(), "frame {name}");
    }
    let sensor = &model.frames[model.frame("sensor").unwrap()];
    assert_eq!(sensor.parent, Some(0));
    assert!(
        (sensor.placement.translation.vector - nalgebra::Vector3::new(0.0, 0.1, 0.0)).norm()
            < 1e-15
    );
    assert_eq!(model.frames[model.frame("base").unwrap()].parent, None);
    assert!(
        (model.tool.translation.vector - nalgebra::Vector3::new(0.25, 0.0, 0.0)).norm() < 1e-15
    );
    assert_eq!(model.frames[model.tool_frame()].name, "tool");
}
