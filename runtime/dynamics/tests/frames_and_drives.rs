//! The algorithms against each other on random chains and trees with rotor inertias (armature)
//! and frames hung anywhere, without any outside oracle (`vendor_models.rs` has Pinocchio's):
//! `T = A q'' + h`, forward dynamics inverts it, `A^-1 A = 1`, the kinetic energy is
//! `q'^T A q' / 2`, the orthogonality residual vanishes with the rotors as branches; a frame's
//! Jacobian is the derivative of its placement and maps `q'` to its velocity in all three
//! references; the centre-of-mass Jacobian is the derivative of the centre of mass.

use nalgebra::{DMatrix, DVector, Isometry3, Translation3, UnitQuaternion, Vector3};
use tellegen_dynamics::sample::{random_chain, random_state, random_tree};
use tellegen_dynamics::{
    Data, Frame, FrameKind, LANES, Model, Reference, bias, center_of_mass, center_of_mass_jacobian,
    forward_dynamics, forward_kinematics, frame_jacobian, frame_placement, frame_velocity,
    inverse_dynamics, inverse_dynamics_batch, inverse_mass_matrix, kinetic_energy, mass_matrix,
    power_balance,
};

/// A random chain (even seeds) or tree (odd seeds) with rotors on every joint.
fn model(n: usize, seed: u64) -> Model {
    let base = if seed.is_multiple_of(2) {
        random_chain(n, 0.3, seed)
    } else {
        random_tree(n, 0.3, seed)
    };
    let armature: Vec<f64> = (0..n).map(|i| 0.05 + 0.1 * i as f64).collect();
    base.with_joint_values("test", tellegen_dynamics::JointValue::Armature, &armature)
        .unwrap()
}

fn frames(model: &Model) -> Vec<Frame> {
    let mut f = Vec::new();
    for i in 0..model.nv() {
        let k = i as f64;
        f.push(Frame {
            name: format!("side{i}"),
            kind: FrameKind::FixedJoint,
            parent: Some(i),
            placement: Isometry3::from_parts(
                Translation3::new(0.1 + 0.01 * k, -0.2, 0.05 * k),
                UnitQuaternion::from_euler_angles(0.3, -0.2 + 0.1 * k, 1.1),
            ),
        });
    }
    f
}

#[test]
fn rotors_enter_inverse_and_forward_dynamics_mass_matrix_energy_and_power_balance() {
    for n in [1, 3, 6, 9, 14] {
        for seed in 0..3 {
            let model = model(n, 40 + seed);
            let mut data = Data::new(&model);
            let (q, qd, qdd) = random_state(n, seed);
            let tau = inverse_dynamics(&model, &mut data, &q, &qd, &qdd, None)
                .unwrap()
                .clone();
            let a = mass_matrix(&model, &mut data, &q).unwrap().clone();
            let h = bias(&model, &mut data, &q, &qd).unwrap().clone();
            let (qdd_v, qd_v) = (
                DVector::from_column_slice(&qdd),
                DVector::from_column_slice(&qd),
            );
            let scale = tau.amax().max(1.0);
            assert!(
                (&a * &qdd_v + &h - &tau).amax() < 1e-10 * scale,
                "n = {n}: T = A q'' + h"
            );
            let back = forward_dynamics(&model, &mut data, &q, &qd, tau.as_slice(), None).unwrap();
            assert!((back - &qdd_v).amax() < 1e-8 * qdd_v.amax(), "n = {n}: ABA");
            let minv = inverse_mass_matrix(&model, &mut data, &q).unwrap();
            let eye = minv * &a;
            assert!(
                (eye - DMatrix::identity(n, n)).amax() < 1e-9,
                "n = {n}: A^-1 A = 1"
            );
            let ke = kinetic_energy(&model, &mut data, &q, &qd).unwrap();
            let want = 0.5 * qd_v.dot(&(&a * &qd_v));
            assert!((ke - want).abs() < 1e-12 * want.max(1.0), "n = {n}: energy");
            let pb = power_balance(&model, &mut data, &q, &qd, &qdd, tau.as_slice(), None).unwrap();
            assert!(pb.rotors != 0.0 && pb.relative < 1e-12, "n = {n}: {pb:?}");
            // without the rotors the same torques leave exactly their power unexplained
            let bare = if seed.is_multiple_of(2) {
                random_chain(n, 0.3, 40 + seed)
            } else {
                random_tree(n, 0.3, 40 + seed)
            };
            let pb0 = power_balance(&bare, &mut data, &q, &qd, &qdd, tau.as_slice(), None).unwrap();
            assert!(
                (pb0.residual + pb.rotors).abs() < 1e-9 * scale,
                "n = {n}: {pb0:?}"
            );
        }
    }
}

