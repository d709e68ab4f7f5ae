//! The generated Rust, compiled as part of this test: the checked-in files are what the
//! generator makes today (regenerate with `TELLEGEN_BLESS=1 cargo test -p
//! tellegen-closed-form --test generated_rust`), and they agree with the numeric core to 1e-12
//! at random states (random first coordinate included), for the paper arm, the PUMA 560, a
//! SCARA with a prismatic joint and the Franka Panda with its two fingers (a tree: both finger
//! joints hang from the hand on joint 7); with symbolic parameters, the paper arm agrees with the
//! paper's corrected closed form (`tellegen_dynamics::paper3r`) at random parameters.

mod common;

use common::{CHECKED_IN, golden, model, rel_err, source};
use tellegen_closed_form::codegen::Language;
use tellegen_dynamics::paper3r::{self, ArmParameters};
use tellegen_dynamics::sample::random_state;
use tellegen_dynamics::{Data, bias, inverse_dynamics, joint_reactions, mass_matrix};

macro_rules! generated {
    ($($m:ident),*) => {$(
        #[allow(clippy::all, unused_parens, dead_code)]
        mod $m {
            include!(concat!("generated/", stringify!($m), ".rs"));
        }
    )*};
}
generated!(paper_arm, puma560, scara, panda, paper_arm_symbolic);

/// The printed closed form of the paper arm (the docs quote these files).
#[test]
fn checked_in_printed_forms_are_what_the_printer_makes() {
    use tellegen_closed_form::print::{Notation, print};
    for (file, symbolic, notation, out) in [
        ("paper-arm.toml", false, Notation::Text, "paper_arm.txt"),
        (
            "paper-arm.toml",
            true,
            Notation::Text,
            "paper_arm_symbolic.txt",
        ),
        (
            "paper-arm.toml",
            true,
            Notation::Latex,
            "paper_arm_symbolic.tex",
        ),
    ] {
        let cf = tellegen_closed_form::derive(&model(file), &common::options(symbolic)).unwrap();
        golden(out, &print(&cf, notation, true).unwrap());
    }
}

#[test]
fn checked_in_code_is_what_the_generator_makes() {
    for (module, file, symbolic) in CHECKED_IN {
        golden(
            &format!("{module}.rs"),
            &source(file, symbolic, Language::Rust, ""),
        );
    }
}

/// A generated function of three joint vectors (`q, qd, qdd` or `q, qd, tau`).
type Of3<const N: usize, R> = fn(&[f64; N], &[f64; N], &[f64; N]) -> R;

/// One model's generated functions.
struct Generated<const N: usize> {
    tau: Of3<N, [f64; N]>,
    a: fn(&[f64; N]) -> [[f64; N]; N],
    b: Of3<N, [f64; N]>,
    reactions: Of3<N, [[f64; 6]; N]>,
}

fn agree<const N: usize>(file: &str, g: Generated<N>) {
    let model = model(file);
    let mut data = Data::new(&model);
    let mut worst = [0.0f64; 4];
    for seed in 0..50 {
        let (q, qd, qdd) = random_state(N, 900 + seed);
        let (q, qd, qdd): ([f64; N], [f64; N], [f64; N]) = (
            q.try_into().unwrap(),
            qd.try_into().unwrap(),
            qdd.try_into().unwrap(),
        );
        let tau = inverse_dynamics(&model, &mut data, &q, &qd, &qdd, None)
            .unwrap()
            .clone();
        let e = rel_err(&(g.tau)(&q, &qd, &qdd), tau.as_slice());
        worst[0] = worst[0].max(e);
        let a = mass_matrix(&model, &mut data, &q).unwrap().clone();
        let ga: Vec<f64> = (g.a)(&q).iter().flatten().copied().collect();
        // row-major against nalgebra's column-major: A is symmetric, and both triangles count
        let e = rel_err(&ga, a.transpose().as_slice());
        worst[1] = worst[1].max(e);
        let h = bias(&model, &mut data, &q, &qd).unwrap().clone();
        let b_ref: Vec<f64> = tau.iter().zip(&h).map(|(t, h)| t - h).collect();
        let e = rel_err(&(g.b)(&q, &qd, tau.as_slice().try_into().unwrap()), &b_ref);
        worst[2] = worst[2].max(e);
        let r: Vec<f64> = joint_reactions(&model, &mut data, &q, &qd, &qdd, None)
            .unwrap()
            .iter()
            .flat_map(|w| w.to_array())
            .collect();
        let gr: Vec<f64> = (g.reactions)(&q, &qd, &qdd)
            .iter()
            .flatten()
            .copied()
            .collect();
        worst[3] = worst[3].max(rel_err(&gr, &r));
    }
    for (what, e) in ["torques", "A", "B", "reactions"].iter().zip(worst) {
        assert!(e < 1e-12, "{file}: {what} differ by {e:e} (relative)");
    }
}

#[test]
fn paper_arm_agrees_with_the_numeric_core() {
    agree(
        "paper-arm.toml",
        Generated {
            tau: paper_arm::inverse_dynamics,
            a: paper_arm::mass_matrix,
            b: paper_arm::rhs,
            reactions: paper_arm::reactions,
        },
    );
}

#[test]
fn puma560_agrees_with_the_numeric_core() {
    agree(
        "puma560.toml",
        Generated {
            tau: puma560::inverse_dynamics,
            a: puma560::mass_matrix,
            b: puma560::rhs,
            reactions: puma560::reactions,
        },
    );
}

