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
//! A tree takes the joint-frame form at every size (`tree_frames`): each column walks its own
//! ancestors only, and a tree's paths to the base are short beside `n`. Callgrind, instructions a
//! call against the world form (written for trees for the measurement): Baxter (19 joints) 12367
//! / 15659, the Allegro hand (16) 6556 / 11637, TIAGo dual (101) 98357 / 134821.
//! A deep tree numbered depth-first (subtrees of 4 joints or more on average) takes the same
//! transforms as blocks (`tree_blocks`, Pinocchio's layout): each subtree's columns are
//! contiguous, kept as structure of arrays, and moved to the parent's frame several columns per
//! instruction (more instructions, less time). Paired runs against `tree_frames`: the Panda (mean
//! subtree 4.9) 0.92x its time, Baxter (4.7) 0.88-0.94x, TIAGo dual (9.2) 0.75-0.90x, but the
//! Allegro hand (2.5) 1.15-1.27x, which keeps `tree_frames` (BENCHMARKS.md). Across a joint
//! whose axis is an axis of its parent's frame (the URDFs' quarter-turn placements,
//! `AxisJoint::aligned_row`) the block kernel turns vectors and inertias with the zeros left out
//! (`spatial::Aligned`): 5 multiplications a vector instead of 9; paired runs 0.80-0.86x the
//! time on the Panda and Baxter.
//!
//! The kernels are compiled twice, for baseline x86-64 and for AVX2 + FMA, and the better one
//! for the running CPU is picked at the first call.

use nalgebra::{DMatrix, Matrix3, Vector3};

use crate::data::Data;
use crate::error::Result;
use crate::model::{Model, NO_PARENT};
use crate::spatial::{Aligned, Motion, RigidInertia, Rotate, mul3, mulv, rotate_symmetric};

/// Chains up to this many joints take the joint-frame kernel.
const JOINT_FRAMES_MAX_DOF: usize = 11;

