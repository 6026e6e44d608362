//! Configuration errors and the checks shared by every parameter struct.

/// A bad parameter or input file. The message names the field, so a CLI can print it as is.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ConfigError {
    /// A field holds a value outside its domain.
    #[error("{field}: {problem}")]
    Invalid {
        /// dotted path of the field, e.g. `guidance.l_min_m`
        field: String,
        /// what is wrong with it
        problem: String,
    },
    /// A file or document could not be parsed.
    #[error("{what}: {message}")]
    Parse {
        /// which document
        what: String,
        /// the parser's message
        message: String,
    },
}

impl ConfigError {
    /// An `Invalid` error for `prefix.field`.
    pub fn invalid(prefix: &str, field: &str, problem: impl Into<String>) -> Self {
        let field = if prefix.is_empty() {
            field.to_string()
        } else {
            format!("{prefix}.{field}")
        };
        Self::Invalid {
            field,
            problem: problem.into(),
        }
    }
}

pub(crate) fn finite(prefix: &str, field: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            prefix,
            field,
            format!("must be a finite number, got {v}"),
        ))
    }
}

pub(crate) fn finite_positive(prefix: &str, field: &str, v: f64) -> Result<(), ConfigError> {
    finite(prefix, field, v)?;
    if v > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            prefix,
            field,
            format!("must be positive, got {v}"),
        ))
    }
}

pub(crate) fn finite_positive_or_zero(
    prefix: &str,
    field: &str,
    v: f64,
) -> Result<(), ConfigError> {
    finite(prefix, field, v)?;
    if v >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            prefix,
            field,
            format!("must not be negative, got {v}"),
        ))
    }
}

impl From<skimmer_proto::sea::SeaError> for ConfigError {
    fn from(e: skimmer_proto::sea::SeaError) -> Self {
        Self::Invalid {
            field: e.field,
            problem: e.problem,
        }
    }
}
