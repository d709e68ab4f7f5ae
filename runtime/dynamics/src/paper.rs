//! The reference path: section 2.2 of the paper, equation by equation.
//!
//! Nothing here is fast and nothing is clever: every across and through variable of both graphs
//! is formed explicitly from the graph matrices of [`crate::graph`] (`P^-1` is a general dense
//! inverse, applied entry by entry), so that the fast path (module `algo`) can be checked
//! against it (`tests/reference_path.rs`, agreement 1e-12).
//!
//! The procedure is generic over its number type ([`GraphScalar`]): `f64` here, and symbolic
//! expressions in `tellegen-closed-form`, which derives the closed-form equations of motion by
//! running these same functions on symbols. The model's numbers enter through [`Parameters`],
//! the joint coordinates through [`Coordinate`] (a revolute joint by its cosine and sine).
//!
//! The same functions take chains and trees: the graph's matrices carry the topology
//! ([`crate::graph`]), and a tree's equations are the chain's with them.
//!
//! Conventions (the consistent form, see the deviations in [`crate::graph`]):
//! * across variables: G_p branches carry positions of the vertices from `O0` (their rates are
//!   velocities), G_p chords the local vectors `rho_k = x(head) - x(tail)`; G_r carries angular
//!   velocities, a contact vertex `C_{p(i),i}` moving with its parent body `p(i)`;
//! * through variables: branch `O0 -> C_i` the D'Alembert force/torque, the branch of a joint on
//!   the base its base reaction, a reaction chord `C_i -> contact` minus the force (G_p) and minus
//!   the pure moment about the contact point (G_r) exerted on link i there; external chords the
//!   loads on `C_i`.
//! * vectors in world axes; index vectors are 0-based in code (vertex `k` of the paper is entry
//!   `k-1` of a branch vector, the k-th reaction chord is entry `k-1` of a chord vector, and the
//!   cut-set unknowns are in the graph's slot order, [`crate::graph`]).

use std::ops::Neg;

use nalgebra::{
    ClosedAddAssign, ClosedMulAssign, ClosedSubAssign, DMatrix, DVector, Matrix3, Scalar, Vector3,
};
use num_traits::{One, Zero};

use crate::data::{ExternalWrench, Wrench};
use crate::error::{Error, Result};
use crate::graph::EnergyGraph;
use crate::model::{JointKind, Model};

/// The number type of the procedure: `f64`, or a symbolic expression (the closed form).
pub trait GraphScalar:
    Scalar
    + Copy
    + Zero
    + One
    + ClosedAddAssign
    + ClosedSubAssign
    + ClosedMulAssign
    + Neg<Output = Self>
{
    /// A number as a scalar (graph-matrix entries, numeric model parameters).
    fn constant(x: f64) -> Self;
}

impl GraphScalar for f64 {
    fn constant(x: f64) -> f64 {
        x
    }
}

/// One joint coordinate as the procedure uses it: its value (the displacement of a prismatic
/// joint) and, for a revolute joint, the cosine and sine of its angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coordinate<T> {
    /// `q_i` \[rad or m\].
    pub value: T,
    /// `cos q_i`.
    pub cos: T,
    /// `sin q_i`.
    pub sin: T,
}

impl Coordinate<f64> {
    /// The coordinate `q`, its cosine and sine computed.
    pub fn of(q: f64) -> Self {
        let (sin, cos) = q.sin_cos();
        Coordinate { value: q, cos, sin }
    }
}

fn coordinates(q: &[f64]) -> Vec<Coordinate<f64>> {
    q.iter().map(|&x| Coordinate::of(x)).collect()
}

/// One joint's numbers. Axes and placement rotations are geometry and stay numbers; lengths,
/// masses, centres of mass and inertias are scalars of the procedure (they may be symbols).
#[derive(Debug, Clone, PartialEq)]
pub struct JointParameters<T> {
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// The parent joint ([`crate::Joint::parent`]): `None` on the base.
    pub parent: Option<usize>,
    /// Unit joint axis, joint frame i.
    pub axis: Vector3<f64>,
    /// Placement rotation of joint frame i in frame i-1 at `q_i = 0`.
    pub rotation: Matrix3<f64>,
    /// Placement translation (origin of frame i in frame i-1 at `q_i = 0`).
    pub translation: Vector3<T>,
    /// Mass of link i.
    pub mass: T,
    /// Centre of mass, joint frame i.
    pub com: Vector3<T>,
    /// Inertia about the centre of mass, joint-frame axes.
    pub inertia_com: Matrix3<T>,
}

