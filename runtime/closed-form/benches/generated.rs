//! Generated inverse dynamics (the checked-in `tests/generated` code) against the numeric fast
//! path on the same model and state: `cargo bench -p tellegen-closed-form --bench generated`.

use std::hint::black_box;
use std::path::Path;

use criterion::measurement::WallTime;
use criterion::{BenchmarkGroup, Criterion, criterion_group, criterion_main};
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
#[allow(clippy::all, unused_parens, dead_code)]
mod panda {
    include!("../tests/generated/panda.rs");
}

/// A generated inverse dynamics of N joints.
type Generated<const N: usize> = fn(&[f64; N], &[f64; N], &[f64; N]) -> [f64; N];

/// The generated code and the fast path of one model file, at one random state.
fn pair<const N: usize>(g: &mut BenchmarkGroup<'_, WallTime>, file: &str, generated: Generated<N>) {
    let name = file.split('.').next().unwrap();
    let (q, qd, qdd) = random_state(N, 1);
    let [q, qd, qdd]: [[f64; N]; 3] = [q, qd, qdd].map(|v| v.try_into().unwrap());
    g.bench_function(format!("{name}/generated"), |b| {
        b.iter(|| generated(black_box(&q), &qd, &qdd))
    });
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../models")
        .join(file);
    let model = load_model(&path, Validation::default()).unwrap();
    let mut data = Data::new(&model);
    g.bench_function(format!("{name}/fast-path"), |b| {
        b.iter(|| inverse_dynamics(&model, &mut data, black_box(&q), &qd, &qdd, None).unwrap()[0])
    });
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("closed-form");
    pair(&mut g, "paper-arm.toml", paper_arm::inverse_dynamics);
    pair(&mut g, "puma560.toml", puma560::inverse_dynamics);
    pair(&mut g, "panda.urdf", panda::inverse_dynamics);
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
