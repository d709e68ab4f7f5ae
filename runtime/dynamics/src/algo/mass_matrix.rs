//! The mass matrix `A(q)` of (33): `A = J^T M J` summed over bodies, computed as composite
//! inertias. `A_ji = S_j . (I^c_i S_i)` where `I^c_i` is the inertia of bodies i..n: the cut-set
//! suffix sum applied to a unit acceleration of joint i.
//!
//! Two placements of the same sums, chosen by the chain length:
//!
//! Both run on the chain in *axis frames* (each joint frame turned once, at load, so that its
//! axis is `z`): a joint's transform is then a constant rotation times `Rz(q)` and `S_j . f` is
//! one component, whatever the axes.
//!
//! * **joint frames** (`n <= JOINT_FRAMES_MAX_DOF`): `I^c_i` is accumulated in joint frame i and
//!   carried to frame i-1 (`I^c_{i-1} = I_{i-1} + X_i^* I^c_i`), and the column `F_i = I^c_i S_i`
//!   is carried up the chain frame by frame, meeting each `S_j` in its own frame. No world
//!   kinematics at all, but `n(n-1)/2` wrench transforms.
//! * **world frame** (longer chains): every body's inertia is rotated into world axes about `O0`
//!   once, the suffix sum needs no transforms, and each entry is one 6-term dot product, taken
//!   for a whole column at once over the motion subspaces stored as structure of arrays.
//!
//! The crossover was measured (BENCHMARKS.md, interleaved A/B and callgrind): the joint-frame
//! form takes 0.93x the world form's time at n = 11 (0.96x the instructions), 0.97x at 12
//! (1.01x), 1.00x at 13 (1.06x) and 1.21x at 15.
//!
//! Both kernels are compiled twice, for baseline x86-64 and for AVX2 + FMA, and the better one
//! for the running CPU is picked at the first call.

use nalgebra::{DMatrix, Matrix3, Vector3};

use super::kinematics::{mul3, mulv, rotate_symmetric};
use crate::data::Data;
use crate::error::Result;
use crate::model::Model;
use crate::spatial::{Motion, RigidInertia};

/// Chains up to this many joints take the joint-frame kernel.
const JOINT_FRAMES_MAX_DOF: usize = 11;

/// `A(q)`, full symmetric, into `data.mass_matrix`.
///
/// The kernels work in axis frames (each joint frame turned so that its axis is `z`, see
/// `AxisJoint`), so the world poses of `data` (`rotation`, `origin`, ...) are not updated: call
/// [`super::forward_kinematics`] when they are needed.
pub fn mass_matrix<'d>(model: &Model, data: &'d mut Data, q: &[f64]) -> Result<&'d DMatrix<f64>> {
    super::check("q", q, model.nv())?;
    if model.nv() <= JOINT_FRAMES_MAX_DOF {
        joint_frames(model, data, q);
    } else {
        world_frame(model, data, q);
    }
    if model.has_armature() {
        for (i, c) in model.cache.iter().enumerate() {
            data.mass_matrix[(i, i)] += c.armature;
        }
    }
    Ok(&data.mass_matrix)
}

#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn joint_frames(model: &Model, data: &mut Data, q: &[f64]) {
    let n = model.nv();
    let chain = &model.axis_chain;
    // frame 0's own pose in the base is never needed (S_0 is read in frame 0)
    for ((j, &qi), (r, p)) in chain
        .iter()
        .zip(q)
        .zip(
            data.local_rotation
                .iter_mut()
                .zip(data.local_translation.iter_mut()),
        )
        .skip(1)
    {
        (*r, *p) = j.transform(qi);
    }
    // every slice cut to its known length: the indexing below then needs no bounds checks
    let (r, p) = (&data.local_rotation[..n], &data.local_translation[..n]);
    let chain = &chain[..n];
    let a = &mut data.mass_matrix.as_mut_slice()[..n * n];
    // Frame 0 only ever needs one component (`S_0 . f`) of what reaches it, so the last hop of
    // every column and of the composite inertia computes that component alone.
    // I^c_i, axis frame i, about its origin
    let mut composite = RigidInertia::ZERO;
    for i in (1..n).rev() {
        let joint = &chain[i];
        composite = composite.add(&joint.body);
        let mut f = joint.column(&composite);
        a[i * n + i] = joint.project(&f);
        for k in (1..i).rev() {
            // frame k+1 -> frame k
            f = f.to_parent(&r[k + 1], &p[k + 1]);
            let v = chain[k].project(&f);
            a[i * n + k] = v;
            a[k * n + i] = v;
        }
        let v = chain[0].project_from_child(&f, &r[1], &p[1]);
        a[i * n] = v;
        a[i] = v;
        if i > 1 {
            composite = composite.to_parent(&r[i], &p[i]);
        }
    }
    // A_00 = S_0 . (I_0 + X_1^* I^c_1) S_0
    let base = &chain[0];
    a[0] = base.project(&base.column(&base.body));
    if n > 1 {
        a[0] += base.diagonal_from_child(&composite, &r[1], &p[1]);
    }
}

