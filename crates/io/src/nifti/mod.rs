//! NIfTI-1 and NIfTI-2 in: `.nii`, `.nii.gz`, and `.hdr` + `.img` (or
//! `.img.gz`) pairs.
//!
//! `sizeof_hdr` tells the two apart (348 or 540, either byte order). A
//! NIfTI-1 header is parsed by the `nifti` crate (`v1`), a NIfTI-2 one by
//! hand (`v2`); both become one `v1::Header` of plain numbers, and
//! everything after that is shared. The voxels are read here, so
//! that every size is checked before anything is allocated: the data span
//! against the file size (uncompressed), or against the largest output
//! deflate can make of the compressed file (`compress::inflate_bound`), and at most one
//! frame of a 4D file is ever read. The frame is streamed in chunks (from
//! the file or through the gzip decoder) straight into the volume's samples
//! (`crates/io/src/stream.rs`): the peak is the volume plus one chunk; float and
//! 32-bit data are read (or decompressed) twice, a range scan first.
//!
//! Geometry (NIfTI-1 §"3 methods"): the sform or the qform (quaternion,
//! `pixdim[0]` = qfac) as ITK chooses between them, or as nibabel does
//! (`LoadOptions::nifti_transform`, see `xform.rs`), else `diag(pixdim)` at
//! the origin (ANALYZE, noted). NIfTI world space is RAS;
//! brickcast's is LPS, so the first two rows of the affine are negated. The
//! affine's columns give spacing (their lengths) and direction (unit columns).
//!
//! Values: `scl_slope`/`scl_inter` when the slope is finite and non-zero
//! (a zero slope means "unscaled", per the standard), through
//! `stream::Values::Scaled` — exact for 8/16-bit data, and HU-exact
//! (`SIGNED16`) for int16 CT with slope 1 and an integral intercept.

use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

use brickcast_core::math::{Mat3, Vec3};
use brickcast_core::volume::check_dims;
use brickcast_core::Geometry;

use crate::compress::{inflate_bound, is_gzip, Gzip, DEFLATE_MAX_RATIO};
use crate::error::{Error, ErrorKind};
use crate::loaded::{LoadOptions, Loaded, SourceInfo};
use crate::sample::{check_span, DType};
use crate::stream::{self, stream_span, Failed, Sink, Values};
use v1::Header;
use xform::Method;
pub use xform::NiftiTransform;

mod v1;
mod v2;
mod xform;

/// Loads a NIfTI-1 or NIfTI-2 file (`.nii`, `.nii.gz`, `.hdr`, `.img`, `.hdr.gz`, `.img.gz`).
pub fn load(path: &Path, opts: &LoadOptions) -> Result<Loaded, Error> {
    let (hdr_path, img_path) = pair_paths(path)?;
    let header = read_header(&hdr_path)?;
    let img_path = if header.single { hdr_path.clone() } else { img_path };
    let mut notes = Vec::new();
    if header.version == 2 {
        notes.push("NIfTI-2 (540-byte header)".to_string());
    }
    let frame = Frame::of(&header, &hdr_path, opts, &mut notes)?;
    let (dtype, name) = sample_type(&header, &hdr_path)?;

    // Where the voxels start, and how many bytes one frame takes.
    let offset = header.offset.clone().map_err(|m| Error::invalid(&hdr_path, m))?;
    let frame_bytes = frame.voxels as u64 * dtype.size() as u64;
    // Saturating: a vox_offset of 2⁶⁴ or more (an f32 can say so) is past the
    // end of any file, and check_voxels reports it (an overflow found by fuzzing).
    let start = offset.saturating_add((frame.index as u64).saturating_mul(frame_bytes));
    let (dims, frames) = (frame.dims, frame.frames);
    // Checked against the file size before anything is allocated.
    check_voxels(&img_path, start, frame_bytes, dims, frames, name)?;

    let values = scaling(&header, &mut notes);
    // The voxels are read before a bad geometry is reported, as ever: a
    // read error wins over a geometry error, which wins over a volume error.
    let geometry = geometry_of(&header, opts.nifti_transform);
    let decoded = stream::decode(
        dtype,
        header.endian,
        dims,
        geometry.as_ref().map_or_else(|_| Geometry::default(), |(g, _, _)| *g),
        values,
        frame.voxels,
        &mut |sink| stream_voxels(&img_path, start, frame_bytes, dims, frames, name, sink),
    );
    if let Err(Failed::Read(e)) = decoded {
        return Err(e);
    }
    let (_, method, why) = geometry.map_err(|m| Error::invalid(&hdr_path, m))?;
    notes.push(format!("geometry from the {} ({why}; RAS converted to LPS)", method.name()));
    let volume = decoded.map_err(|e| e.at(&hdr_path))?;
    let description = String::from_utf8_lossy(&header.descrip).trim_end_matches('\0').trim().to_string();
    Ok(Loaded {
        volume,
        info: SourceInfo {
            format: "nifti".into(),
            dtype: name.into(),
            modality: None,
            description: (!description.is_empty()).then_some(description),
            has_patient_orientation: method != Method::Pixdim,
            notes,
        },
    })
}

