//! Why an output file could not be written or read.

use std::path::{Path, PathBuf};

/// Why an output file could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// The file could not be created, written or read.
    #[error("{}: {reason}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// What went wrong, in words.
        reason: String,
    },
    /// Drawing a figure or an animation frame failed.
    #[error("{}: drawing failed: {reason}", path.display())]
    Draw {
        /// The file being drawn.
        path: PathBuf,
        /// What went wrong, in words.
        reason: String,
    },
}

impl OutputError {
    /// A file error on `path`.
    pub fn file(path: &Path, e: impl std::fmt::Display) -> Self {
        OutputError::File {
            path: path.to_path_buf(),
            reason: e.to_string(),
        }
    }

    /// The same error with its reason rewritten by `f` (which gets the old one).
    pub fn with_reason(self, f: impl FnOnce(&str) -> String) -> Self {
        match self {
            OutputError::File { path, reason } => OutputError::File {
                reason: f(&reason),
                path,
            },
            OutputError::Draw { path, reason } => OutputError::Draw {
                reason: f(&reason),
                path,
            },
        }
    }

    /// A drawing error on `path`.
    pub fn draw(path: &Path, e: impl std::fmt::Display) -> Self {
        OutputError::Draw {
            path: path.to_path_buf(),
            reason: e.to_string(),
        }
    }
}
