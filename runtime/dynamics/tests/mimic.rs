//! Mimic joints: read from URDF (bad ones refused by name), independent by default, coupled on
//! request (`coupled`), and the coupled dynamics checked against physics: free motion in the
//! independent coordinates conserves the energy of the whole model. Against Pinocchio's
//! `mimic=True`: `tests/vendor_models.rs`.

use tellegen_dynamics::coupled::{self, Coupled, CoupledData};
use tellegen_dynamics::sample::{random_state, random_tree};
use tellegen_dynamics::{
    Data, Error, Mimic, Model, Validation, inverse_dynamics, kinetic_energy, load::urdf,
    potential_energy,
};

/// A hand on a turning base: two fingers, the right one mirroring the left with an offset, and
/// a thumb `a_thumb` that follows `z_lead`, a joint after it in the joint order.
fn hand(mimic_of_right: &str, multiplier: &str) -> String {
    let link = |name: &str| {
        format!(
            r#"<link name="{name}"><inertial><mass value="0.3"/><origin xyz="0 0.01 0.02"/><inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/></inertial></link>"#
        )
    };
    let joint = |name: &str, kind: &str, parent: &str, child: &str, extra: &str| {
        format!(
            r#"<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/><origin xyz="0.01 0.02 0.05" rpy="0.1 0 0.2"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="5" velocity="2"/>{extra}</joint>"#
        )
    };
    [
        r#"<robot name="hand"><link name="base"/>"#.to_owned(),
        link("palm"),
        link("left"),
        link("right"),
        link("thumb"),
        link("lead"),
        joint("base_joint", "revolute", "base", "palm", ""),
        joint("left_joint", "prismatic", "palm", "left", ""),
        joint(
            "right_joint",
            "prismatic",
            "palm",
            "right",
            &format!(
                r#"<mimic joint="{mimic_of_right}" multiplier="{multiplier}" offset="0.01"/>"#
            ),
        ),
        joint(
            "a_thumb",
            "revolute",
            "palm",
            "thumb",
            r#"<mimic joint="z_lead" multiplier="0.5"/>"#,
        ),
        joint("z_lead", "revolute", "palm", "lead", ""),
        "</robot>".to_owned(),
    ]
    .concat()
}

#[test]
fn urdf_mimics_load_independent_and_bad_ones_are_refused() {
    let model = urdf::from_str(
        &hand("left_joint", "-1"),
        "hand.urdf",
        Validation::default(),
    )
    .unwrap();
    let names: Vec<&str> = model.joint_names().collect();
    assert_eq!(
        names,
        [
            "base_joint",
            "a_thumb",
            "left_joint",
            "right_joint",
            "z_lead"
        ]
    );
    assert_eq!(model.nv(), 5, "by default every joint is independent");
    let index = |n: &str| names.iter().position(|x| *x == n).unwrap();
    assert_eq!(
        model.mimics,
        [
            Mimic {
                joint: index("a_thumb"),
                source: index("z_lead"),
                multiplier: 0.5,
                offset: 0.0
            },
            Mimic {
                joint: index("right_joint"),
                source: index("left_joint"),
                multiplier: -1.0,
                offset: 0.01
            },
        ]
    );
    let c = Coupled::new(model).unwrap();
    assert_eq!(
        c.joint_names().collect::<Vec<_>>(),
        ["base_joint", "left_joint", "z_lead"]
    );
    let mut q = vec![0.0; 5];
    c.positions(&[0.3, 0.02, -0.4], &mut q);
    assert_eq!(q, [0.3, -0.2, 0.02, -0.02 + 0.01, -0.4]);
    for (text, words) in [
        (
            hand("no_such_joint", "1"),
            &["right_joint", "no_such_joint", "no moving joint"][..],
        ),
        (
            hand("a_thumb", "1"),
            &["right_joint", "a_thumb", "mimics nothing"][..],
        ),
        (
            hand("right_joint", "1"),
            &["right_joint", "mimics nothing"][..],
        ),
        (
            hand("left_joint", "nan"),
            &["right_joint", "<mimic multiplier>", "NaN"][..],
        ),
    ] {
        // it still loads, independent, with a warning naming it (as example-robot-data's
        // alex_psyonic_hands.urdf, whose mimics name joints that do not exist); the coupling
        // then refuses the model with the same words
        let model = urdf::from_str(&text, "hand.urdf", Validation::default()).unwrap();
        assert_eq!(model.nv(), 5);
        assert_eq!(model.unusable_mimics.len(), 1);
        let warning = model.warnings.last().unwrap().clone();
        let err = Coupled::new(model).unwrap_err().to_string();
        for text in [&warning, &err] {
            assert!(
                text.contains("hand.urdf") && text.contains("cannot be coupled"),
                "{text}"
            );
            for w in words {
                assert!(text.contains(w), "{w:?} missing in: {text}");
            }
        }
    }
}

