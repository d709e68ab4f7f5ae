//! Model loaders. All formats produce the same [`Model`]:
//!
//! | extension | format | module |
//! |---|---|---|
//! | `.toml` | DH table, standard or modified (Craig) convention | [`dh`] |
//! | `.urdf` | URDF serial chain, fixed joints merged into their parent body | [`urdf`] |
//! | `.json` | explicit joint frames (`dynamics-oracle-vectors/1` joint list) | [`frames_json`] |

pub mod dh;
pub mod frames_json;
pub mod urdf;

use std::path::Path;

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};

use crate::error::{Error, Result};
use crate::model::{Model, Validation};

/// The models built into the crate, so that a program works from any directory: `(name, where
/// it comes from, DH table)`.
const BUILTIN: [(&str, &str, &str); 1] = [(
    "paper-arm",
    "models/paper-arm.toml (built in)",
    include_str!("../../../../models/paper-arm.toml"),
)];

/// The built-in model `name`: `paper-arm`, the paper's 3-DoF arm (Table 1).
pub fn builtin(name: &str, validation: Validation) -> Result<Model> {
    match BUILTIN.iter().find(|(n, ..)| *n == name) {
        Some((_, source, text)) => dh::from_str(text, source, validation),
        None => Err(Error::UnknownBuiltin {
            name: name.to_owned(),
            known: BUILTIN.map(|(n, ..)| n).join(", "),
        }),
    }
}

/// Load a model file, choosing the format by extension.
pub fn load_model(path: &Path, validation: Validation) -> Result<Model> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
        path: path.to_owned(),
        source,
    })?;
    let source = path.display().to_string();
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("toml") => dh::from_str(&text, &source, validation),
        Some("urdf") => urdf::from_str(&text, &source, validation),
        Some("json") => frames_json::from_str(&text, &source, validation),
        _ => Err(Error::UnknownFormat {
            path: path.to_owned(),
        }),
    }
}

/// Deserialize with the path of the failing field in the message.
pub(crate) fn deserialize_json<T: serde::de::DeserializeOwned>(
    text: &str,
    source: &str,
) -> Result<T> {
    let mut de = serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(&mut de).map_err(|e| Error::Parse {
        source_name: source.to_owned(),
        format: "JSON",
        message: format!("at `{}`: {}", e.path(), e.inner()),
    })
}

pub(crate) fn deserialize_toml<T: serde::de::DeserializeOwned>(
    text: &str,
    source: &str,
) -> Result<T> {
    let de = toml::Deserializer::parse(text).map_err(|e| Error::Parse {
        source_name: source.to_owned(),
        format: "TOML",
        message: e.to_string(),
    })?;
    serde_path_to_error::deserialize(de).map_err(|e| Error::Parse {
        source_name: source.to_owned(),
        format: "TOML",
        message: format!("at `{}`: {}", e.path(), e.inner().message()),
    })
}

/// An angle within this of a multiple of a quarter turn is read as that multiple [rad].
///
/// Files print the quarter turn to some digits (example-robot-data's URDFs: `1.57079632679`,
/// whose cosine is 4.9e-12, not 0); the intent is the quarter turn, and an exact one makes a
/// placement a signed permutation, which the mass matrix's kernels exploit
/// (`AxisJoint::aligned_row`). The model then differs from the printed number by under 1e-9 rad.
pub(crate) const QUARTER_TURN_SNAP: f64 = 1e-9;

/// `(sin a, cos a)`, exact (0 or +-1) for an angle within [`QUARTER_TURN_SNAP`] of a multiple of
/// a quarter turn.
fn sin_cos_snapped(a: f64) -> (f64, f64) {
    let turns = a / std::f64::consts::FRAC_PI_2;
    let k = turns.round();
    if (a - k * std::f64::consts::FRAC_PI_2).abs() > QUARTER_TURN_SNAP || !k.is_finite() {
        return a.sin_cos();
    }
    match k.rem_euclid(4.0) as u8 {
        0 => (0.0, 1.0),
        1 => (1.0, 0.0),
        2 => (0.0, -1.0),
        _ => (-1.0, 0.0),
    }
}

/// `R = Rz(yaw) Ry(pitch) Rx(roll)` (URDF convention), quarter turns exact
/// ([`QUARTER_TURN_SNAP`]).
pub(crate) fn rpy(r: [f64; 3]) -> Matrix3<f64> {
    let (sr, cr) = sin_cos_snapped(r[0]);
    let (sp, cp) = sin_cos_snapped(r[1]);
    let (sy, cy) = sin_cos_snapped(r[2]);
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, cr, -sr, 0.0, sr, cr);
    let ry = Matrix3::new(cp, 0.0, sp, 0.0, 1.0, 0.0, -sp, 0.0, cp);
    let rz = Matrix3::new(cy, -sy, 0.0, sy, cy, 0.0, 0.0, 0.0, 1.0);
    rz * ry * rx
}

pub(crate) fn isometry(rotation: &Matrix3<f64>, translation: Vector3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(translation),
        UnitQuaternion::from_matrix_eps(rotation, 1e-15, 100, UnitQuaternion::identity()),
    )
}

pub(crate) fn mat3(m: [[f64; 3]; 3]) -> Matrix3<f64> {
    Matrix3::from_fn(|r, c| m[r][c])
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    /// A quarter turn printed to 11 digits is read as exact; 1.5708 (4e-6 off) is not.
    #[test]
    #[allow(clippy::approx_constant)] // the digits as example-robot-data's URDFs print them
    fn quarter_turns_are_exact() {
        let printed = [1.57079632679, -1.57079632679, 3.14159265359];
        let r = rpy(printed);
        assert!(r.iter().all(|&x| x == 0.0 || x.abs() == 1.0), "{r}");
        let [a, b, c] = printed;
        let nearly = Rotation3::from_euler_angles(a, b, c).into_inner();
        assert!((r - nearly).abs().max() < 1e-11);
        let near = rpy([1.5708, 0.0, 0.0]);
        assert_eq!(
            near,
            Rotation3::from_euler_angles(1.5708, 0.0, 0.0).into_inner()
        );
        let r = rpy([0.3, 1.57079632679, -0.2]);
        let exact = Rotation3::from_euler_angles(0.3, std::f64::consts::FRAC_PI_2, -0.2);
        assert!((r - exact.into_inner()).abs().max() < 1e-15);
    }

    /// The Panda's arm joints turn about an axis of their parent's frame, and the mass matrix's
    /// kernels see it (`AxisJoint::aligned_row`); its fingers slide at 45 degrees to joint 7's
    /// axes (the hand's yaw of -0.785398163397), so they take the general transform.
    #[test]
    fn the_panda_is_aligned() {
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/panda.urdf");
        let model = load_model(&file, Validation::default()).unwrap();
        assert_eq!(model.nv(), 9);
        let rows: Vec<_> = model.axis_chain.iter().map(|j| j.aligned_row).collect();
        let arm = [2, 1, 1, 1, 1, 1, 1].map(Some);
        assert_eq!(rows, [&arm[..], &[None, None]].concat());
    }
}
