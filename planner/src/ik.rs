//! Inverse kinematics of the paper's planar 3R arm (three parallel revolute axes).
//!
//! The gripper point `P` (the model's tool frame origin) has 2 coordinates in the plane of motion
//! and the arm 3 joints: one degree of redundancy, parametrised by the direction `phi` of the last
//! link. For a given `phi` the wrist point `W = P - l3 (cos phi, sin phi)` leaves a 2R problem with
//! two elbow branches, in closed form.
//!
//! **Redundancy resolution** for a point-to-point task ([`resolve_point_to_point`]): among all
//! pairs of solutions (any `phi_A`, `phi_B`, both elbow branches at each end) that lie within the
//! joint limits, take the pair whose synchronised trapezoid has the smallest minimum feasible time
//! under the velocity and acceleration limits ([`crate::profile::minimum_time`]); ties go to the
//! smaller limit-weighted displacement `sum (dq_i / v_max,i)^2`. This is the motion that keeps the
//! largest margin to the limits in the given task time, and it is feasible whenever any admissible
//! pair is. Search: 1 degree grid over both angles, then two refinements (0.01 and 1e-4 degree).
//!
//! Plane coordinates are world `x, y` relative to the axis of joint 1.

use nalgebra::Vector3;
use tellegen_dynamics::{Data, JointKind, Model, forward_kinematics, tool_pose};

use crate::PlanError;
use crate::profile::{JointLimits, minimum_time};

/// A planar 3R arm extracted from a model.
#[derive(Debug, Clone, PartialEq)]
pub struct Planar3R {
    /// Link lengths: joint 1 -> joint 2 -> joint 3 -> gripper point \[m\].
    pub lengths: [f64; 3],
    /// Direction of link i at `q = 0` relative to link i-1 \[rad\].
    pub offsets: [f64; 3],
    /// `+1` if the axis points along world `+z`, `-1` along `-z`.
    pub signs: [f64; 3],
    /// Position limits `(lower, upper)`.
    pub limits: [(f64, f64); 3],
    /// World `(x, y)` of joint 1's axis.
    pub base: [f64; 2],
}

fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let r = (a + std::f64::consts::PI).rem_euclid(t) - std::f64::consts::PI;
    if r <= -std::f64::consts::PI { r + t } else { r }
}

impl Planar3R {
    /// Recognise a planar 3R arm: three revolute joints whose axes stay parallel to world z.
    pub fn from_model(model: &Model) -> Result<Self, PlanError> {
        if model.nv() != 3
            || !model.is_chain()
            || model.joints.iter().any(|j| j.kind != JointKind::Revolute)
        {
            return Err(PlanError::NotPlanar3R(
                "it needs a chain of exactly three revolute joints".into(),
            ));
        }
        let mut data = Data::new(model);
        let fk = |data: &mut Data, q: &[f64]| -> [Vector3<f64>; 4] {
            forward_kinematics(model, data, q).expect("three joints");
            let (_, p) = tool_pose(model, data);
            [data.origin[0], data.origin[1], data.origin[2], p]
        };
        let p0 = fk(&mut data, &[0.0; 3]);
        let mut signs = [0.0; 3];
        for (i, z) in data.axis.iter().enumerate() {
            if (z.x.abs() + z.y.abs()) > 1e-9 {
                return Err(PlanError::NotPlanar3R(format!(
                    "joint {i} axis {z:?} is not parallel to world z"
                )));
            }
            signs[i] = z.z.signum();
        }
        let mut lengths = [0.0; 3];
        let mut offsets = [0.0; 3];
        let mut cumulative = 0.0;
        for i in 0..3 {
            let d = p0[i + 1] - p0[i];
            lengths[i] = d.xy().norm();
            let dir = d.y.atan2(d.x);
            offsets[i] = wrap(dir - cumulative);
            cumulative = dir;
        }
        let arm = Planar3R {
            lengths,
            offsets,
            signs,
            limits: [0, 1, 2].map(|i| (model.joints[i].limits.lower, model.joints[i].limits.upper)),
            base: [p0[0].x, p0[0].y],
        };
        // the planar formula must reproduce the model's kinematics
        for q in [[0.3, -0.7, 1.1], [-1.2, 0.4, -0.5], [2.0, 1.5, -2.5]] {
            let p = fk(&mut data, &q)[3];
            let f = arm.forward(q);
            if (p.x - f[0]).abs() + (p.y - f[1]).abs() > 1e-9 {
                return Err(PlanError::NotPlanar3R(format!(
                    "kinematics at q = {q:?} is not that of a planar 3R chain"
                )));
            }
        }
        Ok(arm)
    }

    /// Absolute directions of the three links for joint angles `q`.
    fn link_angles(&self, q: [f64; 3]) -> [f64; 3] {
        let mut a = [0.0; 3];
        let mut cum = 0.0;
        for i in 0..3 {
            cum += self.signs[i] * q[i] + self.offsets[i];
            a[i] = cum;
        }
        a
    }

