//! The orthogonality principle as a run-time self-check: the sum over all edges of the energy
//! graph of (rate of the across variable) . (through variable) is zero.
//!
//! Edge classes and their terms (world frame):
//! * branches `O0 -> C_i`: G_p `v_Ci . F^d_i` with the D'Alembert force `F^d = -m a_Ci` (17);
//!   G_r `w_i . T^d_i` with `T^d = -(I_i w'_i + w_i x I_i w_i)` (18);
//! * branches `O0 -> C_{i-1,i}`: massless contact points, zero through variable (the base force on
//!   branch 1 meets a fixed point, zero across rate) — they contribute nothing;
//! * external chords `O0 -> C_i`: gravity `m_i g . v_Ci` and user loads;
//! * the drives' rotors ([`crate::model::Drive::armature`], not in the paper): a rotor turning
//!   with `q'_i` through its gear stores `armature_i q'_i^2 / 2`, a branch whose term is
//!   `-armature_i q''_i q'_i`;
//! * reaction chords: relative twist across joint i times the reaction wrench. For an ideal joint
//!   only the drive component works, so their sum is `sum_i T_i q'_i` with the given `T`.
//!
//! With `T` = inverse dynamics of `(q, q', q'')` the residual vanishes to rounding; with a measured
//! or commanded `T` it is `q' . (T - T_model)`, the power the model cannot explain.

use super::kinematics::update_joint;
use crate::data::{Data, ExternalWrench};
use crate::error::Result;
use crate::model::Model;
use crate::spatial::Motion;

/// Edge sums of the orthogonality principle \[W\].
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct PowerBalance {
    /// G_p branches to the mass centres: `sum v_Ci . (-m_i a_Ci)` (minus the translational
    /// kinetic-energy rate).
    pub branches_p: f64,
    /// G_r branches to the mass centres: `sum w_i . -(I_i w'_i + w_i x I_i w_i)`.
    pub branches_r: f64,
    /// External chords carrying gravity.
    pub gravity: f64,
    /// External chords carrying the user loads `f_ext`.
    pub external: f64,
    /// The drives' rotors: `-sum armature_i q''_i q'_i`.
    pub rotors: f64,
    /// Reaction chords: `sum T_i q'_i`.
    pub joints: f64,
    /// Sum over all edges.
    pub residual: f64,
    /// `|residual|` over the sum of the magnitudes of the terms (0 when all terms are 0).
    pub relative: f64,
}

/// Evaluate the orthogonality sum for the state `(q, q', q'')`, drive torques `tau` and loads.
pub fn power_balance(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    tau: &[f64],
    f_ext: Option<&[ExternalWrench]>,
) -> Result<PowerBalance> {
    let n = model.nv();
    for (name, x) in [("q", q), ("qd", qd), ("qdd", qdd), ("tau", tau)] {
        super::check(name, x, n)?;
    }
    super::check_external(f_ext, n)?;
    let mut pb = PowerBalance::default();
    for i in 0..n {
        update_joint(model, data, i, q[i]);
        let s = data.subspace[i];
        let sv = s.scale(qd[i]);
        let (v_parent, a_parent) = super::parent_motion(model, data, i, &Motion::ZERO);
        let v = v_parent.add(&sv);
        let a = a_parent.add(&s.scale(qdd[i])).add(&v.cross(&sv));
        data.velocity[i] = v;
        data.acceleration[i] = a;
        let body = &model.joints[i].body;
        let c = data.com[i];
        let r = data.rotation[i];
        let i_c = r * body.inertia_com * r.transpose();
        let (w, alpha) = (v.ang, a.ang);
        let v_c = v.point_velocity(&c);
        let a_c = a.point_velocity(&c) + w.cross(&v_c);
        pb.branches_p += v_c.dot(&(-body.mass * a_c));
        pb.branches_r += w.dot(&(-(i_c * alpha + w.cross(&(i_c * w)))));
        pb.gravity += body.mass * model.gravity.dot(&v_c);
        if let Some(ext) = f_ext {
            pb.external += ext[i].force.dot(&v_c) + ext[i].couple.dot(&w);
        }
        pb.rotors -= model.cache[i].armature * qdd[i] * qd[i];
        pb.joints += tau[i] * qd[i];
    }
    let terms = [
        pb.branches_p,
        pb.branches_r,
        pb.gravity,
        pb.external,
        pb.rotors,
        pb.joints,
    ];
    pb.residual = terms.iter().sum();
    let scale: f64 = terms.iter().map(|t| t.abs()).sum();
    pb.relative = if scale > 0.0 {
        pb.residual.abs() / scale
    } else {
        0.0
    };
    Ok(pb)
}
