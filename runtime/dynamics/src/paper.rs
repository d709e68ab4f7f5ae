//! The reference path: section 2.2 of the paper, equation by equation, with dense matrices.
//!
//! Nothing here is fast and nothing is clever: every across and through variable of both graphs
//! is formed explicitly from the graph matrices of [`crate::graph`] (`P^-1` is a general dense
//! inverse, the products are Kronecker-expanded block products), so that the fast path of
//! [`crate::algo`] can be checked against it (`tests/reference_path.rs`, agreement 1e-12).
//!
//! Conventions (the consistent form, see the deviations in [`crate::graph`]):
//! * across variables: G_p branches carry positions of the vertices from `O0` (their rates are
//!   velocities), G_p chords the local vectors `rho_k = x(head) - x(tail)`; G_r carries angular
//!   velocities, a contact vertex `C_{i-1,i}` moving with link i-1;
//! * through variables: branch `O0 -> C_i` the D'Alembert force/torque, branch 1 the base reaction
//!   on link 1, a reaction chord `C_i -> contact` minus the force (G_p) and minus the pure moment
//!   about the contact point (G_r) exerted on link i there; external chords the loads on `C_i`.
//! * vectors in world axes; index vectors are 0-based in code (vertex `k` of the paper is entry
//!   `k-1` of a branch vector, chord `2n+k` is entry `k-1` of a chord vector).

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

use crate::data::{ExternalWrench, Wrench};
use crate::error::{Error, Result};
use crate::graph::EnergyGraph;
use crate::model::{JointKind, Model};

/// Every across and through variable of both graphs for one state.
#[derive(Debug, Clone)]
pub struct GraphVariables {
    /// World rotation of each link (orientation kinematics; G_r carries only its rates).
    pub rotation: Vec<Matrix3<f64>>,
    /// World joint axes `e_3^(i)`.
    pub axis: Vec<Vector3<f64>>,
    /// G_p branch across variables: positions of the 2n vertices.
    pub x_b_p: Vec<Vector3<f64>>,
    /// G_p chord across variables `rho_k` (2n-1).
    pub x_c_p: Vec<Vector3<f64>>,
    /// Rates of the above.
    pub xd_b_p: Vec<Vector3<f64>>,
    pub xd_c_p: Vec<Vector3<f64>>,
    pub xdd_b_p: Vec<Vector3<f64>>,
    pub xdd_c_p: Vec<Vector3<f64>>,
    /// G_r: angular velocities of the vertices and relative ones of the chords, and their rates.
    pub xd_b_r: Vec<Vector3<f64>>,
    pub xd_c_r: Vec<Vector3<f64>>,
    pub xdd_b_r: Vec<Vector3<f64>>,
    pub xdd_c_r: Vec<Vector3<f64>>,
    /// Through variables: branches (entry 0 = base reaction on branch 1), chords, external chords.
    pub y_b_p: Vec<Vector3<f64>>,
    pub y_c_p: Vec<Vector3<f64>>,
    pub y_e_p: Vec<Vector3<f64>>,
    pub y_b_r: Vec<Vector3<f64>>,
    pub y_c_r: Vec<Vector3<f64>>,
    pub y_e_r: Vec<Vector3<f64>>,
}

/// The result of the reference inverse dynamics.
#[derive(Debug, Clone)]
pub struct ReferenceSolution {
    pub tau: DVector<f64>,
    /// Same convention as [`crate::joint_reactions`].
    pub reactions: Vec<Wrench>,
    pub variables: GraphVariables,
}

/// `M (x) I_3`: a scalar graph matrix acting on stacked 3-vectors.
fn kron3(m: &DMatrix<f64>) -> DMatrix<f64> {
    DMatrix::from_fn(3 * m.nrows(), 3 * m.ncols(), |r, c| {
        if r % 3 == c % 3 {
            m[(r / 3, c / 3)]
        } else {
            0.0
        }
    })
}

fn stack(v: &[Vector3<f64>]) -> DVector<f64> {
    DVector::from_iterator(3 * v.len(), v.iter().flat_map(|x| x.iter().copied()))
}

fn unstack(v: &DVector<f64>) -> Vec<Vector3<f64>> {
    (0..v.len() / 3)
        .map(|k| Vector3::new(v[3 * k], v[3 * k + 1], v[3 * k + 2]))
        .collect()
}

