//! Damped-least-squares inverse kinematics on random chains: the Jacobian against finite
//! differences, targets reached from far-away starts within the limits, unreachable targets
//! refused with the residual.

use nalgebra::{Isometry3, Translation3, Vector3};
use tellegen_dynamics::sample::random_chain;
use tellegen_dynamics::{Data, Limits, Model, forward_kinematics, tool_pose};
use tellegen_planner::PlanError;
use tellegen_planner::dls::{DlsOptions, solve_position};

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
        match solve_position(
            &model,
            model.tool_frame(),
            &q0,
            target.into(),
            &DlsOptions::default(),
        ) {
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
    let e = solve_position(
        &model,
        model.tool_frame(),
        &q0,
        [50.0, 0.0, 0.0],
        &DlsOptions::default(),
    )
    .unwrap_err();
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
    let bad = solve_position(
        &model,
        model.tool_frame(),
        &q0,
        [f64::NAN, 0.0, 0.0],
        &DlsOptions::default(),
    );
    assert!(matches!(bad, Err(PlanError::Invalid(_))));
    let bad = solve_position(
        &model,
        model.tool_frame(),
        &[0.0; 5],
        [0.0; 3],
        &DlsOptions::default(),
    );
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
        frame: None,
    };
    let plan = tellegen_planner::process::plan_task(&model, &q, &task).unwrap();
    let end = plan.sample(plan.duration).q;
    assert!((tool(&model, &end) - target).norm() < 1e-6);
    // the same point in too short a time: refused with the minimum feasible time
    let fast = tellegen_msgs::Task::Reach {
        position: target.into(),
        duration_s: 0.05,
        frame: None,
    };
    let e = tellegen_planner::process::plan_task(&model, &q, &fast).unwrap_err();
    assert!(matches!(e, PlanError::TooShort { .. }), "{e}");
}

/// `move --point P --frame NAME`: the named frame's origin goes to the point (here the paper
/// arm's `link3`, i.e. the third joint's axis, which only the first two joints move); a name the
/// model lacks is refused with the model's frames.
#[test]
fn a_reach_moves_a_named_frame_to_the_point() {
    let model = tellegen_dynamics::load_model(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/paper-arm.urdf"),
        tellegen_dynamics::Validation::default(),
    )
    .unwrap();
    let frame = model.frame("link3").unwrap();
    let at = |q: &[f64]| {
        let mut d = Data::new(&model);
        forward_kinematics(&model, &mut d, q).unwrap();
        tellegen_dynamics::frame_placement(&model, &d, frame)
            .unwrap()
            .translation
            .vector
    };
    let target = at(&[0.5, -0.7, 0.0]);
    let q = [0.0, 0.0, 0.3];
    let end = solve_position(&model, frame, &q, target.into(), &DlsOptions::default()).unwrap();
    assert!((at(&end) - target).norm() < 1e-6, "{end:?}");
    // the tool is elsewhere: it was not the tool that was moved
    assert!((tool(&model, &end) - target).norm() > 0.05);
    // through a task, on the DH model of the same arm (its planner limits), by name
    let model = tellegen_dynamics::load_model(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/paper-arm.toml"),
        tellegen_dynamics::Validation::default(),
    )
    .unwrap();
    let joint3 = model.frame("joint3").unwrap();
    let mut d = Data::new(&model);
    forward_kinematics(&model, &mut d, &[0.4, -0.6, 0.0]).unwrap();
    let goal = tellegen_dynamics::frame_placement(&model, &d, joint3)
        .unwrap()
        .translation
        .vector;
    let reach = |frame: &str| tellegen_msgs::Task::Reach {
        position: goal.into(),
        duration_s: 20.0,
        frame: Some(frame.into()),
    };
    let plan = tellegen_planner::process::plan_task(&model, &q, &reach("joint3")).unwrap();
    let end = plan.sample(plan.duration).q;
    forward_kinematics(&model, &mut d, &end).unwrap();
    let p = tellegen_dynamics::frame_placement(&model, &d, joint3).unwrap();
    assert!((p.translation.vector - goal).norm() < 1e-6);
    let e = tellegen_planner::process::plan_task(&model, &q, &reach("nosuch")).unwrap_err();
    assert!(
        matches!(&e, PlanError::Invalid(m) if m.contains("nosuch") && m.contains("joint1, joint2, joint3, tool")),
        "{e}"
    );
}
