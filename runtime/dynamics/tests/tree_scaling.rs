//! Inverse and forward dynamics on trees are O(n): instructions per body, counted by callgrind
//! (repeatable where time is not on a shared VM), stay within +-10 % of their mean over random
//! trees of 10 to 200 bodies, so that an O(n^2) fallback (a search of ancestors per joint, a dense
//! solve) cannot pass. Not a timing test: the count of executed instructions is deterministic.
//!
//! The test runs this test binary again under `valgrind --tool=callgrind`, with its worker test
//! selected, counting only inside [`counted_calls`] (`--toggle-collect`). Without valgrind it says
//! so and passes, unless `TELLEGEN_REQUIRE_VALGRIND=1` (CI). The timing of the same trees is
//! `cargo bench -p tellegen-dynamics --bench dynamics -- tree-scaling` (BENCHMARKS.md).

use std::hint::black_box;
use std::process::Command;

use tellegen_dynamics::sample::{random_state, random_tree};
use tellegen_dynamics::{Data, forward_dynamics, inverse_dynamics};

/// The tree sizes, the calls counted per size, and the seed of each tree.
const SIZES: [usize; 5] = [10, 20, 50, 100, 200];
const CALLS: usize = 50;
const WORKER: &str = "TELLEGEN_TREE_SCALING_WORKER";

/// `CALLS` calls of one algorithm on one tree; only the calls are counted.
#[inline(never)]
fn counted_calls(algorithm: &str, n: usize) -> f64 {
    let model = random_tree(n, 0.0, 1000 + n as u64);
    let mut data = Data::new(&model);
    let (q, qd, qdd) = random_state(n, 5);
    let tau = inverse_dynamics(&model, &mut data, &q, &qd, &qdd, None)
        .unwrap()
        .clone();
    let mut sum = 0.0;
    let run = |data: &mut Data| match algorithm {
        "inverse" => inverse_dynamics(&model, data, black_box(&q), &qd, &qdd, None).unwrap()[0],
        "forward" => {
            forward_dynamics(&model, data, black_box(&q), &qd, tau.as_slice(), None).unwrap()[0]
        }
        other => panic!("unknown algorithm {other}"),
    };
    counted_region(&mut || {
        for _ in 0..CALLS {
            sum += run(&mut data);
        }
    });
    sum
}

/// The region callgrind counts (`--toggle-collect=*counted_region*`).
#[inline(never)]
fn counted_region(f: &mut dyn FnMut()) {
    f();
}

/// The worker: under callgrind, run the calls of `$TELLEGEN_TREE_SCALING_WORKER` = `ALGO:N`.
#[test]
fn worker() {
    let Ok(job) = std::env::var(WORKER) else {
        return;
    };
    let (algorithm, n) = job.split_once(':').unwrap();
    black_box(counted_calls(algorithm, n.parse().unwrap()));
}

/// Instructions callgrind counted inside the region for one job.
fn instructions(algorithm: &str, n: usize) -> u64 {
    let dir = std::env::temp_dir().join(format!("tellegen-tree-scaling-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out_file = dir.join(format!("{algorithm}-{n}.out"));
    let out = Command::new("valgrind")
        .arg("--tool=callgrind")
        .arg("--toggle-collect=*counted_region*")
        .arg(format!("--callgrind-out-file={}", out_file.display()))
        .arg(std::env::current_exe().unwrap())
        .args(["--exact", "worker", "--test-threads=1"])
        .env(WORKER, format!("{algorithm}:{n}"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "callgrind failed:\n{stderr}");
    // "==pid== Collected : N"
    let collected = stderr
        .lines()
        .find_map(|l| {
            l.split_once("Collected :")
                .map(|(_, n)| n.trim().to_owned())
        })
        .unwrap_or_else(|| panic!("no instruction count in:\n{stderr}"));
    std::fs::remove_dir_all(&dir).ok();
    collected.parse().unwrap()
}

#[test]
fn inverse_and_forward_dynamics_take_the_same_instructions_per_body_from_10_to_200_bodies() {
    let have = Command::new("valgrind")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !have {
        assert!(
            std::env::var_os("TELLEGEN_REQUIRE_VALGRIND").is_none(),
            "TELLEGEN_REQUIRE_VALGRIND is set but there is no valgrind"
        );
        eprintln!("skipped: no valgrind (apt install valgrind)");
        return;
    }
    for algorithm in ["inverse", "forward"] {
        let per_body: Vec<f64> = SIZES
            .iter()
            .map(|&n| instructions(algorithm, n) as f64 / (CALLS * n) as f64)
            .collect();
        let mean = per_body.iter().sum::<f64>() / per_body.len() as f64;
        eprintln!(
            "{algorithm} dynamics, instructions per body a call: {SIZES:?} -> {per_body:.0?}"
        );
        for (n, x) in SIZES.iter().zip(&per_body) {
            assert!(
                (x / mean - 1.0).abs() <= 0.10,
                "{algorithm} dynamics: {x:.0} instructions per body at n = {n}, mean {mean:.0}: not O(n) ({per_body:.0?})"
            );
        }
    }
}
