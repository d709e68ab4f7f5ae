//! Mimic joints coupled: the dynamics in the independent coordinates.
//!
//! A URDF `<mimic>` joint follows its source, `q_j = m_j q_s + o_j` ([`Mimic`]). The model's
//! algorithms take every joint as independent (Pinocchio's default); on request a [`Coupled`]
//! model runs them in the `n_c` independent coordinates `q_c` (every joint that mimics nothing,
//! in the model's order), through the constant `n x n_c` matrix `G` with `q = G q_c + o`,
//! `q' = G q'_c`, `q'' = G q''_c`:
//!
//! * inverse dynamics `T_c = G^T T(q, q', q'')`: the generalised force on each coordinate is the
//!   virtual power of every joint it moves, `q'_c . T_c = q' . T`;
//! * mass matrix `A_c = G^T A G`, bias `h_c = G^T h`, so that `A_c q''_c + h_c = T_c`;
//! * forward dynamics `q''_c = A_c^-1 (T_c - h_c)` (Cholesky of `A_c`, in place);
//! * joint reactions per joint of the model (a mimic joint's drive torque is the coupling's
//!   constraint torque there).
//!
//! This is Pinocchio's `buildModelFromUrdf(..., mimic=True)` for `rnea` and `crba`
//! (`tests/vendor_models.rs` compares them on the Panda, whose second finger mimics the first).
//! Unlike Pinocchio 4.1 a source may come after its mimic in the joint order (TALOS, Romeo).
//! Nothing here allocates after [`CoupledData::new`].

use nalgebra::{DMatrix, DVector};

use crate::data::{Data, ExternalWrench, Wrench};
use crate::error::{Error, Result};
use crate::model::{Mimic, Model};

/// A model with its mimic joints coupled to their sources.
#[derive(Debug, Clone, PartialEq)]
pub struct Coupled {
    model: Model,
    /// The independent joints (indices into the model's joints), in order: coordinate `k` of
    /// `q_c` is joint `independent[k]`.
    independent: Vec<usize>,
    /// Per joint of the model: the coordinate it follows, the multiplier and the offset
    /// (`1` and `0` for an independent joint).
    follows: Vec<(usize, f64, f64)>,
}

impl Coupled {
    /// Couples the model's [`Model::mimics`] (a model without mimics is its own coupling);
    /// refuses a model with [`Model::unusable_mimics`].
    pub fn new(model: Model) -> Result<Self> {
        if let Some(reason) = model.unusable_mimics.first() {
            return Err(Error::Uncoupled {
                model: model.name.clone(),
                reason: reason.clone(),
            });
        }
        let n = model.nv();
        let mimic_of = |j: usize| model.mimics.iter().find(|m| m.joint == j);
        let independent: Vec<usize> = (0..n).filter(|&j| mimic_of(j).is_none()).collect();
        let coordinate = |j: usize| independent.iter().position(|&i| i == j);
        let follows = (0..n)
            .map(|j| match mimic_of(j) {
                Some(&Mimic {
                    source,
                    multiplier,
                    offset,
                    ..
                }) => (
                    coordinate(source)
                        .expect("a mimic's source mimics nothing (the loader checks)"),
                    multiplier,
                    offset,
                ),
                None => (coordinate(j).expect("an independent joint"), 1.0, 0.0),
            })
            .collect();
        Ok(Coupled {
            model,
            independent,
            follows,
        })
    }

    /// The model with every joint, mimic joints included.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Number of independent coordinates `n_c`.
    pub fn nv(&self) -> usize {
        self.independent.len()
    }

    /// The names of the independent coordinates, in the order of `q_c`.
    pub fn joint_names(&self) -> impl Iterator<Item = &str> {
        self.independent
            .iter()
            .map(|&j| self.model.joints[j].name.as_str())
    }

    /// `q = G q_c + o`: every joint's position from the independent coordinates.
    pub fn positions(&self, q_c: &[f64], q: &mut [f64]) {
        for (x, &(k, m, o)) in q.iter_mut().zip(&self.follows) {
            *x = m * q_c[k] + o;
        }
    }