/// Placement at `q`, as (rotation, translation).
fn pose(model: &Model, data: &mut Data, q: &[f64], frame: usize) -> Isometry3<f64> {
    forward_kinematics(model, data, q).unwrap();
    frame_placement(model, data, frame).unwrap()
}

#[test]
fn frame_jacobians_are_the_derivatives_of_the_placements_and_give_the_velocities() {
    let eps = 1e-6;
    for n in [2, 5, 8, 9] {
        // the random chain's own frames (joints, tool) plus the side frames
        let mut model = model(n, 70 + n as u64);
        let extra = frames(&model);
        model.frames.extend(extra);
        let mut data = Data::new(&model);
        let (q, qd, _) = random_state(n, 9);
        for frame in 0..model.frames.len() {
            let name = &model.frames[frame].name;
            let p0 = pose(&model, &mut data, &q, frame);
            // finite differences, world-aligned at the frame origin: (dp/dq, dθ/dq)
            let mut fd = DMatrix::zeros(6, n);
            for j in 0..n {
                let mut qp = q.clone();
                qp[j] += eps;
                let p1 = pose(&model, &mut data, &qp, frame);
                let dp = (p1.translation.vector - p0.translation.vector) / eps;
                let dr = (p1.rotation * p0.rotation.inverse()).scaled_axis() / eps;
                fd.view_mut((0, j), (3, 1)).copy_from(&dp);
                fd.view_mut((3, j), (3, 1)).copy_from(&dr);
            }
            let j_lwa = frame_jacobian(&model, &mut data, &q, frame, Reference::LocalWorldAligned)
                .unwrap()
                .clone();
            assert!(
                (&j_lwa - &fd).amax() < 1e-5,
                "n = {n}, frame {name}: Jacobian vs finite differences\n{j_lwa}\n{fd}"
            );
            let r = p0.rotation.to_rotation_matrix().into_inner();
            let o = p0.translation.vector;
            let qd_v = DVector::from_column_slice(&qd);
            for reference in [
                Reference::World,
                Reference::Local,
                Reference::LocalWorldAligned,
            ] {
                let j = frame_jacobian(&model, &mut data, &q, frame, reference)
                    .unwrap()
                    .clone();
                let v = frame_velocity(&model, &mut data, &q, &qd, frame, reference).unwrap();
                let jv = &j * &qd_v;
                let got = Vector3::new(jv[0], jv[1], jv[2]);
                let ang = Vector3::new(jv[3], jv[4], jv[5]);
                assert!(
                    (got - v.linear).norm() < 1e-12 && (ang - v.angular).norm() < 1e-12,
                    "n = {n}, frame {name}, {reference:?}: J q' = v"
                );
                // the references are one twist seen three ways
                let (lin_o, w) = (
                    j_lwa.fixed_rows::<3>(0) * &qd_v,
                    j_lwa.fixed_rows::<3>(3) * &qd_v,
                );
                let (lin_o, w) = (
                    Vector3::from_column_slice(lin_o.as_slice()),
                    Vector3::from_column_slice(w.as_slice()),
                );
                let want = match reference {
                    Reference::World => (lin_o - w.cross(&o), w),
                    Reference::Local => (r.transpose() * lin_o, r.transpose() * w),
                    Reference::LocalWorldAligned => (lin_o, w),
                };
                assert!(
                    (v.linear - want.0).norm() < 1e-12 && (v.angular - want.1).norm() < 1e-12,
                    "n = {n}, frame {name}, {reference:?}: reference change"
                );
            }
        }
    }
}

#[test]
fn the_centre_of_mass_jacobian_is_the_derivative_of_the_centre_of_mass() {
    let eps = 1e-6;
    for n in [1, 4, 7, 10] {
        let model = model(n, 90 + n as u64);
        let mut data = Data::new(&model);
        let (q, _, _) = random_state(n, 3);
        let c0 = center_of_mass(&model, &mut data, &q).unwrap();
        let mut fd = DMatrix::zeros(3, n);
        for j in 0..n {
            let mut qp = q.clone();
            qp[j] += eps;
            let c1 = center_of_mass(&model, &mut data, &qp).unwrap();
            fd.view_mut((0, j), (3, 1)).copy_from(&((c1 - c0) / eps));
        }
        let jc = center_of_mass_jacobian(&model, &mut data, &q).unwrap();
        assert!((jc - &fd).amax() < 1e-5, "n = {n}\n{jc}\n{fd}");
    }
}

