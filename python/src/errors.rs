//! Rust errors → Python exceptions. Bad values are `ValueError`, bad types
//! `TypeError`, the operating system's refusals `OSError` subclasses; the
//! message is the core's, which names the field and the accepted range.

use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyPermissionError, PyValueError};
use pyo3::PyErr;

pub fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A load error: missing files and permissions as their `OSError`s, bad or
/// unsupported contents as `ValueError`.
pub fn io_error(e: brickcast_io::Error) -> PyErr {
    let msg = e.to_string();
    match &e.kind {
        brickcast_io::ErrorKind::Io(io) => match io.kind() {
            std::io::ErrorKind::NotFound => PyFileNotFoundError::new_err(msg),
            std::io::ErrorKind::PermissionDenied => PyPermissionError::new_err(msg),
            _ => PyOSError::new_err(msg),
        },
        _ => PyValueError::new_err(msg),
    }
}
