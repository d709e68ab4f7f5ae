//! The reference vectors of an established library (Pinocchio 4.1.0, cross-checked with the
//! Robotics Toolbox), copied into `tests/data/` from `shared/reference/`: every sample's torques,
//! mass matrix, bias, gravity torques, forward-dynamics accelerations and joint reaction wrenches
//! match to 1e-9, through the fast path and through the paper's reference path.
//!
//! Finding (see docs/dynamics.md, "Reference vectors"):
//! the files' `joint_placement_world` entries are all identity poses and `joint_wrench_world`
//! equals `joint_wrench_local`, i.e. the generator did not update the placements before writing
//! them; those two fields are not used. `placements_in_files_are_not_updated` pins this.

mod common;

use serde_json::Value;
use tellegen_dynamics::{
    Data, Validation, bias, forward_dynamics, gravity_torque, inverse_dynamics, joint_reactions,
    load_model, mass_matrix, paper,
};

const TOL: f64 = 1e-9;
const FILES: [&str; 3] = [
    "planar3r_gravity.json",
    "planar3r_nogravity.json",
    "puma560.json",
];

fn vec_of(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn flat(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().flat_map(vec_of).collect()
}

fn check(what: &str, file: &str, k: usize, got: &[f64], want: &[f64]) {
    let e = common::rel_err(got, want, 1.0);
    assert!(
        e < TOL,
        "{file} sample {k}: {what} error {e:e}\n got  {got:?}\n want {want:?}"
    );
}

/// The model of a reference file and its 20 samples.
fn load(file: &str) -> (tellegen_dynamics::Model, Vec<Value>) {
    let path = common::data(file);
    let model = load_model(&path, Validation::default()).unwrap();
    let doc: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let samples = doc["samples"].as_array().unwrap().clone();
    assert_eq!(samples.len(), 20, "{file}");
    (model, samples)
}

#[test]
fn every_sample_matches_the_fast_path() {
    for file in FILES {
        let (model, samples) = load(file);
        let mut data = Data::new(&model);
        for (k, s) in samples.iter().enumerate() {
            let (q, qd, qdd) = (vec_of(&s["q"]), vec_of(&s["qd"]), vec_of(&s["qdd"]));
            let tau = inverse_dynamics(&model, &mut data, &q, &qd, &qdd, None).unwrap();
            check("tau", file, k, tau.as_slice(), &vec_of(&s["tau_rnea"]));
            let a = mass_matrix(&model, &mut data, &q).unwrap();
            check(
                "mass matrix",
                file,
                k,
                a.transpose().as_slice(),
                &flat(&s["mass_matrix"]),
            );
            let h = bias(&model, &mut data, &q, &qd).unwrap();
            check("nle", file, k, h.as_slice(), &vec_of(&s["nle"]));
            let g = gravity_torque(&model, &mut data, &q).unwrap();
            check(
                "gravity",
                file,
                k,
                g.as_slice(),
                &vec_of(&s["gravity_torque"]),
            );
            let qdd_aba =
                forward_dynamics(&model, &mut data, &q, &qd, &vec_of(&s["tau_aba_in"]), None)
                    .unwrap();
            check(
                "qdd_aba",
                file,
                k,
                qdd_aba.as_slice(),
                &vec_of(&s["qdd_aba"]),
            );
            let r = joint_reactions(&model, &mut data, &q, &qd, &qdd, None).unwrap();
            let got: Vec<f64> = r.iter().flat_map(|w| w.to_array()).collect();
            check(
                "joint wrench",
                file,
                k,
                &got,
                &flat(&s["joint_wrench_local"]),
            );
        }
    }
}

#[test]
fn every_sample_matches_the_reference_path() {
    for file in FILES {
        let (model, samples) = load(file);
        for (k, s) in samples.iter().enumerate() {
            let (q, qd, qdd) = (vec_of(&s["q"]), vec_of(&s["qd"]), vec_of(&s["qdd"]));
            let sol = paper::inverse_dynamics(&model, &q, &qd, &qdd, None).unwrap();
            check(
                "paper tau",
                file,
                k,
                sol.tau.as_slice(),
                &vec_of(&s["tau_rnea"]),
            );
            let got: Vec<f64> = sol.reactions.iter().flat_map(|w| w.to_array()).collect();
            check(
                "paper joint wrench",
                file,
                k,
                &got,
                &flat(&s["joint_wrench_local"]),
            );
            let a = paper::eq33_mass_matrix(&model, &q).unwrap();
            check(
                "paper A",
                file,
                k,
                a.transpose().as_slice(),
                &flat(&s["mass_matrix"]),
            );
            let qdd_fd =
                paper::forward_dynamics(&model, &q, &qd, &vec_of(&s["tau_aba_in"]), None).unwrap();
            check(
                "paper qdd",
                file,
                k,
                qdd_fd.as_slice(),
                &vec_of(&s["qdd_aba"]),
            );
        }
    }
}

#[test]
fn placements_in_files_are_not_updated() {
    let doc: Value =
        serde_json::from_str(&std::fs::read_to_string(common::data("puma560.json")).unwrap())
            .unwrap();
    let s = &doc["samples"][0];
    let p = &s["joint_placement_world"][0];
    assert_eq!(
        flat(&p["rotation"]),
        vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    );
    assert_eq!(vec_of(&p["translation"]), vec![0.0, 0.0, 0.0]);
    assert_eq!(s["joint_wrench_world"], s["joint_wrench_local"]);
    // whereas joint 1 of the PUMA sits 0.672 m above the world origin
    let model = load_model(&common::data("puma560.json"), Validation::default()).unwrap();
    let mut data = Data::new(&model);
    tellegen_dynamics::forward_kinematics(&model, &mut data, &vec_of(&s["q"])).unwrap();
    assert!((data.origin[1].z - 0.67183).abs() < 1e-9);
}

#[test]
fn puma_link_one_loads_with_a_warning_and_is_refused_under_strict() {
    let path = common::data("puma560.json");
    let model = load_model(&path, Validation::default()).unwrap();
    // link 1 (inertia about its axis only) and link 3 (0.086 > 0.066 + 0.0125)
    assert!(
        model.warnings.len() == 2
            && model.warnings[0].contains("joints[0].body.inertia_com")
            && model.warnings[1].contains("joints[2].body.inertia_com"),
        "{:?}",
        model.warnings
    );
    let err = load_model(&path, Validation { strict: true })
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("joints[0].body.inertia_com") && err.contains("triangle inequality"),
        "{err}"
    );
}
