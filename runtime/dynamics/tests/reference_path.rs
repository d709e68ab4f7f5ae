//! The fast path against the paper's reference path (section 2.2 equation by equation, dense
//! graph matrices) on random chains: torques, reactions, A, h and q'' agree to 1e-12.

mod common;

use nalgebra::{DVector, Vector3};
use tellegen_dynamics::graph::EdgeKind;
use tellegen_dynamics::sample::{random_chain, random_state, random_tree};
use tellegen_dynamics::{
    Data, EnergyGraph, ExternalWrench, Model, forward_dynamics, joint_reactions, mass_matrix, paper,
};

const TOL: f64 = 1e-12;

/// Torques, reactions, `A`, `B` and `q''` of both paths on one model, with and without loads.
fn paths_agree(model: &Model, seed: u64) {
    let n = model.nv();
    let what = &model.name;
    let mut data = Data::new(model);
    let (q, qd, qdd) = random_state(n, 100 + seed);
    let loads: Vec<ExternalWrench> = (0..n)
        .map(|i| ExternalWrench {
            force: nalgebra::Vector3::new(0.1 * i as f64, -0.2, 0.3),
            couple: nalgebra::Vector3::new(0.05, 0.01 * i as f64, -0.02),
        })
        .collect();
    for f_ext in [None, Some(loads.as_slice())] {
        let reference = paper::inverse_dynamics(model, &q, &qd, &qdd, f_ext).unwrap();
        let fast = joint_reactions(model, &mut data, &q, &qd, &qdd, f_ext)
            .unwrap()
            .to_vec();
        let tau = data.tau.clone();
        let e = common::rel_err(tau.as_slice(), reference.tau.as_slice(), 1.0);
        assert!(e < TOL, "{what}: tau {e:e}");
        for (a, b) in fast.iter().zip(&reference.reactions) {
            let e = common::rel_err(&a.to_array(), &b.to_array(), 1.0);
            assert!(e < TOL, "{what}: reaction {e:e}");
        }
        let qdd_ref = paper::forward_dynamics(model, &q, &qd, tau.as_slice(), f_ext).unwrap();
        let qdd_fast = forward_dynamics(model, &mut data, &q, &qd, tau.as_slice(), f_ext).unwrap();
        let e = common::rel_err(qdd_fast.as_slice(), qdd_ref.as_slice(), 1.0);
        assert!(e < TOL, "{what}: qdd {e:e}");
        // both recover the acceleration the torques were made for
        let e = common::rel_err(qdd_fast.as_slice(), &qdd, 1.0);
        assert!(e < 1e-11, "{what}: qdd round trip {e:e}");
    }
    let a_ref = paper::eq33_mass_matrix(model, &q).unwrap();
    let a = mass_matrix(model, &mut data, &q).unwrap();
    let e = common::rel_err(a.as_slice(), a_ref.as_slice(), 1.0);
    assert!(e < TOL, "{what}: A {e:e}");
    let tau0 = DVector::zeros(n);
    let b = paper::eq35_right_hand_side(model, &q, &qd, tau0.as_slice(), None).unwrap();
    let h = tellegen_dynamics::bias(model, &mut data, &q, &qd).unwrap();
    let e = common::rel_err((-h).as_slice(), b.as_slice(), 1.0);
    assert!(e < TOL, "{what}: B {e:e}");
}

#[test]
fn fast_and_reference_paths_agree() {
    for n in 1..=12 {
        for seed in 0..3u64 {
            paths_agree(&random_chain(n, 0.35, 31 * n as u64 + seed), seed);
        }
    }
}

/// The same on trees: the reference path runs on the tree's graph matrices, the fast path by
/// its tree kernels; random trees of 2 to 24 joints (several on the base among them).
#[test]
fn fast_and_reference_paths_agree_on_trees() {
    let mut several_roots = 0;
    for n in [2, 3, 5, 8, 13, 24] {
        for seed in 0..4u64 {
            let model = random_tree(n, 0.35, 77 * n as u64 + seed);
            several_roots +=
                usize::from(model.joints.iter().filter(|j| j.parent.is_none()).count() > 1);
            paths_agree(&model, seed);
        }
    }
    assert!(
        several_roots > 0,
        "no tree with a second joint on the base was drawn"
    );
}

