//! The crate's error type: a kind a caller can match on, plus a message a
//! user can act on.

use std::fmt;

/// What went wrong, coarsely.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum ErrorKind {
    /// An argument is out of its documented domain: a zero image size, a
    /// zero supersampling factor, a negative or non-finite sigma, a board
    /// with no corners, an empty distance range, ...
    InvalidInput,
    /// A pose sampler could not find a pose that keeps the board in view
    /// within its bounded number of attempts.
    NotInView,
}

/// An error of this crate: a [`ErrorKind`] and a human-readable message.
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

    pub(crate) fn invalid(message: impl Into<String>) -> Error {
        Error::new(ErrorKind::InvalidInput, message)
    }

    /// The kind of this error.
    pub fn kind(&self) -> ErrorKind {
        self.kind
    }

    /// The message of this error (no trailing period).
    pub fn message(&self) -> &str {
        &self.message
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let kind = match self.kind {
            ErrorKind::InvalidInput => "invalid input",
            ErrorKind::NotInView => "board not in view",
        };
        write!(f, "{}: {}", kind, self.message)
    }
}

impl std::error::Error for Error {}

/// Checks that `x` is finite and `>= 0`, naming it in the error.
pub(crate) fn check_nonneg(name: &str, x: f64) -> Result<(), Error> {
    if !x.is_finite() || x < 0.0 {
        return Err(Error::invalid(format!("{} must be finite and >= 0, got {}", name, x)));
    }
    Ok(())
}
