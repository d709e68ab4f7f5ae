//! The fast path against an independent recursive Newton-Euler on random chains n = 1..30 with
//! mixed revolute/prismatic joints, random axes, placements, centres of mass and full inertias.

mod common;

use nalgebra::{DVector, Vector3};
use tellegen_dynamics::sample::{random_chain, random_state};
use tellegen_dynamics::{
    Data, bias, forward_dynamics, inverse_dynamics, joint_reactions, mass_matrix,
};

const TOL: f64 = 1e-10;

#[test]
fn inverse_dynamics_and_reactions_match_independent_rnea() {
    for n in 1..=30 {
        for seed in 0..4u64 {
            let model = random_chain(n, 0.3, 1000 * n as u64 + seed);
            let mut data = Data::new(&model);
            let (q, qd, qdd) = random_state(n, seed);
            let reference = common::rnea(&model, &q, &qd, &qdd);
            let tau = inverse_dynamics(&model, &mut data, &q, &qd, &qdd, None)
                .unwrap()
                .clone();
            let e = common::rel_err(tau.as_slice(), reference.tau.as_slice(), 1e-3);
            assert!(e < TOL, "n = {n}, seed {seed}: torque relative error {e:e}");
            let reactions = joint_reactions(&model, &mut data, &q, &qd, &qdd, None).unwrap();
            for (i, w) in reactions.iter().enumerate() {
                let want: Vec<f64> = reference.force[i]
                    .iter()
                    .chain(reference.moment[i].iter())
                    .copied()
                    .collect();
                let e = common::rel_err(&w.to_array(), &want, 1e-3);
                assert!(
                    e < TOL,
                    "n = {n}, seed {seed}, joint {i}: reaction relative error {e:e}"
                );
            }
        }
    }
}

#[test]
fn mass_matrix_bias_and_forward_dynamics_match_independent_rnea() {
    for n in 1..=30 {
        let model = random_chain(n, 0.3, 77 + n as u64);
        let mut data = Data::new(&model);
        let (q, qd, _) = random_state(n, 5 + n as u64);
        let a_ref = common::mass_matrix(&model, &q);
        let a = mass_matrix(&model, &mut data, &q).unwrap().clone();
        let e = common::rel_err(a.as_slice(), a_ref.as_slice(), 1e-3);
        assert!(e < TOL, "n = {n}: mass matrix relative error {e:e}");
        let zero = vec![0.0; n];
        let h_ref = common::rnea(&model, &q, &qd, &zero).tau;
        let h = bias(&model, &mut data, &q, &qd).unwrap().clone();
        assert!(
            common::rel_err(h.as_slice(), h_ref.as_slice(), 1e-3) < TOL,
            "n = {n}: bias"
        );
        // forward dynamics: tau = A qdd + h for a known qdd, then recover it
        let qdd_true = DVector::from_fn(n, |i, _| ((i * 7 % 11) as f64 - 5.0) * 0.7);
        let tau = &a_ref * &qdd_true + &h_ref;
        let qdd = forward_dynamics(&model, &mut data, &q, &qd, tau.as_slice(), None).unwrap();
        let cond = a_ref.clone().svd(false, false).singular_values;
        let kappa = cond.max() / cond.min();
        let e = common::rel_err(qdd.as_slice(), qdd_true.as_slice(), 1.0);
        assert!(
            e < TOL.max(1e-15 * kappa * 100.0),
            "n = {n}: forward dynamics relative error {e:e} (cond {kappa:e})"
        );
    }
}

#[test]
fn external_loads_enter_like_a_point_force() {
    // A force F at the COM of the last body and a couple T: the independent check is the
    // Jacobian transpose, T_ext = J_c^T F + J_w^T T, obtained from two inverse dynamics calls.
    let n = 6;
    let model = random_chain(n, 0.3, 4242);
    let mut data = Data::new(&model);
    let (q, qd, qdd) = random_state(n, 9);
    let free = inverse_dynamics(&model, &mut data, &q, &qd, &qdd, None)
        .unwrap()
        .clone();
    let mut loads = vec![tellegen_dynamics::ExternalWrench::default(); n];
    loads[n - 1].force = Vector3::new(1.0, -2.0, 0.5);
    loads[n - 1].couple = Vector3::new(0.3, 0.2, -0.1);
    let loaded = inverse_dynamics(&model, &mut data, &q, &qd, &qdd, Some(&loads))
        .unwrap()
        .clone();
    // the same load as an equivalent extra gravity on a point mass is hard to set up; instead use
    // the reference path, which forms the load on the external chord of (24)
    let paper =
        tellegen_dynamics::paper::inverse_dynamics(&model, &q, &qd, &qdd, Some(&loads)).unwrap();
    assert!(common::rel_err(loaded.as_slice(), paper.tau.as_slice(), 1e-3) < 1e-12);
    assert!(
        (loaded - free).norm() > 1e-3,
        "the load must change the torques"
    );
}
