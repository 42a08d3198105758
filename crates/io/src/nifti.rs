//! NIfTI-1 in: `.nii`, `.nii.gz`, and `.hdr` + `.img` (or `.img.gz`) pairs.
//!
//! The header is parsed by the `nifti` crate; the voxels are read here, so
//! that every size is checked before anything is allocated: the data span
//! against the file size (uncompressed), or against the largest output
//! deflate can make of the compressed file (gzip: 1032 : 1), and at most one
//! frame of a 4D file is ever read.
//!
//! Geometry (NIfTI-1 §"3 methods"): the sform when `sform_code > 0`, else the
//! qform (quaternion, `pixdim[0]` = qfac) when `qform_code > 0`, else
//! `diag(pixdim)` at the origin (ANALYZE, noted). NIfTI world space is RAS;
//! brickcast's is LPS, so the first two rows of the affine are negated. The
//! affine's columns give spacing (their lengths) and direction (unit columns).
//!
//! Values: `scl_slope`/`scl_inter` when the slope is finite and non-zero
//! (a zero slope means "unscaled", per the standard), through
//! [`crate::scaled::decode_scaled`] — exact for 8/16-bit data, and HU-exact
//! (`SIGNED16`) for int16 CT with slope 1 and an integral intercept.

use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

use brickcast_core::math::{Mat3, Vec3};
use brickcast_core::volume::check_dims;
use brickcast_core::Geometry;
use nifti::{Endianness, NiftiHeader};

use crate::error::{Error, ErrorKind};
use crate::raw::{DType, Endian};
use crate::{LoadOptions, Loaded, SourceInfo};

/// Largest output deflate produces per compressed byte (RFC 1951 limit,
/// rounded up), used to refuse headers that promise more than a `.gz` holds.
pub(crate) const DEFLATE_MAX_RATIO: u64 = 1032;

