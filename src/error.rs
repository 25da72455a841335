//! The crate-wide error type. Every layer below `script/` reports failures with
//! [`Error`]; the script layer turns it into a Rhai error that carries the
//! script position, so a message here should be one sentence that says what was
//! expected and what was found.

/// What went wrong, in words a script author can act on.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Bad input: a wrong dimension, an out-of-range option, an empty data set.
    #[error("{0}")]
    Invalid(String),
    /// A numerical failure: a matrix that is not positive definite, a non-finite value.
    #[error("{0}")]
    Numerical(String),
    /// A file that could not be parsed, with the place inside it.
    #[error("{file}:{line}: {msg}")]
    Parse {
        /// The file's path as given.
        file: String,
        /// The 1-based line (0 when the problem is the whole file).
        line: usize,
        /// What was expected there.
        msg: String,
    },
    /// A file that could not be read or written.
    #[error("{path}: {msg}")]
    Io {
        /// The file's path as given.
        path: String,
        /// The operating system's explanation.
        msg: String,
    },
}

impl Error {
    /// Shorthand for [`Error::Invalid`].
    pub fn invalid(msg: impl Into<String>) -> Self {
        Error::Invalid(msg.into())
    }
    /// Shorthand for [`Error::Numerical`].
    pub fn numerical(msg: impl Into<String>) -> Self {
        Error::Numerical(msg.into())
    }
    /// An I/O failure on `path`.
    pub fn io(path: impl AsRef<std::path::Path>, err: impl std::fmt::Display) -> Self {
        Error::Io {
            path: path.as_ref().display().to_string(),
            msg: err.to_string(),
        }
    }
}

/// Result with the crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
