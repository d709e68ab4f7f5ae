//! Generated inverse dynamics (the checked-in `tests/generated` code) against the numeric fast
//! path on the same model and state: `cargo bench -p tellegen-closed-form --bench generated`.

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use tellegen_dynamics::sample::random_state;
use tellegen_dynamics::{Data, Validation, inverse_dynamics, load_model};

#[allow(clippy::all, unused_parens, dead_code)]
mod paper_arm {
    include!("../tests/generated/paper_arm.rs");
}
#[allow(clippy::all, unused_parens, dead_code)]
mod puma560 {
    include!("../tests/generated/puma560.rs");
}

fn state<const N: usize>(seed: u64) -> [[f64; N]; 3] {
    let (q, qd, qdd) = random_state(N, seed);
    [q, qd, qdd].map(|v| v.try_into().unwrap())
}

fn bench(c: &mut Criterion) {
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models");
    let load = |f: &str| load_model(&models.join(f), Validation::default()).unwrap();
    let mut g = c.benchmark_group("closed-form");
    let [q, qd, qdd] = state::<3>(1);
    g.bench_function("paper-arm/generated", |b| {
        b.iter(|| paper_arm::inverse_dynamics(black_box(&q), &qd, &qdd))
    });
    let model = load("paper-arm.toml");
    let mut data = Data::new(&model);
    g.bench_function("paper-arm/fast-path", |b| {
        b.iter(|| inverse_dynamics(&model, &mut data, black_box(&q), &qd, &qdd, None).unwrap()[0])
    });
    let [q, qd, qdd] = state::<6>(1);
    g.bench_function("puma560/generated", |b| {
        b.iter(|| puma560::inverse_dynamics(black_box(&q), &qd, &qdd))
    });
    let model = load("puma560.toml");
    let mut data = Data::new(&model);
    g.bench_function("puma560/fast-path", |b| {
        b.iter(|| inverse_dynamics(&model, &mut data, black_box(&q), &qd, &qdd, None).unwrap()[0])
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(60)
        .warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2));
    targets = bench
}
criterion_main!(benches);
