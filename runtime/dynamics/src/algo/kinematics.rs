//! Forward kinematics: the across variables of G_p (positions of `C_i` and `C_{i-1,i}`) and the
//! joint axes, by the prefix sums of the circuit equations.

use nalgebra::{Matrix3, Vector3};

use crate::data::Data;
use crate::error::Result;
use crate::model::{JointCache, Model};
use crate::spatial::{Motion, RigidInertia};

/// Pose of joint frame i in joint frame i-1: `(R, p)`.
#[inline(always)]
pub(crate) fn joint_transform(c: &JointCache, q: f64) -> (Matrix3<f64>, Vector3<f64>) {
    if c.revolute {
        let (s, co) = q.sin_cos();
        (c.rot_a + c.rot_b * s + c.rot_c * (1.0 - co), c.trans)
    } else {
        (c.rot_a, c.trans + c.axis_parent * q)
    }
}

/// Update pose, axis and motion subspace of joint i from its parent's pose.
#[inline(always)]
pub(crate) fn update_joint(model: &Model, data: &mut Data, i: usize, q: f64) {
    let c = &model.cache[i];
    let (r_rel, p_rel) = joint_transform(c, q);
    let (r, o) = if i == 0 {
        (r_rel, p_rel)
    } else {
        let rp = data.rotation[i - 1];
        (rp * r_rel, data.origin[i - 1] + rp * p_rel)
    };
    let z = r * c.axis;
    data.rotation[i] = r;
    data.origin[i] = o;
    data.axis[i] = z;
    data.com[i] = o + r * model.joints[i].body.com;
    data.subspace[i] = if c.revolute {
        Motion {
            ang: z,
            lin: o.cross(&z),
        }
    } else {
        Motion {
            ang: Vector3::zeros(),
            lin: z,
        }
    };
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

/// `R S R^T` for a symmetric `S`, forming only the six distinct entries (45 multiplications
/// instead of 54).
#[inline(always)]
pub(crate) fn rotate_symmetric(r: &Matrix3<f64>, s: &Matrix3<f64>) -> Matrix3<f64> {
    let m = r * s;
    let e =
        |i: usize, j: usize| m[(i, 0)] * r[(j, 0)] + m[(i, 1)] * r[(j, 1)] + m[(i, 2)] * r[(j, 2)];
    let (xx, xy, xz, yy, yz, zz) = (e(0, 0), e(0, 1), e(0, 2), e(1, 1), e(1, 2), e(2, 2));
    Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz)
}
