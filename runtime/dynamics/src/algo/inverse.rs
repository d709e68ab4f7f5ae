//! Inverse dynamics `T = A(q) q'' + h(q, q')` in two sweeps.
//!
//! Outward (circuit equations (28)-(30), a prefix sum): twists and accelerations of every body.
//! Terminal equations (17)-(18): the D'Alembert wrench of every body, `-(I a + v x* I v)`, together
//! with its external chords (gravity enters as the base acceleration `-g`, user loads as `f_ext`).
//! Inward (cut-set equations (24)-(27), `P^-1` as a suffix sum): the wrench through joint i is the
//! sum over bodies i..n; its projection on the joint axis (`S` of (32)) is the drive torque.

use nalgebra::DVector;

use super::kinematics::update_joint;
use crate::data::{Data, ExternalWrench};
use crate::error::Result;
use crate::model::{Model, NO_PARENT};
use crate::spatial::{Force, Motion};

/// Inverse dynamics. Fills `data.tau` and `data.joint_force` (and the kinematics) and returns
/// `&data.tau`. `f_ext`, if given, holds one external load per body.
pub fn inverse_dynamics<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    f_ext: Option<&[ExternalWrench]>,
) -> Result<&'d DVector<f64>> {
    let n = model.nv();
    super::check("q", q, n)?;
    super::check("qd", qd, n)?;
    super::check("qdd", qdd, n)?;
    super::check_external(f_ext, n)?;
    rnea(model, data, q, qd, qdd, f_ext, true);
    Ok(&data.tau)
}

/// The unchecked recursion (inputs validated by the callers). `with_gravity = false` drops the
/// base acceleration (used by the power balance, which wants true accelerations).
pub(crate) fn rnea(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    f_ext: Option<&[ExternalWrench]>,
    with_gravity: bool,
) {
    let n = model.nv();
    let base = Motion {
        ang: nalgebra::Vector3::zeros(),
        lin: if with_gravity {
            -model.gravity
        } else {
            nalgebra::Vector3::zeros()
        },
    };
    // on a chain the parent is the joint before: its twist and acceleration stay in registers
    let chain = model.is_chain();
    let (mut v_previous, mut a_previous) = (Motion::ZERO, base);
    for i in 0..n {
        update_joint(model, data, i, q[i]);
        let (v_parent, a_parent) = if chain {
            (v_previous, a_previous)
        } else {
            super::parent_motion(model, data, i, &base)
        };
        let s = data.subspace[i];
        let sv = s.scale(qd[i]);
        let v = v_parent.add(&sv);
        let a = a_parent.add(&s.scale(qdd[i])).add(&v.cross(&sv));
        // Terminal equations (17)-(18) at the mass centre, the inertia kept in body axes:
        // F = m a_C, N_C = R (I R^T w' + (R^T w) x I R^T w); then the moment is referred to O0.
        let body = &model.joints[i].body;
        let (c, r) = (data.com[i], data.rotation[i]);
        let w = v.ang;
        let a_c = a.point_velocity(&c) + w.cross(&v.point_velocity(&c));
        let f_lin = a_c * body.mass;
        let (w_b, wd_b) = (r.tr_mul(&w), r.tr_mul(&a.ang));
        let n_c = r * (body.inertia_com * wd_b + w_b.cross(&(body.inertia_com * w_b)));
        let mut f = Force {
            ang: n_c + c.cross(&f_lin),
            lin: f_lin,
        };
        if let Some(ext) = f_ext {
            let w = &ext[i];
            f = f.sub(&Force::at_point(&w.force, &w.couple, &c));
        }
        data.velocity[i] = v;
        data.acceleration[i] = a;
        data.joint_force[i] = f;
        (v_previous, a_previous) = (v, a);
    }
    // Children come after their parents: from the last joint back, each joint's wrench is
    // complete when it is reached, and is passed on to its parent (on a chain, in a register).
    // (the rotor's inertia acts on the joint axis alone: Pinocchio's armature)
    let drive = |data: &Data, i: usize, f: &Force| {
        data.subspace[i].dot(f) + model.cache[i].armature * qdd[i]
    };
    if chain {
        let mut child = Force::ZERO;
        for i in (0..n).rev() {
            let f = data.joint_force[i].add(&child);
            data.joint_force[i] = f;
            data.tau[i] = drive(data, i, &f);
            child = f;
        }
    } else {
        for i in (0..n).rev() {
            let f = data.joint_force[i];
            let p = model.cache[i].parent;
            if p != NO_PARENT {
                data.joint_force[p] = data.joint_force[p].add(&f);
            }
            data.tau[i] = drive(data, i, &f);
        }
    }
}

/// `h(q, q') = C(q, q') q' + g(q)` (inverse dynamics at `q'' = 0`, no external loads) into
/// `data.bias`.
pub fn bias<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    qd: &[f64],
) -> Result<&'d DVector<f64>> {
    let n = model.nv();
    super::check("q", q, n)?;
    super::check("qd", qd, n)?;
    let zeros = std::mem::take(&mut data.zeros);
    rnea(model, data, q, qd, zeros.as_slice(), None, true);
    data.zeros = zeros;
    data.bias.copy_from(&data.tau);
    Ok(&data.bias)
}

/// Gravity torques `g(q)` (returned in `data.tau`).
pub fn gravity_torque<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
) -> Result<&'d DVector<f64>> {
    super::check("q", q, model.nv())?;
    let zeros = std::mem::take(&mut data.zeros);
    rnea(
        model,
        data,
        q,
        zeros.as_slice(),
        zeros.as_slice(),
        None,
        true,
    );
    data.zeros = zeros;
    Ok(&data.tau)
}