/// `A(q)`, full symmetric, into `data.mass_matrix`.
///
/// The kernels work in axis frames (each joint frame turned so that its axis is `z`, see
/// `AxisJoint`), so the world poses of `data` (`rotation`, `origin`, ...) are not updated: call
/// [`super::forward_kinematics`] when they are needed.
pub fn mass_matrix<'d>(model: &Model, data: &'d mut Data, q: &[f64]) -> Result<&'d DMatrix<f64>> {
    super::check("q", q, model.nv())?;
    if let Some(end) = &model.subtree_end {
        tree_blocks(model, data, q, end);
    } else if !model.is_chain() {
        tree_frames(model, data, q);
    } else if model.nv() <= JOINT_FRAMES_MAX_DOF {
        chain_frames(model, data, q);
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

/// Each joint's axis frame in its parent's at `q`, into `data.local_rotation` /
/// `local_translation`. A root's own pose in the base is never needed (its `S` is read in its own
/// frame), so it is not computed: on a chain, joint 0's.
#[inline(always)]
fn local_transforms(model: &Model, data: &mut Data, q: &[f64]) {
    let frames = data
        .local_rotation
        .iter_mut()
        .zip(data.local_translation.iter_mut());
    for (((j, &qi), (r, p)), c) in model.axis_chain.iter().zip(q).zip(frames).zip(&model.cache) {
        if c.parent != NO_PARENT {
            (*r, *p) = j.transform(qi);
        }
    }
}

/// The tree kernels' start: the local transforms, every composite inertia its own body's, no
/// root diagonal yet.
#[inline(always)]
fn tree_start(model: &Model, data: &mut Data, q: &[f64]) {
    local_transforms(model, data, q);
    for (c, j) in data.composite.iter_mut().zip(&model.axis_chain) {
        *c = j.body;
    }
    data.root_diagonal.fill(0.0);
}

/// The joint-frame kernel on a chain: each joint's parent is the one before, so the composite
/// inertia and every column are carried along in registers. The tree kernel below does the
/// same sums through parent indices and per-body scratch; on chains it took 1.15-1.25x this one's
/// time at n = 6-7 (interleaved A/B), hence both.
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn chain_frames(model: &Model, data: &mut Data, q: &[f64]) {
    let n = model.nv();
    let chain = &model.axis_chain;
    local_transforms(model, data, q);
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

/// The joint-frame kernel on a tree: composite inertias per body, added to the parent's as they
/// complete; each column carried up its own ancestors.
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn tree_frames(model: &Model, data: &mut Data, q: &[f64]) {
    let n = model.nv();
    let chain = &model.axis_chain[..n];
    let cache = &model.cache[..n];
    let parent = |k: usize| cache[k].parent;
    tree_start(model, data, q);
    // every slice cut to its known length: the indexing below then needs no bounds checks
    let (r, p) = (&data.local_rotation[..n], &data.local_translation[..n]);
    let composite = &mut data.composite[..n];
    let diagonal = &mut data.root_diagonal[..n];
    let a = &mut data.mass_matrix.as_mut_slice()[..n * n];
    // A root only ever needs one component (`S . f`) of what reaches it, so the last hop of every
    // column and of every composite inertia computes that component alone. Entries of joints of
    // which neither is the other's ancestor are zero and never written.
    for i in (0..n).rev() {
        // I^c_i, axis frame i, about its origin: complete, its children added
        let joint = &chain[i];
        let ci = composite[i];
        let mut f = joint.column(&ci);
        a[i * n + i] = joint.project(&f) + diagonal[i];
        let (mut c, mut k) = (i, parent(i));
        while k != NO_PARENT {
            let v = if parent(k) == NO_PARENT {
                chain[k].project_from_child(&f, &r[c], &p[c])
            } else {
                // frame c -> frame k
                f = f.to_parent(&r[c], &p[c]);
                chain[k].project(&f)
            };
            a[i * n + k] = v;
            a[k * n + i] = v;
            (c, k) = (k, parent(k));
        }
        let k = parent(i);
        if k != NO_PARENT {
            if parent(k) == NO_PARENT {
                diagonal[k] += chain[k].diagonal_from_child(&ci, &r[i], &p[i]);
            } else {
                composite[k] = composite[k].add(&ci.to_parent(&r[i], &p[i]));
            }
        }
    }
}

/// The joint-frame kernel on a tree numbered depth-first (Pinocchio's `crba`): the columns of
/// joint i's subtree are the contiguous block `i..end[i]`, kept as structure of arrays (one lane
/// per wrench component, `data.subspace_lanes`); at joint i the block is in frame i, row i of `A`
/// over the subtree is one lane (`S_i` is `z`), and the whole block moves to the parent's frame
/// in one vectorised pass. The same transforms as [`tree_frames`], several columns per
/// instruction.
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn tree_blocks(model: &Model, data: &mut Data, q: &[f64], end: &[usize]) {
    let n = model.nv();
    let chain = &model.axis_chain[..n];
    let cache = &model.cache[..n];
    let end = &end[..n];
    let parent = |k: usize| cache[k].parent;
    tree_start(model, data, q);
    let (r, p) = (&data.local_rotation[..n], &data.local_translation[..n]);
    let composite = &mut data.composite[..n];
    let diagonal = &mut data.root_diagonal[..n];
    let a = &mut data.mass_matrix.as_mut_slice()[..n * n];
    let lanes = &mut data.subspace_lanes.as_mut_slice()[..6 * n];
    let (ax, rest) = lanes.split_at_mut(n);
    let (ay, rest) = rest.split_at_mut(n);
    let (az, rest) = rest.split_at_mut(n);
    let (lx, rest) = rest.split_at_mut(n);
    let (ly, lz) = rest.split_at_mut(n);
    for i in (0..n).rev() {
        let joint = &chain[i];
        let ci = composite[i];
        let f = joint.column(&ci);
        (ax[i], ay[i], az[i]) = (f.ang.x, f.ang.y, f.ang.z);
        (lx[i], ly[i], lz[i]) = (f.lin.x, f.lin.y, f.lin.z);
        let e = end[i].min(n);
        // row i over the subtree: S_i . F_c, the block being in frame i
        let row = if joint.prismatic {
            &lz[i..e]
        } else {
            &az[i..e]
        };
        for (c, &v) in (i..e).zip(row) {
            a[c * n + i] = v;
            a[i * n + c] = v;
        }
        a[i * n + i] += diagonal[i];
        let k = parent(i);
        if k == NO_PARENT {
            continue;
        }
        let (rot, pos) = (&r[i], &p[i]);
        let block = [
            &mut ax[i..e],
            &mut ay[i..e],
            &mut az[i..e],
            &mut lx[i..e],
            &mut ly[i..e],
            &mut lz[i..e],
        ];
        if parent(k) == NO_PARENT {
            // a root reads one component of what reaches it: that lane alone
            diagonal[k] += chain[k].diagonal_from_child(&ci, rot, pos);
            project_to_root(chain[k].prismatic, rot, pos, block);
        } else {
            match joint.aligned_row {
                Some(0) => to_parent(&Aligned::<0>::of(rot), pos, &ci, &mut composite[k], block),
                Some(1) => to_parent(&Aligned::<1>::of(rot), pos, &ci, &mut composite[k], block),
                Some(2) => to_parent(&Aligned::<2>::of(rot), pos, &ci, &mut composite[k], block),
                _ => to_parent(rot, pos, &ci, &mut composite[k], block),
            }
        }
    }
}

/// Across a joint at pose `(r, p)` in its parent's frame: the composite inertia `ci` added to the
/// parent's, and `F <- X^* F` for the block of wrenches as lanes `[ang x, y, z, lin x, y, z]`
/// (`lin' = R lin`, `ang' = R ang + p x lin'`). The lanes are indexed cut to one length, so that
/// the loop needs no bounds checks and vectorises across columns.
#[inline(always)]
fn to_parent(
    r: &(impl Rotate + Copy),
    p: &Vector3<f64>,
    ci: &RigidInertia,
    parent: &mut RigidInertia,
    [ax, ay, az, lx, ly, lz]: [&mut [f64]; 6],
) {
    *parent = parent.add(&ci.rotated_to_parent(r, p));
    // by value: its entries then stay in registers across the loop
    let (r, p) = (*r, *p);
    let len = ax.len();
    let (ay, az, lx, ly, lz) = (
        &mut ay[..len],
        &mut az[..len],
        &mut lx[..len],
        &mut ly[..len],
        &mut lz[..len],
    );
    for c in 0..len {
        let [l0, l1, l2] = r.turn(lx[c], ly[c], lz[c]);
        let [w0, w1, w2] = r.turn(ax[c], ay[c], az[c]);
        ax[c] = w0 + (p.y * l2 - p.z * l1);
        ay[c] = w1 + (p.z * l0 - p.x * l2);
        az[c] = w2 + (p.x * l1 - p.y * l0);
        (lx[c], ly[c], lz[c]) = (l0, l1, l2);
    }
}

/// The one lane of `X^* F` a root joint reads (`lin z` if prismatic, else `ang z`; see
/// `AxisJoint::project_from_child`), written in place of that lane.
#[inline(always)]
fn project_to_root(
    prismatic: bool,
    r: &Matrix3<f64>,
    p: &Vector3<f64>,
    [ax, ay, az, lx, ly, lz]: [&mut [f64]; 6],
) {
    let len = ax.len();
    let (ay, az, lx, ly, lz) = (
        &mut ay[..len],
        &mut az[..len],
        &mut lx[..len],
        &mut ly[..len],
        &mut lz[..len],
    );
    if prismatic {
        for c in 0..len {
            lz[c] = r.m31 * lx[c] + r.m32 * ly[c] + r.m33 * lz[c];
        }
    } else {
        for c in 0..len {
            let (x, y, z) = (lx[c], ly[c], lz[c]);
            let l0 = r.m11 * x + r.m12 * y + r.m13 * z;
            let l1 = r.m21 * x + r.m22 * y + r.m23 * z;
            az[c] = r.m31 * ax[c] + r.m32 * ay[c] + r.m33 * az[c] + p.x * l1 - p.y * l0;
        }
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
    use crate::sample::{random_chain, random_state, random_tree};

    /// The kernels against each other on random chains with prismatic joints, on both sides of
    /// the crossover (the world-frame one, the chain one, the two tree ones: chains are trees),
    /// and the tree kernels on random trees against the inverse dynamics' columns
    /// (`A e_j = ID(q, 0, e_j) - ID(q, 0, 0)`).
    ///
    /// Seeds 6-8 are random trees with the URDFs' quarter turns: every other joint's axis a
    /// coordinate axis and its placement a quarter-turn `rpy`, so that the kernels' aligned
    /// transforms (`AxisJoint::aligned_row`) meet general ones.
    #[test]
    fn the_kernels_agree() {
        let mut aligned = 0;
        for n in 1..=14 {
            for seed in 0..9u64 {
                let tree = seed >= 3;
                let model = if tree {
                    random_tree(n, 0.3, 500 + 10 * n as u64 + seed)
                } else {
                    random_chain(n, 0.3, 500 + 10 * n as u64 + seed)
                };
                let model = if seed >= 6 {
                    quarter_turns(model, seed)
                } else {
                    model
                };
                aligned += model
                    .axis_chain
                    .iter()
                    .filter(|j| j.aligned_row.is_some())
                    .count();
                let (q, _, _) = random_state(n, seed);
                let mut data = Data::new(&model);
                let b = if tree {
                    let zeros = vec![0.0; n];
                    let g = crate::inverse_dynamics(&model, &mut data, &q, &zeros, &zeros, None)
                        .unwrap()
                        .clone();
                    DMatrix::from_fn(n, n, |r, c| {
                        let mut e = zeros.clone();
                        e[c] = 1.0;
                        crate::inverse_dynamics(&model, &mut data, &q, &zeros, &e, None).unwrap()[r]
                            - g[r]
                    })
                } else {
                    world_frame(&model, &mut data, &q);
                    data.mass_matrix.clone()
                };
                let mut kernels: Vec<fn(&Model, &mut Data, &[f64])> =
                    vec![tree_frames, |m, d, q| {
                        let end = crate::model::preorder_subtrees(&m.joints).expect("depth-first");
                        tree_blocks(m, d, q, &end)
                    }];
                if !tree {
                    kernels.push(chain_frames);
                }
                for kernel in kernels {
                    let mut data = Data::new(&model);
                    kernel(&model, &mut data, &q);
                    let a = &data.mass_matrix;
                    let err = (a - &b).abs().max() / b.abs().max();
                    assert!(
                        err < 1e-12,
                        "n = {n}, seed {seed}: relative difference {err:e}"
                    );
                }
            }
        }
        assert!(aligned > 50, "{aligned} aligned joints");
    }

    /// Every other joint of `model` turned onto a coordinate axis and placed by a quarter-turn
    /// `rpy` (as a URDF loads it).
    fn quarter_turns(model: Model, seed: u64) -> Model {
        let quarter = std::f64::consts::FRAC_PI_2;
        let joints = model
            .joints
            .into_iter()
            .enumerate()
            .map(|(i, mut j)| {
                if (i as u64 + seed).is_multiple_of(2) {
                    let k = (i * 7 + seed as usize) % 6;
                    let mut axis = Vector3::zeros();
                    axis[k % 3] = if k < 3 { 1.0 } else { -1.0 };
                    j.axis = nalgebra::Unit::new_normalize(axis);
                    let turns = [i % 4, (i / 2 + 1) % 4, (i / 3 + seed as usize) % 4];
                    let r = crate::load::rpy(turns.map(|t| t as f64 * quarter));
                    j.placement.rotation = nalgebra::UnitQuaternion::from_matrix(&r);
                }
                j
            })
            .collect();
        Model::new(&model.name, joints, model.gravity, model.tool)
    }
}
