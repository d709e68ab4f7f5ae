//! The vendors' URDFs as they ship (example-robot-data 6.0.0, from PyPI) and the PUMA 560,
//! against Pinocchio 4.1.0 run on the same files at the same random states
//! (`oracle/pinocchio_oracle.py`): inverse dynamics, the full symmetric mass matrix, the bias,
//! forward dynamics, the joint reactions, the gravity torques, `A^-1`, the energies, the centre
//! of mass and its Jacobian, and every frame's placement, velocity and Jacobian in Pinocchio's
//! three reference frames, at 1e-9; with and without rotor inertias (armature); chains and trees.
//!
//! Needs `python3` with `pin==4.1.0` and `example-robot-data==6.0.0` (`.ci/run` installs them).
//! Without them the test says so and passes, unless `TELLEGEN_REQUIRE_PINOCCHIO=1` (CI).

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;
use tellegen_dynamics::{
    Data, Reference, Validation, bias, center_of_mass, center_of_mass_jacobian, forward_dynamics,
    frame_jacobian, frame_placement, frame_velocity, gravity_torque, inverse_mass_matrix,
    joint_reactions, kinetic_energy, load_model, mass_matrix, potential_energy,
};

const ORACLE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/oracle/pinocchio_oracle.py"
);
const TOLERANCE: f64 = 1e-9;

/// `(file under the robots folder, what it shows)`: serial arms with side frames, fixed
/// grippers, continuous joints, unaligned axes.
const VENDOR: [(&str, &str); 7] = [
    (
        "ur_description/urdf/ur5_robot.urdf",
        "fixed base and tool0 beside the chain",
    ),
    (
        "so_arm_description/urdf/so101.urdf",
        "SO-101, gripper joint moving",
    ),
    ("xarm_description/urdf/xarm7.urdf", "7 joints"),
    ("z1_description/urdf/z1.urdf", "axes x, y, z"),
    ("kinova_description/robots/kinova.urdf", "continuous joints"),
    (
        "finger_edu_description/robots/finger_edu.urdf",
        "an unaligned axis",
    ),
    ("talos_data/robots/talos_left_arm.urdf", "a humanoid's arm"),
];

fn oracle(args: &[&str]) -> Option<Vec<u8>> {
    let out = Command::new("python3")
        .arg(ORACLE)
        .args(args)
        .output()
        .ok()?;
    if out.status.success() {
        Some(out.stdout)
    } else {
        eprintln!("{}", String::from_utf8_lossy(&out.stderr));
        None
    }
}

/// The robots folder, or `None` (and a note) when Pinocchio or the package is missing.
fn robots() -> Option<PathBuf> {
    let dir = oracle(&["robots-dir"])
        .map(|o| PathBuf::from(String::from_utf8_lossy(&o).trim()))
        .filter(|d| d.join(VENDOR[0].0).exists());
    if dir.is_none() {
        assert!(
            std::env::var_os("TELLEGEN_REQUIRE_PINOCCHIO").is_none(),
            "TELLEGEN_REQUIRE_PINOCCHIO is set but python3 has no pinocchio 4.1 / example-robot-data 6.0 (pip install pin==4.1.0 example-robot-data==6.0.0)"
        );
        eprintln!(
            "SKIPPED: python3 with pin==4.1.0 and example-robot-data==6.0.0 not found; the vendor-model cross-check did not run"
        );
    }
    dir
}

fn numbers(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(a) => a.iter().flat_map(numbers).collect(),
        Value::Number(x) => vec![x.as_f64().unwrap()],
        other => panic!("not a number: {other}"),
    }
}

#[track_caller]
fn close(got: &[f64], want: &Value, what: &str) {
    let want = numbers(want);
    assert_eq!(got.len(), want.len(), "{what}: length");
    let scale = want.iter().fold(1.0f64, |m, x| m.max(x.abs()));
    let err = got
        .iter()
        .zip(&want)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(
        err <= TOLERANCE * scale,
        "{what}: max deviation {err:e} (scale {scale})\n got  {got:?}\n want {want:?}"
    );
}

