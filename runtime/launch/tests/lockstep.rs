//! The case study on the simulated HerkuleX bus in lockstep with the shipped set's settings:
//! planner -> computed torque -> servo cycle -> simulated servos and arm, in bus time.

use tellegen_launch::SetConfig;
use tellegen_launch::lockstep::{LockstepConfig, run};
use tellegen_planner::ik::Planar3R;

#[test]
fn the_case_study_on_the_simulated_servos_ends_within_2_mm_of_b() {
    let set = SetConfig::sim().unwrap();
    let config = LockstepConfig::of_set(&set, 0.5).unwrap();
    let arm = Planar3R::from_model(&set.model).unwrap();
    let to = set.task.as_ref().unwrap().to;
    let b = [to[0] * 1e-3, to[1] * 1e-3];
    let r = run(&config).unwrap();
    let last = r.samples.last().unwrap();
    let p = arm.forward([last.q_true[0], last.q_true[1], last.q_true[2]]);
    let miss = ((p[0] - b[0]).powi(2) + (p[1] - b[1]).powi(2)).sqrt();
    let peak = |f: fn(&tellegen_launch::lockstep::Sample) -> &Vec<f64>| -> Vec<f64> {
        (0..3)
            .map(|i| r.samples.iter().map(|s| f(s)[i].abs()).fold(0.0, f64::max))
            .collect()
    };
    println!(
        "case study on the simulated servos: max tracking error {:.4} rad, gripper {:.2} mm from B, peak commanded {:.3?} applied {:.3?} N m, {} cycles, bus {:?}",
        r.max_error,
        miss * 1e3,
        peak(|s| &s.tau),
        peak(|s| &s.tau_applied),
        r.samples.len(),
        r.bus
    );
    assert!(miss < 2e-3, "gripper {:.2} mm from B", miss * 1e3);
    assert!(r.max_error < 0.01, "tracking error {} rad", r.max_error);
    for s in &r.servos {
        assert!(s.status.error.is_empty(), "servo {}: {:?}", s.id, s.status);
    }
    // the drives could deliver what was asked: no command beyond the stall torque
    assert!(
        peak(|s| &s.tau).iter().all(|t| *t < 1.18),
        "{:?}",
        peak(|s| &s.tau)
    );
}

#[test]
fn a_set_on_another_bus_is_refused_with_its_reason_as_a_variant() {
    let text = tellegen_launch::config::SIM_TOML
        .replace("bus = \"sim://?baud=666666\"", "bus = \"ideal\"");
    let set = SetConfig::parse(&text, "ideal.toml", None).unwrap();
    let e = LockstepConfig::of_set(&set, 0.5).unwrap_err();
    assert_eq!(
        e.to_string(),
        "launcher: lockstep run of ideal.toml: needs a simulated bus, not ideal"
    );
    match e {
        tellegen_launch::Error::Lockstep { of, why } => {
            assert_eq!(of.as_deref(), Some("ideal.toml"));
            assert!(matches!(
                *why,
                tellegen_launch::lockstep::LockstepFault::NotSimulated(_)
            ));
        }
        other => panic!("{other:?}"),
    }
}
