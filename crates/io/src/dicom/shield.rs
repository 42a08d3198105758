//! The fence around the third-party DICOM parsers and codecs: a panic
//! inside them becomes an error for the file, so one bad slice cannot take
//! a viewer down.

use std::path::Path;

use crate::error::Error;

/// Runs `f`, turning a panic inside dicom-rs or one of its codecs into an
/// error for `path`. Found by the mutation test: the RLE decoder indexes past
/// its buffer on corrupt segments. Our own code does not panic on input; this
/// is the fence around the third-party parsers (the default panic hook still
/// prints the panic message to stderr).
pub(crate) fn shielded<T>(path: &Path, what: &str, f: impl FnOnce() -> Result<T, Error>) -> Result<T, Error> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).unwrap_or_else(|panic| {
        let msg = panic
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| panic.downcast_ref::<String>().cloned())
            .unwrap_or_default();
        Err(Error::invalid(
            path,
            format!("{what} failed on this file (corrupt data; the parser panicked: {msg})"),
        ))
    })
}