/// The one 3-D volume to read: 3D data, or one frame of 4D; nothing above.
struct Frame {
    dims: [usize; 3],
    voxels: usize,
    /// Volumes in the file (`dim[4]`).
    frames: usize,
    /// The volume picked (`--frame`).
    index: usize,
}

impl Frame {
    fn of(header: &Header, hdr_path: &Path, opts: &LoadOptions, notes: &mut Vec<String>) -> Result<Frame, Error> {
        let ndim = header.dim[0];
        if !(1..=7).contains(&ndim) {
            return Err(Error::invalid(hdr_path, format!("dim[0] = {ndim} (must be 1..7)")));
        }
        let ndim = ndim as usize;
        let mut dd = [1usize; 8];
        for i in 1..=ndim {
            dd[i] = usize::try_from(header.dim[i])
                .map_err(|_| Error::invalid(hdr_path, format!("dim[{i}] = {} (must be ≥ 0)", header.dim[i])))?;
        }
        if let Some(i) = (5..=ndim).find(|&i| dd[i] > 1) {
            return Err(Error::unsupported(
                hdr_path,
                format!("{ndim}-D data (dim[{i}] = {}): only 3D and 4D volumes are read", dd[i]),
            ));
        }
        let dims = [dd[1], dd[2], dd[3]];
        let frames = dd[4];
        let voxels = check_dims(dims).map_err(|e| Error::new(hdr_path, ErrorKind::Volume(e)))?;
        let index = opts.frame.unwrap_or(0);
        if index >= frames {
            return Err(Error::invalid(
                hdr_path,
                format!("frame {index} requested, but the file has {frames} volume(s)"),
            ));
        }
        if frames > 1 {
            notes.push(format!(
                "4D file with {frames} volumes: loaded volume {index} (choose with --frame)"
            ));
        }
        Ok(Frame {
            dims,
            voxels,
            frames,
            index,
        })
    }
}

/// The element type, checked against `bitpix`, and its NIfTI name.
fn sample_type(header: &Header, hdr_path: &Path) -> Result<(DType, &'static str), Error> {
    let (dtype, name) = dtype_of(header.datatype).map_err(|m| Error::unsupported(hdr_path, m))?;
    if header.bitpix as usize != dtype.size() * 8 {
        return Err(Error::invalid(
            hdr_path,
            format!(
                "bitpix {} does not match datatype {name} ({} bits)",
                header.bitpix,
                dtype.size() * 8
            ),
        ));
    }
    Ok((dtype, name))
}

/// `scl_slope`/`scl_inter` when usable (a zero slope means "unscaled", per
/// the standard), else unscaled, noted either way.
fn scaling(header: &Header, notes: &mut Vec<String>) -> Values {
    let (slope, inter) = (header.scl_slope, header.scl_inter);
    let (slope, inter) = if slope.is_finite() && slope != 0.0 && inter.is_finite() {
        (slope, inter)
    } else {
        if slope != 0.0 || (inter != 0.0 && inter.is_finite()) {
            notes.push(format!("scl_slope {slope} / scl_inter {inter} unusable: data read unscaled"));
        }
        (1.0, 0.0)
    };
    if (slope, inter) != (1.0, 0.0) {
        notes.push(format!("values scaled: value = stored × {slope} + {inter} (scl_slope, scl_inter)"));
    }
    Values::Scaled { slope, intercept: inter }
}

/// `(header file, image file)` for any of the accepted names.
fn pair_paths(path: &Path) -> Result<(PathBuf, PathBuf), Error> {
    let name = path.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
    let lower = name.to_lowercase();
    let swap = |from: &str, to: &str| -> PathBuf {
        let stem = &name[..name.len() - from.len()];
        path.with_file_name(format!("{stem}{to}"))
    };
    let find = |candidates: [PathBuf; 2]| {
        candidates
            .iter()
            .find(|p| p.exists())
            .cloned()
            .unwrap_or_else(|| candidates[0].clone())
    };
    Ok(if lower.ends_with(".hdr") {
        (path.to_path_buf(), find([swap(".hdr", ".img"), swap(".hdr", ".img.gz")]))
    } else if lower.ends_with(".hdr.gz") {
        (path.to_path_buf(), find([swap(".hdr.gz", ".img.gz"), swap(".hdr.gz", ".img")]))
    } else if lower.ends_with(".img") {
        (find([swap(".img", ".hdr"), swap(".img", ".hdr.gz")]), path.to_path_buf())
    } else if lower.ends_with(".img.gz") {
        (find([swap(".img.gz", ".hdr.gz"), swap(".img.gz", ".hdr")]), path.to_path_buf())
    } else {
        (path.to_path_buf(), path.to_path_buf())
    })
}