/// `(M (x) I_3) x` for stacked 3-vectors.
fn apply(m: &DMatrix<f64>, x: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
    unstack(&(kron3(m) * stack(x)))
}

/// `[first; rest]`.
fn prepend(first: Vector3<f64>, rest: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
    std::iter::once(first).chain(rest.iter().copied()).collect()
}

/// The graph matrices a call needs.
struct Matrices {
    /// `P^-T` (lower triangular, entries +-1), by a general dense inverse.
    p_hat_inv_t: DMatrix<f64>,
    /// `P^-1`.
    p_hat_inv: DMatrix<f64>,
    p_star_t: DMatrix<f64>,
    p_star: DMatrix<f64>,
    e: DMatrix<f64>,
}

impl Matrices {
    fn new(n: usize) -> Self {
        let graph = EnergyGraph::new(n);
        let p_hat_inv = graph
            .p_hat()
            .try_inverse()
            .expect("P^ of an energy graph is invertible");
        Matrices {
            p_hat_inv_t: p_hat_inv.transpose(),
            p_hat_inv,
            p_star_t: graph.p_star().transpose(),
            p_star: graph.p_star(),
            e: graph.e(),
        }
    }
}

/// Link orientations `R_i` and world axes (the rotational part of forward kinematics).
pub fn link_orientations(model: &Model, q: &[f64]) -> (Vec<Matrix3<f64>>, Vec<Vector3<f64>>) {
    let mut r = Matrix3::identity();
    let mut rot = Vec::with_capacity(q.len());
    let mut axes = Vec::with_capacity(q.len());
    for (j, &qi) in model.joints.iter().zip(q) {
        let pl = j.placement.rotation.to_rotation_matrix().into_inner();
        let jr = match j.kind {
            JointKind::Revolute => nalgebra::Rotation3::from_axis_angle(&j.axis, qi).into_inner(),
            JointKind::Prismatic => Matrix3::identity(),
        };
        r = r * pl * jr;
        rot.push(r);
        axes.push(r * j.axis.into_inner());
    }
    (rot, axes)
}

/// (9) for G_p positions: the chord across variables `rho_k` (world), and the position of the
/// base contact point `C_{0,1}` (the across variable of branch 1).
pub fn eq9_chord_vectors(
    model: &Model,
    q: &[f64],
    rot: &[Matrix3<f64>],
) -> (Vector3<f64>, Vec<Vector3<f64>>) {
    let n = model.nv();
    // placement translation of joint i+1 in frame i, moved along its axis if prismatic
    let offset = |i: usize| {
        let j = &model.joints[i];
        let t = j.placement.translation.vector;
        match j.kind {
            JointKind::Revolute => t,
            JointKind::Prismatic => t + j.placement.rotation * j.axis.into_inner() * q[i],
        }
    };
    let base = offset(0);
    let mut rho = Vec::with_capacity(2 * n - 1);
    for i in 0..n {
        let c = rot[i] * model.joints[i].body.com;
        rho.push(-c); // chord C_i -> C_{i-1,i}
        if i + 1 < n {
            rho.push(rot[i] * offset(i + 1) - c); // chord C_i -> C_{i,i+1}
        }
    }
    (base, rho)
}

/// (28) for G_p and (30) for G_r: branch across variables from the chord ones,
/// `X_b = -P^-T [X_b,1; X_c]` (the across variable of branch 1 is an input: the base point).
pub fn eq28_30_branch_across(
    p_hat_inv_t: &DMatrix<f64>,
    first: Vector3<f64>,
    chords: &[Vector3<f64>],
) -> Vec<Vector3<f64>> {
    apply(&(-p_hat_inv_t), &prepend(first, chords))
}

/// (31)-(32): chord across rates of G_r, `X'_c^r = -S Q'` (chord `C_i -> C_{i-1,i}` carries
/// `w_{i-1} - w_i = -q'_i e_3^(i)` for a revolute joint; the other chords are zero).
/// The sign is the paper's `S Q'` with the chord directions of Figure 3.
pub fn eq31_32_joint_rates(model: &Model, axes: &[Vector3<f64>], qd: &[f64]) -> Vec<Vector3<f64>> {
    let n = model.nv();
    let mut x = vec![Vector3::zeros(); 2 * n - 1];
    for i in 0..n {
        if model.joints[i].kind == JointKind::Revolute {
            x[2 * i] = -axes[i] * qd[i];
        }
    }
    x
}