    /// `x = G x_c`: every joint's rate (velocity, acceleration) from the coordinates'.
    pub fn rates(&self, x_c: &[f64], x: &mut [f64]) {
        for (x, &(k, m, _)) in x.iter_mut().zip(&self.follows) {
            *x = m * x_c[k];
        }
    }

    /// `y_c = G^T y`: the generalised forces on the coordinates from the joints'.
    fn reduce(&self, y: &[f64], y_c: &mut DVector<f64>) {
        y_c.fill(0.0);
        for (y, &(k, m, _)) in y.iter().zip(&self.follows) {
            y_c[k] += m * y;
        }
    }

    fn check(&self, args: &[(&'static str, &[f64])]) -> Result<()> {
        for (argument, x) in args {
            if x.len() != self.nv() {
                return Err(Error::Dimension {
                    argument,
                    expected: self.nv(),
                    got: x.len(),
                });
            }
        }
        Ok(())
    }
}

/// The workspace of a [`Coupled`] model: the model's [`Data`], the expanded state and the
/// outputs in the independent coordinates.
#[derive(Debug, Clone)]
pub struct CoupledData {
    /// The workspace of the model with every joint.
    pub data: Data,
    /// The expanded state (every joint of the model): positions.
    pub q: Vec<f64>,
    /// Velocities of every joint.
    pub qd: Vec<f64>,
    /// Accelerations of every joint.
    pub qdd: Vec<f64>,
    /// `T_c`: the drive torques of the independent coordinates.
    pub tau: DVector<f64>,
    /// `A_c`: their mass matrix.
    pub mass_matrix: DMatrix<f64>,
    /// `h_c`: their bias torques (Coriolis, centrifugal, gravity).
    pub bias: DVector<f64>,
    /// `q''_c`: their accelerations.
    pub qdd_c: DVector<f64>,
    /// The Cholesky factor of `A_c` (lower triangle).
    factor: DMatrix<f64>,
}

impl CoupledData {
    /// The workspace of `coupled`, allocated here once.
    pub fn new(coupled: &Coupled) -> Self {
        let (n, n_c) = (coupled.model.nv(), coupled.nv());
        CoupledData {
            data: Data::new(&coupled.model),
            q: vec![0.0; n],
            qd: vec![0.0; n],
            qdd: vec![0.0; n],
            tau: DVector::zeros(n_c),
            mass_matrix: DMatrix::zeros(n_c, n_c),
            bias: DVector::zeros(n_c),
            qdd_c: DVector::zeros(n_c),
            factor: DMatrix::zeros(n_c, n_c),
        }
    }

    fn expand(&mut self, c: &Coupled, q: &[f64], qd: &[f64], qdd: &[f64]) {
        c.positions(q, &mut self.q);
        c.rates(qd, &mut self.qd);
        c.rates(qdd, &mut self.qdd);
    }
}

/// `T_c = G^T T(q, q', q'')` into `d.tau`.
pub fn inverse_dynamics<'d>(
    c: &Coupled,
    d: &'d mut CoupledData,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    f_ext: Option<&[ExternalWrench]>,
) -> Result<&'d DVector<f64>> {
    c.check(&[("q", q), ("qd", qd), ("qdd", qdd)])?;
    d.expand(c, q, qd, qdd);
    let state = (d.q.as_slice(), d.qd.as_slice(), d.qdd.as_slice());
    reduced_inverse_dynamics(c, &mut d.data, state, f_ext, &mut d.tau)?;
    Ok(&d.tau)
}

/// `G^T T` of the expanded state `d.q, d.qd, d.qdd` into `out` (`d.tau` or `d.bias`).
fn reduced_inverse_dynamics(
    c: &Coupled,
    data: &mut Data,
    (q, qd, qdd): (&[f64], &[f64], &[f64]),
    f_ext: Option<&[ExternalWrench]>,
    out: &mut DVector<f64>,
) -> Result<()> {
    let tau = crate::inverse_dynamics(&c.model, data, q, qd, qdd, f_ext)?;
    c.reduce(tau.as_slice(), out);
    Ok(())
}

