#![doc = include_str!("../README.md")]
// a `pub` item is part of the crate's API, reachable from its root
#![warn(unreachable_pub, missing_docs)]

pub mod codegen;
pub mod derive;
/// The closed form's errors.
pub mod error;
pub mod expr;
pub mod poly;
pub mod print;
pub mod symbols;

pub use derive::{ClosedForm, MAX_DOF, Options, derive};
pub use error::{Error, Result};
pub use symbols::{ParamClass, Symbol, Symbols};
