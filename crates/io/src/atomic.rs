//! Atomic file writes: write a temporary file beside the target, flush and
//! fsync it, then rename it over the target.
//!
//! Invariant: a reader of `path` sees either the old file or the complete new
//! one, never a prefix. On any failure (including a panic inside the writer
//! closure) the temporary file is removed and `path` is left untouched.

use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::error::Error;

/// Writes `path` atomically: `f` fills a buffered writer on a temporary file
/// in the same directory (`temp_path_for`), which is then flushed,
/// fsynced and renamed over `path`.
///
/// Errors name `path` (not the temporary name). The temporary file never
/// outlives a failed call.
pub fn write_atomic(path: &Path, f: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>) -> Result<(), Error> {
    let mut tmp = TempFile {
        path: temp_path_for(path),
        renamed: false,
    };
    let result = (|| {
        let file = OpenOptions::new().write(true).create(true).truncate(true).open(&tmp.path)?;
        let mut w = BufWriter::with_capacity(1 << 20, file);
        f(&mut w)?;
        w.flush()?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        drop(file);
        fs::rename(&tmp.path, path)
    })();
    match result {
        Ok(()) => {
            // The rename consumed the temporary name: nothing left to clean up.
            tmp.renamed = true;
            sync_parent_dir(path);
            Ok(())
        }
        // `tmp` is dropped here, which removes the temporary file.
        Err(e) => Err(Error::io(path, e)),
    }
}

/// Removes the temporary file when dropped (error or panic paths).
struct TempFile {
    path: PathBuf,
    renamed: bool,
}

impl Drop for TempFile {
    fn drop(&mut self) {
        if !self.renamed {
            let _ = fs::remove_file(&self.path);
        }
    }
}

/// Makes the rename itself durable where the platform allows it. Best effort:
/// the new file is already complete and in place, so a failure here is not
/// reported.
fn sync_parent_dir(path: &Path) {
    #[cfg(unix)]
    {
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        if let Ok(d) = File::open(dir) {
            let _ = d.sync_all();
        }
    }
    #[cfg(not(unix))]
    let _ = path;
}

/// A path next to `path` for writing before the rename.
pub(crate) fn temp_path_for(path: &Path) -> PathBuf {
    let mut name = path.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(format!(".{}.tmp", std::process::id()));
    path.with_file_name(name)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("brickcast-atomic-{}-{name}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn writes_and_replaces() {
        let dir = scratch("replace");
        let p = dir.join("out.bin");
        write_atomic(&p, |w| w.write_all(b"first")).unwrap();
        write_atomic(&p, |w| w.write_all(b"second")).unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"second");
        assert!(!temp_path_for(&p).exists());
        fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn failure_keeps_old_file_and_removes_temp() {
        let dir = scratch("fail");
        let p = dir.join("out.bin");
        fs::write(&p, b"old").unwrap();
        let err = write_atomic(&p, |w| {
            w.write_all(b"partial")?;
            Err(io::Error::other("disk on fire"))
        })
        .unwrap_err();
        assert!(err.to_string().contains("out.bin"), "{err}");
        assert!(err.to_string().contains("disk on fire"), "{err}");
        assert_eq!(fs::read(&p).unwrap(), b"old");
        assert!(!temp_path_for(&p).exists());
        fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn panic_in_writer_removes_temp() {
        let dir = scratch("panic");
        let p = dir.join("out.bin");
        let r = std::panic::catch_unwind(|| {
            let _ = write_atomic(&p, |_| panic!("writer bug"));
        });
        assert!(r.is_err());
        assert!(!p.exists());
        assert!(!temp_path_for(&p).exists());
        fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn missing_directory_is_an_error_naming_the_file() {
        let p = std::env::temp_dir().join("brickcast-no-such-dir-xyz/out.bin");
        let err = write_atomic(&p, |w| w.write_all(b"x")).unwrap_err();
        assert!(err.to_string().contains("out.bin"), "{err}");
    }
}
