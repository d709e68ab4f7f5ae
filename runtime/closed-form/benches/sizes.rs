//! Expression sizes and derivation times of the closed form, n = 2..7 (random revolute chains
//! with random axes, placements and full inertias: no zero to fold) and the shipped models:
//! `cargo bench -p tellegen-closed-form --bench sizes`. Numbers go into BENCHMARKS.md.
//!
//! Columns: the operations the procedure requested (all outputs, before any folding or
//! sharing); per output, the operations written out as trees (constants folded, nothing
//! shared) and with every shared subexpression once (the generated code); the terms of the
//! canonical expanded polynomial of `T_1` (or `>` the printer's limit).

use std::path::Path;

use tellegen_closed_form::codegen::{shared_ops, tree_ops};
use tellegen_closed_form::poly::Expander;
use tellegen_closed_form::print::TERM_LIMIT;
use tellegen_closed_form::{ClosedForm, Options, derive};
use tellegen_dynamics::sample::random_chain;
use tellegen_dynamics::{Model, Validation, load_model};

fn row(name: &str, model: &Model) {
    // the median of three derivations
    let mut runs: Vec<ClosedForm> = (0..3)
        .map(|_| derive(model, &Options::default()).unwrap())
        .collect();
    runs.sort_by_key(|c| c.elapsed);
    let cf = &runs[1];
    let mut ex = Expander::new(&cf.arena, &cf.symbols, TERM_LIMIT);
    let terms = ex
        .expand(cf.tau[0])
        .map_or(format!("> {TERM_LIMIT}"), |p| p.len().to_string());
    let out = |roots: &[u32]| {
        format!(
            "{:.3e} | {}",
            tree_ops(&cf.arena, roots),
            shared_ops(&cf.arena, roots).total()
        )
    };
    println!(
        "| {name} | {} | {:.1} | {} | {} | {} | {} | {terms} |",
        cf.dof(),
        cf.elapsed.as_secs_f64() * 1e3,
        cf.arena.requested(),
        out(&cf.tau),
        out(&cf.mass_matrix),
        out(&cf.rhs),
    );
}

fn main() {
    // `cargo bench` passes `--bench`; nothing to parse
    println!(
        "| chain | n | derivation [ms] | requested | torques: tree / shared | A: tree / shared | B: tree / shared | T_1 expanded terms |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for n in 2..=7 {
        row("random", &random_chain(n, 0.0, 70 + n as u64));
    }
    for n in [12, 20, 30] {
        row("random", &random_chain(n, 0.0, 70 + n as u64));
    }
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models");
    for f in ["paper-arm.toml", "scara.toml", "puma560.toml", "panda.urdf"] {
        let m = load_model(&models.join(f), Validation::default()).unwrap();
        row(f.split('.').next().unwrap(), &m);
    }
}
