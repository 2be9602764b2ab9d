//! Errors of the image toolkit.

use std::path::PathBuf;

/// Everything that can go wrong in the image toolkit, with the data a user needs to fix it.
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    /// The file could not be opened, read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating-system error.
        source: std::io::Error,
    },
    /// A NIfTI file is corrupt, truncated, not 3-D or of an unsupported datatype.
    #[error("{path}: not a usable NIfTI-1 volume: {reason}")]
    Nifti {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// An STL file is empty, malformed, non-finite or not closed.
    #[error("{path}: not a usable STL surface: {reason}")]
    Stl {
        /// The file (or a description of the in-memory mesh).
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// Two volumes that must share a grid do not.
    #[error("{operation}: volumes are on different grids (dims {left:?} vs {right:?}, or different affines)")]
    GridMismatch {
        /// The operation that needed one grid.
        operation: String,
        /// Dims of the first volume.
        left: [usize; 3],
        /// Dims of the second volume.
        right: [usize; 3],
    },
    /// An argument is out of its valid range.
    #[error("invalid {name}: {reason}")]
    InvalidArgument {
        /// The argument.
        name: String,
        /// Why it is invalid.
        reason: String,
    },
}