/// A random tree with two mimics: joint 5 follows joint 2 with an offset, joint 7 follows joint
/// 1 with a gain above one.
fn coupled_tree() -> Coupled {
    let model = random_tree(8, 0.3, 41)
        .with_mimics(
            "test",
            vec![
                Mimic {
                    joint: 5,
                    source: 2,
                    multiplier: -0.7,
                    offset: 0.2,
                },
                Mimic {
                    joint: 7,
                    source: 1,
                    multiplier: 1.3,
                    offset: 0.0,
                },
            ],
        )
        .unwrap();
    Coupled::new(model).unwrap()
}

/// The energy of the whole model at the expanded state.
fn energy(c: &Coupled, data: &mut Data, q_c: &[f64], qd_c: &[f64]) -> f64 {
    let n = c.model().nv();
    let (mut q, mut qd) = (vec![0.0; n], vec![0.0; n]);
    c.positions(q_c, &mut q);
    c.rates(qd_c, &mut qd);
    kinetic_energy(c.model(), data, &q, &qd).unwrap()
        + potential_energy(c.model(), data, &q).unwrap()
}

/// Free motion (no drive torques) in the 6 independent coordinates of an 8-joint tree keeps
/// the energy of all 8 bodies: the coupling's forces do no work only if `A_c = G^T A G` and
/// `h_c = G^T h` are what they should be (a wrong multiplier or a missing offset breaks it).
#[test]
fn coupled_free_motion_conserves_the_whole_models_energy() {
    let c = coupled_tree();
    let n_c = c.nv();
    assert_eq!(n_c, 6);
    let mut d = CoupledData::new(&c);
    let mut data = Data::new(c.model());
    let (q0, qd0, _) = random_state(n_c, 9);
    let (mut q, mut qd) = (q0.clone(), qd0.iter().map(|x| 0.5 * x).collect::<Vec<_>>());
    let zero = vec![0.0; n_c];
    let mut accel = |q: &[f64], qd: &[f64]| -> Vec<f64> {
        coupled::forward_dynamics(&c, &mut d, q, qd, &zero, None)
            .unwrap()
            .as_slice()
            .to_vec()
    };
    let e0 = energy(&c, &mut data, &q, &qd);
    let dt = 1e-3;
    let mut worst = 0.0f64;
    let axpy = |x: &[f64], k: &[f64], h: f64| -> Vec<f64> {
        x.iter().zip(k).map(|(x, k)| x + h * k).collect()
    };
    for _ in 0..1000 {
        // RK4 on (q, q')
        let k1v = qd.clone();
        let k1a = accel(&q, &qd);
        let (q2, qd2) = (axpy(&q, &k1v, dt / 2.0), axpy(&qd, &k1a, dt / 2.0));
        let k2a = accel(&q2, &qd2);
        let (q3, qd3) = (axpy(&q, &qd2, dt / 2.0), axpy(&qd, &k2a, dt / 2.0));
        let k3a = accel(&q3, &qd3);
        let (q4, qd4) = (axpy(&q, &qd3, dt), axpy(&qd, &k3a, dt));
        let k4a = accel(&q4, &qd4);
        for i in 0..n_c {
            q[i] += dt / 6.0 * (k1v[i] + 2.0 * qd2[i] + 2.0 * qd3[i] + qd4[i]);
            qd[i] += dt / 6.0 * (k1a[i] + 2.0 * k2a[i] + 2.0 * k3a[i] + k4a[i]);
        }
        let e = energy(&c, &mut data, &q, &qd);
        worst = worst.max((e - e0).abs() / e0.abs().max(1.0));
    }
    assert!(worst < 1e-9, "relative energy drift {worst:e} over 1 s");
    let moved: f64 = q.iter().zip(&q0).map(|(a, b)| (a - b).abs()).sum();
    assert!(moved > 0.1, "the tree moved ({moved})");
}

