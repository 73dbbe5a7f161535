//! The error type shared by camcal's crates.

use std::fmt;

/// What kind of problem an [`Error`] reports.
///
/// The kind tells a caller what to do: fix the input
/// ([`ErrorKind::InvalidInput`]), collect better data
/// ([`ErrorKind::Degenerate`]), or loosen a setting
/// ([`ErrorKind::NotConverged`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum ErrorKind {
    /// An argument is malformed: wrong length or shape, NaN or infinite
    /// values, a non-positive size, an unknown name.
    InvalidInput,
    /// The input is well formed but does not determine the answer: too few
    /// views or points, collinear points, boards that are all parallel.
    Degenerate,
    /// An iterative method did not reach its tolerance.
    NotConverged,
}

/// An error with a [`kind`](Error::kind) and a message that names the
/// argument at fault and says what to do about it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Error {
    kind: ErrorKind,
    message: String,
}

impl Error {
    /// Creates an error of the given kind.
    pub fn new(kind: ErrorKind, message: impl Into<String>) -> Error {
        Error { kind, message: message.into() }
    }

    /// An [`ErrorKind::InvalidInput`] error.
    pub fn invalid(message: impl Into<String>) -> Error {
        Error::new(ErrorKind::InvalidInput, message)
    }

    /// An [`ErrorKind::Degenerate`] error.
    pub fn degenerate(message: impl Into<String>) -> Error {
        Error::new(ErrorKind::Degenerate, message)
    }

    /// The kind of this error.
    pub fn kind(&self) -> ErrorKind {
        self.kind
    }

    /// The message, without the kind.
    pub fn message(&self) -> &str {
        &self.message
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Error {}

/// A `Result` whose error is camcal's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// Checks that every value is finite, naming `what` in the error.
pub fn check_finite(values: &[f64], what: &str) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(Error::invalid(format!(
            "{what} contains a non-finite value ({}) at flat index {i}; remove NaN and infinite values",
            values[i]
        ))),
    }
}
