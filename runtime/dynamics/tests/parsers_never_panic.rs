//! The model-file parsers on arbitrary input: random bytes, and valid files with bytes flipped,
//! cut or spliced. Every outcome is a model or an error; none panics (a panic fails the property).
//! Long runs of the same properties with more cases: `PROPTEST_CASES=100000 cargo test --release
//! -p tellegen-dynamics --test parsers_never_panic` (RELIABILITY.md).

use proptest::prelude::*;
use tellegen_dynamics::Validation;
use tellegen_dynamics::load::{dh, frames_json, urdf};

const DH: &str = include_str!("../../../models/paper-arm.toml");
const URDF: &str = include_str!("../../../models/paper-arm.urdf");

fn all(text: &str) {
    let v = Validation::default();
    let _ = dh::from_str(text, "fuzz.toml", v);
    let _ = urdf::from_str(text, "fuzz.urdf", v);
    let _ = frames_json::from_str(text, "fuzz.json", v);
}

/// `base` with up to 8 bytes replaced, a cut and a splice of itself.
fn mutated(base: &'static str) -> impl Strategy<Value = String> {
    (
        proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..8),
        any::<prop::sample::Index>(),
        any::<prop::sample::Index>(),
        any::<bool>(),
    )
        .prop_map(move |(flips, cut, splice, do_splice)| {
            let mut b = base.as_bytes().to_vec();
            for (i, v) in flips {
                let i = i.index(b.len());
                b[i] = v;
            }
            b.truncate(cut.index(b.len() + 1));
            if do_splice && !b.is_empty() {
                let at = splice.index(b.len());
                let tail = b[at..].to_vec();
                b.extend_from_slice(&tail);
            }
            String::from_utf8_lossy(&b).into_owned()
        })
}

proptest! {
    #[test]
    fn random_text_never_panics(text in ".{0,400}") {
        all(&text);
    }

    #[test]
    fn mutated_dh_files_never_panic(text in mutated(DH)) {
        all(&text);
    }

    #[test]
    fn mutated_urdf_files_never_panic(text in mutated(URDF)) {
        all(&text);
    }

    #[test]
    fn mutated_json_models_never_panic(text in mutated(JSON)) {
        all(&text);
    }
}

const JSON: &str = r#"{"gravity": [0.0, 0.0, -9.81], "joints": [{"index": 0, "name": "j0", "type": "revolute", "axis": [0.0, 0.0, 1.0], "parent": -1, "placement": {"rotation": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], "translation": [0.0, 0.0, 0.0]}, "limits": {"lower": -1.0, "upper": 1.0}, "body": {"mass": 1.0, "com": [0.0, 0.0, 0.0], "inertia_com": [[0.01, 0.0, 0.0], [0.0, 0.02, 0.0], [0.0, 0.0, 0.02]]}}]}"#;