#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn world_frame(model: &Model, data: &mut Data, q: &[f64]) {
    let n = model.nv();
    // world poses of the axis frames, the parent's carried along
    let (mut r_parent, mut o_parent) = (Matrix3::identity(), Vector3::zeros());
    for (i, (joint, &qi)) in model.axis_chain.iter().zip(q).enumerate() {
        let (r_rel, p_rel) = joint.transform(qi);
        let r = mul3(&r_parent, &r_rel);
        let o = o_parent + mulv(&r_parent, &p_rel);
        let z = Vector3::new(r.m13, r.m23, r.m33);
        let s = Motion::joint(joint.prismatic, &z, &o);
        data.subspace[i] = s;
        data.inertia[i] = RigidInertia::new(
            joint.mass,
            &(o + mulv(&r, &joint.com)),
            &rotate_symmetric(&r, &joint.inertia_com),
        );
        let lanes = data.subspace_lanes.as_mut_slice();
        for (c, x) in [s.ang.x, s.ang.y, s.ang.z, s.lin.x, s.lin.y, s.lin.z]
            .into_iter()
            .enumerate()
        {
            lanes[c * n + i] = x;
        }
        (r_parent, o_parent) = (r, o);
    }
    let lanes = data.subspace_lanes.as_slice();
    let (s0, rest) = lanes.split_at(n);
    let (s1, rest) = rest.split_at(n);
    let (s2, rest) = rest.split_at(n);
    let (s3, rest) = rest.split_at(n);
    let (s4, s5) = rest.split_at(n);
    let a = data.mass_matrix.as_mut_slice();
    // I^c_i, world axes, about O0
    let mut composite = RigidInertia::ZERO;
    for i in (0..n).rev() {
        composite = composite.add(&data.inertia[i]);
        let f = composite.mul(&data.subspace[i]);
        // column i, rows 0..=i: S_j . F_i, vectorised over j
        let column = a[i * n..=i * n + i]
            .iter_mut()
            .zip(&s0[..=i])
            .zip(&s1[..=i])
            .zip(&s2[..=i])
            .zip(&s3[..=i])
            .zip(&s4[..=i])
            .zip(&s5[..=i]);
        for ((((((v, w0), w1), w2), v0), v1), v2) in column {
            *v = w0 * f.ang.x
                + w1 * f.ang.y
                + w2 * f.ang.z
                + v0 * f.lin.x
                + v1 * f.lin.y
                + v2 * f.lin.z;
        }
    }
    // mirror: row i of the lower triangle is column i of the upper one
    for i in 1..n {
        let (upper, lower) = a.split_at_mut(i * n);
        for (j, v) in lower[..i].iter().enumerate() {
            upper[j * n + i] = *v;
        }
    }
}

#[cfg(all(test, feature = "sample"))]
mod tests {
    use super::*;
    use crate::sample::{random_chain, random_state};

    /// The two kernels against each other on random chains with prismatic joints, on both sides
    /// of the crossover.
    #[test]
    fn joint_frames_and_world_frame_agree() {
        for n in 1..=14 {
            for seed in 0..3u64 {
                let model = random_chain(n, 0.3, 500 + 10 * n as u64 + seed);
                let (q, _, _) = random_state(n, seed);
                let mut data = Data::new(&model);
                joint_frames(&model, &mut data, &q);
                let a = data.mass_matrix.clone();
                world_frame(&model, &mut data, &q);
                let b = &data.mass_matrix;
                let err = (&a - b).abs().max() / b.abs().max();
                assert!(
                    err < 1e-12,
                    "n = {n}, seed {seed}: relative difference {err:e}"
                );
            }
        }
    }
}