    /// Gripper point (world x, y) for joint angles `q`.
    pub fn forward(&self, q: [f64; 3]) -> [f64; 2] {
        let a = self.link_angles(q);
        let mut p = self.base;
        for i in 0..3 {
            p[0] += self.lengths[i] * a[i].cos();
            p[1] += self.lengths[i] * a[i].sin();
        }
        p
    }

    fn admissible(&self, q: f64, i: usize) -> Option<f64> {
        let (lo, hi) = self.limits[i];
        [q, q - std::f64::consts::TAU, q + std::f64::consts::TAU]
            .into_iter()
            .find(|&x| x >= lo && x <= hi)
    }

    /// The (up to two) solutions within the joint limits that put the gripper at `target` with
    /// the last link pointing along `phi`.
    pub fn solve(&self, target: [f64; 2], phi: f64) -> Vec<[f64; 3]> {
        let [l1, l2, l3] = self.lengths;
        let w = [
            target[0] - self.base[0] - l3 * phi.cos(),
            target[1] - self.base[1] - l3 * phi.sin(),
        ];
        let r2 = w[0] * w[0] + w[1] * w[1];
        let c2 = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
        if !(-1.0..=1.0).contains(&c2) {
            return Vec::new();
        }
        let mut out = Vec::with_capacity(2);
        for elbow in [1.0, -1.0] {
            let t2 = elbow * c2.acos();
            let t1 = w[1].atan2(w[0]) - (l2 * t2.sin()).atan2(l1 + l2 * t2.cos());
            let t3 = phi - t1 - t2;
            let rel = [t1, t2, t3];
            let q: Option<Vec<f64>> = (0..3)
                .map(|i| self.admissible(wrap(self.signs[i] * (rel[i] - self.offsets[i])), i))
                .collect();
            if let Some(q) = q {
                let q = [q[0], q[1], q[2]];
                if !out.contains(&q) {
                    out.push(q);
                }
            }
            if t2 == 0.0 {
                break;
            }
        }
        out
    }
}

/// The chosen start and goal configurations of a point-to-point task.
#[derive(Debug, Clone, PartialEq)]
pub struct Resolution {
    /// The start configuration \[rad\].
    pub start: [f64; 3],
    /// The goal configuration \[rad\].
    pub goal: [f64; 3],
    /// Last-link directions at start and goal \[rad\].
    pub phi: [f64; 2],
    /// Minimum feasible time of the synchronised trapezoid between them \[s\].
    pub minimum_time: f64,
}

/// The best candidate so far with its cost.
type Best = Option<((f64, f64), Resolution)>;

/// Keep `start -> goal` if it is faster than the best so far (ties: smaller weighted displacement).
fn offer(
    best: &mut Best,
    start: [f64; 3],
    goal: [f64; 3],
    phi: [f64; 2],
    limits: &[JointLimits; 3],
) {
    let d = [goal[0] - start[0], goal[1] - start[1], goal[2] - start[2]];
    let c = cost(&d, limits);
    if best
        .as_ref()
        .is_none_or(|(bc, _)| c.0 < bc.0 - 1e-12 || (c.0 <= bc.0 + 1e-12 && c.1 < bc.1))
    {
        *best = Some((
            c,
            Resolution {
                start,
                goal,
                phi,
                minimum_time: c.0,
            },
        ));
    }
}

fn cost(d: &[f64; 3], limits: &[JointLimits; 3]) -> (f64, f64) {
    let (t, _) = minimum_time(d, limits);
    let w: f64 = d
        .iter()
        .zip(limits)
        .map(|(x, l)| (x / l.velocity).powi(2))
        .sum();
    (t, w)
}

/// The goal configuration for gripper point `b` from the fixed configuration `start` (a running
/// arm): the same criterion as [`resolve_point_to_point`] with the start given.
pub fn resolve_goal(
    arm: &Planar3R,
    start: [f64; 3],
    b: [f64; 2],
    limits: &[JointLimits; 3],
) -> Result<Resolution, PlanError> {
    let reach = arm.lengths.iter().sum::<f64>();
    let d = ((b[0] - arm.base[0]).powi(2) + (b[1] - arm.base[1]).powi(2)).sqrt();
    if d > reach {
        return Err(PlanError::Unreachable {
            x: b[0],
            y: b[1],
            reach,
        });
    }
    let deg = std::f64::consts::PI / 180.0;
    let mut best: Best = None;
    let phi0 = arm.link_angles(start)[2];
    for (center, half, step) in [
        (0.0, 180.0 * deg, deg),
        (f64::NAN, deg, 0.01 * deg),
        (f64::NAN, 0.01 * deg, 1e-4 * deg),
    ] {
        let c = if center.is_nan() {
            best.as_ref().map_or(0.0, |(_, r)| r.phi[1])
        } else {
            center
        };
        let steps = (half / step).round() as i64;
        for k in -steps..=steps {
            let phi = c + k as f64 * step;
            for qb in arm.solve(b, phi) {
                offer(&mut best, start, qb, [phi0, phi], limits);
            }
        }
    }
    best.map(|(_, r)| r)
        .ok_or(PlanError::OutsideLimits { x: b[0], y: b[1] })
}