/// The model's numbers as scalars of the procedure.
#[derive(Debug, Clone, PartialEq)]
pub struct Parameters<T> {
    /// Per joint, base to tip.
    pub joints: Vec<JointParameters<T>>,
    /// Gravity, world frame.
    pub gravity: Vector3<T>,
}

impl<T: GraphScalar> Parameters<T> {
    /// Every number of the model as a constant.
    pub fn of(model: &Model) -> Self {
        let c = |x: &f64| T::constant(*x);
        Parameters {
            joints: model
                .joints
                .iter()
                .map(|j| JointParameters {
                    kind: j.kind,
                    parent: j.parent,
                    axis: j.axis.into_inner(),
                    rotation: j.placement.rotation.to_rotation_matrix().into_inner(),
                    translation: j.placement.translation.vector.map(|x| c(&x)),
                    mass: c(&j.body.mass),
                    com: j.body.com.map(|x| c(&x)),
                    inertia_com: j.body.inertia_com.map(|x| c(&x)),
                })
                .collect(),
            gravity: model.gravity.map(|x| c(&x)),
        }
    }

    /// Degrees of freedom.
    pub fn nv(&self) -> usize {
        self.joints.len()
    }

    /// The energy graph of these joints.
    pub fn graph(&self) -> EnergyGraph {
        let parents: Vec<Option<usize>> = self.joints.iter().map(|j| j.parent).collect();
        EnergyGraph::tree(&parents)
    }
}

/// Every across and through variable of both graphs for one state.
#[derive(Debug, Clone)]
pub struct GraphVariables<T = f64> {
    /// World rotation of each link (orientation kinematics; G_r carries only its rates).
    pub rotation: Vec<Matrix3<T>>,
    /// World joint axes `e_3^(i)`.
    pub axis: Vec<Vector3<T>>,
    /// G_p branch across variables: positions of the 2n vertices.
    pub x_b_p: Vec<Vector3<T>>,
    /// G_p chord across variables `rho_k`, one per reaction chord (`2n-1` in a chain).
    pub x_c_p: Vec<Vector3<T>>,
    /// Velocities of the vertices (G_p branch across rates).
    pub xd_b_p: Vec<Vector3<T>>,
    /// Rates of the chord vectors `rho_k`.
    pub xd_c_p: Vec<Vector3<T>>,
    /// Accelerations of the vertices.
    pub xdd_b_p: Vec<Vector3<T>>,
    /// Second rates of the chord vectors.
    pub xdd_c_p: Vec<Vector3<T>>,
    /// G_r: angular velocities of the vertices (their bodies') \[rad/s\].
    pub xd_b_r: Vec<Vector3<T>>,
    /// G_r: relative angular velocities across the reaction chords.
    pub xd_c_r: Vec<Vector3<T>>,
    /// G_r: angular accelerations of the vertices.
    pub xdd_b_r: Vec<Vector3<T>>,
    /// G_r: relative angular accelerations across the reaction chords.
    pub xdd_c_r: Vec<Vector3<T>>,
    /// Through variables of G_p (forces \[N\]) on the branches (the entry of a joint on the
    /// base: its base reaction; in a chain entry 0, branch 1).
    pub y_b_p: Vec<Vector3<T>>,
    /// G_p forces on the reaction chords (the joint reaction forces).
    pub y_c_p: Vec<Vector3<T>>,
    /// G_p forces on the external chords (the loads on the mass centres).
    pub y_e_p: Vec<Vector3<T>>,
    /// Through variables of G_r (torques \[N m\]) on the branches.
    pub y_b_r: Vec<Vector3<T>>,
    /// G_r torques on the reaction chords (the joint reaction moments).
    pub y_c_r: Vec<Vector3<T>>,
    /// G_r torques on the external chords (the couples on the bodies).
    pub y_e_r: Vec<Vector3<T>>,
}

/// The result of the reference inverse dynamics.
#[derive(Debug, Clone)]
pub struct ReferenceSolution {
    /// Drive torques (forces at prismatic joints).
    pub tau: DVector<f64>,
    /// Same convention as [`crate::joint_reactions`].
    pub reactions: Vec<Wrench>,
    /// Every across and through variable of the solution.
    pub variables: GraphVariables,
}

