//! brickcast-io: files → [`Volume`](brickcast_core::Volume), images → files.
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

use std::path::Path;

pub mod atomic;
mod compress;
pub mod dicom;
pub mod error;
pub mod inputs;
pub mod labels;
mod loaded;
#[cfg(test)]
mod loader_tests;
pub mod metaimage;
pub mod nifti;
pub mod nrrd;
#[cfg(test)]
mod oracle;
pub mod png_out;
pub mod raw;
mod sample;
mod stream;
pub mod text;
pub mod vti;
pub mod zarr;

pub use error::{Error, ErrorKind, SeriesChoice};
pub use loaded::{parse_bytes, LoadOptions, Loaded, RawOptions, SourceInfo, WARNING};
pub use nifti::NiftiTransform;
pub use sample::{DType, Endian, ParseDTypeError, ParseEndianError};

/// Loads any supported input: a file (format from its extension or magic),
/// a directory (an OME-Zarr store, else a DICOM series) or an `http(s)://`
/// URL (an OME-Zarr store).
pub fn load(path: &Path, opts: &LoadOptions) -> Result<Loaded, Error> {
    let url = zarr::is_url(path);
    if url && opts.raw.is_some() {
        return Err(Error::invalid(path, "raw input is read from a local file, not a URL"));
    }
    let is_dir = !url && std::fs::metadata(path).map_err(|e| Error::io(path, e))?.is_dir();
    if url || (is_dir && opts.raw.is_none() && zarr::is_store(path)) {
        single_volume(path, opts)?;
        let choice = zarr::LevelChoice {
            level: opts.level,
            budget: opts.memory_budget,
        };
        return zarr::load(path, choice);
    }
    single_level(path, opts)?;
    if let Some(raw) = &opts.raw {
        single_volume(path, opts)?;
        return raw::load(path, raw);
    }
    if is_dir {
        return dicom::load_dir(path, opts);
    }
    let name = path.file_name().map(|n| n.to_string_lossy().to_lowercase()).unwrap_or_default();
    if name.ends_with(".nrrd") || name.ends_with(".nhdr") || nrrd::has_magic(path) {
        return nrrd::load_frame(path, opts.frame);
    }
    if name.ends_with(".raw") {
        return Err(Error::new(path, ErrorKind::NeedsRawOptions));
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
    if name.ends_with(".vti") || vti::has_magic(path) {
        single_volume(path, opts)?;
        return vti::load(path);
    }
    if name.ends_with(".dcm") || name.ends_with(".dicom") || !name.contains('.') || dicom::looks_like_dicom(path) {
        return dicom::load_file(path, opts);
    }
    Err(Error::new(path, ErrorKind::UnknownFormat { name }))
}

/// Formats without a pyramid: a level above 0, or a memory budget (which
/// picks a level), asks for what is not there and is refused.
fn single_level(path: &Path, opts: &LoadOptions) -> Result<(), Error> {
    if let Some(l) = opts.level.filter(|&l| l > 0) {
        return Err(Error::invalid(
            path,
            format!("level {l} requested, but only OME-Zarr stores hold levels (convert it with brickcast convert)"),
        ));
    }
    if opts.memory_budget.is_some() {
        return Err(Error::invalid(
            path,
            "a memory budget picks an OME-Zarr pyramid level; this input has one level (convert it with brickcast convert)",
        ));
    }
    Ok(())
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
