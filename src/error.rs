//! Input errors: what is wrong with a scenario, URDF or command-line input.
//!
//! A [`FieldError`] names the offending field by its dotted path inside its
//! section (e.g. `lambda`); the scenario loader prefixes the section and turns
//! it into a file:line:column message (exit status 2).

use std::fmt;

/// One invalid field of a configuration section.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldError {
    /// Dotted path of the field relative to its section (e.g. `t0` or `floor.texture_scale`).
    pub field: String,
    /// What is wrong with it.
    pub message: String,
}

impl FieldError {
    /// Creates an error for `field`.
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            message: message.into(),
        }
    }

    /// Prefixes the field path with a section name (`section.field`).
    pub fn in_section(mut self, section: &str) -> Self {
        self.field = if self.field.is_empty() {
            section.to_string()
        } else {
            format!("{section}.{}", self.field)
        };
        self
    }
}

impl fmt::Display for FieldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "field `{}`: {}", self.field, self.message)
    }
}

impl std::error::Error for FieldError {}

/// Checks that a number is finite, naming the field otherwise.
pub fn finite(field: &str, v: f64) -> Result<f64, FieldError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(FieldError::new(
            field,
            format!("must be a finite number (got {v})"),
        ))
    }
}

/// Checks that a number is finite and strictly positive.
pub fn positive(field: &str, v: f64) -> Result<f64, FieldError> {
    finite(field, v)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(FieldError::new(field, format!("must be > 0 (got {v})")))
    }
}
