//! Bounded reads of small text inputs (transfer-function JSON, presets).
//!
//! Invariant: no text input is read past its stated cap, so `--tf /dev/zero`
//! or a multi-gigabyte file named by mistake is an error after `limit + 1`
//! bytes, not a process that grows until the kernel kills it. Headers of the
//! volume formats have their own caps where they are parsed (e.g.
//! `nrrd::MAX_HEADER_BYTES`).

use std::fs::File;
use std::io::Read;
use std::path::Path;

use crate::error::Error;

/// Cap for a transfer-function JSON file: a TF with thousands of points is a
/// few hundred KiB, so 4 MiB is generous and still instant to refuse.
pub const MAX_TF_BYTES: u64 = 4 << 20;

/// Reads `path` as UTF-8 text, refusing it once more than `limit` bytes have
/// been read (the file's size is never trusted: devices and FIFOs have none).
pub fn read_text_capped(path: &Path, limit: u64) -> Result<String, Error> {
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    let mut bytes = Vec::new();
    file.take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| Error::io(path, e))?;
    if bytes.len() as u64 > limit {
        return Err(Error::invalid(
            path,
            format!("larger than the {} limit for this kind of file", human_bytes(limit)),
        ));
    }
    String::from_utf8(bytes).map_err(|e| Error::invalid(path, format!("not UTF-8 text (byte {})", e.utf8_error().valid_up_to())))
}

fn human_bytes(n: u64) -> String {
    if n >= 1 << 20 && n.is_multiple_of(1 << 20) {
        format!("{} MiB", n >> 20)
    } else if n >= 1 << 10 && n.is_multiple_of(1 << 10) {
        format!("{} KiB", n >> 10)
    } else {
        format!("{n} bytes")
    }
}

/// A byte count for people, rounded: B, KiB, MiB, GiB or TiB with one
/// decimal (for estimates; [`human_bytes`] writes exact limits).
pub(crate) fn approx_bytes(bytes: u64) -> String {
    let units = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut v = bytes as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < units.len() {
        v /= 1024.0;
        u += 1;
    }
    match u {
        0 => format!("{bytes} B"),
        _ => format!("{v:.1} {}", units[u]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn approximate_sizes_scale_their_unit() {
        assert_eq!(approx_bytes(16), "16 B");
        assert_eq!(approx_bytes(2560), "2.5 KiB");
        assert_eq!(approx_bytes(283_115_520), "270.0 MiB");
        assert_eq!(approx_bytes(3 << 30), "3.0 GiB");
    }

    #[test]
    fn dev_zero_is_refused_at_the_cap() {
        let err = read_text_capped(Path::new("/dev/zero"), 1 << 10).unwrap_err();
        assert!(err.to_string().contains("1 KiB limit"), "{err}");
    }

    #[test]
    fn small_file_is_read() {
        let p = std::env::temp_dir().join(format!("brickcast-text-{}.json", std::process::id()));
        std::fs::write(&p, "{}").unwrap();
        assert_eq!(read_text_capped(&p, 2).unwrap(), "{}");
        assert!(read_text_capped(&p, 1).is_err());
        std::fs::remove_file(p).unwrap();
    }
}
