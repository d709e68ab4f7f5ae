//! The one error type of the dynamics crate.
//!
//! Every error coming from a model file names the file (`source`), the field (a path such as
//! `joints[2].body.mass` or `links[1].inertia`) and the offending value, so that a user can fix the
//! file without reading code.

use std::path::PathBuf;

/// Errors of model loading, validation and of the algorithms' argument checks.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The model file could not be read.
    #[error("{path}: cannot read model file: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The file is not valid TOML / JSON / URDF, or a field has the wrong type or is missing.
    #[error("{source_name}: {format} parse error: {message}")]
    Parse {
        source_name: String,
        format: &'static str,
        message: String,
    },
    /// A field parsed but its value is not acceptable.
    #[error("{source_name}: field `{field}` = {value}: {reason}")]
    Invalid {
        source_name: String,
        field: String,
        value: String,
        reason: String,
    },
    /// `builtin:NAME` names no model built in.
    #[error("unknown built-in model `{name}` (built in: {known})")]
    UnknownBuiltin { name: String, known: String },
    /// The file extension does not name a supported format.
    #[error("{path}: unknown model format (expected .toml, .urdf or .json)")]
    UnknownFormat { path: PathBuf },
    /// A vector passed to an algorithm has the wrong length.
    #[error("argument `{argument}` has length {got}, the model has {expected} degrees of freedom")]
    Dimension {
        argument: &'static str,
        expected: usize,
        got: usize,
    },
    /// A state or torque contains NaN or infinity.
    #[error("argument `{argument}`[{index}] = {value} is not finite")]
    NonFinite {
        argument: &'static str,
        index: usize,
        value: f64,
    },
    /// Mimic joints asked to be coupled where the file's `<mimic>` cannot be.
    #[error("model `{model}`: its mimic joints cannot be coupled: {reason}")]
    Uncoupled { model: String, reason: String },
    /// A frame index past the model's frames.
    #[error("frame {index} does not exist (the model has {count} frames)")]
    UnknownFrame { index: usize, count: usize },
    /// The centre of mass of a model whose moving bodies have no mass.
    #[error("the moving bodies have no mass: the centre of mass is undefined")]
    Massless,
    /// Forward dynamics met a joint whose articulated inertia about its axis is not positive
    /// (a massless tip, or a body whose inertia is only semi-definite).
    #[error(
        "joint {joint} (`{name}`): articulated inertia about the axis is {value:e}, not positive; the mass matrix is singular"
    )]
    Singular {
        joint: usize,
        name: String,
        value: f64,
    },
}

/// Result alias of the crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    pub(crate) fn invalid(
        source_name: &str,
        field: impl Into<String>,
        value: impl std::fmt::Display,
        reason: impl Into<String>,
    ) -> Self {
        Error::Invalid {
            source_name: source_name.to_owned(),
            field: field.into(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}