fn rows(m: &nalgebra::DMatrix<f64>) -> Vec<f64> {
    m.row_iter()
        .flat_map(|r| r.iter().copied().collect::<Vec<_>>())
        .collect()
}

/// Every quantity of every state of Pinocchio's answer for `file` against ours.
fn compare(file: &Path, armature: Option<&[f64]>) {
    let name = file.display().to_string();
    let mut model = load_model(file, Validation::default()).unwrap_or_else(|e| panic!("{e}"));
    let mut args = vec![name.clone(), "7".into(), "4".into()];
    if let Some(a) = armature {
        model = model
            .with_joint_values("test", tellegen_dynamics::JointValue::Armature, a)
            .unwrap();
        args.push(a.iter().map(f64::to_string).collect::<Vec<_>>().join(","));
    }
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let out: Value = serde_json::from_slice(&oracle(&args).expect("the oracle runs")).unwrap();
    let names: Vec<&str> = model.joint_names().collect();
    assert_eq!(names, strings(&out["joint_names"]), "{name}: joint order");
    let mut data = Data::new(&model);
    let mut frames_checked = 0;
    for (k, s) in out["states"].as_array().unwrap().iter().enumerate() {
        let at = |what: &str| format!("{name} state {k}: {what}");
        let v = |key: &str| numbers(&s[key]);
        let (q, qd, qdd, tau) = (v("q"), v("qd"), v("qdd"), v("tau"));
        let reactions = joint_reactions(&model, &mut data, &q, &qd, &qdd, None).unwrap();
        let flat: Vec<f64> = reactions.iter().flat_map(|w| w.to_array()).collect();
        close(&flat, &s["reactions"], &at("joint reactions"));
        close(data.tau.as_slice(), &s["rnea"], &at("inverse dynamics"));
        let a = mass_matrix(&model, &mut data, &q).unwrap();
        close(&rows(a), &s["mass_matrix"], &at("mass matrix"));
        let h = bias(&model, &mut data, &q, &qd).unwrap();
        close(h.as_slice(), &s["bias"], &at("bias"));
        let g = gravity_torque(&model, &mut data, &q).unwrap();
        close(g.as_slice(), &s["gravity"], &at("gravity torques"));
        let qdd_fd = forward_dynamics(&model, &mut data, &q, &qd, &tau, None).unwrap();
        close(qdd_fd.as_slice(), &s["aba"], &at("forward dynamics"));
        let minv = inverse_mass_matrix(&model, &mut data, &q).unwrap();
        close(&rows(minv), &s["minv"], &at("inverse mass matrix"));
        let ke = kinetic_energy(&model, &mut data, &q, &qd).unwrap();
        // Pinocchio 4.1's computeKineticEnergy drops the armature of its RevoluteUnaligned joints
        // (every PUMA joint as built here; 0 J of 0.0005 J expected for a finger_edu joint), so
        // with rotors the comparison is with q'^T A q' / 2 of Pinocchio's own crba
        let want = if armature.is_some() {
            "kinetic_energy_crba"
        } else {
            "kinetic_energy"
        };
        close(&[ke], &s[want], &at("kinetic energy"));
        let pe = potential_energy(&model, &mut data, &q).unwrap();
        close(&[pe], &s["potential_energy"], &at("potential energy"));
        let c = center_of_mass(&model, &mut data, &q).unwrap();
        close(c.as_slice(), &s["com"], &at("centre of mass"));
        let jc = center_of_mass_jacobian(&model, &mut data, &q).unwrap();
        close(
            &rows(jc),
            &s["com_jacobian"],
            &at("centre-of-mass Jacobian"),
        );
        for (frame, want) in s["frames"].as_object().unwrap() {
            let i = model
                .frame(frame)
                .unwrap_or_else(|| panic!("{name}: Pinocchio's frame `{frame}` is missing"));
            tellegen_dynamics::forward_kinematics(&model, &mut data, &q).unwrap();
            let p = frame_placement(&model, &data, i).unwrap();
            let r = p.rotation.to_rotation_matrix().into_inner();
            let r: Vec<f64> = (0..3)
                .flat_map(|a| (0..3).map(move |b| r[(a, b)]))
                .collect();
            close(
                &r,
                &want["rotation"],
                &at(&format!("frame {frame} rotation")),
            );
            close(
                p.translation.vector.as_slice(),
                &want["translation"],
                &at(&format!("frame {frame} translation")),
            );
            for (key, reference) in [
                ("world", Reference::World),
                ("local", Reference::Local),
                ("local_world_aligned", Reference::LocalWorldAligned),
            ] {
                let j = frame_jacobian(&model, &mut data, &q, i, reference).unwrap();
                close(
                    &rows(j),
                    &want[format!("jacobian_{key}")],
                    &at(&format!("frame {frame} Jacobian ({key})")),
                );
                let t = frame_velocity(&model, &mut data, &q, &qd, i, reference).unwrap();
                let tw: Vec<f64> = t.linear.iter().chain(t.angular.iter()).copied().collect();
                close(
                    &tw,
                    &want[format!("velocity_{key}")],
                    &at(&format!("frame {frame} velocity ({key})")),
                );
            }
            frames_checked += 1;
        }
    }
    assert!(frames_checked > 0, "{name}: no frame compared");
}

