//! Forward dynamics `q'' = A^-1 (T - h)` in O(n) by the articulated-body recursion.
//!
//! In graph terms: the cut-set suffix sum of the inverse dynamics cannot be run directly because
//! the D'Alembert through variables depend on the unknown accelerations. Eliminating one joint at
//! a time from the tip (block Gaussian elimination of the bidiagonal `P` system) replaces each
//! subtree by its articulated inertia; referred to `O0` in world axes the elimination needs no
//! frame changes. Outward again, the accelerations follow from the circuit prefix sums.

use nalgebra::{DVector, Vector6};

use super::kinematics::{update_inertia, update_joint};
use crate::data::{Data, ExternalWrench};
use crate::error::{Error, Result};
use crate::model::{Model, NO_PARENT};
use crate::spatial::{Force, Motion};

/// Forward dynamics for drive torques `tau` (and optional external loads), into `data.qdd`.
pub fn forward_dynamics<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    f_ext: Option<&[ExternalWrench]>,
) -> Result<&'d DVector<f64>> {
    let n = model.nv();
    super::check("q", q, n)?;
    super::check("qd", qd, n)?;
    super::check("tau", tau, n)?;
    super::check_external(f_ext, n)?;
    // on a chain the parent is the joint before: its twist and acceleration stay in registers
    let chain = model.is_chain();
    let mut v_previous = Motion::ZERO;
    for i in 0..n {
        update_joint(model, data, i, q[i]);
        update_inertia(model, data, i);
        let v_parent = if chain {
            v_previous
        } else {
            super::parent_velocity(model, data, i)
        };
        let s = data.subspace[i];
        let sv = s.scale(qd[i]);
        let v = v_parent.add(&sv);
        data.velocity[i] = v;
        data.art_c[i] = v.cross(&sv);
        let inertia = &data.inertia[i];
        let mut p = v.cross_force(&inertia.mul(&v));
        if let Some(ext) = f_ext {
            let w = &ext[i];
            p = p.sub(&Force::at_point(&w.force, &w.couple, &data.com[i]));
        }
        data.art_inertia[i] = inertia.to_matrix();
        data.art_bias[i] = p.to_vector();
        data.art_tau[i] = tau[i];
        v_previous = v;
    }
    for i in (0..n).rev() {
        let s = data.subspace[i].to_vector();
        let ia = data.art_inertia[i];
        let u_vec = ia * s;
        let d = s.dot(&u_vec) + model.cache[i].armature;
        let scale = (0..6).map(|k| ia[(k, k)]).sum::<f64>();
        if d.is_nan() || d <= 1e-14 * scale {
            return Err(Error::Singular {
                joint: i,
                name: model.joints[i].name.clone(),
                value: d,
            });
        }
        let u = data.art_tau[i] - s.dot(&data.art_bias[i]);
        data.art_u[i] = u_vec;
        data.art_d[i] = d;
        data.art_tau[i] = u;
        let p = model.cache[i].parent;
        if p != NO_PARENT {
            let ia_art = ia - u_vec * (u_vec.transpose() / d);
            let c = data.art_c[i].to_vector();
            let pa = data.art_bias[i] + ia_art * c + u_vec * (u / d);
            data.art_inertia[p] += ia_art;
            data.art_bias[p] += pa;
        }
    }
    let g = model.gravity;
    let base = Vector6::new(0.0, 0.0, 0.0, -g.x, -g.y, -g.z);
    let mut a_previous = base;
    for i in 0..n {
        let a_parent = match model.cache[i].parent {
            _ if chain => a_previous,
            NO_PARENT => base,
            p => data.acceleration[p].to_vector(),
        };
        let a = a_parent + data.art_c[i].to_vector();
        let qdd = (data.art_tau[i] - data.art_u[i].dot(&a)) / data.art_d[i];
        data.qdd[i] = qdd;
        let a = a + data.subspace[i].to_vector() * qdd;
        data.acceleration[i] = Motion::from_vector(&a);
        a_previous = a;
    }
    Ok(&data.qdd)
}
