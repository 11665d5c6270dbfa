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

/// Checks that `value` is finite and strictly positive.
pub(crate) fn positive(field: &str, value: f64) -> Result<f64, PatternError> {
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
    Ok(value)
}

/// Checks that `value` is finite.
pub(crate) fn finite(field: &str, value: f64) -> Result<f64, PatternError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(PatternError::param(
            field,
            format!("must be a finite number, got {value}"),
        ))
    }
}
