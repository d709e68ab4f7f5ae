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
        /// The file.
        path: PathBuf,
        /// Why it cannot be read.
        #[source]
        source: std::io::Error,
    },
    /// The file is not valid TOML / JSON / URDF, or a field has the wrong type or is missing.
    #[error("{source_name}: {format} parse error: {message}")]
    Parse {
        /// The file (or `builtin:NAME`).
        source_name: String,
        /// `TOML`, `JSON` or `URDF`.
        format: &'static str,
        /// The parser's message (the field, the line).
        message: String,
    },
    /// A field parsed but its value is not acceptable.
    #[error("{source_name}: field `{field}` = {value}: {reason}")]
    Invalid {
        /// The file (or `builtin:NAME`).
        source_name: String,
        /// The field's path (`joints[2].body.mass`).
        field: String,
        /// Its value, as read.
        value: String,
        /// Why it is not acceptable.
        reason: String,
    },
    /// `builtin:NAME` names no model built in.
    #[error("unknown built-in model `{name}` (built in: {known})")]
    UnknownBuiltin {
        /// The name asked for.
        name: String,
        /// The names built in.
        known: String,
    },
    /// The file extension does not name a supported format.
    #[error("{path}: unknown model format (expected .toml, .urdf or .json)")]
    UnknownFormat {
        /// The file.
        path: PathBuf,
    },
    /// A vector passed to an algorithm has the wrong length.
    #[error("argument `{argument}` has length {got}, the model has {expected} degrees of freedom")]
    Dimension {
        /// The argument (`q`, `qd`, `tau`, ...).
        argument: &'static str,
        /// The model's degrees of freedom.
        expected: usize,
        /// The argument's length.
        got: usize,
    },
    /// An array of a batch does not hold one row of `nv` values per state of `q`.
    #[error(
        "argument `{argument}` has length {got}: {states} states of a model with {nv} degrees of \
         freedom take {} values",
        states * nv
    )]
    BatchDimension {
        /// The argument (`qd`, `qdd`, `tau`, ...).
        argument: &'static str,
        /// The states `q` holds (its length over `nv`).
        states: usize,
        /// The model's degrees of freedom.
        nv: usize,
        /// The argument's length.
        got: usize,
    },
    /// A state or torque contains NaN or infinity.
    #[error("argument `{argument}`[{index}] = {value} is not finite")]
    NonFinite {
        /// The argument.
        argument: &'static str,
        /// The entry.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// Mimic joints asked to be coupled where the file's `<mimic>` cannot be.
    #[error("model `{model}`: its mimic joints cannot be coupled: {reason}")]
    Uncoupled {
        /// The model's name.
        model: String,
        /// Why its mimic joints cannot be coupled.
        reason: String,
    },
    /// A frame index past the model's frames.
    #[error("frame {index} does not exist (the model has {count} frames)")]
    UnknownFrame {
        /// The index asked for.
        index: usize,
        /// The model's frames.
        count: usize,
    },
    /// The centre of mass of a model whose moving bodies have no mass.
    #[error("the moving bodies have no mass: the centre of mass is undefined")]
    Massless,
    /// Forward dynamics met a joint whose articulated inertia about its axis is not positive
    /// (a massless tip, or a body whose inertia is only semi-definite).
    #[error(
        "joint {joint} (`{name}`): articulated inertia about the axis is {value:e}, not positive; the mass matrix is singular"
    )]
    Singular {
        /// The joint (0-based).
        joint: usize,
        /// Its name.
        name: String,
        /// The articulated inertia about its axis.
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