fn strings(v: &Value) -> Vec<&str> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap())
        .collect()
}

#[test]
fn vendor_urdfs_agree_with_pinocchio_on_the_same_files() {
    let Some(robots) = robots() else { return };
    for (file, _) in VENDOR {
        compare(&robots.join(file), None);
    }
    // rotor inertias, as a geared servo adds them
    compare(
        &robots.join(VENDOR[0].0),
        Some(&[0.4, 0.3, 0.2, 0.05, 0.04, 0.03]),
    );
}

#[test]
fn the_puma_560_agrees_with_pinocchio_with_and_without_armature() {
    let Some(_) = robots() else { return };
    let puma = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/puma560.json");
    compare(&puma, None);
    // Corke's motor inertias times the gear ratios squared (the part the reference file removed)
    compare(&puma, Some(&[1.14, 4.71, 0.827, 0.0348, 0.0375, 0.0344]));
}

/// Trees: the Panda's hand with two fingers (one a mimic, loaded as a joint of its own, as
/// Pinocchio does by default), Baxter's two arms on one torso, the Allegro hand's four fingers,
/// TIAGo dual's two arms and its grippers.
const TREES: [(&str, &str); 4] = [
    (
        "panda_description/urdf/panda.urdf",
        "a hand with two fingers",
    ),
    ("baxter_description/urdf/baxter.urdf", "two arms on a torso"),
    (
        "allegro_hand_description/urdf/allegro_right_hand.urdf",
        "four fingers",
    ),
    (
        "tiago_description/robots/tiago_dual.urdf",
        "two arms with grippers",
    ),
];

#[test]
fn vendor_trees_agree_with_pinocchio_on_the_same_files() {
    let Some(robots) = robots() else { return };
    for (file, _) in TREES {
        let model = load_model(&robots.join(file), Validation::default()).unwrap();
        assert!(!model.is_chain(), "{file} is a tree");
        compare(&robots.join(file), None);
    }
}

