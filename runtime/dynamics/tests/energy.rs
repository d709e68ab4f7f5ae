//! Energy and power: free motion conserves energy; the orthogonality residual (power balance)
//! vanishes for consistent states and measures inconsistent torques.

use nalgebra::{DVector, Vector3};
use tellegen_dynamics::sample::{random_chain, random_state};
use tellegen_dynamics::{
    Data, ExternalWrench, Model, forward_dynamics, inverse_dynamics, kinetic_energy, power_balance,
};

fn accel(
    model: &Model,
    data: &mut Data,
    q: &DVector<f64>,
    qd: &DVector<f64>,
    tau: &[f64],
) -> DVector<f64> {
    forward_dynamics(model, data, q.as_slice(), qd.as_slice(), tau, None)
        .unwrap()
        .clone()
}

#[test]
fn free_motion_of_a_7_dof_chain_conserves_energy_for_10_s() {
    let model = random_chain(7, 0.3, 2024).with_gravity(Vector3::zeros());
    let mut data = Data::new(&model);
    let (q0, qd0, _) = random_state(7, 1);
    let (mut q, mut qd) = (DVector::from_vec(q0), DVector::from_vec(qd0));
    let tau = vec![0.0; 7];
    let dt = 1e-3; // RK4 at 1 kHz
    let e0 = kinetic_energy(&model, &mut data, q.as_slice(), qd.as_slice()).unwrap();
    assert!(e0 > 0.1, "a moving chain");
    let (mut worst_drift, mut worst_power) = (0.0f64, 0.0f64);
    for _ in 0..10_000 {
        let k1v = accel(&model, &mut data, &q, &qd, &tau);
        let k1q = qd.clone();
        let (q2, qd2) = (&q + &k1q * (dt / 2.0), &qd + &k1v * (dt / 2.0));
        let k2v = accel(&model, &mut data, &q2, &qd2, &tau);
        let (q3, qd3) = (&q + &qd2 * (dt / 2.0), &qd + &k2v * (dt / 2.0));
        let k3v = accel(&model, &mut data, &q3, &qd3, &tau);
        let (q4, qd4) = (&q + &qd3 * dt, &qd + &k3v * dt);
        let k4v = accel(&model, &mut data, &q4, &qd4, &tau);
        q += (k1q + &qd2 * 2.0 + &qd3 * 2.0 + &qd4) * (dt / 6.0);
        qd += (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (dt / 6.0);
        let e = kinetic_energy(&model, &mut data, q.as_slice(), qd.as_slice()).unwrap();
        worst_drift = worst_drift.max((e - e0).abs() / e0);
        let qdd = accel(&model, &mut data, &q, &qd, &tau);
        let pb = power_balance(
            &model,
            &mut data,
            q.as_slice(),
            qd.as_slice(),
            qdd.as_slice(),
            &tau,
            None,
        )
        .unwrap();
        worst_power = worst_power.max(pb.residual.abs() / e0);
    }
    println!("energy drift {worst_drift:e}, power residual {worst_power:e} 1/s");
    assert!(worst_drift < 1e-8, "relative energy drift {worst_drift:e}");
    assert!(
        worst_power < 1e-11,
        "power residual {worst_power:e} (per unit energy)"
    );
}

#[test]
fn power_balance_vanishes_for_inverse_dynamics_and_measures_torque_errors() {
    for n in [1, 3, 7, 15] {
        let model = random_chain(n, 0.3, 500 + n as u64);
        let mut data = Data::new(&model);
        let (q, qd, qdd) = random_state(n, 11);
        let loads: Vec<ExternalWrench> = (0..n)
            .map(|i| ExternalWrench {
                force: Vector3::new(0.3, -0.1 * i as f64, 0.2),
                couple: Vector3::new(-0.1, 0.05, 0.02 * i as f64),
            })
            .collect();
        let tau = inverse_dynamics(&model, &mut data, &q, &qd, &qdd, Some(&loads))
            .unwrap()
            .clone();
        let pb = power_balance(
            &model,
            &mut data,
            &q,
            &qd,
            &qdd,
            tau.as_slice(),
            Some(&loads),
        )
        .unwrap();
        assert!(pb.relative < 1e-12, "n = {n}: {pb:?}");
        assert!(pb.gravity.abs() > 0.0 && pb.external.abs() > 0.0 && pb.joints.abs() > 0.0);
        // a torque error dT shows as the power q' . dT
        let mut wrong = tau.clone();
        wrong[n - 1] += 0.5;
        let pb2 = power_balance(
            &model,
            &mut data,
            &q,
            &qd,
            &qdd,
            wrong.as_slice(),
            Some(&loads),
        )
        .unwrap();
        assert!(
            (pb2.residual - 0.5 * qd[n - 1]).abs() < 1e-9,
            "n = {n}: {}",
            pb2.residual
        );
        // and so does an unmodelled load
        let pb3 = power_balance(&model, &mut data, &q, &qd, &qdd, tau.as_slice(), None).unwrap();
        assert!(
            pb3.relative > 1e-6,
            "n = {n}: dropping the loads must unbalance the sum"
        );
    }
}