/// Whether the file starts with the gzip magic (any read error is "no").
fn is_gz(path: &Path) -> bool {
    let mut magic = [0u8; 2];
    File::open(path).and_then(|mut f| f.read_exact(&mut magic)).is_ok() && is_gzip(&magic)
}

fn open_maybe_gz(path: &Path) -> Result<Box<dyn Read>, Error> {
    let f = BufReader::new(File::open(path).map_err(|e| Error::io(path, e))?);
    Ok(if is_gz(path) { Box::new(Gzip::new(f)) } else { Box::new(f) })
}

/// Reads the header: NIfTI-2 when `sizeof_hdr` says 540, else NIfTI-1.
fn read_header(path: &Path) -> Result<Header, Error> {
    let mut r = open_maybe_gz(path)?;
    let mut raw = [0u8; v2::HEADER_LEN];
    let mut n = 0;
    while n < raw.len() {
        match r.read(&mut raw[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) => return Err(Error::invalid(path, format!("cannot read the header: {e}"))),
        }
    }
    if let Some(endian) = v2::sniff(&raw[..n]) {
        return v2::parse(path, &raw[..n], endian);
    }
    v1::parse(path, &raw[..n])
}

/// Checks that the `len` bytes at `start` of the (possibly gzipped) image
/// file can exist: within the file (uncompressed), or within the most that
/// deflate can make of the compressed bytes.
fn check_voxels(path: &Path, start: u64, len: u64, dims: [usize; 3], frames: usize, dtype: &str) -> Result<(), Error> {
    let file_len = std::fs::metadata(path).map_err(|e| Error::io(path, e))?.len();
    let what = || format!("dims {dims:?} × {frames} volume(s) of {dtype}");
    if !is_gz(path) {
        return check_span(path, start, len, file_len, what);
    }
    // gzip: refuse a promise the compressed size cannot keep.
    let need = start.saturating_add(len);
    if need > inflate_bound(file_len) {
        return Err(Error::truncated(
            path,
            format!(
                "{} need {need} bytes uncompressed, more than {file_len} compressed bytes can hold (deflate expands at most {DEFLATE_MAX_RATIO}×)",
                what()
            ),
        ));
    }
    Ok(())
}

/// Streams the `len` bytes at `start` of the (possibly gzipped) image file
/// to `sink`; [`check_voxels`] has passed.
fn stream_voxels(
    path: &Path,
    start: u64,
    len: u64,
    dims: [usize; 3],
    frames: usize,
    dtype: &str,
    sink: &mut Sink<'_>,
) -> Result<(), Error> {
    if !is_gz(path) {
        return stream_span(path, start, len, sink);
    }
    let what = || format!("dims {dims:?} × {frames} volume(s) of {dtype}");
    let mut r = open_maybe_gz(path)?;
    let skipped = std::io::copy(&mut (&mut r).take(start), &mut std::io::sink()).map_err(|e| gz_error(path, e))?;
    if skipped < start {
        return Err(Error::truncated(
            path,
            format!("the decompressed file ends at byte {skipped}, before the voxels at {start}"),
        ));
    }
    let got = stream::pump(&mut r, len, sink).map_err(|(e, _)| gz_error(path, e))?;
    if got != len {
        return Err(Error::truncated(
            path,
            format!(
                "{} need {len} bytes from byte {start}, the decompressed file has only {got}",
                what()
            ),
        ));
    }
    Ok(())
}

fn gz_error(path: &Path, e: std::io::Error) -> Error {
    match e.kind() {
        std::io::ErrorKind::InvalidInput | std::io::ErrorKind::InvalidData | std::io::ErrorKind::UnexpectedEof => {
            Error::invalid(path, format!("corrupt gzip data: {e}"))
        }
        _ => Error::io(path, e),
    }
}

/// brickcast's element type for a NIfTI datatype code, and the code's name.
fn dtype_of(code: i16) -> Result<(DType, &'static str), String> {
    Ok(match code {
        2 => (DType::U8, "uint8"),
        4 => (DType::I16, "int16"),
        8 => (DType::I32, "int32"),
        16 => (DType::F32, "float32"),
        64 => (DType::F64, "float64"),
        256 => (DType::I8, "int8"),
        512 => (DType::U16, "uint16"),
        768 => (DType::U32, "uint32"),
        32 => return Err("datatype complex64 is not a scalar volume".into()),
        128 | 2304 => return Err("RGB datatypes are not scalar volumes".into()),
        1024 | 1280 => return Err("64-bit integer datatypes are not read".into()),
        1536 | 1792 | 2048 => return Err("128-bit datatypes are not read".into()),
        c => return Err(format!("unknown datatype code {c}")),
    })
}

