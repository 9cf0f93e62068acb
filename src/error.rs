//! Errors and the exit codes they map to (docs/model.md section 6):
//! 0 success, 1 a difference or a failed check, 2 bad input.

use std::fmt;

/// Everything that can stop a command.
#[derive(Debug)]
pub enum Error {
    /// Bad input: a scene key, a file or a value. The message names it and says what is allowed.
    Input(String),
    /// A difference or a failed check (replay mismatch, diff, unstable run).
    Check(String),
    /// An I/O failure while writing results.
    Io(String),
}

impl Error {
    pub fn input(msg: impl Into<String>) -> Self {
        Error::Input(msg.into())
    }
    pub fn check(msg: impl Into<String>) -> Self {
        Error::Check(msg.into())
    }
    /// Wraps an I/O error with the path it concerns.
    pub fn io(path: &std::path::Path, e: std::io::Error) -> Self {
        Error::Io(format!("{}: {e}", path.display()))
    }
    /// The message without its kind's prefix ("bad input: ..."), for an error quoted inside
    /// another one's message.
    pub fn message(&self) -> &str {
        match self {
            Error::Input(m) | Error::Check(m) | Error::Io(m) => m,
        }
    }
    /// Process exit code for this error.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Input(_) => 2,
            Error::Check(_) => 1,
            Error::Io(_) => 2,
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Input(m) => write!(f, "bad input: {m}"),
            Error::Check(m) => write!(f, "check failed: {m}"),
            Error::Io(m) => write!(f, "i/o error: {m}"),
        }
    }
}

impl std::error::Error for Error {}

pub type Result<T> = std::result::Result<T, Error>;
