//! `A(q)^-1`, full symmetric (Pinocchio: `computeMinverse`).
//!
//! The mass matrix of a chain is factored from the tip, `A = L^T D L` with `L` unit lower
//! triangular (Featherstone's LTDL, RBDA section 6.2): eliminating joint k first is the
//! articulated-body step of [`super::forward_dynamics`] written on `A` (the pivot `D_k` is joint
//! k's inertia with everything beyond it articulated), so a zero pivot names the same joint as
//! the forward dynamics' [`crate::Error::Singular`]. Then `A^-1 = L^-1 D^-1 L^-T`, column by
//! column. Everything in `data`; nothing allocates.

use nalgebra::DMatrix;

use crate::data::Data;
use crate::error::{Error, Result};
use crate::model::Model;

/// `A(q)^-1` into `data.inverse_mass_matrix` (also leaves `A(q)` in `data.mass_matrix`).
pub fn inverse_mass_matrix<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
) -> Result<&'d DMatrix<f64>> {
    super::mass_matrix(model, data, q)?;
    let n = model.nv();
    let h = &mut data.ltdl;
    h.copy_from(&data.mass_matrix);
    let scale = (0..n).map(|k| h[(k, k)].abs()).fold(0.0, f64::max);
    let parent = |i: usize| model.joints[i].parent;
    for k in (0..n).rev() {
        let d = h[(k, k)];
        if d.is_nan() || d <= 1e-14 * scale {
            return Err(Error::Singular {
                joint: k,
                name: model.joints[k].name.clone(),
                value: d,
            });
        }
        // over k's ancestors only: the tree keeps A's sparsity (no fill-in)
        let mut i = parent(k);
        while let Some(ii) = i {
            let a = h[(k, ii)] / d;
            let mut j = Some(ii);
            while let Some(jj) = j {
                h[(ii, jj)] -= a * h[(k, jj)];
                j = parent(jj);
            }
            h[(k, ii)] = a;
            i = parent(ii);
        }
    }
    // column c of A^-1 solves A x = e_c: L^T z = e_c, D w = z, L x = w
    let x = &mut data.inverse_mass_matrix;
    for c in 0..n {
        for i in (0..n).rev() {
            let mut z = if i == c { 1.0 } else { 0.0 };
            for k in i + 1..n {
                z -= h[(k, i)] * x[(k, c)];
            }
            x[(i, c)] = z;
        }
        for i in 0..n {
            x[(i, c)] /= h[(i, i)];
        }
        for i in 0..n {
            let mut v = x[(i, c)];
            for j in 0..i {
                v -= h[(i, j)] * x[(j, c)];
            }
            x[(i, c)] = v;
        }
    }
    Ok(&data.inverse_mass_matrix)
}