/// `T_c = G^T T`: the coordinates' power is the joints' (`q'_c . T_c = q' . T`), `A_c q''_c +
/// h_c = T_c`, and forward dynamics inverts the inverse dynamics.
#[test]
fn coupled_inverse_and_forward_dynamics_are_consistent() {
    let c = coupled_tree();
    let (n, n_c) = (c.model().nv(), c.nv());
    let mut d = CoupledData::new(&c);
    let (q, qd, qdd) = random_state(n_c, 4);
    let tau_c = coupled::inverse_dynamics(&c, &mut d, &q, &qd, &qdd, None)
        .unwrap()
        .clone();
    let (mut qe, mut qde, mut qdde) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    c.positions(&q, &mut qe);
    c.rates(&qd, &mut qde);
    c.rates(&qdd, &mut qdde);
    let mut data = Data::new(c.model());
    let tau = inverse_dynamics(c.model(), &mut data, &qe, &qde, &qdde, None).unwrap();
    let p_c: f64 = qd.iter().zip(&tau_c).map(|(a, b)| a * b).sum();
    let p: f64 = qde.iter().zip(tau).map(|(a, b)| a * b).sum();
    assert!((p_c - p).abs() < 1e-12 * p.abs().max(1.0), "{p_c} vs {p}");
    let a = coupled::mass_matrix(&c, &mut d, &q).unwrap().clone();
    assert!((&a - a.transpose()).amax() < 1e-14 * a.amax());
    let h = coupled::bias(&c, &mut d, &q, &qd).unwrap().clone();
    let qdd_v = nalgebra::DVector::from_column_slice(&qdd);
    assert!((&a * &qdd_v + &h - &tau_c).amax() < 1e-11 * tau_c.amax().max(1.0));
    let back = coupled::forward_dynamics(&c, &mut d, &q, &qd, tau_c.as_slice(), None).unwrap();
    assert!((back - &qdd_v).amax() < 1e-10 * qdd_v.amax());
    let r = coupled::joint_reactions(&c, &mut d, &q, &qd, &qdd, None).unwrap();
    assert_eq!(
        r.len(),
        n,
        "a reaction per joint of the model, mimics included"
    );
    // a model without mimics is its own coupling
    let plain: Model = random_tree(5, 0.3, 2);
    let c = Coupled::new(plain.clone()).unwrap();
    let mut d = CoupledData::new(&c);
    let (q, qd, qdd) = random_state(5, 1);
    let mut data = Data::new(&plain);
    assert_eq!(
        coupled::inverse_dynamics(&c, &mut d, &q, &qd, &qdd, None).unwrap(),
        inverse_dynamics(&plain, &mut data, &q, &qd, &qdd, None).unwrap()
    );
    // lengths are the coordinates'
    let c = coupled_tree();
    let mut d = CoupledData::new(&c);
    assert!(matches!(
        coupled::mass_matrix(&c, &mut d, &[0.0; 8]),
        Err(Error::Dimension {
            expected: 6,
            got: 8,
            ..
        })
    ));
    // bad mimics are refused by name
    let err = random_tree(4, 0.0, 1)
        .with_mimics(
            "set.toml",
            vec![
                Mimic {
                    joint: 1,
                    source: 0,
                    multiplier: 1.0,
                    offset: 0.0,
                },
                Mimic {
                    joint: 2,
                    source: 1,
                    multiplier: 1.0,
                    offset: 0.0,
                },
            ],
        )
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("set.toml") && err.contains("mimics[1]") && err.contains("a mimic itself"),
        "{err}"
    );
}