/// Kirchhoff's laws on the computed variables, with the full incidence matrix: every vertex
/// balances its through variables (G_p exactly; G_r with the connection moments at the mass
/// centres), every chord's across variable is head minus tail, and the orthogonality principle
/// (Tellegen's theorem) holds: the across rates are orthogonal to the through variables over
/// all edges of G_p, and over G_r up to the power of the connection moments.
#[test]
fn graph_variables_satisfy_the_cut_set_and_circuit_equations() {
    let models = [
        random_chain(5, 0.4, 8),
        random_tree(9, 0.4, 8),
        random_tree(13, 0.3, 3),
    ];
    for model in &models {
        let n = model.nv();
        let (q, qd, qdd) = random_state(n, 3);
        let g = EnergyGraph::of(model);
        let v = paper::inverse_dynamics(model, &q, &qd, &qdd, None)
            .unwrap()
            .variables;
        let inc = g.incidence();
        // the connection moments rho x Y_c^p, entering G_r's cut-sets through P*
        let connection: Vec<Vector3<f64>> = v
            .x_c_p
            .iter()
            .zip(&v.y_c_p)
            .map(|(r, y)| r.cross(y))
            .collect();
        let p_star = g.p_star();
        let through_p: Vec<_> = v.y_b_p.iter().chain(&v.y_c_p).chain(&v.y_e_p).collect();
        let through_r: Vec<_> = v.y_b_r.iter().chain(&v.y_c_r).chain(&v.y_e_r).collect();
        for r in 1..g.vertex_count() {
            let cut = |through: &[&Vector3<f64>]| -> Vector3<f64> {
                (0..g.edge_count()).map(|j| through[j] * inc[(r, j)]).sum()
            };
            let sum = cut(&through_p);
            assert!(sum.norm() < 1e-12, "{}: G_p vertex {r}: {sum}", model.name);
            let moments: Vector3<f64> = (0..connection.len())
                .map(|k| connection[k] * p_star[(r - 1, k)])
                .sum();
            let sum = cut(&through_r) + moments;
            assert!(sum.norm() < 1e-12, "{}: G_r vertex {r}: {sum}", model.name);
        }
        let reaction_chords = g.edges.iter().filter(|e| e.kind == EdgeKind::ReactionChord);
        for (k, e) in reaction_chords.enumerate() {
            let d = v.x_b_p[e.head - 1] - v.x_b_p[e.tail - 1];
            assert!((d - v.x_c_p[k]).norm() < 1e-12);
            let dw = v.xd_b_r[e.head - 1] - v.xd_b_r[e.tail - 1];
            assert!((dw - v.xd_c_r[k]).norm() < 1e-12);
            let dv = v.xd_b_p[e.head - 1] - v.xd_b_p[e.tail - 1];
            assert!((dv - v.xd_c_p[k]).norm() < 1e-12);
        }
        // orthogonality: an external chord O0 -> C_i moves with C_i
        let rates = |b: &[Vector3<f64>], c: &[Vector3<f64>]| -> Vec<Vector3<f64>> {
            let external = (0..n).map(|i| b[2 * i + 1]);
            b.iter().chain(c).copied().chain(external).collect()
        };
        let power = |x: &[Vector3<f64>], y: &[&Vector3<f64>]| -> (f64, f64) {
            let terms = x.iter().zip(y).map(|(x, y)| x.dot(y));
            (terms.clone().sum(), terms.map(f64::abs).sum())
        };
        let (p_p, scale_p) = power(&rates(&v.xd_b_p, &v.xd_c_p), &through_p);
        assert!(
            p_p.abs() < 1e-12 * scale_p,
            "{}: G_p power {p_p:e}",
            model.name
        );
        let connection_power: f64 = (0..connection.len())
            .map(|k| {
                let w: Vector3<f64> = (0..2 * n).map(|r| v.xd_b_r[r] * p_star[(r, k)]).sum();
                w.dot(&connection[k])
            })
            .sum();
        let (p_r, scale_r) = power(&rates(&v.xd_b_r, &v.xd_c_r), &through_r);
        assert!(
            (p_r - connection_power).abs() < 1e-12 * scale_r,
            "{}: G_r power {p_r:e}, connection {connection_power:e}",
            model.name
        );
    }
}
