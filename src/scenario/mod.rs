//! Ready-made load cases (the Nahum impact, the frontal blast, a user's own configuration)
//! and the writers of their results: CSV time histories, VTU series, PNG plots, a summary.

pub mod history;
pub mod plots;
pub mod series;

use std::path::{Path, PathBuf};

/// Errors of the scenarios and their result writers.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A CSV file is malformed.
    #[error("{origin}, line {line}: {reason}")]
    Csv {
        /// The file (or other source).
        origin: String,
        /// 1-based line number (0: the file as a whole).
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// A scenario option or configuration value is invalid.
    #[error("{name}: {reason}")]
    InvalidOption {
        /// The option or configuration key.
        name: String,
        /// What is wrong.
        reason: String,
    },
    /// Drawing a figure failed.
    #[error("plot {path}: {message}")]
    Plot {
        /// The PNG file.
        path: PathBuf,
        /// The drawing backend's message.
        message: String,
    },
    /// A broken internal invariant (a bug, reported instead of panicking).
    #[error("internal error: {0}")]
    Internal(String),
}

impl ScenarioError {
    /// An I/O error on `path`.
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}
