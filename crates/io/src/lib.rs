//! brickcast-io: files → [`Volume`], images → files.
//!
//! Every loader validates at the boundary: header fields are checked against
//! each other and against the file's actual size *before* any allocation is
//! sized by them, and every failure is an [`Error`] naming the file and the
//! problem. Samples are then streamed from the file (or its decompressor) in
//! bounded chunks straight into the volume's `u16` samples, so a load peaks
//! at the volume plus one chunk, never the file's bytes next to the volume
//! (`stream`; DICOM decodes each file straight into its slices). Every
//! writer writes to a temporary name in the target directory and renames, so
//! nothing is left half-written.
//!
//! All loaders produce one coordinate convention: patient LPS millimetres, as
//! DICOM and ITK (see `brickcast_core::volume`).

use std::path::{Path, PathBuf};

use brickcast_core::Volume;

pub mod atomic;
pub mod dicom;
pub mod error;
pub mod inputs;
pub mod metaimage;
pub mod nifti;
mod nifti2;
pub mod nrrd;
pub mod png_out;
pub mod raw;
mod stream;
pub mod text;

pub use error::{Error, ErrorKind};
pub use raw::{DType, Endian, RawOptions};

/// What a loader knew about the data besides the voxels (for `brickcast info`).
#[derive(Clone, Debug, Default)]
pub struct SourceInfo {
    /// "nrrd", "raw", "dicom", "nifti", "metaimage".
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
}

/// Loads any supported input: a file (format from its extension or magic)
/// or a directory (DICOM series).
pub fn load(path: &Path, opts: &LoadOptions) -> Result<Loaded, Error> {
    if let Some(raw) = &opts.raw {
        single_volume(path, opts)?;
        return raw::load(path, raw);
    }
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if meta.is_dir() {
        return dicom::load_dir(path, opts);
    }
    let name = path.file_name().map(|n| n.to_string_lossy().to_lowercase()).unwrap_or_default();
    if name.ends_with(".nrrd") || name.ends_with(".nhdr") || nrrd::has_magic(path) {
        single_volume(path, opts)?;
        return nrrd::load(path);
    }
    if name.ends_with(".raw") {
        return Err(Error::new(
            path,
            ErrorKind::Invalid("a raw file needs --raw-dims and --raw-type (it has no header)".into()),
        ));
    }
    if [".nii", ".nii.gz", ".hdr", ".img", ".hdr.gz", ".img.gz"]
        .iter()
        .any(|e| name.ends_with(e))
    {
        return nifti::load(path, opts);
    }
    if name.ends_with(".mhd") || name.ends_with(".mha") {
        return metaimage::load(path, opts);
    }
    if name.ends_with(".dcm") || name.ends_with(".dicom") || !name.contains('.') || dicom::looks_like_dicom(path) {
        return dicom::load_file(path, opts);
    }
    Err(Error::new(path, ErrorKind::Unsupported(format!("unknown file type '{name}'"))))
}

/// Formats that hold one 3D volume: `--frame` above 0 asks for what is not
/// there, and is refused rather than ignored.
fn single_volume(path: &Path, opts: &LoadOptions) -> Result<(), Error> {
    match opts.frame {
        Some(f) if f > 0 => Err(Error::invalid(
            path,
            format!("frame {f} requested, but the file holds a single volume (frame 0)"),
        )),
        _ => Ok(()),
    }
}

/// A path next to `path` for writing before the rename.
pub(crate) fn temp_path_for(path: &Path) -> PathBuf {
    let mut name = path.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(format!(".{}.tmp", std::process::id()));
    path.with_file_name(name)
}
