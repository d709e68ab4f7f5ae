//! Damped-least-squares inverse kinematics on random chains: the Jacobian against finite
//! differences, targets reached from far-away starts within the limits, unreachable targets
//! refused with the residual.

use nalgebra::{Isometry3, Translation3, Vector3};
use tellegen_dynamics::sample::random_chain;
use tellegen_dynamics::{Data, Limits, Model, forward_kinematics, tool_pose};
use tellegen_planner::PlanError;
use tellegen_planner::dls::{DlsOptions, point_jacobian, solve_position};

/// A random chain with position limits (+-2.5 rad, +-0.3 m) and a tool offset.
fn limited_chain(n: usize, seed: u64) -> Model {
    let m = random_chain(n, 0.2, seed);
    let joints = m
        .joints
        .iter()
        .cloned()
        .map(|mut j| {
            let r = if matches!(j.kind, tellegen_dynamics::JointKind::Prismatic) {
                0.3
            } else {
                2.5
            };
            j.limits = Limits {
                lower: -r,
                upper: r,
                ..Limits::NONE
            };
            j
        })
        .collect();
    Model::new(
        "limited",
        joints,
        m.gravity,
        Isometry3::from_parts(Translation3::new(0.1, 0.05, 0.0), Default::default()),
    )
}

fn tool(model: &Model, q: &[f64]) -> Vector3<f64> {
    let mut d = Data::new(model);
    forward_kinematics(model, &mut d, q).unwrap();
    tool_pose(model, &d).1
}

fn pseudo_random(seed: u64, n: usize, scale: f64) -> Vec<f64> {
    let mut x = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (0..n)
        .map(|_| {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) * scale
        })
        .collect()
}

#[test]
fn the_point_jacobian_matches_finite_differences() {
    for (n, seed) in [(3, 1), (6, 2), (7, 3)] {
        let model = limited_chain(n, seed);
        let q = pseudo_random(seed, n, 1.0);
        let mut d = Data::new(&model);
        forward_kinematics(&model, &mut d, &q).unwrap();
        let p = tool_pose(&model, &d).1;
        let jac = point_jacobian(&d, &p);
        let h = 1e-6;
        for i in 0..n {
            let (mut qp, mut qm) = (q.clone(), q.clone());
            qp[i] += h;
            qm[i] -= h;
            let fd = (tool(&model, &qp) - tool(&model, &qm)) / (2.0 * h);
            assert!(
                (fd - jac[i]).norm() < 1e-7,
                "n={n} column {i}: {fd:?} vs {:?}",
                jac[i]
            );
        }
    }
}

#[test]
fn reachable_targets_are_reached_within_the_limits() {
    let mut reached = 0;
    for seed in 0..40u64 {
        let n = 6 + (seed % 2) as usize;
        let model = limited_chain(n, 100 + seed);
        let q_goal: Vec<f64> = pseudo_random(seed, n, 1.5)
            .iter()
            .zip(&model.joints)
            .map(|(x, j)| x.clamp(j.limits.lower, j.limits.upper))
            .collect();
        let target = tool(&model, &q_goal);
        let q0 = pseudo_random(seed + 1000, n, 1.5);
        match solve_position(&model, &q0, target.into(), &DlsOptions::default()) {
            Ok(q) => {
                reached += 1;
                assert!((tool(&model, &q) - target).norm() <= 1e-6, "seed {seed}");
                for (j, x) in model.joints.iter().zip(&q) {
                    assert!(
                        j.limits.lower <= *x && *x <= j.limits.upper,
                        "seed {seed}: {x}"
                    );
                }
            }
            // a local method may stall against a limit; it must say so with the residual
            Err(PlanError::NotReached { residual, .. }) => assert!(residual > 1e-6),
            Err(e) => panic!("seed {seed}: {e}"),
        }
    }
    assert!(
        reached >= 39,
        "only {reached} of 40 reachable targets reached"
    );
}

#[test]
fn unreachable_targets_are_refused_with_the_residual() {
    let model = limited_chain(6, 7);
    let q0 = vec![0.0; 6];
    let e = solve_position(&model, &q0, [50.0, 0.0, 0.0], &DlsOptions::default()).unwrap_err();
    match &e {
        PlanError::NotReached { x, residual, .. } => {
            assert_eq!(*x, 50.0);
            assert!(*residual > 45.0, "{e}");
        }
        other => panic!("{other}"),
    }
    assert!(
        e.to_string()
            .contains("did not reach (50.0000, 0.0000, 0.0000)"),
        "{e}"
    );
    let bad = solve_position(&model, &q0, [f64::NAN, 0.0, 0.0], &DlsOptions::default());
    assert!(matches!(bad, Err(PlanError::Invalid(_))));
    let bad = solve_position(&model, &[0.0; 5], [0.0; 3], &DlsOptions::default());
    assert!(matches!(bad, Err(PlanError::Invalid(_))));
}

#[test]
fn a_reach_task_plans_a_trapezoid_to_the_point() {
    let model = tellegen_dynamics::load_model(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/paper-arm.toml"),
        tellegen_dynamics::Validation::default(),
    )
    .unwrap();
    let target = tool(&model, &[0.4, -0.3, 0.5]);
    let q = [0.0, 0.0, 0.0];
    let task = tellegen_msgs::Task::Reach {
        position: target.into(),
        duration_s: 5.0,
    };
    let plan = tellegen_planner::process::plan_task(&model, &q, &task).unwrap();
    let end = plan.sample(plan.duration).q;
    assert!((tool(&model, &end) - target).norm() < 1e-6);
    // the same point in too short a time: refused with the minimum feasible time
    let fast = tellegen_msgs::Task::Reach {
        position: target.into(),
        duration_s: 0.05,
    };
    let e = tellegen_planner::process::plan_task(&model, &q, &fast).unwrap_err();
    assert!(matches!(e, PlanError::TooShort { .. }), "{e}");
}