/// The Panda with its second finger coupled to the first (`<mimic>`), against Pinocchio's
/// `buildModelFromUrdf(..., mimic=True)`: the inverse dynamics, mass matrix, bias and gravity in
/// the 8 independent coordinates, and our forward dynamics against Pinocchio's `A` and `h`
/// (Pinocchio 4.1 has no `aba` with mimic joints).
#[test]
fn mimic_joints_coupled_agree_with_pinocchio() {
    use tellegen_dynamics::coupled::{self, Coupled, CoupledData};
    if robots().is_none() {
        return;
    }
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/panda.urdf");
    let name = file.display().to_string();
    let model = load_model(&file, Validation::default()).unwrap();
    assert_eq!(
        model.mimics.len(),
        1,
        "panda_finger_joint2 mimics panda_finger_joint1"
    );
    let c = Coupled::new(model).unwrap();
    let mut d = CoupledData::new(&c);
    let out: Value =
        serde_json::from_slice(&oracle(&["--mimic", &name, "3", "4"]).expect("the oracle runs"))
            .unwrap();
    let names: Vec<&str> = c.joint_names().collect();
    assert_eq!(
        names,
        strings(&out["joint_names"]),
        "the independent coordinates"
    );
    for (k, s) in out["states"].as_array().unwrap().iter().enumerate() {
        let at = |what: &str| format!("coupled Panda, state {k}: {what}");
        let v = |key: &str| numbers(&s[key]);
        let (q, qd, qdd) = (v("q"), v("qd"), v("qdd"));
        let tau = coupled::inverse_dynamics(&c, &mut d, &q, &qd, &qdd, None).unwrap();
        close(tau.as_slice(), &s["rnea"], &at("rnea"));
        let tau = tau.clone();
        let a = coupled::mass_matrix(&c, &mut d, &q).unwrap();
        close(&rows(a), &s["mass_matrix"], &at("crba"));
        let h = coupled::bias(&c, &mut d, &q, &qd).unwrap();
        close(h.as_slice(), &s["bias"], &at("nonLinearEffects"));
        let zeros = vec![0.0; c.nv()];
        let g = coupled::bias(&c, &mut d, &q, &zeros).unwrap();
        close(g.as_slice(), &s["gravity"], &at("gravity"));
        // forward dynamics recovers q'' from Pinocchio's torques
        let back = coupled::forward_dynamics(&c, &mut d, &q, &qd, tau.as_slice(), None).unwrap();
        close(back.as_slice(), &s["qdd"], &at("forward dynamics of rnea"));
    }
}

/// `model` in the joint-frame JSON schema (what `pinocchio_oracle.py` builds joint by joint).
fn to_json(model: &tellegen_dynamics::Model) -> Value {
    let m3 = |m: &nalgebra::Matrix3<f64>| -> Vec<Vec<f64>> {
        (0..3)
            .map(|r| (0..3).map(|c| m[(r, c)]).collect())
            .collect()
    };
    let joints: Vec<Value> = model
        .joints
        .iter()
        .enumerate()
        .map(|(i, j)| {
            serde_json::json!({
                "index": i,
                "name": j.name,
                "type": j.kind,
                "axis": j.axis.as_slice(),
                "parent": j.parent.map_or(-1, |p| p as i64),
                "placement": {
                    "rotation": m3(&j.placement.rotation.to_rotation_matrix().into_inner()),
                    "translation": j.placement.translation.vector.as_slice(),
                },
                "limits": {"lower": -10.0, "upper": 10.0},
                "body": {
                    "mass": j.body.mass,
                    "com": j.body.com.as_slice(),
                    "inertia_com": m3(&j.body.inertia_com),
                },
            })
        })
        .collect();
    serde_json::json!({"robot": model.name, "gravity": model.gravity.as_slice(), "joints": joints})
}

/// Random trees (several bodies on one parent, several roots, prismatic joints), on both sides
/// of the mass-matrix kernels' crossover (11 joints), against Pinocchio.
#[test]
fn random_trees_agree_with_pinocchio() {
    let Some(_) = robots() else { return };
    let dir = std::env::temp_dir().join(format!("tellegen-trees-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (n, seed) in [(4, 1), (9, 2), (13, 3), (24, 4)] {
        let model = tellegen_dynamics::sample::random_tree(n, 0.2, seed);
        assert!(!model.is_chain());
        let path = dir.join(format!("tree{n}.json"));
        std::fs::write(&path, to_json(&model).to_string()).unwrap();
        compare(&path, None);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
