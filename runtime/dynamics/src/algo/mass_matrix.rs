//! The mass matrix `A(q)` of (33): `A = J^T M J` summed over bodies, computed as composite
//! inertias. `A_ji = S_j . (I^c_i S_i)` where `I^c_i` is the inertia of bodies i..n about `O0`:
//! the cut-set suffix sum applied to unit accelerations of joint i.

use nalgebra::DMatrix;

use super::kinematics::{update_inertia, update_joint};
use crate::data::Data;
use crate::error::Result;
use crate::model::Model;

/// `A(q)`, full symmetric, into `data.mass_matrix`.
pub fn mass_matrix<'d>(model: &Model, data: &'d mut Data, q: &[f64]) -> Result<&'d DMatrix<f64>> {
    let n = model.nv();
    super::check("q", q, n)?;
    for (i, &qi) in q.iter().enumerate() {
        update_joint(model, data, i, qi);
        update_inertia(model, data, i);
    }
    for i in (0..n).rev() {
        if i + 1 < n {
            data.inertia[i] = data.inertia[i].add(&data.inertia[i + 1]);
        }
        let f = data.inertia[i].mul(&data.subspace[i]);
        // column i, rows 0..=i: contiguous in column-major storage
        let column = &mut data.mass_matrix.as_mut_slice()[i * n..i * n + i + 1];
        for (a, s) in column.iter_mut().zip(&data.subspace) {
            *a = s.dot(&f);
        }
    }
    // mirror the upper triangle
    for i in 0..n {
        for j in 0..i {
            data.mass_matrix[(i, j)] = data.mass_matrix[(j, i)];
        }
    }
    Ok(&data.mass_matrix)
}
