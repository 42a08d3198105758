//! Rust errors → Python exceptions. Bad values are `ValueError`, bad types
//! `TypeError`, the operating system's refusals `OSError` subclasses; the
//! message is the core's, which names the field and the accepted range.

use brickcast_core::{RenderError, RendererError};
use pyo3::exceptions::{PyFileNotFoundError, PyMemoryError, PyOSError, PyPermissionError, PyValueError};
use pyo3::PyErr;

pub fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A frame that could not be rendered: `MemoryError` when a buffer could
/// not be allocated (the message names it and its size), else `ValueError`.
pub fn render_error(e: RenderError) -> PyErr {
    match e {
        RenderError::OutOfMemory(m) => PyMemoryError::new_err(m.to_string()),
        e => value_error(e),
    }
}

/// A renderer that could not be built: `MemoryError` for the bricks, else
/// `ValueError`.
pub fn renderer_error(e: RendererError) -> PyErr {
    match e {
        RendererError::OutOfMemory(m) => PyMemoryError::new_err(m.to_string()),
        e => value_error(e),
    }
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

/// A label frame that could not be rendered: `MemoryError` for the image,
/// else `ValueError`.
pub fn label_error(e: brickcast_core::labels::LabelError) -> PyErr {
    match e {
        brickcast_core::labels::LabelError::Render(r) => render_error(r),
        e => value_error(e),
    }
}
