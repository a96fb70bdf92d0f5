//! The error type of `corridor-pipeline`: every variant names the file, column or record.

use std::path::PathBuf;

/// Errors of `corridor-pipeline`.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// I/O on a named path.
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, #[source] source: std::io::Error },
    /// Polars failed on a named file.
    #[error("{}: {source}", path.display())]
    Polars { path: PathBuf, #[source] source: polars::error::PolarsError },
    /// An input file is unusable for a stated reason (lands in the manifest as `rejected`).
    #[error("{}: {reason}", path.display())]
    Rejected { path: PathBuf, reason: String },
    /// Bad settings or arguments.
    #[error("{0}")]
    Usage(String),
    /// Errors from the numerics crate.
    #[error(transparent)]
    Optimizer(#[from] corridor_optimizer::Error),
    /// Anything else, with context.
    #[error("{0}")]
    Other(String),
}

/// Result alias of this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io { path: path.into(), source }
    }
    /// Polars error on `path`.
    pub fn polars(path: impl Into<PathBuf>, source: polars::error::PolarsError) -> Self {
        Error::Polars { path: path.into(), source }
    }
}
