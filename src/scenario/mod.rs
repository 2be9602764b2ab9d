//! Ready-made load cases (the Nahum impact, the frontal blast, a user's own configuration)
//! and the writers of their results: CSV time histories, VTU series, PNG plots, a summary.

pub mod cli;
pub mod config;
pub mod history;
pub mod plots;
pub mod report;
pub mod run;
pub mod series;

pub use config::{HeadSource, LoadSpec, ScenarioConfig};
pub use run::{run, Case, RunOptions, RunSummary};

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
    /// Reading the head image failed.
    #[error(transparent)]
    Image(#[from] crate::image::ImageError),
    /// Meshing failed.
    #[error(transparent)]
    Mesh(#[from] crate::mesh::MeshError),
    /// Building or running the solver model failed.
    #[error(transparent)]
    Solver(#[from] crate::solver::SolverError),
    /// A load could not be set up.
    #[error(transparent)]
    Load(#[from] crate::solver::loads::LoadError),
    /// An injury metric, sensor or threshold is invalid.
    #[error(transparent)]
    Injury(#[from] crate::injury::InjuryError),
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