/// `A_c = G^T A G` into `d.mass_matrix`.
pub fn mass_matrix<'d>(c: &Coupled, d: &'d mut CoupledData, q: &[f64]) -> Result<&'d DMatrix<f64>> {
    c.check(&[("q", q)])?;
    c.positions(q, &mut d.q);
    let a = crate::mass_matrix(&c.model, &mut d.data, &d.q)?;
    d.mass_matrix.fill(0.0);
    for (j, &(kj, mj, _)) in c.follows.iter().enumerate() {
        for (i, &(ki, mi, _)) in c.follows.iter().enumerate() {
            d.mass_matrix[(ki, kj)] += mi * mj * a[(i, j)];
        }
    }
    Ok(&d.mass_matrix)
}

/// `h_c = G^T h(q, q')` into `d.bias`.
pub fn bias<'d>(
    c: &Coupled,
    d: &'d mut CoupledData,
    q: &[f64],
    qd: &[f64],
) -> Result<&'d DVector<f64>> {
    c.check(&[("q", q), ("qd", qd)])?;
    c.positions(q, &mut d.q);
    c.rates(qd, &mut d.qd);
    let h = crate::bias(&c.model, &mut d.data, &d.q, &d.qd)?;
    c.reduce(h.as_slice(), &mut d.bias);
    Ok(&d.bias)
}

/// `q''_c = A_c^-1 (T_c - h_c)` into `d.qdd_c`, `h_c` with the external loads.
pub fn forward_dynamics<'d>(
    c: &Coupled,
    d: &'d mut CoupledData,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    f_ext: Option<&[ExternalWrench]>,
) -> Result<&'d DVector<f64>> {
    c.check(&[("q", q), ("qd", qd), ("tau", tau)])?;
    mass_matrix(c, d, q)?;
    c.rates(qd, &mut d.qd);
    d.qdd.fill(0.0);
    // h_c with the loads
    let state = (d.q.as_slice(), d.qd.as_slice(), d.qdd.as_slice());
    reduced_inverse_dynamics(c, &mut d.data, state, f_ext, &mut d.bias)?;
    for ((x, t), h) in d.qdd_c.iter_mut().zip(tau).zip(&d.bias) {
        *x = t - h;
    }
    d.factor.copy_from(&d.mass_matrix);
    cholesky_solve(&mut d.factor, &mut d.qdd_c).map_err(|(k, value)| Error::Singular {
        joint: c.independent[k],
        name: c.model.joints[c.independent[k]].name.clone(),
        value,
    })?;
    Ok(&d.qdd_c)
}

/// The joint reactions at the expanded state, per joint of the model (see
/// [`crate::joint_reactions`]).
pub fn joint_reactions<'d>(
    c: &Coupled,
    d: &'d mut CoupledData,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    f_ext: Option<&[ExternalWrench]>,
) -> Result<&'d [Wrench]> {
    c.check(&[("q", q), ("qd", qd), ("qdd", qdd)])?;
    d.expand(c, q, qd, qdd);
    crate::joint_reactions(&c.model, &mut d.data, &d.q, &d.qd, &d.qdd, f_ext)
}

/// Solves `A x = b` in place by Cholesky (`a`'s lower triangle becomes the factor, `b` becomes
/// `x`). `Err((k, pivot))` where the `k`-th pivot is not positive.
fn cholesky_solve(
    a: &mut DMatrix<f64>,
    b: &mut DVector<f64>,
) -> std::result::Result<(), (usize, f64)> {
    let n = a.nrows();
    for j in 0..n {
        let pivot = a[(j, j)] - (0..j).map(|k| a[(j, k)] * a[(j, k)]).sum::<f64>();
        if pivot.is_nan() || pivot <= 0.0 {
            return Err((j, pivot));
        }
        let l = pivot.sqrt();
        a[(j, j)] = l;
        for i in j + 1..n {
            let s = a[(i, j)] - (0..j).map(|k| a[(i, k)] * a[(j, k)]).sum::<f64>();
            a[(i, j)] = s / l;
        }
    }
    for i in 0..n {
        b[i] = (b[i] - (0..i).map(|k| a[(i, k)] * b[k]).sum::<f64>()) / a[(i, i)];
    }
    for i in (0..n).rev() {
        b[i] = (b[i] - (i + 1..n).map(|k| a[(k, i)] * b[k]).sum::<f64>()) / a[(i, i)];
    }
    Ok(())
}