/// `(M (x) I_3) x` for stacked 3-vectors, entry by entry (zero entries skipped, `+-1` without a
/// product). Each row is summed from the end where consecutive rows of a triangular `M` overlap
/// (ascending columns for a lower-triangular `M`, descending otherwise), so that for a symbolic
/// scalar the suffix and prefix sums of `P^-1` and `P^-T` share their partial sums.
fn apply<T: GraphScalar>(m: &DMatrix<f64>, x: &[Vector3<T>]) -> Vec<Vector3<T>> {
    let lower = m.upper_triangle() == m.lower_triangle().upper_triangle();
    (0..m.nrows())
        .map(|r| {
            let mut sum = Vector3::zeros();
            let mut add = |c: usize| {
                let k = m[(r, c)];
                if k == 1.0 {
                    sum += x[c];
                } else if k == -1.0 {
                    sum -= x[c];
                } else if k != 0.0 {
                    sum += x[c] * T::constant(k);
                }
            };
            if lower {
                (0..m.ncols()).for_each(&mut add);
            } else {
                (0..m.ncols()).rev().for_each(&mut add);
            }
            sum
        })
        .collect()
}

/// One 3-vector per branch or chord.
type Stacked<T> = Vec<Vector3<T>>;

/// The graph matrices of one topology, and where its chords and base branches stand among the
/// cut-set unknowns (the slots of [`crate::graph`]).
#[derive(Debug, Clone)]
pub struct GraphMatrices {
    /// `P^-T` (lower triangular, entries +-1), by a general dense inverse.
    pub p_hat_inv_t: DMatrix<f64>,
    /// `P^-1`.
    pub p_hat_inv: DMatrix<f64>,
    /// `P*^T`.
    pub p_star_t: DMatrix<f64>,
    /// `P*` (21): `P` restricted to the mass-centre rows.
    pub p_star: DMatrix<f64>,
    /// `E`: the external-chord columns of the reduced incidence.
    pub e: DMatrix<f64>,
    /// Slot of each reaction chord.
    chord_slots: Vec<usize>,
    /// The joints on the base (0-based), in order; joint i's base branch is slot `2i`.
    roots: Vec<usize>,
    /// Per joint, the index of its body's chord and of its parent-side chord.
    body_chord: Vec<usize>,
    parent_chord: Vec<Option<usize>>,
}

impl GraphMatrices {
    /// The matrices of `graph`.
    pub fn new(graph: &EnergyGraph) -> Self {
        let p_hat_inv = graph
            .p_hat()
            .try_inverse()
            .expect("P^ of an energy graph is invertible");
        let n = graph.n;
        GraphMatrices {
            p_hat_inv_t: p_hat_inv.transpose(),
            p_hat_inv,
            p_star_t: graph.p_star().transpose(),
            p_star: graph.p_star(),
            e: graph.e(),
            chord_slots: graph.chord_slots(),
            roots: (0..n).filter(|&i| graph.parents[i].is_none()).collect(),
            body_chord: (0..n).map(|i| graph.body_chord(i)).collect(),
            parent_chord: (0..n).map(|i| graph.parent_chord(i)).collect(),
        }
    }

    /// Number of reaction chords.
    pub fn chords(&self) -> usize {
        self.chord_slots.len()
    }

    /// The slot vector: one entry per base branch of [`Self::roots`] (`bases`, in that order) and
    /// per reaction chord.
    fn slots<T: GraphScalar>(&self, bases: &[Vector3<T>], chords: &[Vector3<T>]) -> Stacked<T> {
        let mut u = vec![Vector3::zeros(); 2 * self.body_chord.len()];
        for (&i, b) in self.roots.iter().zip(bases) {
            u[2 * i] = *b;
        }
        for (&s, c) in self.chord_slots.iter().zip(chords) {
            u[s] = *c;
        }
        u
    }

    /// The inverse of [`Self::slots`]: `(bases, chords)`.
    fn unslot<T: GraphScalar>(&self, u: &[Vector3<T>]) -> (Stacked<T>, Stacked<T>) {
        (
            self.roots.iter().map(|&i| u[2 * i]).collect(),
            self.chord_slots.iter().map(|&s| u[s]).collect(),
        )
    }
}

fn constant<T: GraphScalar>(m: &Matrix3<f64>) -> Matrix3<T> {
    m.map(T::constant)
}

