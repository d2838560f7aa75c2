//! Error type of the whole crate: every failure names the file (where there is one) and the problem.

use std::fmt;
use std::path::{Path, PathBuf};

/// What went wrong, and where.
#[derive(Debug)]
pub enum Error {
    /// Reading or writing a file failed.
    Io { path: PathBuf, source: std::io::Error },
    /// A file could be read but its content is malformed.
    Parse { path: PathBuf, message: String },
    /// A value is out of range or inconsistent (NaN vertex, zero-sized image, ...).
    /// `path` names the scene or model file the value came from, when known.
    Invalid { path: Option<PathBuf>, message: String },
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    pub fn io(path: impl AsRef<Path>, source: std::io::Error) -> Self {
        Error::Io { path: path.as_ref().to_path_buf(), source }
    }
    pub fn parse(path: impl AsRef<Path>, message: impl Into<String>) -> Self {
        Error::Parse { path: path.as_ref().to_path_buf(), message: message.into() }
    }
    pub fn invalid(message: impl Into<String>) -> Self {
        Error::Invalid { path: None, message: message.into() }
    }
    pub fn invalid_in(path: impl AsRef<Path>, message: impl Into<String>) -> Self {
        Error::Invalid { path: Some(path.as_ref().to_path_buf()), message: message.into() }
    }
    /// Attach a file name to an error that has none yet.
    pub fn in_file(self, path: impl AsRef<Path>) -> Self {
        match self {
            Error::Invalid { path: None, message } => Error::invalid_in(path, message),
            other => other,
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Io { path, source } => write!(f, "{}: {}", path.display(), source),
            Error::Parse { path, message } => write!(f, "{}: {}", path.display(), message),
            Error::Invalid { path: Some(path), message } => write!(f, "{}: {}", path.display(), message),
            Error::Invalid { path: None, message } => write!(f, "{}", message),
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Error::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}
