//! The pattern library's error type.

/// Why a pattern could not be built.
///
/// `field` is the dotted path of the offending parameter inside the pattern node
/// (`radius`, `parts[1].text`), empty when the problem is the node as a whole; the show crate
/// prefixes it with the node's own place in the file to point at a line and column.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}{message}", if field.is_empty() { String::new() } else { format!("`{field}`: ") })]
pub struct PatternError {
    /// Dotted path of the parameter at fault, relative to the pattern node.
    pub field: String,
    /// What is wrong, in words.
    pub message: String,
}

impl PatternError {
    /// An error about parameter `field`.
    pub fn param(field: impl Into<String>, message: impl Into<String>) -> Self {
        PatternError {
            field: field.into(),
            message: message.into(),
        }
    }

    /// An error about the node as a whole.
    pub fn node(message: impl Into<String>) -> Self {
        Self::param("", message)
    }

    /// The same error seen from a parent node: `prefix` is put before the field path.
    pub fn within(mut self, prefix: &str) -> Self {
        self.field = if self.field.is_empty() {
            prefix.to_string()
        } else if self.field.starts_with('[') {
            format!("{prefix}{}", self.field)
        } else {
            format!("{prefix}.{}", self.field)
        };
        self
    }
}

/// Checks that `value` is finite, strictly positive and at most
/// [`MAX_COORDINATE_M`](aeroswarm_types::limits::MAX_COORDINATE_M) (every positive parameter is
/// a size, a spacing or a count of turns: none needs more).
pub(crate) fn positive(field: &str, value: f64) -> Result<f64, PatternError> {
    use aeroswarm_types::limits::MAX_COORDINATE_M;
    if !value.is_finite() {
        return Err(PatternError::param(
            field,
            format!("must be a finite number, got {value}"),
        ));
    }
    if value <= 0.0 {
        return Err(PatternError::param(
            field,
            format!("must be greater than zero, got {value}"),
        ));
    }
    if value > MAX_COORDINATE_M {
        return Err(PatternError::param(
            field,
            format!(
                "must be at most {MAX_COORDINATE_M} (the size limit, MAX_COORDINATE_M), got {value}"
            ),
        ));
    }
    Ok(value)
}

/// Checks that `value` is finite and within ±[`MAX_COORDINATE_M`](aeroswarm_types::limits::MAX_COORDINATE_M).
pub(crate) fn finite(field: &str, value: f64) -> Result<f64, PatternError> {
    use aeroswarm_types::limits::MAX_COORDINATE_M;
    if !value.is_finite() {
        Err(PatternError::param(
            field,
            format!("must be a finite number, got {value}"),
        ))
    } else if value.abs() > MAX_COORDINATE_M {
        Err(PatternError::param(
            field,
            format!("must be within ±{MAX_COORDINATE_M} (MAX_COORDINATE_M), got {value}"),
        ))
    } else {
        Ok(value)
    }
}
