//! Safe file writes: write a temporary file beside the target, flush and
//! fsync it, then rename it over the target.
//!
//! Invariant: a reader of `path` sees either the old file or the complete new
//! one, never a prefix. On any failure (including a panic inside the writer
//! closure) the temporary file is removed and `path` is left untouched.
//!
//! Two cases are not replaced by a rename, because replacing them would
//! destroy something that is not the user's output: a symlink is followed
//! and its final target is replaced (the link stays a link), and a target
//! that exists but is not a regular file (`/dev/null`, `/dev/stdout`, a FIFO)
//! is written through in place, as a shell redirection does. Every write
//! error, including a full device's (`/dev/full`), is reported.
//!
//! [`write_atomic`] is for files this process writes; [`TempOutput`] is the
//! same discipline for a file another program writes by name (an encoder
//! such as ffmpeg): it names the temporary file, and `commit` renames it.

use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::error::Error;

/// Symlink hops followed before giving up (Linux's own limit is 40).
const MAX_SYMLINK_HOPS: usize = 40;

/// Writes `path` safely: `f` fills a buffered writer on a temporary file in
/// the same directory as the file `path` finally names (`temp_path_for`),
/// which is then flushed, fsynced and renamed over it; see the module doc for
/// symlinks and non-regular files.
///
/// Errors name `path` (not the temporary name). The temporary file never
/// outlives a failed call.
pub fn write_atomic(path: &Path, f: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>) -> Result<(), Error> {
    let target = follow_symlinks(path).map_err(|e| Error::io(path, e))?;
    match fs::metadata(&target) {
        Ok(m) if m.is_dir() => Err(Error::invalid(path, "is a directory, not a file")),
        Ok(m) if !m.is_file() => write_through(&target, f).map_err(|e| Error::io(path, e)),
        _ => replace(&target, f).map_err(|e| Error::io(path, e)),
    }
}

/// The path `path` finally names after following every symlink (the link
/// itself when it dangles: the rename then creates its target).
fn follow_symlinks(path: &Path) -> io::Result<PathBuf> {
    let mut p = path.to_path_buf();
    for _ in 0..MAX_SYMLINK_HOPS {
        match fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let link = fs::read_link(&p)?;
                p = match p.parent() {
                    Some(dir) if link.is_relative() => dir.join(link),
                    _ => link,
                };
            }
            _ => return Ok(p),
        }
    }
    Err(io::Error::other(format!("more than {MAX_SYMLINK_HOPS} symlinks to follow")))
}

/// Writes into the existing non-regular file `target` (a device or FIFO).
fn write_through(target: &Path, f: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>) -> io::Result<()> {
    let file = OpenOptions::new().write(true).open(target)?;
    let mut w = BufWriter::with_capacity(1 << 20, file);
    f(&mut w)?;
    w.flush()?;
    let file = w.into_inner().map_err(|e| e.into_error())?;
    match file.sync_all() {
        // Pipes and character devices cannot be synced; that is no failure.
        // (Linux says EINVAL, std's `InvalidInput`; others ENOTSUP, `Unsupported`.)
        Err(e) if matches!(e.kind(), io::ErrorKind::InvalidInput | io::ErrorKind::Unsupported) => Ok(()),
        r => r,
    }
}

/// The temp-file-and-rename write of a regular (or new) file `target`.
fn replace(target: &Path, f: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>) -> io::Result<()> {
    let mut tmp = TempFile {
        path: temp_path_for(target),
        renamed: false,
    };
    let file = OpenOptions::new().write(true).create(true).truncate(true).open(&tmp.path)?;
    let mut w = BufWriter::with_capacity(1 << 20, file);
    f(&mut w)?;
    w.flush()?;
    let file = w.into_inner().map_err(|e| e.into_error())?;
    file.sync_all()?;
    drop(file);
    fs::rename(&tmp.path, target)?;
    // The rename consumed the temporary name: nothing left to clean up.
    tmp.renamed = true;
    sync_parent_dir(target);
    Ok(())
}

/// A temporary file for another program to write (`path()`), which
/// [`TempOutput::commit`] then makes the target: fsynced and renamed over
/// it, or, for a target that is not a regular file (`/dev/null`), copied
/// into it from a temporary file in the system's temp folder. Dropped
/// without a commit (an error, a panic), it removes the temporary file.
#[derive(Debug)]
pub struct TempOutput {
    /// The target as the caller named it (for errors).
    shown: PathBuf,
    /// The file finally replaced or written through (symlinks followed).
    target: PathBuf,
    /// Whether `target` exists and is not a regular file.
    through: bool,
    tmp: TempFile,
}

