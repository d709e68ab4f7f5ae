//! Named frames and what hangs on them: placements, spatial velocities and Jacobians of any
//! [`crate::model::Frame`], the centre of mass and its Jacobian.
//!
//! Conventions are Pinocchio's, so that its results compare entry by entry: a frame's spatial
//! velocity is `[linear; angular]`, and so are the rows of a Jacobian (`v = J q'`). It is
//! expressed in one of three ways ([`Reference`]):
//! * [`Reference::World`]: world axes, the linear part the velocity of the body point at the
//!   world origin (the twist of [`crate::spatial::Motion`], whose rows are the other way round);
//! * [`Reference::Local`]: the frame's own axes, the velocity of the frame origin;
//! * [`Reference::LocalWorldAligned`]: world axes, the velocity of the frame origin.
//!
//! In graph terms a frame is one more across variable of the body that carries it: its twist is
//! the prefix sum of the joint twists up to that body (the circuit equations), and column `j` of
//! its Jacobian is joint j's unit twist `S_j` when joint j is on the way, else zero.

use nalgebra::{DMatrix, Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};

use super::kinematics::update_joint;
use crate::data::Data;
use crate::error::{Error, Result};
use crate::model::Model;
use crate::spatial::Motion;

/// Where a velocity or Jacobian is expressed (Pinocchio's `ReferenceFrame`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Reference {
    /// World axes; the linear part the velocity of the body point at the world origin.
    World,
    /// The frame's own axes; the velocity of the frame's origin.
    Local,
    /// World axes; the velocity of the frame's origin.
    LocalWorldAligned,
}

/// A spatial velocity `[linear; angular]` (see [`Reference`] for the point and the axes).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Twist {
    /// Linear velocity \[m/s\] (of which point, and in which axes: the [`Reference`]).
    pub linear: Vector3<f64>,
    /// Angular velocity \[rad/s\] (in the [`Reference`]'s axes).
    pub angular: Vector3<f64>,
}

fn check_frame(model: &Model, frame: usize) -> Result<()> {
    if frame < model.frames.len() {
        Ok(())
    } else {
        Err(Error::UnknownFrame {
            index: frame,
            count: model.frames.len(),
        })
    }
}

/// `(R, p)` of frame `frame` in the world, from the joint poses in `data`.
fn placement_of(model: &Model, data: &Data, frame: usize) -> (Matrix3<f64>, Vector3<f64>) {
    let f = &model.frames[frame];
    let r_pl = f.placement.rotation.to_rotation_matrix().into_inner();
    let p_pl = f.placement.translation.vector;
    match f.parent {
        Some(i) => (
            data.rotation[i] * r_pl,
            data.origin[i] + data.rotation[i] * p_pl,
        ),
        None => (r_pl, p_pl),
    }
}

/// Pose of frame `frame` ([`Model::frames`]) in the world, after
/// [`crate::forward_kinematics`] (Pinocchio: `updateFramePlacement`).
pub fn frame_placement(model: &Model, data: &Data, frame: usize) -> Result<Isometry3<f64>> {
    check_frame(model, frame)?;
    let (r, p) = placement_of(model, data, frame);
    Ok(Isometry3::from_parts(
        Translation3::from(p),
        UnitQuaternion::from_matrix_eps(&r, 1e-15, 100, UnitQuaternion::identity()),
    ))
}

/// `m` (Plücker at the world origin, world axes) as seen at frame `(r, p)` in `reference`.
fn express(m: &Motion, r: &Matrix3<f64>, p: &Vector3<f64>, reference: Reference) -> Twist {
    match reference {
        Reference::World => Twist {
            linear: m.lin,
            angular: m.ang,
        },
        Reference::LocalWorldAligned => Twist {
            linear: m.point_velocity(p),
            angular: m.ang,
        },
        Reference::Local => Twist {
            linear: r.tr_mul(&m.point_velocity(p)),
            angular: r.tr_mul(&m.ang),
        },
    }
}