#[test]
fn scara_with_a_prismatic_joint_agrees_with_the_numeric_core() {
    agree(
        "scara.toml",
        Generated {
            tau: scara::inverse_dynamics,
            a: scara::mass_matrix,
            b: scara::rhs,
            reactions: scara::reactions,
        },
    );
}

#[test]
fn panda_with_its_fingers_agrees_with_the_numeric_core() {
    agree(
        "panda.urdf",
        Generated {
            tau: panda::inverse_dynamics,
            a: panda::mass_matrix,
            b: panda::rhs,
            reactions: panda::reactions,
        },
    );
}

#[test]
fn symbolic_parameters_at_the_model_values_agree_with_the_numeric_code() {
    use paper_arm_symbolic as s;
    for seed in 0..20 {
        let (q, qd, qdd) = random_state(3, 40 + seed);
        let (q, qd, qdd): ([f64; 3], [f64; 3], [f64; 3]) = (
            q.try_into().unwrap(),
            qd.try_into().unwrap(),
            qdd.try_into().unwrap(),
        );
        let e = rel_err(
            &s::inverse_dynamics(&s::VALUES, &q, &qd, &qdd),
            &paper_arm::inverse_dynamics(&q, &qd, &qdd),
        );
        assert!(e < 1e-12, "torques {e:e}");
        let r = s::reactions(&s::VALUES, &q, &qd, &qdd);
        let e = rel_err(
            r.as_flattened(),
            paper_arm::reactions(&q, &qd, &qdd).as_flattened(),
        );
        assert!(e < 1e-12, "reactions {e:e}");
    }
}

/// The paper arm with symbolic parameters is the paper's closed form (section 3.2.1, as
/// corrected in `paper3r`) for any masses, lengths and inertias: link lengths `2 d_i` (the
/// placements `p_{2,x}`, `p_{3,x}` and the tool), mass centres at `d_i`.
#[test]
fn symbolic_paper_arm_is_the_papers_corrected_closed_form() {
    use paper_arm_symbolic as s;
    let mut rng_state = 7u64;
    let mut uniform = |lo: f64, hi: f64| {
        // a small LCG: no dependency for a handful of numbers
        rng_state = rng_state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        lo + (hi - lo) * ((rng_state >> 11) as f64 / (1u64 << 53) as f64)
    };
    for _ in 0..20 {
        let arm = ArmParameters {
            d: [uniform(0.05, 0.3), uniform(0.05, 0.3), uniform(0.05, 0.3)],
            m: [uniform(0.1, 2.0), uniform(0.1, 2.0), uniform(0.1, 2.0)],
            izz: [
                uniform(0.001, 0.1),
                uniform(0.001, 0.1),
                uniform(0.001, 0.1),
            ],
        };
        let p: [f64; s::PARAMETERS.len()] = std::array::from_fn(|k| {
            let name = s::PARAMETERS[k];
            let joint: usize = name[name.len() - 1..].parse().unwrap();
            let i = joint - 1;
            match &name[..name.len() - 1] {
                "m" => arm.m[i],
                "Izz" => arm.izz[i],
                // the other inertia entries do not enter planar torques; keep the model's
                n if n.starts_with('I') => s::VALUES[k],
                "cx" => arm.d[i],
                // p_{i,x}: frame i sits at the end of link i-1 (length 2 d_{i-1})
                "px" => 2.0 * arm.d[i - 1],
                // the base height moves nothing in the plane
                "pz" => s::VALUES[k],
                other => panic!("unexpected parameter {other}"),
            }
        });
        let q = [uniform(-2.0, 2.0), uniform(-2.0, 2.0), uniform(-2.0, 2.0)];
        let qd = [uniform(-2.0, 2.0), uniform(-2.0, 2.0), uniform(-2.0, 2.0)];
        let a = s::mass_matrix(&p, &q);
        let expected = paper3r::derived_a(&arm, q);
        let ours = [a[0][0], a[0][1], a[0][2], a[1][1], a[1][2], a[2][2]];
        let e = rel_err(&ours, &expected);
        assert!(e < 1e-12, "A {e:e}: {ours:?} vs {expected:?}");
        let b = s::rhs(&p, &q, &qd, &[0.0; 3]);
        let expected = paper3r::derived_b(&arm, q, qd, [0.0; 3]);
        let e = rel_err(&b, &expected);
        assert!(e < 1e-12, "B {e:e}: {b:?} vs {expected:?}");
    }
}

#[test]
fn too_long_a_chain_is_refused_with_the_limit() {
    let chain = tellegen_dynamics::sample::random_chain(tellegen_closed_form::MAX_DOF + 1, 0.0, 1);
    let err = tellegen_closed_form::derive(&chain, &tellegen_closed_form::Options::default())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains(&format!("at most {}", tellegen_closed_form::MAX_DOF)),
        "{err}"
    );
}

#[test]
fn too_large_an_expansion_is_refused_not_printed() {
    // a random 6-joint chain has no zero to fold: its expanded torques exceed the printer's
    // limit, and the printer says so instead of running on
    let chain = tellegen_dynamics::sample::random_chain(6, 0.0, 3);
    let cf =
        tellegen_closed_form::derive(&chain, &tellegen_closed_form::Options::default()).unwrap();
    let err =
        tellegen_closed_form::print::print(&cf, tellegen_closed_form::print::Notation::Text, false)
            .unwrap_err()
            .to_string();
    assert!(err.contains("--format rust or c"), "{err}");
}
