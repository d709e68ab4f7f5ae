//! Shared test helpers: an independent recursive Newton-Euler (Luh-Walker-Paul, link frames,
//! Craig's form), written from the textbook and sharing no code with the crate beyond the model's
//! public fields; relative-error helpers.
#![allow(dead_code)]

use nalgebra::{DMatrix, DVector, Matrix3, Rotation3, Vector3};
use tellegen_dynamics::{JointKind, Model};

/// Result of the independent recursion: torques and, per joint, the force and moment (about the
/// joint-frame origin) exerted on body i by body i-1, in joint frame i.
pub struct Rnea {
    pub tau: DVector<f64>,
    pub force: Vec<Vector3<f64>>,
    pub moment: Vec<Vector3<f64>>,
}

/// Craig, Introduction to Robotics, eqs. 6.45-6.53, with arbitrary joint axes and placements.
pub fn rnea(model: &Model, q: &[f64], qd: &[f64], qdd: &[f64]) -> Rnea {
    let n = model.nv();
    let mut rot = Vec::with_capacity(n); // R_{i-1,i}
    let mut pos = Vec::with_capacity(n); // origin of frame i in frame i-1
    for (j, &qi) in model.joints.iter().zip(q) {
        let pl = j.placement.rotation.to_rotation_matrix().into_inner();
        let t = j.placement.translation.vector;
        match j.kind {
            JointKind::Revolute => {
                rot.push(pl * Rotation3::from_axis_angle(&j.axis, qi).into_inner());
                pos.push(t);
            }
            JointKind::Prismatic => {
                rot.push(pl);
                pos.push(t + pl * j.axis.into_inner() * qi);
            }
        }
    }
    let mut w = Vector3::zeros();
    let mut wd = Vector3::zeros();
    let mut vd = -model.gravity;
    let mut big_f = Vec::with_capacity(n);
    let mut big_n = Vec::with_capacity(n);
    for i in 0..n {
        let j = &model.joints[i];
        let z = j.axis.into_inner();
        let rt = rot[i].transpose();
        let (w_new, wd_new, vd_new);
        match j.kind {
            JointKind::Revolute => {
                w_new = rt * w + z * qd[i];
                wd_new = rt * wd + (rt * w).cross(&(z * qd[i])) + z * qdd[i];
                vd_new = rt * (wd.cross(&pos[i]) + w.cross(&w.cross(&pos[i])) + vd);
            }
            JointKind::Prismatic => {
                w_new = rt * w;
                wd_new = rt * wd;
                vd_new = rt * (wd.cross(&pos[i]) + w.cross(&w.cross(&pos[i])) + vd)
                    + (w_new * 2.0).cross(&(z * qd[i]))
                    + z * qdd[i];
            }
        }
        w = w_new;
        wd = wd_new;
        vd = vd_new;
        let c = j.body.com;
        let vdc = wd.cross(&c) + w.cross(&w.cross(&c)) + vd;
        let ic: Matrix3<f64> = j.body.inertia_com;
        big_f.push(vdc * j.body.mass);
        big_n.push(ic * wd + w.cross(&(ic * w)));
    }
    let mut force = vec![Vector3::zeros(); n];
    let mut moment = vec![Vector3::zeros(); n];
    let mut tau = DVector::zeros(n);
    for i in (0..n).rev() {
        let c = model.joints[i].body.com;
        let (f_child, n_child, p_child) = if i + 1 < n {
            (
                rot[i + 1] * force[i + 1],
                rot[i + 1] * moment[i + 1],
                pos[i + 1],
            )
        } else {
            (Vector3::zeros(), Vector3::zeros(), Vector3::zeros())
        };
        force[i] = f_child + big_f[i];
        moment[i] = big_n[i] + n_child + c.cross(&big_f[i]) + p_child.cross(&f_child);
        let z = model.joints[i].axis.into_inner();
        tau[i] = match model.joints[i].kind {
            JointKind::Revolute => moment[i].dot(&z),
            JointKind::Prismatic => force[i].dot(&z),
        };
    }
    Rnea { tau, force, moment }
}

/// Mass matrix from the independent recursion: column j = RNEA(q, 0, e_j) without gravity.
pub fn mass_matrix(model: &Model, q: &[f64]) -> DMatrix<f64> {
    let n = model.nv();
    let m0 = model.clone().with_gravity(Vector3::zeros());
    let zero = vec![0.0; n];
    let mut a = DMatrix::zeros(n, n);
    for j in 0..n {
        let mut e = vec![0.0; n];
        e[j] = 1.0;
        a.set_column(j, &rnea(&m0, q, &zero, &e).tau);
    }
    a
}

/// `max |a - b| / max(max |b|, floor)`.
pub fn rel_err(a: &[f64], b: &[f64], floor: f64) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(floor, |m, x| m.max(x.abs()));
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

/// Path of a test data file.
pub fn data(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}
