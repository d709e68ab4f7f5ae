//! Forward kinematics: the across variables of G_p (positions of `C_i` and `C_{i-1,i}`) and the
//! joint axes, by the prefix sums of the circuit equations.

use nalgebra::{Matrix3, Vector3};

use crate::data::Data;
use crate::error::Result;
use crate::model::{JointCache, JointMotion, Model, NO_PARENT};
use crate::spatial::{Motion, RigidInertia, mul3, mulv, rotate_symmetric, sin_cos, then_rz};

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
