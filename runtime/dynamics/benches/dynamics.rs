//! Inverse dynamics, mass matrix and forward dynamics, fast path, median ns per call (and the
//! batch kernel over 256 states, the time of the batch):
//! n = 3 (the paper arm), 6 (PUMA 560), 7, 15, 30, 60 (random revolute chains with random axes),
//! and the vendors' URDFs as example-robot-data ships them (found through
//! `tests/oracle/pinocchio_oracle.py robots-dir`; left out with a note when python3 lacks the
//! package), the UR5 also with rotor inertias; the trees among them (Panda with its fingers,
//! Baxter, the Allegro hand, TIAGo dual), and random trees of 10 to 200 bodies (`tree-scaling`,
//! the trees whose instructions per body `tests/tree_scaling.rs` counts). The same files go to
//! `../shared/bench/pinocchio/run.sh` for the same-hour ratio.
//! Run: `cargo bench -p tellegen-dynamics --bench dynamics`; medians go into BENCHMARKS.md.

use std::hint::black_box;
use std::path::Path;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use tellegen_dynamics::sample::{random_chain, random_state, random_tree};
use tellegen_dynamics::{
    Data, Model, Validation, forward_dynamics, inverse_dynamics, inverse_dynamics_batch,
    load_model, mass_matrix,
};

fn models() -> Vec<(String, Model)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models");
    let lenient = Validation::default();
    let mut v = vec![
        (
            "n3-paper-arm".to_string(),
            load_model(&root.join("paper-arm.toml"), lenient).unwrap(),
        ),
        (
            "n6-puma560".to_string(),
            load_model(&root.join("puma560.toml"), lenient).unwrap(),
        ),
    ];
    for n in [7, 15, 30, 60] {
        v.push((format!("n{n}-random"), random_chain(n, 0.0, n as u64)));
    }
    // the scaling of the tree kernels: the random trees of tests/tree_scaling.rs
    for n in [10, 20, 50, 100, 200] {
        v.push((
            format!("tree-scaling-n{n}"),
            random_tree(n, 0.0, 1000 + n as u64),
        ));
    }
    let puma = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/puma560.json");
    v.push(("puma560-json".into(), load_model(&puma, lenient).unwrap()));
    let Some(robots) = vendor_robots() else {
        eprintln!("vendor URDFs left out: python3 has no example-robot-data");
        return v;
    };
    for (name, file) in [
        ("ur5_robot", "ur_description/urdf/ur5_robot.urdf"),
        ("so101", "so_arm_description/urdf/so101.urdf"),
        ("xarm7", "xarm_description/urdf/xarm7.urdf"),
        ("z1", "z1_description/urdf/z1.urdf"),
        ("kinova", "kinova_description/robots/kinova.urdf"),
        // trees
        ("panda", "panda_description/urdf/panda.urdf"),
        ("baxter", "baxter_description/urdf/baxter.urdf"),
        (
            "allegro_right_hand",
            "allegro_hand_description/urdf/allegro_right_hand.urdf",
        ),
        ("tiago_dual", "tiago_description/robots/tiago_dual.urdf"),
    ] {
        let model = load_model(&robots.join(file), lenient).unwrap();
        if name == "ur5_robot" {
            let rotors = model
                .clone()
                .with_joint_values(
                    "bench",
                    tellegen_dynamics::JointValue::Armature,
                    &[0.4, 0.3, 0.2, 0.05, 0.04, 0.03],
                )
                .unwrap();
            v.push(("ur5_robot-armature".into(), rotors));
        }
        v.push((name.into(), model));
    }
    v
}

fn vendor_robots() -> Option<std::path::PathBuf> {
    let oracle = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/oracle/pinocchio_oracle.py");
    let out = std::process::Command::new("python3")
        .arg(oracle)
        .arg("robots-dir")
        .output()
        .ok()?;
    let dir = std::path::PathBuf::from(String::from_utf8_lossy(&out.stdout).trim());
    (out.status.success() && dir.is_dir()).then_some(dir)
}

fn bench(c: &mut Criterion) {
    for (name, model) in models() {
        let n = model.nv();
        let mut data = Data::new(&model);
        let (q, qd, qdd) = random_state(n, 7);
        let tau = inverse_dynamics(&model, &mut data, &q, &qd, &qdd, None)
            .unwrap()
            .clone();
        let mut g = c.benchmark_group(name.clone());
        g.bench_function(BenchmarkId::new("inverse_dynamics", n), |b| {
            b.iter(|| {
                inverse_dynamics(
                    &model,
                    &mut data,
                    black_box(&q),
                    black_box(&qd),
                    black_box(&qdd),
                    None,
                )
                .unwrap()[0]
            })
        });
        g.bench_function(BenchmarkId::new("mass_matrix", n), |b| {
            b.iter(|| mass_matrix(&model, &mut data, black_box(&q)).unwrap()[(0, 0)])
        });
        g.bench_function(BenchmarkId::new("forward_dynamics", n), |b| {
            b.iter(|| {
                forward_dynamics(
                    &model,
                    &mut data,
                    black_box(&q),
                    black_box(&qd),
                    black_box(tau.as_slice()),
                    None,
                )
                .unwrap()[0]
            })
        });
        // a batch of BATCH states, one thread: the time per batch over BATCH is a state's
        let (mut qs, mut qds, mut qdds) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..BATCH {
            let (q, qd, qdd) = random_state(n, 100 + k as u64);
            qs.extend(q);
            qds.extend(qd);
            qdds.extend(qdd);
        }
        let mut taus = vec![0.0; BATCH * n];
        g.throughput(Throughput::Elements(BATCH as u64));
        g.bench_function(BenchmarkId::new("inverse_dynamics_batch", n), |b| {
            b.iter(|| {
                inverse_dynamics_batch(
                    &model,
                    &mut data,
                    black_box(&qs),
                    black_box(&qds),
                    black_box(&qdds),
                    &mut taus,
                )
                .unwrap();
                taus[0]
            })
        });
        g.finish();
    }
}

/// States of the batch benchmark.
const BATCH: usize = 256;

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(60).warm_up_time(std::time::Duration::from_millis(500)).measurement_time(std::time::Duration::from_secs(2));
    targets = bench
}
criterion_main!(benches);
