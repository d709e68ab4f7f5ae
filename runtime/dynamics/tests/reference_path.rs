//! The fast path against the paper's reference path (section 2.2 equation by equation, dense
//! graph matrices) on random chains: torques, reactions, A, h and q'' agree to 1e-12.

mod common;

use nalgebra::DVector;
use tellegen_dynamics::sample::{random_chain, random_state};
use tellegen_dynamics::{
    Data, ExternalWrench, forward_dynamics, joint_reactions, mass_matrix, paper,
};

const TOL: f64 = 1e-12;

#[test]
fn fast_and_reference_paths_agree() {
    for n in 1..=12 {
        for seed in 0..3u64 {
            let model = random_chain(n, 0.35, 31 * n as u64 + seed);
            let mut data = Data::new(&model);
            let (q, qd, qdd) = random_state(n, 100 + seed);
            let loads: Vec<ExternalWrench> = (0..n)
                .map(|i| ExternalWrench {
                    force: nalgebra::Vector3::new(0.1 * i as f64, -0.2, 0.3),
                    couple: nalgebra::Vector3::new(0.05, 0.01 * i as f64, -0.02),
                })
                .collect();
            for f_ext in [None, Some(loads.as_slice())] {
                let reference = paper::inverse_dynamics(&model, &q, &qd, &qdd, f_ext).unwrap();
                let fast = joint_reactions(&model, &mut data, &q, &qd, &qdd, f_ext)
                    .unwrap()
                    .to_vec();
                let tau = data.tau.clone();
                let e = common::rel_err(tau.as_slice(), reference.tau.as_slice(), 1.0);
                assert!(e < TOL, "n = {n}: tau {e:e}");
                for (a, b) in fast.iter().zip(&reference.reactions) {
                    let e = common::rel_err(&a.to_array(), &b.to_array(), 1.0);
                    assert!(e < TOL, "n = {n}: reaction {e:e}");
                }
                let qdd_ref =
                    paper::forward_dynamics(&model, &q, &qd, tau.as_slice(), f_ext).unwrap();
                let qdd_fast =
                    forward_dynamics(&model, &mut data, &q, &qd, tau.as_slice(), f_ext).unwrap();
                let e = common::rel_err(qdd_fast.as_slice(), qdd_ref.as_slice(), 1.0);
                assert!(e < TOL, "n = {n}: qdd {e:e}");
                // both recover the acceleration the torques were made for
                let e = common::rel_err(qdd_fast.as_slice(), &qdd, 1.0);
                assert!(e < 1e-11, "n = {n}: qdd round trip {e:e}");
            }
            let a_ref = paper::eq33_mass_matrix(&model, &q).unwrap();
            let a = mass_matrix(&model, &mut data, &q).unwrap();
            let e = common::rel_err(a.as_slice(), a_ref.as_slice(), 1.0);
            assert!(e < TOL, "n = {n}: A {e:e}");
            let tau0 = DVector::zeros(n);
            let b = paper::eq35_right_hand_side(&model, &q, &qd, tau0.as_slice(), None).unwrap();
            let h = tellegen_dynamics::bias(&model, &mut data, &q, &qd).unwrap();
            let e = common::rel_err((-h).as_slice(), b.as_slice(), 1.0);
            assert!(e < TOL, "n = {n}: B {e:e}");
        }
    }
}

#[test]
fn graph_variables_satisfy_the_cut_set_and_circuit_equations() {
    // Kirchhoff's laws on the computed variables, with the full incidence matrix: every vertex
    // balances its through variables (G_p exactly; G_r with the connection moments at the mass
    // centres), and every chord's across variable is head minus tail.
    let n = 5;
    let model = random_chain(n, 0.4, 8);
    let (q, qd, qdd) = random_state(n, 3);
    let g = tellegen_dynamics::EnergyGraph::new(n);
    let v = paper::inverse_dynamics(&model, &q, &qd, &qdd, None)
        .unwrap()
        .variables;
    let inc = g.incidence();
    let through_p: Vec<_> = v.y_b_p.iter().chain(&v.y_c_p).chain(&v.y_e_p).collect();
    for r in 1..g.vertex_count() {
        let sum: nalgebra::Vector3<f64> = (0..g.edge_count())
            .map(|j| through_p[j] * inc[(r, j)])
            .sum();
        assert!(sum.norm() < 1e-12, "G_p vertex {r}: {sum}");
    }
    for (k, e) in g
        .edges
        .iter()
        .filter(|e| e.kind == tellegen_dynamics::graph::EdgeKind::ReactionChord)
        .enumerate()
    {
        let d = v.x_b_p[e.head - 1] - v.x_b_p[e.tail - 1];
        assert!((d - v.x_c_p[k]).norm() < 1e-12);
        let dw = v.xd_b_r[e.head - 1] - v.xd_b_r[e.tail - 1];
        assert!((dw - v.xd_c_r[k]).norm() < 1e-12);
        let dv = v.xd_b_p[e.head - 1] - v.xd_b_p[e.tail - 1];
        assert!((dv - v.xd_c_p[k]).norm() < 1e-12);
    }
}
