//! The fast path: O(n) sweeps over the chain (mass matrix O(n^2), it has n^2 entries).
//!
//! The energy graph fixes the structure: the circuit equations (28)-(30) express the across
//! variables of every vertex as sums of chord (joint) variables from the base outwards, i.e. the
//! lower-triangular `P^-T` with entries +-1 is a prefix sum; the cut-set equations (24)-(27) give
//! every reaction as the sum of the D'Alembert and external forces of the bodies beyond it, i.e. the
//! upper-triangular `P^-1` is a suffix sum. Referred to `O0` in world axes (see
//! [`crate::spatial`]) both sums need no frame changes. One algorithm per file:
//!
//! | file | function | output |
//! |---|---|---|
//! | `kinematics.rs` | [`forward_kinematics`] | poses, axes, motion subspaces |
//! | `inverse.rs` | [`inverse_dynamics`], [`bias`], [`gravity_torque`] | `T`, `h` |
//! | `batch.rs` | [`inverse_dynamics_batch`] | `T` at many states, several per instruction |
//! | `reactions.rs` | [`joint_reactions`] | wrench at every contact point `C_{i-1,i}` |
//! | `mass_matrix.rs` | [`mass_matrix`] | `A(q)` |
//! | `forward.rs` | [`forward_dynamics`] | `q''` (articulated-body recursion) |
//! | `power.rs` | [`power_balance`] | the orthogonality residual |
//! | `energy.rs` | [`kinetic_energy`], [`potential_energy`] | energies |
//! | `inverse_mass.rs` | [`inverse_mass_matrix`] | `A(q)^-1` |
//! | `frames.rs` | [`frame_placement`], [`frame_velocity`], [`frame_jacobian`], [`center_of_mass`], [`center_of_mass_jacobian`] | named frames, centre of mass |

mod batch;
mod energy;
mod forward;
mod frames;
mod inverse;
mod inverse_mass;
mod kinematics;
mod mass_matrix;
mod power;
mod reactions;

pub(crate) use batch::Scratch as BatchScratch;
pub use batch::{LANES, inverse_dynamics_batch};
pub use energy::{kinetic_energy, potential_energy};
pub use forward::forward_dynamics;
pub use frames::{
    Reference, Twist, center_of_mass, center_of_mass_jacobian, frame_jacobian, frame_placement,
    frame_velocity,
};
pub use inverse::{bias, gravity_torque, inverse_dynamics};
pub use inverse_mass::inverse_mass_matrix;
pub use kinematics::{forward_kinematics, tool_pose};
pub use mass_matrix::mass_matrix;
pub use power::{PowerBalance, power_balance};
pub use reactions::joint_reactions;

use crate::data::{Data, ExternalWrench};
use crate::error::{Error, Result};
use crate::model::Model;
use crate::spatial::Motion;

/// The twist of joint i's parent body from `data.velocity` (zero for the base).
#[inline(always)]
pub(crate) fn parent_velocity(model: &Model, data: &Data, i: usize) -> Motion {
    parent_motion(model, data, i, &Motion::ZERO).0
}

/// The twist and acceleration of joint i's parent body from `data.velocity` and
/// `data.acceleration`; for the base, zero and `base` (the base's acceleration: `-g` where
/// gravity enters as one).
#[inline(always)]
pub(crate) fn parent_motion(
    model: &Model,
    data: &Data,
    i: usize,
    base: &Motion,
) -> (Motion, Motion) {
    match model.cache[i].parent {
        crate::model::NO_PARENT => (Motion::ZERO, *base),
        p => (data.velocity[p], data.acceleration[p]),
    }
}

/// Check the length and finiteness of an input vector.
pub(crate) fn check(argument: &'static str, x: &[f64], n: usize) -> Result<()> {
    if x.len() != n {
        return Err(Error::Dimension {
            argument,
            expected: n,
            got: x.len(),
        });
    }
    check_finite(argument, x)
}

/// Check that every value of an input is finite: the first that is not, by its index.
pub(crate) fn check_finite(argument: &'static str, x: &[f64]) -> Result<()> {
    match x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        Some((index, &value)) => Err(Error::NonFinite {
            argument,
            index,
            value,
        }),
        None => Ok(()),
    }
}

pub(crate) fn check_external(f_ext: Option<&[ExternalWrench]>, n: usize) -> Result<()> {
    if let Some(f) = f_ext {
        if f.len() != n {
            return Err(Error::Dimension {
                argument: "f_ext",
                expected: n,
                got: f.len(),
            });
        }
        for (index, w) in f.iter().enumerate() {
            if let Some(&value) = w
                .force
                .iter()
                .chain(w.couple.iter())
                .find(|v| !v.is_finite())
            {
                return Err(Error::NonFinite {
                    argument: "f_ext",
                    index,
                    value,
                });
            }
        }
    }
    Ok(())
}
