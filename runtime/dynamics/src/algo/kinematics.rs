//! Forward kinematics: the across variables of G_p (positions of `C_i` and `C_{i-1,i}`) and the
//! joint axes, by the prefix sums of the circuit equations.

use nalgebra::{Matrix3, Vector3};

use crate::data::Data;
use crate::error::Result;
use crate::model::{JointCache, JointMotion, Model, NO_PARENT};
use crate::spatial::{Motion, RigidInertia};

// 3x3 kernels written out on the named fields (`m<row><col>`): nalgebra's generic products and
// its bounds-checked `(i, j)` indexing cost about twice the instructions here.

/// `a b` for 3x3 matrices.
#[inline(always)]
pub(crate) fn mul3(a: &Matrix3<f64>, b: &Matrix3<f64>) -> Matrix3<f64> {
    Matrix3::new(
        a.m11 * b.m11 + a.m12 * b.m21 + a.m13 * b.m31,
        a.m11 * b.m12 + a.m12 * b.m22 + a.m13 * b.m32,
        a.m11 * b.m13 + a.m12 * b.m23 + a.m13 * b.m33,
        a.m21 * b.m11 + a.m22 * b.m21 + a.m23 * b.m31,
        a.m21 * b.m12 + a.m22 * b.m22 + a.m23 * b.m32,
        a.m21 * b.m13 + a.m22 * b.m23 + a.m23 * b.m33,
        a.m31 * b.m11 + a.m32 * b.m21 + a.m33 * b.m31,
        a.m31 * b.m12 + a.m32 * b.m22 + a.m33 * b.m32,
        a.m31 * b.m13 + a.m32 * b.m23 + a.m33 * b.m33,
    )
}

/// `a v` for a 3x3 matrix.
#[inline(always)]
pub(crate) fn mulv(a: &Matrix3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(
        a.m11 * v.x + a.m12 * v.y + a.m13 * v.z,
        a.m21 * v.x + a.m22 * v.y + a.m23 * v.z,
        a.m31 * v.x + a.m32 * v.y + a.m33 * v.z,
    )
}

/// `(sin q, cos q)` with one shared argument reduction (musl's `sincos`, from the `libm` crate):
/// 5.5 ns instead of the 9 ns of `f64::sin_cos`, which calls `sin` and `cos` apart; within an ulp.
/// One per revolute joint in every algorithm.
#[inline(always)]
pub(crate) fn sin_cos(q: f64) -> (f64, f64) {
    libm::sincos(q)
}

/// `a Rz(q)`: the first two columns of `a` rotate, the third stays.
#[inline(always)]
pub(crate) fn then_rz(a: &Matrix3<f64>, q: f64) -> Matrix3<f64> {
    let (s, co) = sin_cos(q);
    Matrix3::new(
        co * a.m11 + s * a.m12,
        co * a.m12 - s * a.m11,
        a.m13,
        co * a.m21 + s * a.m22,
        co * a.m22 - s * a.m21,
        a.m23,
        co * a.m31 + s * a.m32,
        co * a.m32 - s * a.m31,
        a.m33,
    )
}

/// Pose of joint frame i in its parent's joint frame: `(R, p)`.
#[inline(always)]
pub(crate) fn joint_transform(c: &JointCache, q: f64) -> (Matrix3<f64>, Vector3<f64>) {
    match c.motion {
        JointMotion::RevoluteZ => (then_rz(&c.rot_a, q), c.trans),
        JointMotion::Revolute => {
            let (s, co) = sin_cos(q);
            (c.rot_a + c.rot_b * s + c.rot_c * (1.0 - co), c.trans)
        }
        JointMotion::Prismatic => (c.rot_a, c.trans + c.axis_parent * q),
    }
}

/// Update pose, axis and motion subspace of joint i from its parent's pose.
#[inline(always)]
pub(crate) fn update_joint(model: &Model, data: &mut Data, i: usize, q: f64) {
    let c = &model.cache[i];
    let (r_rel, p_rel) = joint_transform(c, q);
    let (r, o) = match c.parent {
        NO_PARENT => (r_rel, p_rel),
        p => {
            let rp = &data.rotation[p];
            (mul3(rp, &r_rel), data.origin[p] + mulv(rp, &p_rel))
        }
    };
    let z = match c.motion {
        JointMotion::RevoluteZ => Vector3::new(r.m13, r.m23, r.m33),
        _ => mulv(&r, &c.axis),
    };
    data.rotation[i] = r;
    data.origin[i] = o;
    data.axis[i] = z;
    data.com[i] = o + mulv(&r, &c.com);
    data.subspace[i] = Motion::joint(c.motion == JointMotion::Prismatic, &z, &o);
}

/// World inertia of body i about `O0` (needs [`update_joint`] first).
#[inline(always)]
pub(crate) fn update_inertia(model: &Model, data: &mut Data, i: usize) {
    let b = &model.joints[i].body;
    data.inertia[i] = RigidInertia::new(
        b.mass,
        &data.com[i],
        &rotate_symmetric(&data.rotation[i], &b.inertia_com),
    );
}

/// Poses of all joint frames, centres of mass, axes and motion subspaces for `q`.
pub fn forward_kinematics(model: &Model, data: &mut Data, q: &[f64]) -> Result<()> {
    super::check("q", q, model.nv())?;
    for (i, &qi) in q.iter().enumerate() {
        update_joint(model, data, i, qi);
    }
    Ok(())
}

/// Pose of the tool frame in the world after [`forward_kinematics`]: `(R, p)`.
pub fn tool_pose(model: &Model, data: &Data) -> (Matrix3<f64>, Vector3<f64>) {
    let n = model.nv() - 1;
    let r = data.rotation[n];
    let t = model.tool;
    (
        r * t.rotation.to_rotation_matrix().into_inner(),
        data.origin[n] + r * t.translation.vector,
    )
}

/// `R S R^T` for a symmetric `S` and a rotation `R` (rows `r_a`): `T_ab = r_a . (S r_b)` for the
/// first two columns, and `T_33 = tr S - T_11 - T_22` (the trace is invariant under rotation):
/// 33 multiplications instead of 54.
#[inline(always)]
pub(crate) fn rotate_symmetric(r: &Matrix3<f64>, s: &Matrix3<f64>) -> Matrix3<f64> {
    let v1 = Vector3::new(
        s.m11 * r.m11 + s.m12 * r.m12 + s.m13 * r.m13,
        s.m21 * r.m11 + s.m22 * r.m12 + s.m23 * r.m13,
        s.m31 * r.m11 + s.m32 * r.m12 + s.m33 * r.m13,
    );
    let v2 = Vector3::new(
        s.m11 * r.m21 + s.m12 * r.m22 + s.m13 * r.m23,
        s.m21 * r.m21 + s.m22 * r.m22 + s.m23 * r.m23,
        s.m31 * r.m21 + s.m32 * r.m22 + s.m33 * r.m23,
    );
    let xx = r.m11 * v1.x + r.m12 * v1.y + r.m13 * v1.z;
    let xy = r.m21 * v1.x + r.m22 * v1.y + r.m23 * v1.z;
    let xz = r.m31 * v1.x + r.m32 * v1.y + r.m33 * v1.z;
    let yy = r.m21 * v2.x + r.m22 * v2.y + r.m23 * v2.z;
    let yz = r.m31 * v2.x + r.m32 * v2.y + r.m33 * v2.z;
    let zz = (s.m11 + s.m22 + s.m33) - xx - yy;
    Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz)
}