/// Our algorithms need parents before children only, not Pinocchio's depth-first numbering
/// (each subtree contiguous): joint 3 hangs from joint 1 after joint 2 hung from joint 0.
#[test]
fn a_tree_numbered_out_of_depth_first_order_is_consistent() {
    let base = random_chain(6, 0.3, 11);
    let parents = [None, Some(0), Some(0), Some(1), Some(2), Some(1)];
    let joints = base
        .joints
        .iter()
        .zip(parents)
        .map(|(j, parent)| tellegen_dynamics::Joint {
            parent,
            ..j.clone()
        })
        .collect();
    let model = Model::new("out-of-order", joints, base.gravity, base.tool);
    assert!(!model.is_chain());
    let mut data = Data::new(&model);
    let (q, qd, qdd) = random_state(6, 5);
    let tau = inverse_dynamics(&model, &mut data, &q, &qd, &qdd, None)
        .unwrap()
        .clone();
    let a = mass_matrix(&model, &mut data, &q).unwrap().clone();
    // joints 2 and 3 are in different branches: no coupling
    assert_eq!(a[(2, 3)], 0.0);
    assert!(a[(0, 3)] != 0.0 && a[(1, 5)] != 0.0);
    let h = bias(&model, &mut data, &q, &qd).unwrap().clone();
    let qdd_v = DVector::from_column_slice(&qdd);
    assert!((&a * &qdd_v + &h - &tau).amax() < 1e-10 * tau.amax().max(1.0));
    let back = forward_dynamics(&model, &mut data, &q, &qd, tau.as_slice(), None).unwrap();
    assert!((back - &qdd_v).amax() < 1e-8 * qdd_v.amax());
    let minv = inverse_mass_matrix(&model, &mut data, &q).unwrap();
    assert!((minv * &a - DMatrix::identity(6, 6)).amax() < 1e-9);
}

/// The batch kernel (axis frames, [`LANES`] states per instruction) against the single call
/// (world frame, one state) on chains and trees with rotors, prismatic joints among them, at a
/// count of states that leaves the last pass part empty; and its errors.
#[test]
fn the_batch_is_the_single_call_at_every_state() {
    for n in [1, 2, 6, 7, 14, 30] {
        for seed in 0..4 {
            let model = model(n, 90 + seed);
            let mut data = Data::new(&model);
            let states = 2 * LANES + 3;
            let (mut q, mut qd, mut qdd) = (Vec::new(), Vec::new(), Vec::new());
            for k in 0..states {
                let (a, b, c) = random_state(n, 1000 * seed + k as u64);
                q.extend(a.iter().map(|x| 3.0 * x));
                qd.extend(b);
                qdd.extend(c);
            }
            let mut tau = vec![f64::NAN; states * n];
            inverse_dynamics_batch(&model, &mut data, &q, &qd, &qdd, &mut tau).unwrap();
            for k in 0..states {
                let row = k * n..(k + 1) * n;
                let (q, qd, qdd) = (&q[row.clone()], &qd[row.clone()], &qdd[row.clone()]);
                let want = inverse_dynamics(&model, &mut data, q, qd, qdd, None).unwrap();
                let scale = want.amax().max(1.0);
                for (i, (got, want)) in tau[row.clone()].iter().zip(want.iter()).enumerate() {
                    assert!(
                        (got - want).abs() <= 1e-12 * scale,
                        "n = {n}, seed {seed}, state {k}, joint {i}: {got} against {want}"
                    );
                }
            }
        }
    }
    let model = model(3, 1);
    let mut data = Data::new(&model);
    let (q, mut tau) = (vec![0.0; 6], vec![0.0; 6]);
    let e = inverse_dynamics_batch(&model, &mut data, &q, &q[..5], &q, &mut tau).unwrap_err();
    assert_eq!(
        e.to_string(),
        "argument `qd` has length 5: 2 states of a model with 3 degrees of freedom take 6 values"
    );
    let mut qdd = q.clone();
    qdd[4] = f64::INFINITY;
    let e = inverse_dynamics_batch(&model, &mut data, &q, &q, &qdd, &mut tau).unwrap_err();
    assert!(e.to_string().contains("qdd"), "{e}");
    assert!(inverse_dynamics_batch(&model, &mut data, &[], &[], &[], &mut []).is_ok());
}
