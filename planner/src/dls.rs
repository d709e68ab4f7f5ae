//! Inverse kinematics for any chain: damped least squares on the position of a named frame's
//! origin (the tool frame by default), with the joint limits enforced (Wampler 1986; Buss,
//! "Introduction to inverse kinematics with Jacobian transpose, pseudoinverse and damped least
//! squares methods", 2004).
//!
//! Each iteration solves `dq = J^T (J J^T + lambda^2 I)^-1 e` for the position error `e` of the
//! frame origin, with `J` the linear rows of the frame's Jacobian in world axes
//! ([`tellegen_dynamics::frame_jacobian`], local-world-aligned: column `i` is
//! `S_i.lin + S_i.ang x p` for the joints that carry the frame, zero beyond).
//! A joint at a limit whose step would push it further out is frozen (its column removed) and the
//! step solved again, so the iterate never leaves the limits and the free joints do the work. The
//! damping adapts as in Levenberg-Marquardt: a step that lowers the error is taken and `lambda`
//! halved, one that does not is refused and `lambda` quadrupled. A local method can stall in a
//! minimum against the limits; then it starts again from `restarts` deterministic pseudo-random
//! poses within the limits (as TRAC-IK does) and returns the first solution found.

use nalgebra::{Matrix3, Vector3};
use tellegen_dynamics::{Data, Model, Reference, frame_jacobian, frame_placement};

use crate::PlanError;

/// Settings of [`solve_position`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DlsOptions {
    /// Initial damping `lambda` \[m\]: larger is more robust near singularities, slower to converge.
    pub damping: f64,
    /// Position error at which the solution is accepted \[m\].
    pub tolerance: f64,
    /// Iterations before it gives up.
    pub max_iterations: usize,
    /// Largest joint step per iteration [rad or m].
    pub max_step: f64,
    /// Further starts after the measured pose fails.
    pub restarts: usize,
}

impl Default for DlsOptions {
    fn default() -> Self {
        DlsOptions {
            damping: 0.01,
            tolerance: 1e-6,
            max_iterations: 1000,
            max_step: 0.2,
            restarts: 16,
        }
    }
}

/// Joint coordinates within the limits that put the origin of frame `frame` ([`Model::frames`];
/// [`Model::tool_frame`] for the tool point) at `target` (world frame), found from `q0` (the
/// measured pose: the solution stays near it) or, failing that, from the restarts.
pub fn solve_position(
    model: &Model,
    frame: usize,
    q0: &[f64],
    target: [f64; 3],
    opts: &DlsOptions,
) -> Result<Vec<f64>, PlanError> {
    if frame >= model.frames.len() {
        return Err(PlanError::Invalid(format!(
            "frame {frame}: the model has {} frames",
            model.frames.len()
        )));
    }
    let first = descend(model, frame, q0, target, opts);
    let Err(PlanError::NotReached { mut residual, .. }) = first else {
        return first;
    };
    // a small linear congruential generator: the same restarts on every run
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut uniform = || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    for _ in 0..opts.restarts {
        let start: Vec<f64> = model
            .joints
            .iter()
            .map(|j| {
                let lo = j.limits.lower.max(-std::f64::consts::PI);
                let hi = j.limits.upper.min(std::f64::consts::PI);
                lo + (hi - lo) * uniform()
            })
            .collect();
        match descend(model, frame, &start, target, opts) {
            Err(PlanError::NotReached { residual: r, .. }) => residual = residual.min(r),
            other => return other,
        }
    }
    Err(PlanError::NotReached {
        x: target[0],
        y: target[1],
        z: target[2],
        residual,
    })
}

/// One damped-least-squares descent from `q0`.
fn descend(
    model: &Model,
    frame: usize,
    q0: &[f64],
    target: [f64; 3],
    opts: &DlsOptions,
) -> Result<Vec<f64>, PlanError> {
    let n = model.nv();
    if q0.len() != n {
        return Err(PlanError::Invalid(format!(
            "{} joint values for {n} joints",
            q0.len()
        )));
    }
    if target.iter().any(|x| !x.is_finite()) {
        return Err(PlanError::Invalid(format!(
            "target {target:?} is not finite"
        )));
    }
    let target = Vector3::from(target);
    let (lower, upper): (Vec<f64>, Vec<f64>) = model
        .joints
        .iter()
        .map(|j| (j.limits.lower, j.limits.upper))
        .unzip();
    let mut q: Vec<f64> = (0..n).map(|i| q0[i].clamp(lower[i], upper[i])).collect();
    let mut data = Data::new(model);
    let mut error_at = |q: &[f64]| -> Result<(Vector3<f64>, Vec<Vector3<f64>>), PlanError> {
        let invalid = |e: tellegen_dynamics::Error| PlanError::Invalid(e.to_string());
        let j = frame_jacobian(model, &mut data, q, frame, Reference::LocalWorldAligned)
            .map_err(invalid)?;
        let columns = (0..n)
            .map(|i| Vector3::new(j[(0, i)], j[(1, i)], j[(2, i)]))
            .collect();
        let p = frame_placement(model, &data, frame).map_err(invalid)?;
        Ok((target - p.translation.vector, columns))
    };
    let (mut e, mut jac) = error_at(&q)?;
    let mut lambda = opts.damping;
    for _ in 0..opts.max_iterations {
        if e.norm() <= opts.tolerance {
            return Ok(q);
        }
        let mut free = vec![true; n];
        let dq = loop {
            let mut jjt = Matrix3::identity() * lambda.powi(2);
            for i in (0..n).filter(|&i| free[i]) {
                jjt += jac[i] * jac[i].transpose();
            }
            let Some(y) = jjt.lu().solve(&e) else {
                return Err(PlanError::Invalid("singular damped system".into()));
            };
            let dq: Vec<f64> = (0..n)
                .map(|i| if free[i] { jac[i].dot(&y) } else { 0.0 })
                .collect();
            let pushing_out: Vec<usize> = (0..n)
                .filter(|&i| {
                    free[i]
                        && ((q[i] <= lower[i] && dq[i] < 0.0) || (q[i] >= upper[i] && dq[i] > 0.0))
                })
                .collect();
            if pushing_out.is_empty() {
                break dq;
            }
            for i in pushing_out {
                free[i] = false;
            }
            if !free.iter().any(|&f| f) {
                break vec![0.0; n];
            }
        };
        let largest = dq.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        if largest < 1e-14 {
            break; // stuck against the limits
        }
        let scale = (opts.max_step / largest).min(1.0);
        let trial: Vec<f64> = (0..n)
            .map(|i| (q[i] + scale * dq[i]).clamp(lower[i], upper[i]))
            .collect();
        let (e_trial, jac_trial) = error_at(&trial)?;
        if e_trial.norm() < e.norm() {
            (q, e, jac) = (trial, e_trial, jac_trial);
            lambda = (lambda * 0.5).max(1e-6);
        } else {
            lambda *= 4.0;
            if lambda > 1e3 {
                break; // no descent direction left: a local minimum against the limits
            }
        }
    }
    let residual = e.norm();
    Err(PlanError::NotReached {
        x: target.x,
        y: target.y,
        z: target.z,
        residual,
    })
}