/// Sliding of prismatic joints: joint i's contact point moves along `e_3^(i)` relative to link
/// i-1, which shows on branch 1 (i = 1) or on chord `C_{i-1} -> C_{i-1,i}`. Returns the branch-1
/// entry and the chord entries (zero for revolute joints). This extends (20), which the paper
/// gives for revolute joints only.
fn sliding(
    model: &Model,
    axes: &[Vector3<f64>],
    rate: &[f64],
) -> (Vector3<f64>, Vec<Vector3<f64>>) {
    let n = model.nv();
    let mut chords = vec![Vector3::zeros(); 2 * n - 1];
    let mut first = Vector3::zeros();
    for i in 0..n {
        if model.joints[i].kind == JointKind::Prismatic {
            if i == 0 {
                first = axes[0] * rate[0];
            } else {
                chords[2 * i - 1] = axes[i] * rate[i];
            }
        }
    }
    (first, chords)
}

/// (20): G_p chord across rates from G_r branch ones, `rho'_k = w_tail(k) x rho_k` with
/// `w_tail = P*^T X'_b^r` (plus the sliding of prismatic joints).
pub fn eq20_connection_rates(
    p_star_t: &DMatrix<f64>,
    rho: &[Vector3<f64>],
    xd_b_r: &[Vector3<f64>],
    slide: &[Vector3<f64>],
) -> Vec<Vector3<f64>> {
    let w_tail = apply(p_star_t, xd_b_r);
    w_tail
        .iter()
        .zip(rho)
        .zip(slide)
        .map(|((w, r), s)| w.cross(r) + s)
        .collect()
}

/// (17): `M_T X''_b^p = -Y_b^p`, masses on the mass-centre vertices, zero on contact points.
pub fn eq17_terminal_forces(model: &Model, xdd_b_p: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
    (0..xdd_b_p.len())
        .map(|k| {
            if k % 2 == 1 {
                -xdd_b_p[k] * model.joints[k / 2].body.mass
            } else {
                Vector3::zeros()
            }
        })
        .collect()
}

/// (18): `I_T X'_b^r = -Y_b^r`, `I_T = I d/dt + w x I w` with the world inertia about `C_i`.
pub fn eq18_terminal_torques(
    model: &Model,
    rot: &[Matrix3<f64>],
    xd_b_r: &[Vector3<f64>],
    xdd_b_r: &[Vector3<f64>],
) -> Vec<Vector3<f64>> {
    (0..xd_b_r.len())
        .map(|k| {
            if k % 2 == 1 {
                let i = k / 2;
                let iw = rot[i] * model.joints[i].body.inertia_com * rot[i].transpose();
                let w = xd_b_r[k];
                -(iw * xdd_b_r[k] + w.cross(&(iw * w)))
            } else {
                Vector3::zeros()
            }
        })
        .collect()
}

/// (25): `[Y_1; Y_c] = P^-1 (Y_b' - E Y_e)` with `Y_b'` the branch through variables whose
/// branch-1 entry (the unknown base force) is moved to the left. Returns `(Y_1, Y_c)`.
pub fn eq25_cut_set(
    p_hat_inv: &DMatrix<f64>,
    e: &DMatrix<f64>,
    y_b: &[Vector3<f64>],
    y_e: &[Vector3<f64>],
    extra: Option<&[Vector3<f64>]>,
) -> (Vector3<f64>, Vec<Vector3<f64>>) {
    let mut rhs = stack(y_b) - kron3(e) * stack(y_e);
    if let Some(x) = extra {
        rhs -= stack(x);
    }
    rhs.fixed_rows_mut::<3>(0).fill(0.0);
    let u = unstack(&(kron3(p_hat_inv) * rhs));
    (u[0], u[1..].to_vec())
}

/// (19): the moments of the G_p chord through variables about the mass centres,
/// `rho_k x Y_c,k^p`, which enter the G_r cut-set at the mass-centre vertices through `P*`.
pub fn eq19_connection_moments(rho: &[Vector3<f64>], y_c_p: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
    rho.iter().zip(y_c_p).map(|(r, y)| r.cross(y)).collect()
}

