//! The preallocated workspace of the algorithms. Create one per model with [`Data::new`] and reuse
//! it: no algorithm allocates.
//!
//! Unless a field says otherwise, vectors are in world axes and spatial quantities are referred to
//! the world origin `O0` (see [`crate::spatial`]). Index i is joint i / body i (0-based).

use nalgebra::{DMatrix, DVector, Matrix3, Matrix6, Vector3, Vector6};

use crate::algo::BatchScratch;
use crate::model::Model;
use crate::spatial::{Force, Motion, RigidInertia};

/// A wrench in a joint frame: force and moment, the moment about the joint-frame origin.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Wrench {
    /// Force \[N\], joint-frame axes.
    pub force: Vector3<f64>,
    /// Moment about the joint-frame origin \[N m\], joint-frame axes.
    pub moment: Vector3<f64>,
}

impl Wrench {
    /// `[fx, fy, fz, nx, ny, nz]` (force first, the order of the reference vectors).
    pub fn to_array(&self) -> [f64; 6] {
        [
            self.force.x,
            self.force.y,
            self.force.z,
            self.moment.x,
            self.moment.y,
            self.moment.z,
        ]
    }
}

/// An external load on body i: a force through its centre of mass and a couple, world axes.
/// These are the external-force chords (green edges) of the energy graph.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct ExternalWrench {
    /// Force through the body's centre of mass \[N\], world axes.
    pub force: Vector3<f64>,
    /// Couple \[N m\], world axes.
    pub couple: Vector3<f64>,
}

/// Workspace and results.
#[derive(Debug, Clone)]
pub struct Data {
    /// `R_world_i`: rotation of joint frame i (after the joint motion) into world axes.
    pub rotation: Vec<Matrix3<f64>>,
    /// `o_i`: origin of joint frame i = contact point `C_{i-1,i}` of the paper, world \[m\].
    pub origin: Vec<Vector3<f64>>,
    /// `C_i`: centre of mass of body i, world \[m\].
    pub com: Vec<Vector3<f64>>,
    /// Joint axis `e_3^(i)` in world axes.
    pub axis: Vec<Vector3<f64>>,
    /// Motion subspace `S_i` of joint i (unit twist, Plücker at `O0`).
    pub subspace: Vec<Motion>,
    /// Inertia of body i about `O0`, world axes.
    pub inertia: Vec<RigidInertia>,
    /// Body twists `v_i` (Plücker at `O0`).
    pub velocity: Vec<Motion>,
    /// Body spatial accelerations (gravity included as a base acceleration `-g`).
    pub acceleration: Vec<Motion>,
    /// Wrench transmitted through joint i from body i-1 (or the base) onto body i, moment about
    /// `O0`, world axes (inverse dynamics; gravity included).
    pub joint_force: Vec<Force>,
    /// Joint torques/forces of the last inverse dynamics call [N m or N].
    pub tau: DVector<f64>,
    /// `A(q)` of the last mass-matrix call (full symmetric).
    pub mass_matrix: DMatrix<f64>,
    /// `h(q, q') = C(q, q') q' + g(q)` of the last bias call (`A q'' = T - h`).
    pub bias: DVector<f64>,
    /// Joint accelerations of the last forward dynamics call.
    pub qdd: DVector<f64>,
    /// `A(q)^-1` of the last [`crate::inverse_mass_matrix`] call (full symmetric).
    pub inverse_mass_matrix: DMatrix<f64>,
    /// The 6 x n Jacobian of the last [`crate::frame_jacobian`] call, rows `[linear; angular]`.
    pub frame_jacobian: DMatrix<f64>,
    /// The 3 x n Jacobian of the last [`crate::center_of_mass_jacobian`] call, world axes.
    pub com_jacobian: DMatrix<f64>,
    /// Joint reactions of the last [`crate::joint_reactions`] call: the wrench from body i-1 (or
    /// the base) onto body i, in joint frame i, moment about the joint-frame origin `o_i`.
    pub reactions: Vec<Wrench>,
    // articulated-body scratch
    pub(crate) art_inertia: Vec<Matrix6<f64>>,
    pub(crate) art_bias: Vec<Vector6<f64>>,
    pub(crate) art_u: Vec<Vector6<f64>>,
    pub(crate) art_d: Vec<f64>,
    pub(crate) art_tau: Vec<f64>,
    pub(crate) art_c: Vec<Motion>,
    pub(crate) zeros: DVector<f64>,
    /// `L` and `D` of `A = L^T D L` (inverse mass matrix scratch).
    pub(crate) ltdl: DMatrix<f64>,
    /// Centre-of-mass Jacobian scratch: mass and first moment of the bodies in joint i's subtree.
    pub(crate) subtree_mass: Vec<f64>,
    pub(crate) subtree_moment: Vec<Vector3<f64>>,
    /// Mass-matrix scratch: composite inertias, and the diagonal entry of each root joint that
    /// its children add.
    pub(crate) composite: Vec<RigidInertia>,
    pub(crate) root_diagonal: Vec<f64>,
    /// `X_i`: rotation of joint frame i into joint frame i-1 axes (mass-matrix scratch).
    pub(crate) local_rotation: Vec<Matrix3<f64>>,
    /// `X_i`: origin of joint frame i in joint frame i-1 [m] (mass-matrix scratch).
    pub(crate) local_translation: Vec<Vector3<f64>>,
    /// Mass-matrix scratch: `subspace` as structure of arrays, component c of `S_k` at `(k, c)`
    /// (order `ang.x, ang.y, ang.z, lin.x, lin.y, lin.z`), each component contiguous over k.
    pub(crate) subspace_lanes: DMatrix<f64>,
    /// [`crate::inverse_dynamics_batch`] scratch.
    pub(crate) batch: BatchScratch,
}

impl Data {
    /// A workspace sized for `model`.
    pub fn new(model: &Model) -> Self {
        let n = model.nv();
        Data {
            rotation: vec![Matrix3::identity(); n],
            origin: vec![Vector3::zeros(); n],
            com: vec![Vector3::zeros(); n],
            axis: vec![Vector3::zeros(); n],
            subspace: vec![Motion::ZERO; n],
            inertia: vec![RigidInertia::ZERO; n],
            velocity: vec![Motion::ZERO; n],
            acceleration: vec![Motion::ZERO; n],
            joint_force: vec![Force::ZERO; n],
            tau: DVector::zeros(n),
            mass_matrix: DMatrix::zeros(n, n),
            bias: DVector::zeros(n),
            qdd: DVector::zeros(n),
            reactions: vec![Wrench::default(); n],
            inverse_mass_matrix: DMatrix::zeros(n, n),
            frame_jacobian: DMatrix::zeros(6, n),
            com_jacobian: DMatrix::zeros(3, n),
            ltdl: DMatrix::zeros(n, n),
            subtree_mass: vec![0.0; n],
            subtree_moment: vec![Vector3::zeros(); n],
            composite: vec![RigidInertia::ZERO; n],
            root_diagonal: vec![0.0; n],
            art_inertia: vec![Matrix6::zeros(); n],
            art_bias: vec![Vector6::zeros(); n],
            art_u: vec![Vector6::zeros(); n],
            art_d: vec![0.0; n],
            art_tau: vec![0.0; n],
            art_c: vec![Motion::ZERO; n],
            zeros: DVector::zeros(n),
            local_rotation: vec![Matrix3::identity(); n],
            local_translation: vec![Vector3::zeros(); n],
            subspace_lanes: DMatrix::zeros(n, 6),
            batch: BatchScratch::new(n),
        }
    }
}
