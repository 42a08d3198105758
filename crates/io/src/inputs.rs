//! Which files a load reads: the input and the companions its header names
//! (a detached NRRD's `data file`, a MetaImage `ElementDataFile`, the other
//! half of a NIfTI `.hdr`/`.img` pair). Writers use this to refuse an output
//! that would overwrite an input.
//!
//! The headers are scanned, not parsed: a name found here that the loader
//! would reject only makes the check stricter, and every read is capped.

use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

/// Bytes of a header scanned for a companion's name (as `nrrd::MAX_HEADER_BYTES`).
const SCAN_BYTES: u64 = 1 << 20;

/// `path` and every companion file its header names. A directory (a DICOM
/// series) is returned alone: every file under it is an input.
pub fn files_read_by(path: &Path) -> Vec<PathBuf> {
    let mut files = vec![path.to_path_buf()];
    if path.is_dir() {
        return files;
    }
    let name = path.file_name().map(|n| n.to_string_lossy().to_lowercase()).unwrap_or_default();
    let dir = path.parent().unwrap_or(Path::new(""));
    let named = |value: &str| -> Option<PathBuf> {
        let v = value.trim();
        let listed = v.is_empty() || v.contains('%') || v.split_whitespace().count() > 1;
        (!listed && v != "LOCAL" && v != "LIST").then(|| dir.join(v))
    };
    if name.ends_with(".nhdr") || name.ends_with(".nrrd") {
        files.extend(header_value(path, |k| k == "datafile", ':').and_then(|v| named(&v)));
    } else if name.ends_with(".mhd") || name.ends_with(".mha") {
        files.extend(header_value(path, |k| k == "elementdatafile", '=').and_then(|v| named(&v)));
    } else {
        files.extend(nifti_pair(path, &name));
    }
    files
}

/// The value of the first `key<sep> value` line whose key (lower case,
/// spaces removed) `is_key` accepts, within the first [`SCAN_BYTES`].
fn header_value(path: &Path, is_key: impl Fn(&str) -> bool, sep: char) -> Option<String> {
    let file = File::open(path).ok()?;
    let mut r = BufReader::new(file.take(SCAN_BYTES));
    let mut line = Vec::new();
    loop {
        line.clear();
        if r.read_until(b'\n', &mut line).ok()? == 0 {
            return None;
        }
        let text = String::from_utf8_lossy(&line);
        let text = text.trim_end_matches(['\n', '\r']);
        if text.is_empty() {
            return None; // the blank line that ends a NRRD header
        }
        if let Some((k, v)) = text.split_once(sep) {
            let k: String = k.chars().filter(|c| !c.is_whitespace()).collect::<String>().to_lowercase();
            if is_key(&k) {
                return Some(v.trim_start_matches('=').to_string());
            }
        }
    }
}

/// The other half of a NIfTI `.hdr`/`.img` pair, in each spelling that exists.
fn nifti_pair(path: &Path, lower: &str) -> Vec<PathBuf> {
    let full = path.to_string_lossy();
    let swaps: &[(&str, &[&str])] = &[
        (".hdr.gz", &[".img.gz", ".img"]),
        (".img.gz", &[".hdr.gz", ".hdr"]),
        (".hdr", &[".img", ".img.gz"]),
        (".img", &[".hdr", ".hdr.gz"]),
    ];
    let Some((from, tos)) = swaps.iter().find(|(from, _)| lower.ends_with(from)) else {
        return Vec::new();
    };
    let stem = &full[..full.len() - from.len()];
    tos.iter()
        .map(|to| PathBuf::from(format!("{stem}{to}")))
        .filter(|p| p.exists())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn detached_nrrd_names_its_data_file() {
        let d = std::env::temp_dir().join(format!("brickcast-inputs-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let h = d.join("a.nhdr");
        std::fs::write(&h, "NRRD0004\ntype: short\nData File: a.raw\n\n").unwrap();
        assert_eq!(files_read_by(&h), vec![h.clone(), d.join("a.raw")]);
        let m = d.join("b.mhd");
        std::fs::write(&m, "NDims = 3\nElementDataFile = b.raw\n").unwrap();
        assert_eq!(files_read_by(&m), vec![m.clone(), d.join("b.raw")]);
        let l = d.join("c.mhd");
        std::fs::write(&l, "NDims = 3\nElementDataFile = LOCAL\n").unwrap();
        assert_eq!(files_read_by(&l), vec![l.clone()]);
        std::fs::write(d.join("p.hdr"), b"").unwrap();
        std::fs::write(d.join("p.img"), b"").unwrap();
        assert_eq!(files_read_by(&d.join("p.img")), vec![d.join("p.img"), d.join("p.hdr")]);
        std::fs::remove_dir_all(d).unwrap();
    }
}
