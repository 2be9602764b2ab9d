//! Errors of the material library.

use std::path::PathBuf;
use thiserror::Error;

/// Everything that can go wrong building, loading or evaluating a material.
#[derive(Debug, Error)]
pub enum MaterialError {
    /// A parameter is outside its admissible range.
    #[error("material `{material}`: parameter `{parameter}` = {value}: {reason}")]
    InvalidParameter {
        /// Material key (e.g. `brain_grey`).
        material: String,
        /// Parameter name as in the JSON (e.g. `prony.g`).
        parameter: String,
        /// The offending value.
        value: f64,
        /// What is wrong and what is expected.
        reason: String,
    },
    /// A local material axis that cannot be normalised.
    #[error("material axis {axis:?} is zero or not finite")]
    InvalidAxis {
        /// The vector given.
        axis: [f64; 3],
    },
    /// A material key that is not in the library.
    #[error("unknown material `{name}` (known: {known})")]
    UnknownMaterial {
        /// The key asked for.
        name: String,
        /// Comma-separated list of known keys.
        known: String,
    },
    /// A structure mapped to a material key that does not exist.
    #[error("structure `{structure}` maps to unknown material `{material}`")]
    UnmappedStructure {
        /// Structure key.
        structure: String,
        /// Material key it names.
        material: String,
    },
    /// A JSON document or one of its entries could not be read.
    #[error("{file}: entry `{entry}`: {message}")]
    Json {
        /// File name (or `<embedded>` for the built-in library).
        file: String,
        /// JSON entry (e.g. `materials.brain_grey`), or `<document>`.
        entry: String,
        /// The parser's message.
        message: String,
    },
    /// An I/O failure on a named file.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// An iterative solve (membrane thickness, lateral stretch) did not converge.
    #[error("{what}: no convergence after {iterations} iterations (residual {residual:e})")]
    NoConvergence {
        /// What was being solved.
        what: String,
        /// Iterations done.
        iterations: usize,
        /// Final residual.
        residual: f64,
    },
    /// A bad argument of the evaluation tool.
    #[error("evaluate: {0}")]
    Evaluate(String),
    /// The PNG plot could not be drawn or written.
    #[error("plot {path}: {message}")]
    Plot {
        /// Output file.
        path: PathBuf,
        /// What failed.
        message: String,
    },
}

/// Checks `value` is finite and strictly positive, else an [`MaterialError::InvalidParameter`].
pub(crate) fn positive(material: &str, parameter: &str, value: f64) -> Result<(), MaterialError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(invalid(
            material,
            parameter,
            value,
            "must be finite and > 0",
        ))
    }
}

/// Builds an [`MaterialError::InvalidParameter`].
pub(crate) fn invalid(material: &str, parameter: &str, value: f64, reason: &str) -> MaterialError {
    MaterialError::InvalidParameter {
        material: material.to_string(),
        parameter: parameter.to_string(),
        value,
        reason: reason.to_string(),
    }
}