/// The rotation by a joint angle about the unit axis `a`, from its cosine and sine (Rodrigues:
/// `R = c (1 - a a^T) + s [a]x + a a^T`).
fn axis_rotation<T: GraphScalar>(a: &Vector3<f64>, x: &Coordinate<T>) -> Matrix3<T> {
    let aa = a * a.transpose();
    let k = a.cross_matrix();
    Matrix3::from_fn(|r, c| {
        let delta = if r == c { 1.0 } else { 0.0 };
        x.cos * T::constant(delta - aa[(r, c)])
            + x.sin * T::constant(k[(r, c)])
            + T::constant(aa[(r, c)])
    })
}

/// Link orientations `R_i` and world axes (the rotational part of forward kinematics).
pub fn link_orientations<T: GraphScalar>(
    p: &Parameters<T>,
    x: &[Coordinate<T>],
) -> (Vec<Matrix3<T>>, Vec<Vector3<T>>) {
    let mut rot: Vec<Matrix3<T>> = Vec::with_capacity(x.len());
    let mut axes = Vec::with_capacity(x.len());
    for (j, xi) in p.joints.iter().zip(x) {
        let mut r = j.parent.map_or_else(Matrix3::identity, |i| rot[i]) * constant(&j.rotation);
        if j.kind == JointKind::Revolute {
            r *= axis_rotation(&j.axis, xi);
        }
        rot.push(r);
        axes.push(r * j.axis.map(T::constant));
    }
    (rot, axes)
}

/// (9) for G_p positions: the chord across variables `rho_k` (world), and the positions of the
/// contact points of the joints on the base (the across variables of their branches; in a chain
/// `C_{0,1}` on branch 1). Returns `(bases, rho)`.
pub fn eq9_chord_vectors<T: GraphScalar>(
    p: &Parameters<T>,
    m: &GraphMatrices,
    x: &[Coordinate<T>],
    rot: &[Matrix3<T>],
) -> (Stacked<T>, Stacked<T>) {
    // placement translation of joint i in its parent's frame, moved along its axis if prismatic
    let offset = |i: usize| {
        let j = &p.joints[i];
        match j.kind {
            JointKind::Revolute => j.translation,
            JointKind::Prismatic => {
                j.translation + (j.rotation * j.axis).map(T::constant) * x[i].value
            }
        }
    };
    // the mass centres from the joints' origins, world axes (a parent's is there before its child)
    let mut centre: Vec<Vector3<T>> = Vec::with_capacity(p.nv());
    let mut rho = vec![Vector3::zeros(); m.chords()];
    for (i, j) in p.joints.iter().enumerate() {
        if let (Some(k), Some(parent)) = (m.parent_chord[i], j.parent) {
            rho[k] = rot[parent] * offset(i) - centre[parent]; // chord C_p(i) -> C_{p(i),i}
        }
        centre.push(rot[i] * j.com);
        rho[m.body_chord[i]] = -centre[i]; // chord C_i -> C_{p(i),i}
    }
    (m.roots.iter().map(|&i| offset(i)).collect(), rho)
}

/// (28) for G_p and (30) for G_r: branch across variables from the chord ones,
/// `X_b = -P^-T [X_b,roots; X_c]` in slot order (the across variables of the base branches are
/// inputs: the base points).
pub fn eq28_30_branch_across<T: GraphScalar>(
    m: &GraphMatrices,
    bases: &[Vector3<T>],
    chords: &[Vector3<T>],
) -> Vec<Vector3<T>> {
    apply(&(-&m.p_hat_inv_t), &m.slots(bases, chords))
}

/// (31)-(32): chord across rates of G_r, `X'_c^r = -S Q'` (chord `C_i -> C_{p(i),i}` carries
/// `w_{p(i)} - w_i = -q'_i e_3^(i)` for a revolute joint; the other chords are zero).
/// The sign is the paper's `S Q'` with the chord directions of Figure 3.
pub fn eq31_32_joint_rates<T: GraphScalar>(
    p: &Parameters<T>,
    m: &GraphMatrices,
    axes: &[Vector3<T>],
    qd: &[T],
) -> Vec<Vector3<T>> {
    let mut x = vec![Vector3::zeros(); m.chords()];
    for (i, j) in p.joints.iter().enumerate() {
        if j.kind == JointKind::Revolute {
            x[m.body_chord[i]] = -axes[i] * qd[i];
        }
    }
    x
}

