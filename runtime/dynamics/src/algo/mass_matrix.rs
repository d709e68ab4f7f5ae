//! The mass matrix `A(q)` of (33): `A = J^T M J` summed over bodies, computed as composite
//! inertias. `A_ji = S_j . (I^c_i S_i)` where `I^c_i` is the inertia of bodies i..n: the cut-set
//! suffix sum applied to a unit acceleration of joint i.
//!
//! Two placements of the same sums, chosen by the chain length:
//!
//! * **joint frames** (`n <= JOINT_FRAMES_MAX_DOF`): `I^c_i` is accumulated in joint frame i and
//!   carried to frame i-1 (`I^c_{i-1} = I_{i-1} + X_i^* I^c_i`), and the column `F_i = I^c_i S_i`
//!   is carried up the chain frame by frame, meeting each `S_j` in its own frame. No world
//!   kinematics at all, but `n(n-1)/2` wrench transforms.
//! * **world frame** (longer chains): every body's inertia is rotated into world axes about `O0`
//!   once, the suffix sum needs no transforms, and each entry is one 6-term dot product, taken
//!   for a whole column at once over the motion subspaces stored as structure of arrays.
//!
//! The crossover was measured (BENCHMARKS.md): the joint-frame form takes 0.66x the world form's
//! time at n = 3, 0.75x at n = 6, 0.83x at n = 7, 0.98x at n = 9 and 1.14x at n = 12.
//!
//! Both kernels are compiled twice, for baseline x86-64 and for AVX2 + FMA, and the better one
//! for the running CPU is picked at the first call.

use nalgebra::DMatrix;

use super::kinematics::{joint_transform, update_inertia, update_joint};
use crate::data::Data;
use crate::error::Result;
use crate::model::{JointMotion, Model};
use crate::spatial::{Force, Motion, RigidInertia};

/// Chains up to this many joints take the joint-frame kernel.
const JOINT_FRAMES_MAX_DOF: usize = 8;

/// `A(q)`, full symmetric, into `data.mass_matrix`.
///
/// Of the other fields of `data` only the kinematics scratch changes; the world-frame poses
/// (`rotation`, `origin`, ...) are updated only for chains longer than eight joints, so call
/// [`super::forward_kinematics`] when they are needed.
pub fn mass_matrix<'d>(model: &Model, data: &'d mut Data, q: &[f64]) -> Result<&'d DMatrix<f64>> {
    super::check("q", q, model.nv())?;
    if model.nv() <= JOINT_FRAMES_MAX_DOF {
        joint_frames(model, data, q);
    } else {
        world_frame(model, data, q);
    }
    Ok(&data.mass_matrix)
}

/// `S_j . f` with `S_j` and `f` in joint frame j; a DH joint's `S_j` picks one component.
#[inline(always)]
fn project(motion: JointMotion, s: &Motion, f: &Force) -> f64 {
    match motion {
        JointMotion::RevoluteZ => f.ang.z,
        _ => s.dot(f),
    }
}

#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn joint_frames(model: &Model, data: &mut Data, q: &[f64]) {
    let n = model.nv();
    for ((c, &qi), (r, p)) in model.cache.iter().zip(q).zip(
        data.local_rotation
            .iter_mut()
            .zip(data.local_translation.iter_mut()),
    ) {
        (*r, *p) = joint_transform(c, qi);
    }
    let a = data.mass_matrix.as_mut_slice();
    // I^c_i, joint frame i, about its origin
    let mut composite = RigidInertia::ZERO;
    for i in (0..n).rev() {
        let c = &model.cache[i];
        composite = composite.add(&c.body_local);
        let mut f = composite.mul(&c.subspace_local);
        a[i * n + i] = project(c.motion, &c.subspace_local, &f);
        for j in (0..i).rev() {
            // frame j+1 -> frame j
            f = f.to_parent(&data.local_rotation[j + 1], &data.local_translation[j + 1]);
            let cj = &model.cache[j];
            let v = project(cj.motion, &cj.subspace_local, &f);
            a[i * n + j] = v;
            a[j * n + i] = v;
        }
        if i > 0 {
            composite = composite.to_parent(&data.local_rotation[i], &data.local_translation[i]);
        }
    }
}

#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn world_frame(model: &Model, data: &mut Data, q: &[f64]) {
    let n = model.nv();
    for (i, &qi) in q.iter().enumerate() {
        update_joint(model, data, i, qi);
        update_inertia(model, data, i);
        let s = &data.subspace[i];
        let lanes = data.subspace_lanes.as_mut_slice();
        for (c, x) in [s.ang.x, s.ang.y, s.ang.z, s.lin.x, s.lin.y, s.lin.z]
            .into_iter()
            .enumerate()
        {
            lanes[c * n + i] = x;
        }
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
    data.mass_matrix.fill_lower_triangle_with_upper_triangle();
}

#[cfg(all(test, feature = "sample"))]
mod tests {
    use super::*;
    use crate::sample::{random_chain, random_state};

    /// The two kernels against each other on random chains with prismatic joints, on both sides
    /// of the crossover.
    #[test]
    fn joint_frames_and_world_frame_agree() {
        for n in 1..=12 {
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