/// Loads a NIfTI-1 file (`.nii`, `.nii.gz`, `.hdr`, `.img`, `.hdr.gz`, `.img.gz`).
pub fn load(path: &Path, opts: &LoadOptions) -> Result<Loaded, Error> {
    let (hdr_path, img_path) = pair_paths(path)?;
    let header = read_header(&hdr_path)?;
    let single = &header.magic == b"n+1\0";
    let img_path = if single { hdr_path.clone() } else { img_path };
    let mut notes = Vec::new();

    // Dimensions: 3D, or 4D with one frame picked; nothing above.
    let ndim = header.dim[0] as usize;
    if !(1..=7).contains(&ndim) {
        return Err(Error::invalid(&hdr_path, format!("dim[0] = {} (must be 1..7)", header.dim[0])));
    }
    let d = |i: usize| if i <= ndim { header.dim[i] as usize } else { 1 };
    if let Some(i) = (5..=ndim).find(|&i| d(i) > 1) {
        return Err(Error::unsupported(
            &hdr_path,
            format!("{ndim}-D data (dim[{i}] = {}): only 3D and 4D volumes are read", d(i)),
        ));
    }
    let dims = [d(1), d(2), d(3)];
    let frames = d(4);
    let voxels = check_dims(dims).map_err(|e| Error::new(&hdr_path, ErrorKind::Volume(e)))?;
    let frame = opts.frame.unwrap_or(0);
    if frame >= frames {
        return Err(Error::invalid(
            &hdr_path,
            format!("frame {frame} requested, but the file has {frames} volume(s)"),
        ));
    }
    if frames > 1 {
        notes.push(format!(
            "4D file with {frames} volumes: loaded volume {frame} (choose with --frame)"
        ));
    }

    let (dtype, name) = dtype_of(header.datatype).map_err(|m| Error::unsupported(&hdr_path, m))?;
    if header.bitpix as usize != dtype.size() * 8 {
        return Err(Error::invalid(
            &hdr_path,
            format!(
                "bitpix {} does not match datatype {name} ({} bits)",
                header.bitpix,
                dtype.size() * 8
            ),
        ));
    }
    let endian = match header.endianness {
        Endianness::Little => Endian::Little,
        Endianness::Big => Endian::Big,
    };

    // Where the voxels start, and how many bytes one frame takes.
    let offset = if single {
        let o = header.vox_offset;
        if !o.is_finite() || o < 348.0 || o.fract() != 0.0 {
            return Err(Error::invalid(&hdr_path, format!("vox_offset {o} (must be an integer ≥ 348)")));
        }
        o as u64
    } else {
        // In a pair the .img holds only voxels; vox_offset may skip a prefix.
        let o = header.vox_offset;
        if o.is_finite() && o >= 0.0 && o.fract() == 0.0 {
            o as u64
        } else {
            0
        }
    };
    let frame_bytes = voxels as u64 * dtype.size() as u64;
    let start = offset + frame as u64 * frame_bytes;
    let bytes = read_voxels(&img_path, start, frame_bytes, dims, frames, name)?;

    // Scaling, then geometry.
    let (slope, inter) = (header.scl_slope as f64, header.scl_inter as f64);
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
    let (geometry, method) = geometry_of(&header).map_err(|m| Error::invalid(&hdr_path, m))?;
    notes.push(format!("geometry from the {method} (RAS converted to LPS)"));
    let volume = crate::scaled::decode_scaled(&bytes, dtype, endian, dims, geometry, slope, inter)
        .map_err(|e| Error::new(&hdr_path, ErrorKind::Volume(e)))?;
    drop(bytes);
    let description = String::from_utf8_lossy(&header.descrip).trim_end_matches('\0').trim().to_string();
    Ok(Loaded {
        volume,
        info: SourceInfo {
            format: "nifti".into(),
            dtype: name.into(),
            modality: None,
            description: (!description.is_empty()).then_some(description),
            has_patient_orientation: method != "pixdim",
            notes,
        },
    })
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

fn is_gz(path: &Path) -> bool {
    let mut magic = [0u8; 2];
    File::open(path).and_then(|mut f| f.read_exact(&mut magic)).is_ok() && magic == [0x1f, 0x8b]
}

fn open_maybe_gz(path: &Path) -> Result<Box<dyn Read>, Error> {
    let f = BufReader::new(File::open(path).map_err(|e| Error::io(path, e))?);
    Ok(if is_gz(path) {
        Box::new(flate2::bufread::MultiGzDecoder::new(f))
    } else {
        Box::new(f)
    })
}

fn read_header(path: &Path) -> Result<NiftiHeader, Error> {
    let mut r = open_maybe_gz(path)?;
    let mut raw = [0u8; 348];
    let mut n = 0;
    while n < raw.len() {
        match r.read(&mut raw[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) => return Err(Error::invalid(path, format!("cannot read the header: {e}"))),
        }
    }
    if n >= 4 && matches!(i32::from_le_bytes([raw[0], raw[1], raw[2], raw[3]]), 540 | 469_893_120) {
        return Err(Error::unsupported(path, "NIfTI-2 (540-byte header); only NIfTI-1 is read"));
    }
    if n < 348 {
        return Err(Error::truncated(path, format!("a NIfTI-1 header has 348 bytes, the file has {n}")));
    }
    if !matches!(&raw[344..348], b"n+1\0" | b"ni1\0") {
        return Err(Error::unsupported(
            path,
            "no NIfTI-1 magic ('n+1' or 'ni1' at byte 344): plain ANALYZE 7.5 is not read",
        ));
    }
    NiftiHeader::from_reader(&raw[..]).map_err(|e| Error::invalid(path, format!("NIfTI header: {e}")))
}

/// Reads the `len` bytes at `start` of the (possibly gzipped) image file.
fn read_voxels(path: &Path, start: u64, len: u64, dims: [usize; 3], frames: usize, dtype: &str) -> Result<Vec<u8>, Error> {
    let file_len = std::fs::metadata(path).map_err(|e| Error::io(path, e))?.len();
    let what = || format!("dims {dims:?} × {frames} volume(s) of {dtype}");
    if !is_gz(path) {
        crate::raw::check_span(path, start, len, file_len, what)?;
        return crate::raw::read_span(path, start, len);
    }
    // gzip: refuse a promise the compressed size cannot keep, then stream.
    let need = start + len;
    if need > file_len.saturating_mul(DEFLATE_MAX_RATIO) + 4096 {
        return Err(Error::truncated(
            path,
            format!(
                "{} need {need} bytes uncompressed, more than {file_len} compressed bytes can hold (deflate expands at most {DEFLATE_MAX_RATIO}×)",
                what()
            ),
        ));
    }
    let cap = usize::try_from(len).map_err(|_| Error::unsupported(path, format!("{len} bytes do not fit in memory")))?;
    let mut r = open_maybe_gz(path)?;
    let skipped = std::io::copy(&mut (&mut r).take(start), &mut std::io::sink()).map_err(|e| gz_error(path, e))?;
    if skipped < start {
        return Err(Error::truncated(
            path,
            format!("the decompressed file ends at byte {skipped}, before the voxels at {start}"),
        ));
    }
    let mut bytes = Vec::with_capacity(cap);
    r.take(len).read_to_end(&mut bytes).map_err(|e| gz_error(path, e))?;
    if bytes.len() as u64 != len {
        return Err(Error::truncated(
            path,
            format!(
                "{} need {len} bytes from byte {start}, the decompressed file has only {}",
                what(),
                bytes.len()
            ),
        ));
    }
    Ok(bytes)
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

/// World (LPS) geometry and the method it came from ("sform", "qform", "pixdim").
fn geometry_of(h: &NiftiHeader) -> Result<(Geometry, &'static str), String> {
    let (linear, origin, method) = if h.sform_code > 0 {
        let r = [h.srow_x, h.srow_y, h.srow_z].map(|row| row.map(|v| v as f64));
        let m = Mat3 {
            m: [
                [r[0][0], r[0][1], r[0][2]],
                [r[1][0], r[1][1], r[1][2]],
                [r[2][0], r[2][1], r[2][2]],
            ],
        };
        (m, [r[0][3], r[1][3], r[2][3]], "sform")
    } else if h.qform_code > 0 {
        let spacing = pixdim(h)?;
        let (b, c, d) = (h.quatern_b as f64, h.quatern_c as f64, h.quatern_d as f64);
        // a is implied by unit length; rounding can push b²+c²+d² a hair past 1.
        let a = (1.0 - (b * b + c * c + d * d)).max(0.0).sqrt();
        let rot = [
            [a * a + b * b - c * c - d * d, 2.0 * (b * c - a * d), 2.0 * (b * d + a * c)],
            [2.0 * (b * c + a * d), a * a + c * c - b * b - d * d, 2.0 * (c * d - a * b)],
            [2.0 * (b * d - a * c), 2.0 * (c * d + a * b), a * a + d * d - c * c - b * b],
        ];
        let qfac = if h.pixdim[0] < 0.0 { -1.0 } else { 1.0 };
        let s = [spacing[0], spacing[1], spacing[2] * qfac];
        let m = Mat3 {
            m: rot.map(|row| [row[0] * s[0], row[1] * s[1], row[2] * s[2]]),
        };
        (m, [h.quatern_x as f64, h.quatern_y as f64, h.quatern_z as f64], "qform")
    } else {
        (Mat3::diag(pixdim(h)?), [0.0; 3], "pixdim")
    };
    // RAS → LPS: negate x and y of every column and of the origin (`+ 0.0`
    // turns the -0.0 of a negated zero into 0.0, for tidy printing).
    let flip = |v: Vec3| Vec3::new(-v.x + 0.0, -v.y + 0.0, v.z);
    let cols = [0, 1, 2].map(|i| flip(linear.col(i)));
    let spacing = cols.map(|c| c.length());
    if let Some(i) = (0..3).find(|&i| !spacing[i].is_finite() || spacing[i] <= 0.0) {
        return Err(format!(
            "the {method} gives axis {i} a spacing of {} (must be finite and > 0)",
            spacing[i]
        ));
    }
    let geometry = Geometry {
        spacing,
        origin: [-origin[0] + 0.0, -origin[1] + 0.0, origin[2]],
        direction: Mat3::from_cols(cols[0].normalized(), cols[1].normalized(), cols[2].normalized()),
    };
    geometry.validate().map_err(|e| format!("{method}: {e}"))?;
    Ok((geometry, method))
}

fn pixdim(h: &NiftiHeader) -> Result<[f64; 3], String> {
    let p = [h.pixdim[1] as f64, h.pixdim[2] as f64, h.pixdim[3] as f64];
    if let Some(i) = (0..3).find(|&i| !p[i].is_finite() || p[i] <= 0.0) {
        return Err(format!("pixdim[{}] = {} (spacing must be finite and > 0)", i + 1, p[i]));
    }
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn datatypes_map_or_name_the_problem() {
        assert_eq!(dtype_of(4).unwrap().0, DType::I16);
        assert!(dtype_of(128).unwrap_err().contains("RGB"));
        assert!(dtype_of(99).unwrap_err().contains("99"));
    }

    #[test]
    fn qform_identity_quaternion_is_ras_to_lps_flip() {
        let mut h = NiftiHeader {
            qform_code: 1,
            sform_code: 0,
            pixdim: [1.0, 0.5, 0.625, 2.0, 1.0, 1.0, 1.0, 1.0],
            quatern_x: 10.0,
            quatern_y: 20.0,
            quatern_z: 30.0,
            ..Default::default()
        };
        let (g, m) = geometry_of(&h).unwrap();
        assert_eq!(m, "qform");
        assert_eq!(g.spacing, [0.5, 0.625, 2.0]);
        assert_eq!(g.origin, [-10.0, -20.0, 30.0]);
        assert_eq!(g.direction.m, [[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]]);
        // d = 1: 180° about z, the usual RAS header of an LPS (DICOM) volume.
        h.quatern_d = 1.0;
        let (g, _) = geometry_of(&h).unwrap();
        assert_eq!(g.direction.m, Mat3::IDENTITY.m);
        h.pixdim[2] = f32::NAN;
        assert!(geometry_of(&h).unwrap_err().contains("pixdim[2]"));
        h.pixdim[2] = -1.0;
        assert!(geometry_of(&h).is_err());
    }
}
