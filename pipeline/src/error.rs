//! The error type of `corridor-pipeline`: every variant names the file, column or record.

use std::path::PathBuf;

/// Errors of `corridor-pipeline`.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// I/O on a named path. The message already carries the cause, so it is not also exposed
    /// as `source()` (an error chain would print it twice).
    #[error("{}: {cause}", path.display())]
    Io { path: PathBuf, cause: std::io::Error },
    /// Polars failed on a named file (cause in the message, not in `source()`, as for `Io`).
    #[error("{}: {cause}", path.display())]
    Polars { path: PathBuf, cause: polars::error::PolarsError },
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
        Error::Io { path: path.into(), cause: source }
    }
    /// Polars error on `path`.
    pub fn polars(path: impl Into<PathBuf>, source: polars::error::PolarsError) -> Self {
        Error::Polars { path: path.into(), cause: source }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cause is printed once in an error chain (`{:#}` of anyhow, as the CLI prints it).
    #[test]
    fn io_cause_is_printed_once() {
        let e = Error::io("/x/cycle.vdri", std::io::Error::new(std::io::ErrorKind::NotFound, "No such file"));
        let chain = format!("{:#}", anyhow::Error::new(e).context("reading cycle /x/cycle.vdri"));
        assert_eq!(chain.matches("No such file").count(), 1, "{chain}");
        assert!(chain.contains("/x/cycle.vdri: No such file"), "{chain}");
    }
}
