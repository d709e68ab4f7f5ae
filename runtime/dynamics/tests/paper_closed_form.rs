//! Section 3.2.1's printed closed form against the graph model, element by element.

use nalgebra::Vector3;
use tellegen_dynamics::paper3r::{ArmParameters, derived_a, derived_b, printed_a, printed_b};
use tellegen_dynamics::sample::random_state;
use tellegen_dynamics::{Data, Validation, bias, load_model, mass_matrix};

fn model() -> tellegen_dynamics::Model {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/paper-arm.toml");
    load_model(&p, Validation::default())
        .unwrap()
        .with_gravity(Vector3::zeros())
}

const NAMES: [&str; 6] = ["a11", "a12", "a13", "a22", "a23", "a33"];

/// Largest relative deviation of each element over random states: (derived vs model, printed vs model).
fn deviations() -> ([f64; 6], [f64; 6], [f64; 3], [f64; 3]) {
    let m = model();
    let mut data = Data::new(&m);
    let p = ArmParameters::PAPER;
    let (mut da, mut pa, mut db, mut pb) = ([0.0f64; 6], [0.0f64; 6], [0.0f64; 3], [0.0f64; 3]);
    for seed in 0..50 {
        let (q, qd, tau) = random_state(3, seed);
        let (qa, qda, ta) = (
            [q[0], q[1], q[2]],
            [qd[0], qd[1], qd[2]],
            [tau[0], tau[1], tau[2]],
        );
        let a = mass_matrix(&m, &mut data, &q).unwrap().clone();
        let want = [
            a[(0, 0)],
            a[(0, 1)],
            a[(0, 2)],
            a[(1, 1)],
            a[(1, 2)],
            a[(2, 2)],
        ];
        let (d, pr) = (derived_a(&p, qa), printed_a(&p, qa));
        for k in 0..6 {
            da[k] = da[k].max(((d[k] - want[k]) / want[k]).abs());
            pa[k] = pa[k].max(((pr[k] - want[k]) / want[k]).abs());
        }
        let h = bias(&m, &mut data, &q, &qd).unwrap();
        let b_model = [ta[0] - h[0], ta[1] - h[1], ta[2] - h[2]];
        let (d, pr) = (derived_b(&p, qa, qda, ta), printed_b(&p, qa, qda, ta));
        let scale = h.amax().max(1e-3);
        for k in 0..3 {
            db[k] = db[k].max((d[k] - b_model[k]).abs() / scale);
            pb[k] = pb[k].max((pr[k] - b_model[k]).abs() / scale);
        }
    }
    (da, pa, db, pb)
}

#[test]
fn derived_closed_form_equals_the_graph_model() {
    let (da, _, db, _) = deviations();
    for k in 0..6 {
        assert!(da[k] < 1e-12, "{}: {:e}", NAMES[k], da[k]);
    }
    for k in 0..3 {
        assert!(db[k] < 1e-12, "b{}: {:e}", k + 1, db[k]);
    }
}

#[test]
fn every_printed_element_of_a_is_wrong() {
    // Each printed a_ij deviates from the model; the test records by how much (relative).
    let (_, pa, _, _) = deviations();
    println!(
        "largest relative deviation of the printed elements: {:?}",
        NAMES.iter().zip(pa).collect::<Vec<_>>()
    );
    for k in 0..6 {
        assert!(
            pa[k] > 1e-3,
            "{} as printed agrees with the model ({:e}): update the errata",
            NAMES[k],
            pa[k]
        );
    }
}

#[test]
fn printed_a_errata_are_exactly_the_documented_ones() {
    // Apply the documented corrections to the printed terms and recover the model.
    let p = ArmParameters::PAPER;
    let [d1, d2, d3] = p.d;
    let (m2b, m3b) = (p.m[1] + p.m[2], p.m[2]);
    let [_, i2, i3] = p.izz;
    for seed in 0..10 {
        let (q, _, _) = random_state(3, seed);
        let q = [q[0], q[1], q[2]];
        let (pr, ok) = (printed_a(&p, q), derived_a(&p, q));
        // a13, a23, a33: I2 printed where I3 belongs
        for k in [2, 4, 5] {
            assert!((pr[k] - i2 + i3 - ok[k]).abs() < 1e-15, "{}", NAMES[k]);
        }
        // a12: d2^2 (M2 + 2 M3) printed, d2^2 (M2 + 3 M3) correct
        assert!((pr[1] + d2 * d2 * m3b - ok[1]).abs() < 1e-15);
        // a22: d2^2 (M2 + M3) -> d2^2 (M2 + 3 M3), 3 d3^2 M3 -> d3^2 M3, I3 missing
        assert!((pr[3] + 2.0 * d2 * d2 * m3b - 2.0 * d3 * d3 * m3b + i3 - ok[3]).abs() < 1e-15);
        let _ = (d1, m2b);
    }
}

#[test]
fn printed_b_has_the_velocity_terms_with_the_wrong_sign_and_one_misprint() {
    let (_, _, _, pb) = deviations();
    for k in 0..3 {
        assert!(pb[k] > 0.1, "b{} as printed agrees with the model", k + 1);
    }
    let p = ArmParameters::PAPER;
    let [d1, d2, d3] = p.d;
    let m3 = p.m[2];
    for seed in 0..10 {
        let (q, qd, tau) = random_state(3, seed);
        let (q, qd, tau) = (
            [q[0], q[1], q[2]],
            [qd[0], qd[1], qd[2]],
            [tau[0], tau[1], tau[2]],
        );
        let (pr, ok) = (printed_b(&p, q, qd, tau), derived_b(&p, q, qd, tau));
        // printed b = T + h (h = T - derived b), except b2's d1 d3 (q1'+q2')^2 sq3 2 m3 term
        let w12 = qd[0] + qd[1];
        let b2_fix = (d2 * d3 - d1 * d3) * w12 * w12 * q[2].sin() * 2.0 * m3;
        assert!((pr[0] - (2.0 * tau[0] - ok[0])).abs() < 1e-12);
        assert!((pr[1] + b2_fix - (2.0 * tau[1] - ok[1])).abs() < 1e-12);
        assert!((pr[2] - (2.0 * tau[2] - ok[2])).abs() < 1e-12);
    }
}
