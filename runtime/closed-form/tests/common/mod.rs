//! The models whose generated code is checked in (`tests/generated/*.rs`), how each was made,
//! and the comparison with the numeric core.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use tellegen_closed_form::codegen::{Language, generate};
use tellegen_closed_form::{Options, ParamClass, derive};
use tellegen_dynamics::{Model, Validation, load_model};

/// `(module, model file, symbolic parameters)`.
pub const CHECKED_IN: [(&str, &str, bool); 5] = [
    ("paper_arm", "paper-arm.toml", false),
    ("puma560", "puma560.toml", false),
    ("scara", "scara.toml", false),
    ("panda", "panda.urdf", false),
    ("paper_arm_symbolic", "paper-arm.toml", true),
];

pub fn model(file: &str) -> Model {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../models")
        .join(file);
    load_model(&path, Validation::default()).unwrap()
}

pub fn options(symbolic: bool) -> Options {
    Options {
        symbolic: if symbolic {
            ParamClass::ALL.to_vec()
        } else {
            Vec::new()
        },
    }
}

pub fn source(file: &str, symbolic: bool, lang: Language, prefix: &str) -> String {
    let cf = derive(&model(file), &options(symbolic)).unwrap();
    generate(&cf, lang, prefix)
}

/// A checked-in file of `tests/generated/`.
pub fn generated_path(file: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/generated")
        .join(file)
}

/// Fails unless the checked-in `file` holds `now`; with `TELLEGEN_BLESS` set, writes it first.
pub fn golden(file: &str, now: &str) {
    let path = generated_path(file);
    if std::env::var_os("TELLEGEN_BLESS").is_some() {
        std::fs::write(&path, now).unwrap();
    }
    let kept = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        kept == now,
        "{} is stale: rerun with TELLEGEN_BLESS=1",
        path.display()
    );
}

/// Largest difference relative to the largest magnitude of `b` (at least 1).
pub fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(1.0f64, |m, x| m.max(x.abs()));
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}