impl TempOutput {
    /// The temporary name for `path`; nothing is created yet.
    pub fn new(path: &Path) -> Result<TempOutput, Error> {
        let target = follow_symlinks(path).map_err(|e| Error::io(path, e))?;
        let through = match fs::metadata(&target) {
            Ok(m) if m.is_dir() => return Err(Error::invalid(path, "is a directory, not a file")),
            Ok(m) => !m.is_file(),
            Err(_) => false,
        };
        let tmp = if through {
            let name = target.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            std::env::temp_dir().join(format!("brickcast-{}-{name}.tmp", std::process::id()))
        } else {
            temp_path_for(&target)
        };
        Ok(TempOutput {
            shown: path.to_path_buf(),
            target,
            through,
            tmp: TempFile { path: tmp, renamed: false },
        })
    }

    /// Where the program should write.
    pub fn path(&self) -> &Path {
        &self.tmp.path
    }

    /// Makes the written temporary file the target (see the type's doc).
    pub fn commit(mut self) -> Result<(), Error> {
        let shown = self.shown.clone();
        let r = if self.through {
            // The temporary file is removed when `self` drops.
            let src = File::open(&self.tmp.path);
            src.and_then(|mut src| write_through(&self.target, |w| io::copy(&mut src, w).map(|_| ())))
        } else {
            self.rename()
        };
        r.map_err(|e| Error::io(&shown, e))
    }

    fn rename(&mut self) -> io::Result<()> {
        File::open(&self.tmp.path)?.sync_all()?;
        fs::rename(&self.tmp.path, &self.target)?;
        self.tmp.renamed = true;
        sync_parent_dir(&self.target);
        Ok(())
    }
}

/// Removes the temporary file when dropped (error or panic paths).
#[derive(Debug)]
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

    #[test]
    #[cfg(unix)]
    fn symlink_is_followed_and_stays_a_link() {
        let dir = scratch("link");
        let real = dir.join("real.png");
        let link = dir.join("link.png");
        fs::write(&real, b"old").unwrap();
        std::os::unix::fs::symlink("real.png", &link).unwrap();
        write_atomic(&link, |w| w.write_all(b"new")).unwrap();
        assert!(fs::symlink_metadata(&link).unwrap().file_type().is_symlink());
        assert_eq!(fs::read(&real).unwrap(), b"new");
        fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    #[cfg(unix)]
    fn dev_null_is_written_through_not_replaced() {
        write_atomic(Path::new("/dev/null"), |w| w.write_all(b"x")).unwrap();
        let m = fs::metadata("/dev/null").unwrap();
        assert!(!m.is_file(), "/dev/null became a regular file");
    }

    #[test]
    #[cfg(unix)]
    fn dev_full_is_an_error() {
        let err = write_atomic(Path::new("/dev/full"), |w| w.write_all(&[0u8; 4096])).unwrap_err();
        assert!(err.to_string().contains("/dev/full"), "{err}");
    }

    #[test]
    fn temp_output_is_renamed_on_commit_and_removed_otherwise() {
        let dir = scratch("tempout");
        let p = dir.join("movie.mp4");
        let t = TempOutput::new(&p).unwrap();
        fs::write(t.path(), b"frames").unwrap();
        assert!(!p.exists());
        let tmp = t.path().to_path_buf();
        t.commit().unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"frames");
        assert!(!tmp.exists());
        // Not committed: the target keeps its old bytes, the temporary file goes.
        let t = TempOutput::new(&p).unwrap();
        fs::write(t.path(), b"half").unwrap();
        let tmp = t.path().to_path_buf();
        drop(t);
        assert!(!tmp.exists());
        assert_eq!(fs::read(&p).unwrap(), b"frames");
        // Nothing written: the commit is an error naming the target.
        let err = TempOutput::new(&p).unwrap().commit().unwrap_err();
        assert!(err.to_string().contains("movie.mp4"), "{err}");
        assert!(TempOutput::new(&dir).is_err());
        fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    #[cfg(unix)]
    fn temp_output_writes_through_a_device() {
        let t = TempOutput::new(Path::new("/dev/null")).unwrap();
        assert!(t.path().starts_with(std::env::temp_dir()));
        fs::write(t.path(), b"x").unwrap();
        let tmp = t.path().to_path_buf();
        t.commit().unwrap();
        assert!(!tmp.exists());
        assert!(!fs::metadata("/dev/null").unwrap().is_file());
    }

    #[test]
    fn directory_target_is_an_error() {
        let dir = scratch("isdir");
        let err = write_atomic(&dir, |w| w.write_all(b"x")).unwrap_err();
        assert!(err.to_string().contains("directory"), "{err}");
        assert!(dir.is_dir());
        fs::remove_dir_all(dir).unwrap();
    }
}
