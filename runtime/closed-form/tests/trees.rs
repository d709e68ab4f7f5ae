//! The closed form of trees with several joints on the base (two arms on one base, a hand of
//! fingers), prismatic joints among them: the derived expression graph, evaluated node by node
//! at random states (random first coordinate included), agrees with the numeric core to 1e-12
//! for the torques, `A`, `B` and the reactions. The generated code of a tree (the Panda) is
//! tested in `generated_rust.rs` and `generated_c.rs`; this covers the trees no file ships.

mod common;

use common::rel_err;
use tellegen_closed_form::expr::Node;
use tellegen_closed_form::{ClosedForm, Options, Symbol, derive};
use tellegen_dynamics::sample::{random_state, random_tree};
use tellegen_dynamics::{Data, Model, bias, inverse_dynamics, joint_reactions, mass_matrix};

/// Every node's value at one state.
fn evaluate(cf: &ClosedForm, q: &[f64], qd: &[f64], qdd: &[f64], tau: &[f64]) -> Vec<f64> {
    let atom = |a: u32| match *cf.symbols.get(a) {
        Symbol::Cos { joint } => q[joint].cos(),
        Symbol::Sin { joint } => q[joint].sin(),
        Symbol::Position { joint } => q[joint],
        Symbol::Velocity { joint } => qd[joint],
        Symbol::Acceleration { joint } => qdd[joint],
        Symbol::Drive { joint } => tau[joint],
        Symbol::Parameter { value, .. } => value,
    };
    let mut v: Vec<f64> = Vec::with_capacity(cf.arena.nodes().len());
    for node in cf.arena.nodes() {
        let x = match *node {
            Node::Const(bits) => f64::from_bits(bits),
            Node::Atom(a) => atom(a),
            Node::Add(a, b) => v[a as usize] + v[b as usize],
            Node::Mul(a, b) => v[a as usize] * v[b as usize],
            Node::Neg(a) => -v[a as usize],
        };
        v.push(x);
    }
    v
}

fn agrees(model: &Model) {
    let n = model.nv();
    let cf = derive(model, &Options::default()).unwrap();
    let mut data = Data::new(model);
    for seed in 0..10 {
        let (q, qd, qdd) = random_state(n, 70 + seed);
        let tau: Vec<f64> = qdd.iter().map(|x| 0.3 * x).collect();
        let v = evaluate(&cf, &q, &qd, &qdd, &tau);
        let of = |ids: &[u32]| -> Vec<f64> { ids.iter().map(|&k| v[k as usize]).collect() };
        let t = inverse_dynamics(model, &mut data, &q, &qd, &qdd, None)
            .unwrap()
            .clone();
        assert!(
            rel_err(&of(&cf.tau), t.as_slice()) < 1e-12,
            "{}: torques",
            model.name
        );
        let a = mass_matrix(model, &mut data, &q).unwrap().transpose();
        assert!(
            rel_err(&of(&cf.mass_matrix), a.as_slice()) < 1e-12,
            "{}: A",
            model.name
        );
        let h = bias(model, &mut data, &q, &qd).unwrap().clone();
        let b: Vec<f64> = tau.iter().zip(&h).map(|(t, h)| t - h).collect();
        assert!(rel_err(&of(&cf.rhs), &b) < 1e-12, "{}: B", model.name);
        let r: Vec<f64> = joint_reactions(model, &mut data, &q, &qd, &qdd, None)
            .unwrap()
            .iter()
            .flat_map(|w| w.to_array())
            .collect();
        let ids: Vec<u32> = cf.reactions.iter().flatten().copied().collect();
        assert!(rel_err(&of(&ids), &r) < 1e-12, "{}: reactions", model.name);
    }
}

#[test]
fn closed_forms_of_trees_with_several_joints_on_the_base_agree_with_the_numeric_core() {
    // random trees of 4 to 12 joints, prismatic joints among them
    for (n, seed) in [(4, 3), (6, 11), (9, 5), (12, 8)] {
        let model = random_tree(n, 0.3, 900 + seed);
        assert!(!model.is_chain(), "{}: a tree", model.name);
        agrees(&model);
    }
    // two arms on one base: the same 3-joint chain twice, both on the base
    let arm = random_tree(3, 0.0, 1);
    let mut joints = arm.joints.clone();
    joints[1].parent = Some(0);
    joints[2].parent = Some(1);
    let mut second = joints.clone();
    second[0].parent = None;
    second[1].parent = Some(3);
    second[2].parent = Some(4);
    joints.extend(second);
    let two_arms = Model::new("two-arms", joints, arm.gravity, arm.tool);
    let roots = two_arms
        .joints
        .iter()
        .filter(|j| j.parent.is_none())
        .count();
    assert_eq!(roots, 2);
    agrees(&two_arms);
}