/// Minimum-time redundancy resolution between gripper points `a` and `b` (see the module doc).
pub fn resolve_point_to_point(
    arm: &Planar3R,
    a: [f64; 2],
    b: [f64; 2],
    limits: &[JointLimits; 3],
) -> Result<Resolution, PlanError> {
    let reach = arm.lengths.iter().sum::<f64>();
    for p in [a, b] {
        let d = ((p[0] - arm.base[0]).powi(2) + (p[1] - arm.base[1]).powi(2)).sqrt();
        if d > reach {
            return Err(PlanError::Unreachable {
                x: p[0],
                y: p[1],
                reach,
            });
        }
    }
    let mut best: Best = None;
    let search = |center: [f64; 2], half: f64, step: f64, best: &mut Best| {
        let steps = (half / step).round() as i64;
        let sols_a: Vec<(f64, Vec<[f64; 3]>)> = (-steps..=steps)
            .map(|k| center[0] + k as f64 * step)
            .map(|p| (p, arm.solve(a, p)))
            .collect();
        let sols_b: Vec<(f64, Vec<[f64; 3]>)> = (-steps..=steps)
            .map(|k| center[1] + k as f64 * step)
            .map(|p| (p, arm.solve(b, p)))
            .collect();
        for (pa, qa_all) in &sols_a {
            for qa in qa_all {
                for (pb, qb_all) in &sols_b {
                    for qb in qb_all {
                        offer(best, *qa, *qb, [*pa, *pb], limits);
                    }
                }
            }
        }
    };
    let deg = std::f64::consts::PI / 180.0;
    search([0.0, 0.0], 180.0 * deg, deg, &mut best);
    for (half, step) in [(1.0 * deg, 0.01 * deg), (0.01 * deg, 1e-4 * deg)] {
        if let Some((_, r)) = &best {
            let c = r.phi;
            search(c, half, step, &mut best);
        }
    }
    best.map(|(_, r)| r)
        .ok_or(PlanError::OutsideLimits { x: b[0], y: b[1] })
}

#[cfg(test)]
mod tests {
    use super::*;
    use tellegen_dynamics::{Validation, load_model};

    fn paper_arm() -> Planar3R {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/paper-arm.toml");
        Planar3R::from_model(&load_model(&path, Validation::default()).unwrap()).unwrap()
    }

    #[test]
    fn paper_arm_is_recognised() {
        let arm = paper_arm();
        assert!(
            (arm.lengths[0] - 0.15).abs() < 1e-12
                && (arm.lengths[1] - 0.1).abs() < 1e-12
                && (arm.lengths[2] - 0.1).abs() < 1e-12
        );
        assert_eq!(arm.signs, [1.0; 3]);
    }

    #[test]
    fn solutions_reach_the_target_within_limits() {
        let arm = paper_arm();
        let mut found = 0;
        for k in 0..72 {
            let phi = k as f64 * 5.0_f64.to_radians() - std::f64::consts::PI;
            for q in arm.solve([0.233, -0.172], phi) {
                found += 1;
                let p = arm.forward(q);
                assert!((p[0] - 0.233).abs() < 1e-12 && (p[1] + 0.172).abs() < 1e-12);
                for i in 0..3 {
                    assert!(q[i].abs() <= std::f64::consts::FRAC_PI_2);
                }
            }
        }
        assert!(found > 10);
        assert!(arm.solve([0.5, 0.0], 0.0).is_empty(), "out of reach");
    }

    #[test]
    fn goal_from_a_fixed_start_is_no_slower_than_any_sampled_solution() {
        let arm = paper_arm();
        let lim = |v: f64, a: f64| JointLimits {
            lower: -std::f64::consts::FRAC_PI_2,
            upper: std::f64::consts::FRAC_PI_2,
            velocity: v,
            acceleration: a,
        };
        let limits = [lim(1.4137, 4.1888), lim(0.0698, 5.5851), lim(1.885, 5.5851)];
        let start = arm.solve([0.233, -0.172], -1.0)[0];
        let r = resolve_goal(&arm, start, [0.269, 0.155], &limits).unwrap();
        let p = arm.forward(r.goal);
        assert!((p[0] - 0.269).abs() < 1e-12 && (p[1] - 0.155).abs() < 1e-12);
        for k in 0..360 {
            for qb in arm.solve([0.269, 0.155], (k as f64).to_radians()) {
                let dq = [qb[0] - start[0], qb[1] - start[1], qb[2] - start[2]];
                assert!(minimum_time(&dq, &limits).0 >= r.minimum_time - 1e-9);
            }
        }
    }
}