/// The spatial velocity of frame `frame` at `(q, q')`; fills the kinematics and
/// `data.velocity` (Pinocchio: `forwardKinematics(q, v)` + `getFrameVelocity`).
pub fn frame_velocity(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    frame: usize,
    reference: Reference,
) -> Result<Twist> {
    let n = model.nv();
    super::check("q", q, n)?;
    super::check("qd", qd, n)?;
    check_frame(model, frame)?;
    for i in 0..n {
        update_joint(model, data, i, q[i]);
        data.velocity[i] =
            super::parent_velocity(model, data, i).add(&data.subspace[i].scale(qd[i]));
    }
    let (r, p) = placement_of(model, data, frame);
    let v = model.frames[frame]
        .parent
        .map_or(Motion::ZERO, |i| data.velocity[i]);
    Ok(express(&v, &r, &p, reference))
}

/// The 6 x n Jacobian of frame `frame` at `q`, rows `[linear; angular]`, into
/// `data.frame_jacobian`; fills the kinematics (Pinocchio: `computeFrameJacobian`).
pub fn frame_jacobian<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    frame: usize,
    reference: Reference,
) -> Result<&'d DMatrix<f64>> {
    super::forward_kinematics(model, data, q)?;
    check_frame(model, frame)?;
    let (r, p) = placement_of(model, data, frame);
    let j = &mut data.frame_jacobian;
    j.fill(0.0);
    // the joints on the way from the base to the frame's body: its ancestors
    let mut on_the_way = model.frames[frame].parent;
    while let Some(c) = on_the_way {
        let t = express(&data.subspace[c], &r, &p, reference);
        for k in 0..3 {
            j[(k, c)] = t.linear[k];
            j[(k + 3, c)] = t.angular[k];
        }
        on_the_way = model.joints[c].parent;
    }
    Ok(&data.frame_jacobian)
}

/// The total mass of the moving bodies (the base is fixed and not counted, as in Pinocchio).
fn total_mass(model: &Model) -> Result<f64> {
    let m: f64 = model.joints.iter().map(|j| j.body.mass).sum();
    if m > 0.0 { Ok(m) } else { Err(Error::Massless) }
}

/// The centre of mass of the moving bodies at `q`, world \[m\]; fills the kinematics
/// (Pinocchio: `centerOfMass`).
pub fn center_of_mass(model: &Model, data: &mut Data, q: &[f64]) -> Result<Vector3<f64>> {
    super::forward_kinematics(model, data, q)?;
    let m = total_mass(model)?;
    Ok(model
        .joints
        .iter()
        .zip(&data.com)
        .map(|(j, c)| c * j.body.mass)
        .sum::<Vector3<f64>>()
        / m)
}

/// The 3 x n Jacobian of the centre of mass at `q` (`c' = J q'`), world axes, into
/// `data.com_jacobian`; fills the kinematics (Pinocchio: `jacobianCenterOfMass`).
///
/// Column j is `(sum_{i in subtree(j)} m_i (S_j.lin + S_j.ang x C_i)) / m`: two subtree sums (a
/// suffix sum on a chain), the mass and the first moment of the bodies beyond joint j.
pub fn center_of_mass_jacobian<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
) -> Result<&'d DMatrix<f64>> {
    super::forward_kinematics(model, data, q)?;
    let total = total_mass(model)?;
    let n = model.nv();
    // subtree mass and first moment per joint, children first
    for j in 0..n {
        let mass = model.joints[j].body.mass;
        data.subtree_mass[j] = mass;
        data.subtree_moment[j] = data.com[j] * mass;
    }
    for j in (0..n).rev() {
        let (m, h) = (data.subtree_mass[j], data.subtree_moment[j]);
        let s = &data.subspace[j];
        let col = (s.lin * m + s.ang.cross(&h)) / total;
        for k in 0..3 {
            data.com_jacobian[(k, j)] = col[k];
        }
        if let Some(p) = model.joints[j].parent {
            data.subtree_mass[p] += m;
            data.subtree_moment[p] += h;
        }
    }
    Ok(&data.com_jacobian)
}
