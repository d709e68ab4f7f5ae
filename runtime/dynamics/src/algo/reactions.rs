//! Joint reactions: the through variables of the reaction chords, which the Lagrange formulation
//! does not give.
//!
//! For joint i the result is the wrench exerted by body i-1 (or the base, i = 0) onto body i at the
//! contact point `C_{i-1,i}` = origin `o_i` of joint frame i, expressed in joint frame i (after the
//! joint motion): `[force; moment about o_i]`. Gravity and external loads are included, so in a
//! static pose it is the weight the joint carries. The drive torque is its axis component
//! (`axis . moment` for a revolute joint, `axis . force` for a prismatic one); the other five
//! components are the constraint force and moment the bearing must take. The wrench on body i-1
//! is the negative (the paper's chord through variables carry the opposite sign: `Y_c = -F_on_i`).

use crate::data::{Data, ExternalWrench, Wrench};
use crate::error::Result;
use crate::model::Model;

/// Inverse dynamics plus the reaction wrench at every joint, into `data.reactions`.
pub fn joint_reactions<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    f_ext: Option<&[ExternalWrench]>,
) -> Result<&'d [Wrench]> {
    super::inverse_dynamics(model, data, q, qd, qdd, f_ext)?;
    for i in 0..model.nv() {
        let rt = data.rotation[i].transpose();
        let f = &data.joint_force[i];
        data.reactions[i] = Wrench {
            force: rt * f.lin,
            moment: rt * f.moment_about(&data.origin[i]),
        };
    }
    Ok(&data.reactions)
}
