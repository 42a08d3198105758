//! Typed I/O errors: every error names the file and the problem.
//!
//! The kinds a caller can act on without reading the message are variants
//! of their own, with the facts as fields: [`ErrorKind::NeedsRawOptions`]
//! (ask for dims and type), [`ErrorKind::UnknownFormat`],
//! [`ErrorKind::NoSuchSeries`] and [`ErrorKind::AmbiguousSeries`] (offer
//! the folder's series). The others carry a message for people.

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
    /// A file given as labels (`--labels`) whose voxels are not labels.
    #[error("not a label map: {0}")]
    NotLabels(String),
    /// A label table file (`--label-colors`) whose edits do not apply.
    #[error("{0}")]
    Labels(Box<brickcast_core::labels::LabelError>),
    /// A valid file using a feature brickcast does not read (names the feature).
    #[error("unsupported: {0}")]
    Unsupported(String),
    /// The voxels do not make a valid volume (dims, spacing, direction).
    #[error("{0}")]
    Volume(#[from] brickcast_core::VolumeError),
    /// A headerless file was given without [`RawOptions`](crate::RawOptions).
    #[error("a raw file needs --raw-dims and --raw-type (it has no header)")]
    NeedsRawOptions,
    /// Neither the file's name nor its first bytes name a format brickcast reads.
    #[error("unsupported: unknown file type '{name}'")]
    UnknownFormat { name: String },
    /// DICOM: no series of the folder has the UID (or UID prefix) asked for.
    #[error("no series {wanted} here; the folder holds: {}", join(available, "; "))]
    NoSuchSeries { wanted: String, available: Vec<SeriesChoice> },
    /// DICOM: the UID prefix asked for starts several series' UIDs.
    #[error("series prefix {prefix} matches {} series: {}", matches.len(), join_uids(matches))]
    AmbiguousSeries { prefix: String, matches: Vec<SeriesChoice> },
}

/// A series a DICOM folder holds, as an error offers it.
#[derive(Clone, Debug, PartialEq)]
pub struct SeriesChoice {
    /// SeriesInstanceUID (what `--series` takes).
    pub uid: String,
    /// The UID with slice count, modality and description, for people.
    pub summary: String,
}

fn join(series: &[SeriesChoice], sep: &str) -> String {
    series.iter().map(|s| s.summary.as_str()).collect::<Vec<_>>().join(sep)
}

fn join_uids(series: &[SeriesChoice]) -> String {
    series.iter().map(|s| s.uid.as_str()).collect::<Vec<_>>().join(", ")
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
