//! The one error type of `corridor-optimizer`: bad input and bugs only. A solver that runs but
//! cannot satisfy its constraints reports that in its solution's status, not as an `Err`.

/// Errors of `corridor-optimizer`.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A setting or input value is out of its domain (names the field and the value).
    #[error("invalid {what}: {why}")]
    Invalid { what: String, why: String },
    /// A text input (VECTO file, TOML preset, ...) could not be parsed.
    #[error("{source_name}: line {line}: {why}")]
    Parse { source_name: String, line: usize, why: String },
    /// A named preset does not exist.
    #[error("unknown vehicle preset `{name}`; known presets: {known}")]
    UnknownPreset { name: String, known: String },
    /// I/O while reading an input file.
    #[error("{path}: {source}")]
    Io { path: String, #[source] source: std::io::Error },
}

/// Result alias of this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// Shorthand for [`Error::Invalid`].
    pub fn invalid(what: impl Into<String>, why: impl Into<String>) -> Self {
        Error::Invalid { what: what.into(), why: why.into() }
    }
}
