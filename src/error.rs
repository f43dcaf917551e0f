//! Errors of the library and the command, typed so that the command can map
//! bad input to exit code 2 and failures at run time to exit code 1.

use std::path::PathBuf;

/// Every error failmode reports.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Bad input: an unknown name, a bad value, a malformed file. Exit code 2.
    #[error("{0}")]
    Input(String),
    /// A file that could not be read or written. Exit code 2 (the user's path).
    #[error("{path}: {source}")]
    Io {
        /// The file at fault.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// A failure while computing. Exit code 1.
    #[error("{0}")]
    Runtime(String),
}

impl Error {
    /// Shorthand for [`Error::Input`].
    pub fn input(msg: impl Into<String>) -> Error {
        Error::Input(msg.into())
    }
    /// Shorthand for [`Error::Runtime`].
    pub fn runtime(msg: impl Into<String>) -> Error {
        Error::Runtime(msg.into())
    }
    /// Wraps an I/O error with the path it concerns.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Error {
        Error::Io {
            path: path.into(),
            source,
        }
    }
    /// The process exit code for this error: 2 for bad input, 1 otherwise.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Input(_) | Error::Io { .. } => 2,
            Error::Runtime(_) => 1,
        }
    }
}

/// Result with failmode's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