/// Sliding of prismatic joints: joint i's contact point moves along `e_3^(i)` relative to its
/// parent body, which shows on its base branch (a joint on the base) or on its parent-side chord
/// `C_{p(i)} -> C_{p(i),i}`. Returns the base-branch entries and the chord entries (zero for
/// revolute joints). This extends (20), which the paper gives for revolute joints only.
fn sliding<T: GraphScalar>(
    p: &Parameters<T>,
    m: &GraphMatrices,
    axes: &[Vector3<T>],
    rate: &[T],
) -> (Stacked<T>, Stacked<T>) {
    let slide = |i: usize| match p.joints[i].kind {
        JointKind::Prismatic => axes[i] * rate[i],
        JointKind::Revolute => Vector3::zeros(),
    };
    let mut chords = vec![Vector3::zeros(); m.chords()];
    for i in 0..p.nv() {
        if let Some(k) = m.parent_chord[i] {
            chords[k] = slide(i);
        }
    }
    (m.roots.iter().map(|&i| slide(i)).collect(), chords)
}

/// (20): G_p chord across rates from G_r branch ones, `rho'_k = w_tail(k) x rho_k` with
/// `w_tail = P*^T X'_b^r` (plus the sliding of prismatic joints).
pub fn eq20_connection_rates<T: GraphScalar>(
    p_star_t: &DMatrix<f64>,
    rho: &[Vector3<T>],
    xd_b_r: &[Vector3<T>],
    slide: &[Vector3<T>],
) -> Vec<Vector3<T>> {
    let w_tail = apply(p_star_t, xd_b_r);
    w_tail
        .iter()
        .zip(rho)
        .zip(slide)
        .map(|((w, r), s)| w.cross(r) + s)
        .collect()
}

/// `R I R^T` of a symmetric `I`: the upper triangle, mirrored (the two triangles are the same
/// numbers, and for symbols the same expressions).
fn world_inertia<T: GraphScalar>(r: &Matrix3<T>, i: &Matrix3<T>) -> Matrix3<T> {
    let ri = r * i;
    let mut w = Matrix3::zeros();
    for a in 0..3 {
        for b in a..3 {
            w[(a, b)] = ri.row(a).dot(&r.row(b));
            w[(b, a)] = w[(a, b)];
        }
    }
    w
}

/// (17): `M_T X''_b^p = -Y_b^p`, masses on the mass-centre vertices, zero on contact points.
pub fn eq17_terminal_forces<T: GraphScalar>(
    p: &Parameters<T>,
    xdd_b_p: &[Vector3<T>],
) -> Vec<Vector3<T>> {
    (0..xdd_b_p.len())
        .map(|k| {
            if k % 2 == 1 {
                -xdd_b_p[k] * p.joints[k / 2].mass
            } else {
                Vector3::zeros()
            }
        })
        .collect()
}

/// (18): `I_T X'_b^r = -Y_b^r`, `I_T = I d/dt + w x I w` with the world inertia about `C_i`.
pub fn eq18_terminal_torques<T: GraphScalar>(
    p: &Parameters<T>,
    rot: &[Matrix3<T>],
    xd_b_r: &[Vector3<T>],
    xdd_b_r: &[Vector3<T>],
) -> Vec<Vector3<T>> {
    (0..xd_b_r.len())
        .map(|k| {
            if k % 2 == 1 {
                let i = k / 2;
                let iw = world_inertia(&rot[i], &p.joints[i].inertia_com);
                let w = xd_b_r[k];
                -(iw * xdd_b_r[k] + w.cross(&(iw * w)))
            } else {
                Vector3::zeros()
            }
        })
        .collect()
}

/// (25): `[Y_1; Y_c] = P^-1 (Y_b' - E Y_e)` with `Y_b'` the branch through variables whose
/// base-branch entries (the unknown base forces; in a chain branch 1's) are moved to the left.
/// Returns `(Y_bases, Y_c)`: the base forces of the joints on the base, and the chords'.
pub fn eq25_cut_set<T: GraphScalar>(
    m: &GraphMatrices,
    y_b: &[Vector3<T>],
    y_e: &[Vector3<T>],
    extra: Option<&[Vector3<T>]>,
) -> (Stacked<T>, Stacked<T>) {
    let e_y = apply(&m.e, y_e);
    let mut rhs: Vec<Vector3<T>> = y_b.iter().zip(&e_y).map(|(b, e)| b - e).collect();
    if let Some(x) = extra {
        for (r, x) in rhs.iter_mut().zip(x) {
            *r -= x;
        }
    }
    for &i in &m.roots {
        rhs[2 * i] = Vector3::zeros();
    }
    m.unslot(&apply(&m.p_hat_inv, &rhs))
}