/// (27): `[Y_1^r; Y_c^r] = P^-1 (Y_b^r' - E Y_e^r - P* (rho x Y_c^p))`.
pub fn eq27_cut_set_torques(
    p_hat_inv: &DMatrix<f64>,
    e: &DMatrix<f64>,
    p_star: &DMatrix<f64>,
    y_b_r: &[Vector3<f64>],
    y_e_r: &[Vector3<f64>],
    connection: &[Vector3<f64>],
) -> (Vector3<f64>, Vec<Vector3<f64>>) {
    let extra = apply(p_star, connection);
    eq25_cut_set(p_hat_inv, e, y_b_r, y_e_r, Some(&extra))
}

/// Steps 1-7 of section 2.2.4 for one state: all variables of both graphs.
fn solve_graph(
    m: &Matrices,
    model: &Model,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    f_ext: Option<&[ExternalWrench]>,
) -> GraphVariables {
    let n = model.nv();
    let (rot, axes) = link_orientations(model, q);
    // positions
    let (base, x_c_p) = eq9_chord_vectors(model, q, &rot);
    let x_b_p = eq28_30_branch_across(&m.p_hat_inv_t, base, &x_c_p);
    // velocities: G_r first (31)-(32), (30); then G_p through the connection (20), (28)
    let xd_c_r = eq31_32_joint_rates(model, &axes, qd);
    let xd_b_r = eq28_30_branch_across(&m.p_hat_inv_t, Vector3::zeros(), &xd_c_r);
    let (slide0, slide) = sliding(model, &axes, qd);
    let xd_c_p = eq20_connection_rates(&m.p_star_t, &x_c_p, &xd_b_r, &slide);
    let xd_b_p = eq28_30_branch_across(&m.p_hat_inv_t, slide0, &xd_c_p);
    // accelerations: the time derivatives of the same relations. The axis of joint i is fixed in
    // link i-1, whose angular velocity is that of the contact vertex C_{i-1,i}.
    let mut xdd_c_r = eq31_32_joint_rates(model, &axes, qdd);
    for i in 0..n {
        if model.joints[i].kind == JointKind::Revolute {
            xdd_c_r[2 * i] -= xd_b_r[2 * i].cross(&axes[i]) * qd[i];
        }
    }
    let xdd_b_r = eq28_30_branch_across(&m.p_hat_inv_t, Vector3::zeros(), &xdd_c_r);
    let (slide_d0, mut slide_d) = sliding(model, &axes, qdd);
    for i in 1..n {
        if model.joints[i].kind == JointKind::Prismatic {
            slide_d[2 * i - 1] += xd_b_r[2 * i].cross(&axes[i]) * qd[i];
        }
    }
    let w_tail = apply(&m.p_star_t, &xd_b_r);
    let xdd_c_p: Vec<Vector3<f64>> = eq20_connection_rates(&m.p_star_t, &x_c_p, &xdd_b_r, &slide_d)
        .iter()
        .enumerate()
        .map(|(k, a)| a + w_tail[k].cross(&xd_c_p[k]))
        .collect();
    let xdd_b_p = eq28_30_branch_across(&m.p_hat_inv_t, slide_d0, &xdd_c_p);
    // terminal equations and external chords
    let y_b_p = eq17_terminal_forces(model, &xdd_b_p);
    let y_b_r = eq18_terminal_torques(model, &rot, &xd_b_r, &xdd_b_r);
    let y_e_p: Vec<Vector3<f64>> = (0..n)
        .map(|i| {
            model.gravity * model.joints[i].body.mass
                + f_ext.map_or(Vector3::zeros(), |f| f[i].force)
        })
        .collect();
    let y_e_r: Vec<Vector3<f64>> = (0..n)
        .map(|i| f_ext.map_or(Vector3::zeros(), |f| f[i].couple))
        .collect();
    // cut-set equations
    let (y1_p, y_c_p) = eq25_cut_set(&m.p_hat_inv, &m.e, &y_b_p, &y_e_p, None);
    let connection = eq19_connection_moments(&x_c_p, &y_c_p);
    let (y1_r, y_c_r) =
        eq27_cut_set_torques(&m.p_hat_inv, &m.e, &m.p_star, &y_b_r, &y_e_r, &connection);
    let mut y_b_p = y_b_p;
    let mut y_b_r = y_b_r;
    y_b_p[0] = y1_p;
    y_b_r[0] = y1_r;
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

/// (32) applied to the through variables, step 7: drive torques are the projections of the
/// reactions at `C_{i-1,i}` on the joint axes; the reactions themselves in joint frames.
fn drive_and_reactions(model: &Model, v: &GraphVariables) -> (DVector<f64>, Vec<Wrench>) {
    let n = model.nv();
    let mut tau = DVector::zeros(n);
    let mut reactions = Vec::with_capacity(n);
    for i in 0..n {
        let force = -v.y_c_p[2 * i];
        let moment = -v.y_c_r[2 * i];
        tau[i] = match model.joints[i].kind {
            JointKind::Revolute => v.axis[i].dot(&moment),
            JointKind::Prismatic => v.axis[i].dot(&force),
        };
        let rt = v.rotation[i].transpose();
        reactions.push(Wrench {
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
    let m = Matrices::new(model.nv());
    let variables = solve_graph(&m, model, q, qd, qdd, f_ext);
    let (tau, reactions) = drive_and_reactions(model, &variables);
    Ok(ReferenceSolution {
        tau,
        reactions,
        variables,
    })
}

/// (33), left side: `A = (S P^-1) I (S P^-1)^T + (S P^-1 P* x diag X_c^p) P^-1 m P^-T (...)^T`,
/// formed as `J_w^T I J_w + J_v^T m J_v` with the Jacobians of the branch across rates,
/// `J_w = P^-T [0; S]` and `J_v = -P^-T [sigma_1; -diag(rho x) P*^T J_w + Sigma]`.
pub fn eq33_mass_matrix(model: &Model, q: &[f64]) -> Result<DMatrix<f64>> {
    check_len(model, &[("q", q)])?;
    let n = model.nv();
    let m = Matrices::new(n);
    let (rot, axes) = link_orientations(model, q);
    let (_, rho) = eq9_chord_vectors(model, q, &rot);
    let nb = 2 * n;
    // [0; S] and the sliding matrix Sigma, block rows indexed like the columns of P^
    let mut s = DMatrix::zeros(3 * nb, n);
    let mut sigma = DMatrix::zeros(3 * nb, n);
    for i in 0..n {
        match model.joints[i].kind {
            JointKind::Revolute => s
                .fixed_view_mut::<3, 1>(3 * (2 * i + 1), i)
                .copy_from(&axes[i]),
            JointKind::Prismatic => {
                let row = if i == 0 { 0 } else { 3 * (2 * i) };
                sigma.fixed_view_mut::<3, 1>(row, i).copy_from(&axes[i]);
            }
        }
    }
    let kinv_t = kron3(&m.p_hat_inv_t);
    let j_w = &kinv_t * &s;
    let w_tail = kron3(&m.p_star_t) * &j_w;
    let mut rho_x = DMatrix::zeros(3 * nb, 3 * (nb - 1));
    for (k, r) in rho.iter().enumerate() {
        rho_x
            .fixed_view_mut::<3, 3>(3 * (k + 1), 3 * k)
            .copy_from(&(-r.cross_matrix()));
    }
    let j_v = -(&kinv_t * (&rho_x * w_tail + sigma));
    let mut inertia = DMatrix::zeros(3 * nb, 3 * nb);
    let mut mass = DMatrix::zeros(3 * nb, 3 * nb);
    for i in 0..n {
        let b = &model.joints[i].body;
        let k = 3 * (2 * i + 1);
        inertia
            .fixed_view_mut::<3, 3>(k, k)
            .copy_from(&(rot[i] * b.inertia_com * rot[i].transpose()));
        mass.fixed_view_mut::<3, 3>(k, k)
            .copy_from(&(Matrix3::identity() * b.mass));
    }
    Ok(j_w.transpose() * inertia * &j_w + j_v.transpose() * mass * &j_v)
}

/// (33), right side (35): `B = T - h(q, q')`, the terms of the procedure without second
/// derivatives moved to the right. (36)-(41) regroup these same terms; as printed they are not
/// consistent (e.g. `B_1` changes sign between section 2.2.4 and 3.2.1, `Z_2` lacks a `diag`), so
/// the reference forms them by running steps 1-7 with `q'' = 0`.
pub fn eq35_right_hand_side(
    model: &Model,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    f_ext: Option<&[ExternalWrench]>,
) -> Result<DVector<f64>> {
    check_len(model, &[("q", q), ("qd", qd), ("tau", tau)])?;
    let zeros = vec![0.0; model.nv()];
    let h = inverse_dynamics(model, q, qd, &zeros, f_ext)?.tau;
    Ok(DVector::from_column_slice(tau) - h)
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
