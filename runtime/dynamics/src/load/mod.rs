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

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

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

/// `R = Rz(yaw) Ry(pitch) Rx(roll)` (URDF convention).
pub(crate) fn rpy(r: [f64; 3]) -> Matrix3<f64> {
    Rotation3::from_euler_angles(r[0], r[1], r[2]).into_inner()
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