/// (19): the moments of the G_p chord through variables about the mass centres,
/// `rho_k x Y_c,k^p`, which enter the G_r cut-set at the mass-centre vertices through `P*`.
pub fn eq19_connection_moments<T: GraphScalar>(
    rho: &[Vector3<T>],
    y_c_p: &[Vector3<T>],
) -> Vec<Vector3<T>> {
    rho.iter().zip(y_c_p).map(|(r, y)| r.cross(y)).collect()
}

/// (27): `[Y_1^r; Y_c^r] = P^-1 (Y_b^r' - E Y_e^r - P* (rho x Y_c^p))`.
pub fn eq27_cut_set_torques<T: GraphScalar>(
    m: &GraphMatrices,
    y_b_r: &[Vector3<T>],
    y_e_r: &[Vector3<T>],
    connection: &[Vector3<T>],
) -> (Stacked<T>, Stacked<T>) {
    let extra = apply(&m.p_star, connection);
    eq25_cut_set(m, y_b_r, y_e_r, Some(&extra))
}

/// External loads on the mass centres, world frame: a force and a couple per link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Load<T> {
    /// Force through the mass centre.
    pub force: Vector3<T>,
    /// Couple.
    pub couple: Vector3<T>,
}

fn loads(f_ext: Option<&[ExternalWrench]>) -> Option<Vec<Load<f64>>> {
    f_ext.map(|f| {
        f.iter()
            .map(|w| Load {
                force: w.force,
                couple: w.couple,
            })
            .collect()
    })
}

/// Steps 1-7 of section 2.2.4 for one state: all variables of both graphs.
pub fn solve_graph<T: GraphScalar>(
    p: &Parameters<T>,
    x: &[Coordinate<T>],
    qd: &[T],
    qdd: &[T],
    f_ext: Option<&[Load<T>]>,
) -> GraphVariables<T> {
    let n = p.nv();
    let m = GraphMatrices::new(&p.graph());
    let revolute = |i: usize| p.joints[i].kind == JointKind::Revolute;
    let (rot, axes) = link_orientations(p, x);
    let still = vec![Vector3::zeros(); m.roots.len()];
    // positions
    let (bases, x_c_p) = eq9_chord_vectors(p, &m, x, &rot);
    let x_b_p = eq28_30_branch_across(&m, &bases, &x_c_p);
    // velocities: G_r first (31)-(32), (30); then G_p through the connection (20), (28)
    let xd_c_r = eq31_32_joint_rates(p, &m, &axes, qd);
    let xd_b_r = eq28_30_branch_across(&m, &still, &xd_c_r);
    let (slide_bases, slide) = sliding(p, &m, &axes, qd);
    let xd_c_p = eq20_connection_rates(&m.p_star_t, &x_c_p, &xd_b_r, &slide);
    let xd_b_p = eq28_30_branch_across(&m, &slide_bases, &xd_c_p);
    // accelerations: the time derivatives of the same relations. The axis of joint i is fixed in
    // its parent body, whose angular velocity is that of the contact vertex C_{p(i),i} (entry 2i).
    let mut xdd_c_r = eq31_32_joint_rates(p, &m, &axes, qdd);
    for i in (0..n).filter(|&i| revolute(i)) {
        xdd_c_r[m.body_chord[i]] -= xd_b_r[2 * i].cross(&axes[i]) * qd[i];
    }
    let xdd_b_r = eq28_30_branch_across(&m, &still, &xdd_c_r);
    let (slide_d_bases, mut slide_d) = sliding(p, &m, &axes, qdd);
    for i in (0..n).filter(|&i| !revolute(i)) {
        if let Some(k) = m.parent_chord[i] {
            slide_d[k] += xd_b_r[2 * i].cross(&axes[i]) * qd[i];
        }
    }
    let w_tail = apply(&m.p_star_t, &xd_b_r);
    let xdd_c_p: Vec<Vector3<T>> = eq20_connection_rates(&m.p_star_t, &x_c_p, &xdd_b_r, &slide_d)
        .iter()
        .enumerate()
        .map(|(k, a)| a + w_tail[k].cross(&xd_c_p[k]))
        .collect();
    let xdd_b_p = eq28_30_branch_across(&m, &slide_d_bases, &xdd_c_p);
    // terminal equations and external chords
    let y_b_p = eq17_terminal_forces(p, &xdd_b_p);
    let y_b_r = eq18_terminal_torques(p, &rot, &xd_b_r, &xdd_b_r);
    let y_e_p: Vec<Vector3<T>> = (0..n)
        .map(|i| {
            let g = p.gravity * p.joints[i].mass;
            f_ext.map_or(g, |f| g + f[i].force)
        })
        .collect();
    let y_e_r: Vec<Vector3<T>> = (0..n)
        .map(|i| f_ext.map_or(Vector3::zeros(), |f| f[i].couple))
        .collect();
    // cut-set equations
    let (base_p, y_c_p) = eq25_cut_set(&m, &y_b_p, &y_e_p, None);
    let connection = eq19_connection_moments(&x_c_p, &y_c_p);
    let (base_r, y_c_r) = eq27_cut_set_torques(&m, &y_b_r, &y_e_r, &connection);
    let mut y_b_p = y_b_p;
    let mut y_b_r = y_b_r;
    for (k, &i) in m.roots.iter().enumerate() {
        y_b_p[2 * i] = base_p[k];
        y_b_r[2 * i] = base_r[k];
    }
    GraphVariables {
        rotation: rot,
        axis: axes,
        x_b_p,
        x_c_p,
        xd_b_p,
        xd_c_p,
        xdd_b_p,
        xdd_c_p,
        xd_b_r,
        xd_c_r,
        xdd_b_r,
        xdd_c_r,
        y_b_p,
        y_c_p,
        y_e_p,
        y_b_r,
        y_c_r,
        y_e_r,
    }
}

