//! Typed I/O errors: every error names the file and the problem.

use std::fmt;
use std::path::{Path, PathBuf};

/// An error reading or writing `path`.
#[derive(Debug)]
pub struct Error {
    pub path: PathBuf,
    pub kind: ErrorKind,
}

/// What went wrong.
#[derive(Debug, thiserror::Error)]
pub enum ErrorKind {
    /// The operating system refused (missing file, permission, disk full).
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// The file ends before the data its header promises.
    #[error("truncated: {0}")]
    Truncated(String),
    /// A header field is malformed, contradictory or out of range.
    #[error("invalid header: {0}")]
    Invalid(String),
    /// A valid file using a feature brickcast does not read (names the feature).
    #[error("unsupported: {0}")]
    Unsupported(String),
    /// The voxels do not make a valid volume (dims, spacing, direction).
    #[error("{0}")]
    Volume(#[from] brickcast_core::VolumeError),
}

impl Error {
    pub fn new(path: impl AsRef<Path>, kind: ErrorKind) -> Self {
        Error {
            path: path.as_ref().to_path_buf(),
            kind,
        }
    }
    pub fn io(path: impl AsRef<Path>, e: std::io::Error) -> Self {
        Self::new(path, ErrorKind::Io(e))
    }
    pub fn invalid(path: impl AsRef<Path>, msg: impl Into<String>) -> Self {
        Self::new(path, ErrorKind::Invalid(msg.into()))
    }
    pub fn truncated(path: impl AsRef<Path>, msg: impl Into<String>) -> Self {
        Self::new(path, ErrorKind::Truncated(msg.into()))
    }
    pub fn unsupported(path: impl AsRef<Path>, msg: impl Into<String>) -> Self {
        Self::new(path, ErrorKind::Unsupported(msg.into()))
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.kind)
    }
}

impl std::error::Error for Error {
    /// None: `Display` already prints the kind and, through it, the OS error
    /// (exposing it as the source too made every error chain, e.g. anyhow's
    /// `{:#}`, print "No such file or directory (os error 2)" twice). Match on
    /// [`Error::kind`] to get at the cause.
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        None
    }
}