/// World (LPS) geometry, the method it came from and why (`xform::choose`).
fn geometry_of(h: &Header, rule: NiftiTransform) -> Result<(Geometry, Method, String), String> {
    let (method, why) = xform::choose(h, rule)?;
    let m = match method {
        Method::Sform => xform::sform(h),
        Method::Qform => {
            pixdim(h)?;
            xform::qform(h)
        }
        Method::Pixdim => xform::qform(&Header {
            qform_code: 0,
            ..h.clone()
        }),
    };
    if method == Method::Pixdim {
        pixdim(h)?;
    }
    let linear = Mat3 {
        m: [0, 1, 2].map(|r| [m[r][0], m[r][1], m[r][2]]),
    };
    let name = method.name();
    // RAS → LPS: negate x and y of every column and of the origin (`+ 0.0`
    // turns the -0.0 of a negated zero into 0.0, for tidy printing).
    let flip = |v: Vec3| Vec3::new(-v.x + 0.0, -v.y + 0.0, v.z);
    let cols = [0, 1, 2].map(|i| flip(linear.col(i)));
    let lengths = cols.map(|c| c.length());
    if let Some(i) = (0..3).find(|&i| !lengths[i].is_finite() || lengths[i] <= 0.0) {
        return Err(format!(
            "the {name} gives axis {i} a spacing of {} (must be finite and > 0)",
            lengths[i]
        ));
    }
    // ITK takes the spacing from pixdim whichever matrix it uses (it warns
    // when an sform's column lengths differ); nibabel keeps the affine.
    let spacing = match (rule, method) {
        (NiftiTransform::Itk, Method::Sform) => pixdim(h)?,
        _ => lengths,
    };
    let geometry = Geometry {
        spacing,
        origin: [-m[0][3] + 0.0, -m[1][3] + 0.0, m[2][3]],
        direction: Mat3::from_cols(cols[0].normalized(), cols[1].normalized(), cols[2].normalized()),
    };
    geometry.validate().map_err(|e| format!("{name}: {e}"))?;
    let scales_differ = (0..3).any(|i| (spacing[i] - lengths[i]).abs() > 1e-3);
    let why = if scales_differ {
        format!("{why}; spacing from pixdim {spacing:?}, not the sform's column lengths {lengths:?} (as ITK)")
    } else {
        why
    };
    Ok((geometry, method, why))
}

fn pixdim(h: &Header) -> Result<[f64; 3], String> {
    let p = [h.pixdim[1], h.pixdim[2], h.pixdim[3]];
    if let Some(i) = (0..3).find(|&i| !p[i].is_finite() || p[i] <= 0.0) {
        return Err(format!("pixdim[{}] = {} (spacing must be finite and > 0)", i + 1, p[i]));
    }
    Ok(p)
}

#[cfg(test)]
mod tests {
    use nifti::NiftiHeader;

    use super::*;

    #[test]
    fn datatypes_map_or_name_the_problem() {
        assert_eq!(dtype_of(4).unwrap().0, DType::I16);
        assert!(dtype_of(128).unwrap_err().contains("RGB"));
        assert!(dtype_of(99).unwrap_err().contains("99"));
    }

    #[test]
    fn qform_identity_quaternion_is_ras_to_lps_flip() {
        let mut h = Header::from_nifti1(&NiftiHeader {
            qform_code: 1,
            sform_code: 0,
            pixdim: [1.0, 0.5, 0.625, 2.0, 1.0, 1.0, 1.0, 1.0],
            quatern_x: 10.0,
            quatern_y: 20.0,
            quatern_z: 30.0,
            ..Default::default()
        });
        let (g, m, _) = geometry_of(&h, NiftiTransform::Itk).unwrap();
        assert_eq!(m, Method::Qform);
        assert_eq!(g.spacing, [0.5, 0.625, 2.0]);
        assert_eq!(g.origin, [-10.0, -20.0, 30.0]);
        assert_eq!(g.direction.m, [[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]]);
        // d = 1: 180° about z, the usual RAS header of an LPS (DICOM) volume.
        h.quatern[2] = 1.0;
        let (g, _, _) = geometry_of(&h, NiftiTransform::Itk).unwrap();
        assert_eq!(g.direction.m, Mat3::IDENTITY.m);
        h.pixdim[2] = f64::NAN;
        assert!(geometry_of(&h, NiftiTransform::Itk).unwrap_err().contains("pixdim[2]"));
        h.pixdim[2] = -1.0;
        assert!(geometry_of(&h, NiftiTransform::Itk).is_err());
    }
}