/// The reaction at one contact point `C_{p(i),i}`: force and moment exerted on link i by its
/// parent `p(i)` (or the base), in joint frame i (see [`crate::joint_reactions`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reaction<T> {
    /// Force, joint-frame axes.
    pub force: Vector3<T>,
    /// Moment about the joint-frame origin, joint-frame axes.
    pub moment: Vector3<T>,
}

/// (32) applied to the through variables, step 7: drive torques are the projections of the
/// reactions at `C_{p(i),i}` on the joint axes; the reactions themselves in joint frames.
pub fn drive_and_reactions<T: GraphScalar>(
    p: &Parameters<T>,
    v: &GraphVariables<T>,
) -> (Vec<T>, Vec<Reaction<T>>) {
    let n = p.nv();
    let graph = p.graph();
    let mut tau = Vec::with_capacity(n);
    let mut reactions = Vec::with_capacity(n);
    for i in 0..n {
        let force = -v.y_c_p[graph.body_chord(i)];
        let moment = -v.y_c_r[graph.body_chord(i)];
        tau.push(match p.joints[i].kind {
            JointKind::Revolute => v.axis[i].dot(&moment),
            JointKind::Prismatic => v.axis[i].dot(&force),
        });
        let rt = v.rotation[i].transpose();
        reactions.push(Reaction {
            force: rt * force,
            moment: rt * moment,
        });
    }
    (tau, reactions)
}

