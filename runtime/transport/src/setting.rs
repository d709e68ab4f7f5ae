//! What every section of a set file shares: the error that names a key as the file writes it
//! (`bridge.rate_hz`) with what is wrong ([`Invalid`]), and the range check most keys need.
//!
//! Each process crate owns its section (its types, its defaults, its `validate`); the set parser
//! only adds the file's name.

/// A setting that cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{key}`: {message}")]
pub struct Invalid {
    /// The key as the set file writes it: `section.key`, `bridge.servo[1].id`.
    pub key: String,
    /// What is wrong with its value.
    pub message: String,
}

impl Invalid {
    /// `key`'s value is wrong: `message` says how.
    pub fn new(key: impl Into<String>, message: impl Into<String>) -> Invalid {
        Invalid {
            key: key.into(),
            message: message.into(),
        }
    }
}

/// `key` holds `value`, which must be finite and within `lo..=hi`.
pub fn in_range(key: &str, value: f64, lo: f64, hi: f64) -> Result<(), Invalid> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(Invalid::new(
            key,
            format!("{value} is out of range {lo}..={hi}"),
        ))
    }
}
