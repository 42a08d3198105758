//! What the loaders take and return: [`LoadOptions`] (with [`RawOptions`]
//! for headerless files) in, a [`Loaded`] volume with its [`SourceInfo`] out.
//! One file below every format, so that `lib.rs` can dispatch to the
//! formats without the formats depending on it.

use brickcast_core::Volume;

use crate::sample::{DType, Endian};

/// What a loader knew about the data besides the voxels (for `brickcast info`).
#[derive(Clone, Debug, Default)]
pub struct SourceInfo {
    /// "nrrd", "raw", "dicom", "nifti", "metaimage", "vti".
    pub format: String,
    /// Element type in the file ("int16", "uint8", "float32", …).
    pub dtype: String,
    /// DICOM modality ("CT", "MR") when known.
    pub modality: Option<String>,
    /// Series description or file comment.
    pub description: Option<String>,
    /// The file carried a patient-space orientation (so the default view can face anterior).
    pub has_patient_orientation: bool,
    /// Human-readable notes: slices skipped and why, series chosen, conversions done.
    pub notes: Vec<String>,
}

/// Start of a note that must not pass unseen (the CLI prints it on stderr,
/// the viewer in /api/info, and `--strict` refuses the input): data that may
/// be missing, such as DICOM files of the folder that could not be read.
pub const WARNING: &str = "warning: ";

impl SourceInfo {
    /// The notes that are warnings ([`WARNING`]).
    pub fn warnings(&self) -> impl Iterator<Item = &str> {
        self.notes.iter().map(String::as_str).filter(|n| n.starts_with(WARNING))
    }
}

/// A loaded volume and what was learnt on the way.
#[derive(Clone, Debug)]
pub struct Loaded {
    pub volume: Volume,
    pub info: SourceInfo,
}

/// Options that apply to some formats.
#[derive(Clone, Debug, Default)]
pub struct LoadOptions {
    /// Required for raw input (`.raw` or any file with `--raw-*` flags).
    pub raw: Option<RawOptions>,
    /// DICOM: SeriesInstanceUID to pick when a folder holds several series.
    pub series: Option<String>,
    /// 4D input: which volume (0-based).
    pub frame: Option<usize>,
    /// NIfTI: whose rule picks between sform and qform (default ITK's).
    pub nifti_transform: crate::nifti::NiftiTransform,
    /// OME-Zarr: which pyramid level (0 = full resolution; `None`: level 0,
    /// or the finest within `memory_budget`). Other formats have level 0 only.
    pub level: Option<usize>,
    /// OME-Zarr: bytes the loaded level may take to render
    /// ([`crate::zarr::memory_estimate`]); the finest level that fits is
    /// loaded. Other formats are refused a budget (they have one level).
    pub memory_budget: Option<u64>,
}

/// How to read a headerless file.
#[derive(Clone, Debug, PartialEq)]
pub struct RawOptions {
    /// Samples along i, j, k (i fastest in the file).
    pub dims: [usize; 3],
    pub dtype: DType,
    pub endian: Endian,
    /// Millimetres between voxel centres along i, j, k.
    pub spacing: [f64; 3],
    /// Bytes to skip before the first sample.
    pub header_offset: u64,
}

impl RawOptions {
    /// Little-endian samples from byte 0 with 1 mm spacing.
    pub fn new(dims: [usize; 3], dtype: DType) -> Self {
        RawOptions {
            dims,
            dtype,
            endian: Endian::Little,
            spacing: [1.0; 3],
            header_offset: 0,
        }
    }
}

/// A byte count: a number with an optional unit B, K/KB/KiB, M/MB/MiB,
/// G/GB/GiB, T/TB/TiB (all binary: K = 1024), e.g. `2GiB`, `1.5G`, `512m`.
pub fn parse_bytes(s: &str) -> Result<u64, String> {
    let t = s.trim();
    let split = t.find(|c: char| !(c.is_ascii_digit() || c == '.')).unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let n: f64 = num.parse().map_err(|_| format!("'{s}' is not a size (e.g. 2GiB, 512MiB)"))?;
    let shift = match unit.trim().to_lowercase().as_str() {
        "" | "b" => 0,
        "k" | "kb" | "kib" => 10,
        "m" | "mb" | "mib" => 20,
        "g" | "gb" | "gib" => 30,
        "t" | "tb" | "tib" => 40,
        u => return Err(format!("'{s}': unknown unit '{u}' (B, KiB, MiB, GiB, TiB)")),
    };
    let bytes = n * (1u64 << shift) as f64;
    if !(bytes >= 1.0 && bytes < u64::MAX as f64) {
        return Err(format!("'{s}': the size must be at least 1 byte and below 16 EiB"));
    }
    Ok(bytes as u64)
}

#[cfg(test)]
mod tests {
    use super::parse_bytes;

    #[test]
    fn byte_counts_parse_with_binary_units() {
        assert_eq!(parse_bytes("2GiB"), Ok(2 << 30));
        assert_eq!(parse_bytes("1.5g"), Ok(3 << 29));
        assert_eq!(parse_bytes("512 MiB"), Ok(512 << 20));
        assert_eq!(parse_bytes("4096"), Ok(4096));
        for bad in ["", "GiB", "2 parsecs", "0", "1e3", "-1G", "99999999T"] {
            assert!(parse_bytes(bad).is_err(), "{bad}");
        }
    }
}