fn check_len(model: &Model, args: &[(&'static str, &[f64])]) -> Result<()> {
    for (name, x) in args {
        if x.len() != model.nv() {
            return Err(Error::Dimension {
                argument: name,
                expected: model.nv(),
                got: x.len(),
            });
        }
    }
    Ok(())
}

/// Inverse dynamics by the graph procedure: drive torques, reactions and every graph variable.
pub fn inverse_dynamics(
    model: &Model,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    f_ext: Option<&[ExternalWrench]>,
) -> Result<ReferenceSolution> {
    check_len(model, &[("q", q), ("qd", qd), ("qdd", qdd)])?;
    let p = Parameters::of(model);
    let variables = solve_graph(&p, &coordinates(q), qd, qdd, loads(f_ext).as_deref());
    let (tau, reactions) = drive_and_reactions(&p, &variables);
    Ok(ReferenceSolution {
        tau: DVector::from_vec(tau),
        reactions: reactions
            .into_iter()
            .map(|r| Wrench {
                force: r.force,
                moment: r.moment,
            })
            .collect(),
        variables,
    })
}

/// (33), left side: `A = (S P^-1) I (S P^-1)^T + (S P^-1 P* x diag X_c^p) P^-1 m P^-T (...)^T`,
/// formed as `J_w^T I J_w + J_v^T m J_v` with the Jacobians of the branch across rates,
/// `J_w = P^-T [0; S]` and `J_v = -P^-T [sigma_1; -diag(rho x) P*^T J_w + Sigma]`, column by
/// column (one column per joint).
pub fn eq33_mass_matrix_of<T: GraphScalar>(p: &Parameters<T>, x: &[Coordinate<T>]) -> DMatrix<T> {
    let n = p.nv();
    let m = GraphMatrices::new(&p.graph());
    let (rot, axes) = link_orientations(p, x);
    let (_, rho) = eq9_chord_vectors(p, &m, x, &rot);
    let nb = 2 * n;
    let columns: Vec<(Stacked<T>, Stacked<T>)> = (0..n)
        .map(|i| {
            // [0; S] and the sliding matrix Sigma, in slot order (the columns of P^): joint i
            // turns its body's chord (slot 2i+1) and slides its parent's side (slot 2i)
            let mut s = vec![Vector3::zeros(); nb];
            let mut sigma = vec![Vector3::zeros(); nb];
            match p.joints[i].kind {
                JointKind::Revolute => s[2 * i + 1] = axes[i],
                JointKind::Prismatic => sigma[2 * i] = axes[i],
            }
            let j_w = apply(&m.p_hat_inv_t, &s);
            let w_tail = apply(&m.p_star_t, &j_w);
            let mut v = sigma;
            for ((r, w), &slot) in rho.iter().zip(&w_tail).zip(&m.chord_slots) {
                v[slot] -= r.cross(w);
            }
            let j_v = apply(&m.p_hat_inv_t, &v).into_iter().map(|x| -x).collect();
            (j_w, j_v)
        })
        .collect();
    let inertia: Vec<Matrix3<T>> = (0..n)
        .map(|b| world_inertia(&rot[b], &p.joints[b].inertia_com))
        .collect();
    DMatrix::from_fn(n, n, |i, j| {
        let (w_i, v_i) = &columns[i];
        let (w_j, v_j) = &columns[j];
        (0..n).fold(T::zero(), |a, b| {
            let k = 2 * b + 1;
            a + w_i[k].dot(&(inertia[b] * w_j[k])) + v_i[k].dot(&v_j[k]) * p.joints[b].mass
        })
    })
}

/// (33) for a numeric model.
pub fn eq33_mass_matrix(model: &Model, q: &[f64]) -> Result<DMatrix<f64>> {
    check_len(model, &[("q", q)])?;
    Ok(eq33_mass_matrix_of(&Parameters::of(model), &coordinates(q)))
}

/// (33), right side (35): `B = T - h(q, q')`, the terms of the procedure without second
/// derivatives moved to the right. (36)-(41) regroup these same terms; as printed they are not
/// consistent (e.g. `B_1` changes sign between section 2.2.4 and 3.2.1, `Z_2` lacks a `diag`), so
/// the reference forms them by running steps 1-7 with `q'' = 0`.
pub fn eq35_right_hand_side_of<T: GraphScalar>(
    p: &Parameters<T>,
    x: &[Coordinate<T>],
    qd: &[T],
    tau: &[T],
    f_ext: Option<&[Load<T>]>,
) -> Vec<T> {
    let zeros = vec![T::zero(); p.nv()];
    let (h, _) = drive_and_reactions(p, &solve_graph(p, x, qd, &zeros, f_ext));
    tau.iter().zip(h).map(|(&t, h)| t - h).collect()
}

/// (35) for a numeric model.
pub fn eq35_right_hand_side(
    model: &Model,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    f_ext: Option<&[ExternalWrench]>,
) -> Result<DVector<f64>> {
    check_len(model, &[("q", q), ("qd", qd), ("tau", tau)])?;
    let b = eq35_right_hand_side_of(
        &Parameters::of(model),
        &coordinates(q),
        qd,
        tau,
        loads(f_ext).as_deref(),
    );
    Ok(DVector::from_vec(b))
}

/// Forward dynamics `q'' = A^-1 B` (Cholesky of the reference `A`).
pub fn forward_dynamics(
    model: &Model,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    f_ext: Option<&[ExternalWrench]>,
) -> Result<DVector<f64>> {
    let a = eq33_mass_matrix(model, q)?;
    let b = eq35_right_hand_side(model, q, qd, tau, f_ext)?;
    let chol = a.cholesky().ok_or_else(|| Error::Singular {
        joint: 0,
        name: model.joints[0].name.clone(),
        value: 0.0,
    })?;
    Ok(chol.solve(&b))
}
