//! The simulated arm against physics: free motion keeps its energy, the brake only dissipates,
//! and a constant torque from rest gives `q'' = A^-1 (T - h)` at the first instant.

use tellegen_drive::{ArmSim, Brake};
use tellegen_dynamics::sample::random_chain;
use tellegen_dynamics::{Data, forward_dynamics, kinetic_energy, potential_energy};

fn energy(arm: &ArmSim) -> f64 {
    let mut d = Data::new(arm.model());
    kinetic_energy(arm.model(), &mut d, arm.q(), arm.qd()).unwrap()
        + potential_energy(arm.model(), &mut d, arm.q()).unwrap()
}

#[test]
fn free_motion_keeps_energy_and_the_brake_dissipates_it() {
    for n in [1, 3, 6] {
        let model = random_chain(n, 0.3, 7 + n as u64);
        let q0: Vec<f64> = (0..n).map(|i| 0.3 * i as f64 - 0.2).collect();
        let mut arm = ArmSim::new(model, &q0).unwrap();
        let e0 = energy(&arm);
        arm.advance(2.0, 1e-3, |_, _, tau| tau.fill(0.0)).unwrap();
        let drift = (energy(&arm) - e0).abs() / e0.abs().max(1e-3);
        assert!(drift < 1e-6, "n={n}: energy drift {drift:e}");
        assert!((arm.t() - 2.0).abs() < 1e-12);
        let moving = arm.qd().iter().map(|v| v * v).sum::<f64>();
        assert!(
            moving > 1e-6,
            "n={n}: gravity should have set the chain moving"
        );
        let mut last = energy(&arm);
        for _ in 0..200 {
            arm.advance(0.01, 1e-3, |_, qd, tau| {
                for (t, v) in tau.iter_mut().zip(qd) {
                    *t = -5.0 * v;
                }
            })
            .unwrap();
            let e = energy(&arm);
            assert!(
                e <= last + 1e-9,
                "n={n}: the brake added energy ({last} -> {e})"
            );
            last = e;
        }
    }
}

#[test]
fn a_short_step_from_rest_follows_the_forward_dynamics() {
    let model = random_chain(4, 0.25, 11);
    let q0 = [0.1, -0.5, 0.7, 0.2];
    let tau = [0.3, -0.2, 0.1, 0.05];
    let mut d = Data::new(&model);
    let qdd = forward_dynamics(&model, &mut d, &q0, &[0.0; 4], &tau, None)
        .unwrap()
        .clone();
    let mut arm = ArmSim::new(model, &q0).unwrap();
    let h = 1e-4;
    arm.step(&tau, h).unwrap();
    for i in 0..4 {
        // q = q0 + qdd h^2 / 2 + O(h^3), q' = qdd h + O(h^2)
        assert!((arm.qd()[i] / h - qdd[i]).abs() < 1e-2 * (1.0 + qdd[i].abs()));
        assert!(
            ((arm.q()[i] - q0[i]) * 2.0 / (h * h) - qdd[i]).abs() < 1e-2 * (1.0 + qdd[i].abs())
        );
    }
}

#[test]
fn a_wrong_initial_pose_is_refused() {
    let model = random_chain(3, 0.0, 1);
    let e = ArmSim::new(model.clone(), &[0.0; 2])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("2 joint values") && e.contains("3 joints"),
        "{e}"
    );
    let e = ArmSim::new(model, &[0.0, f64::NAN, 0.0])
        .unwrap_err()
        .to_string();
    assert!(e.contains("NaN"), "{e}");
}

/// A brake stiffer than an explicit step allows (the paper arm's last joint, A_22 = 0.0233 kg m^2,
/// behind 100 N m s/rad at 1 kHz: b dt / A_22 = 4.3, past the explicit limit of 2) brings the arm to rest
/// without oscillating or diverging (its energy only falls); a weak brake takes the time the
/// damper's physics says.
#[test]
fn a_brake_of_any_damping_stops_the_arm_without_diverging() {
    let model = tellegen_dynamics::load::builtin("paper-arm", Default::default())
        .unwrap()
        .with_gravity(Default::default());
    for (damping, steps) in [(100.0, 50), (0.01, 2000)] {
        let mut arm = ArmSim::new(model.clone(), &[0.1, 0.2, 0.3]).unwrap();
        // spin the arm up, then brake it
        arm.advance(0.2, 1e-3, |_, _, out| out.fill(0.5)).unwrap();
        let e0 = energy(&arm);
        assert!(e0 > 0.01, "{e0}");
        let mut brake = Brake::new(arm.model(), damping, 1e-3).unwrap();
        let mut last = e0;
        for _ in 0..steps {
            brake.advance(&mut arm, 1e-3).unwrap();
            let e = energy(&arm);
            assert!(
                e.is_finite() && e <= last * (1.0 + 1e-9),
                "{e} after {last}"
            );
            last = e;
        }
        // stiff: at rest within 50 ms; weak: 2 s of a 0.01 N m s damper leaves much of the spin
        if damping > 1.0 {
            assert!(last < 1e-6 * e0, "{last} of {e0}");
        } else {
            assert!(last > 0.05 * e0 && last < 0.999 * e0, "{last} of {e0}");
        }
    }
}
