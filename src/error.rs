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

/// The most characters of a file's own text that an error message quotes
/// (a field, a header, a name): enough to recognise the place, too few to
/// read a file through its error messages. Messages of the parsers modpol
/// uses (serde_json, urdf-rs), which may quote the offending token, are cut
/// to [`PARSER_MESSAGE_CHARS`] as a whole.
pub const EXCERPT_CHARS: usize = 80;

/// The most characters of a third-party parser's message about a file.
pub const PARSER_MESSAGE_CHARS: usize = 200;

/// `text` cut to `max` characters, with `…` marking a cut.
pub fn bounded(text: &str, max: usize) -> String {
    match text.char_indices().nth(max) {
        None => text.to_string(),
        Some((i, _)) => format!("{}…", &text[..i]),
    }
}

/// Text quoted from a file in an error message, at most [`EXCERPT_CHARS`].
pub fn excerpt(text: &str) -> String {
    bounded(text, EXCERPT_CHARS)
}

/// Result with the crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

#[cfg(test)]
mod tests {
    #[test]
    fn excerpts_are_cut_at_a_character_boundary() {
        assert_eq!(super::bounded("abc", 3), "abc");
        assert_eq!(super::bounded("äöüß", 2), "äö…");
        assert_eq!(super::excerpt(&"x".repeat(500)).chars().count(), 81);
    }
}
