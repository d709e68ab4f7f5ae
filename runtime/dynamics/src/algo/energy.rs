//! Kinetic and potential energy (for conservation checks and monitoring).

use super::kinematics::{update_inertia, update_joint};
use crate::data::Data;
use crate::error::Result;
use crate::model::Model;

/// `1/2 sum_i (m_i |v_Ci|^2 + w_i . I_i w_i + armature_i q'_i^2)` \[J\] (`q'^T A q' / 2`).
pub fn kinetic_energy(model: &Model, data: &mut Data, q: &[f64], qd: &[f64]) -> Result<f64> {
    let n = model.nv();
    super::check("q", q, n)?;
    super::check("qd", qd, n)?;
    let mut e = 0.0;
    for i in 0..n {
        update_joint(model, data, i, q[i]);
        update_inertia(model, data, i);
        let v = super::parent_velocity(model, data, i).add(&data.subspace[i].scale(qd[i]));
        data.velocity[i] = v;
        e += 0.5 * (v.dot(&data.inertia[i].mul(&v)) + model.cache[i].armature * qd[i] * qd[i]);
    }
    Ok(e)
}

/// `-sum_i m_i g . C_i` \[J\] (zero at the world origin).
pub fn potential_energy(model: &Model, data: &mut Data, q: &[f64]) -> Result<f64> {
    super::forward_kinematics(model, data, q)?;
    Ok(model
        .joints
        .iter()
        .zip(&data.com)
        .map(|(j, c)| -j.body.mass * model.gravity.dot(c))
        .sum())
}
