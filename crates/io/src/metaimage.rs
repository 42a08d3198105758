//! MetaImage in (ITK's MetaIO): `.mhd` + a data file (raw or zlib), or `.mha`
//! with the data after the header (`ElementDataFile = LOCAL`).
//!
//! Invariant: the header is parsed completely and checked (dims, type,
//! spacing, direction, data span against the file size — or, for
//! `CompressedData = True`, the expected size against the most zlib can
//! inflate the compressed bytes to) before the voxel buffer is allocated.
//! The voxels of the frame are then streamed in chunks (from the file or
//! through the zlib decoder) straight into the volume's samples
//! (`crates/io/src/stream.rs`): the peak is the volume plus one chunk; float and
//! 32-bit data are read (or inflated) twice, a range scan first.
//!
//! Geometry, as ITK reads it (`itkMetaImageIO.cxx`): `TransformMatrix` (alias
//! `Rotation`, `Orientation`) lists the direction matrix **column by
//! column**: its first three numbers are the world direction of the i axis,
//! and so on (ITK writes `direction[row][col]` at `col·3 + row`); `Offset`
//! (alias `Origin`, `Position`) is the centre of voxel (0,0,0);
//! `ElementSpacing` (else `ElementSize`) the spacing. World space is LPS, as
//! in ITK, so nothing is flipped. `AnatomicalOrientation` names, per axis,
//! the side it starts from, so ITK's "RAI" (what it writes for an identity
//! direction) means axes towards L, P, S: LPS. ITK itself ignores that key
//! when reading; we use it only when the file has no `TransformMatrix` (and
//! say so), instead of assuming the identity.
//!
//! Not read: `ElementDataFile = LIST` or file patterns (one file per slice),
//! `ElementNumberOfChannels > 1`, `MET_LONG_LONG`/`MET_ULONG_LONG`.

use std::collections::HashMap;
use std::io::Read;
use std::path::{Path, PathBuf};

use brickcast_core::math::{Mat3, Vec3};
use brickcast_core::volume::check_dims;
use brickcast_core::Geometry;

use crate::compress::{inflate_bound, DEFLATE_MAX_RATIO};
use crate::error::{Error, ErrorKind};
use crate::loaded::{LoadOptions, Loaded, SourceInfo};
use crate::sample::{check_span, DType, Endian};
use crate::stream::{self, stream_span, Sink, Values};

/// Longest header accepted (a MetaImage header is a few hundred bytes).
const MAX_HEADER: usize = 64 * 1024;

/// Loads a `.mhd` or `.mha` file.
pub fn load(path: &Path, opts: &LoadOptions) -> Result<Loaded, Error> {
    let (h, header_len) = Header::read(path)?;
    let mut notes = Vec::new();
    let layout = Layout::of(&h, opts, &mut notes)?;
    let (geometry, oriented) = geometry_of(&h, layout.ndims, &mut notes)?;
    let (data_path, local) = data_path(&h)?;
    let span = layout.span(&h, &data_path, local, header_len)?;
    let frame_bytes = layout.frame_bytes();
    let values = Values::Scaled {
        slope: 1.0,
        intercept: 0.0,
    };
    let volume = stream::decode(
        layout.dtype,
        layout.endian,
        layout.dims,
        geometry,
        values,
        layout.voxels,
        &mut |sink| match span {
            Span::Zlib { start, stored, skip } => inflate_frame(&data_path, start, stored, skip, frame_bytes, sink),
            Span::Raw { start } => stream_span(&data_path, start, frame_bytes, sink),
        },
    )
    .map_err(|e| e.at(path))?;
    Ok(Loaded {
        volume,
        info: SourceInfo {
            format: "metaimage".into(),
            dtype: layout.type_name,
            modality: h.get("Modality").map(|m| m.trim_start_matches("MET_MOD_").to_string()),
            description: h.get("Comment").map(str::to_string),
            has_patient_orientation: oriented,
            notes,
        },
    })
}

/// What the samples are: dims, the frame picked, element type, byte order.
struct Layout {
    ndims: usize,
    dim_size: Vec<usize>,
    dims: [usize; 3],
    voxels: usize,
    /// Volumes in the file (the 4th DimSize, else 1).
    frames: usize,
    frame: usize,
    dtype: DType,
    type_name: String,
    endian: Endian,
}

impl Layout {
    fn of(h: &Header, opts: &LoadOptions, notes: &mut Vec<String>) -> Result<Layout, Error> {
        let path = h.path.as_path();
        let inv = |m: String| Error::invalid(path, m);
        if let Some(t) = h.get("ObjectType") {
            if !t.eq_ignore_ascii_case("Image") {
                return Err(Error::unsupported(path, format!("ObjectType {t} (only Image is read)")));
            }
        }
        let ndims: usize = h.parse("NDims")?.ok_or_else(|| inv("no NDims".into()))?;
        if !(2..=4).contains(&ndims) {
            return Err(Error::unsupported(path, format!("NDims {ndims} (2, 3 or 4 are read)")));
        }
        let dim_size: Vec<usize> = h.list("DimSize")?.ok_or_else(|| inv("no DimSize".into()))?;
        if dim_size.len() != ndims {
            return Err(inv(format!("DimSize has {} values for NDims {ndims}", dim_size.len())));
        }
        let dims = [dim_size[0], dim_size[1], *dim_size.get(2).unwrap_or(&1)];
        let frames = *dim_size.get(3).unwrap_or(&1);
        let voxels = check_dims(dims).map_err(|e| Error::new(path, ErrorKind::Volume(e)))?;
        let frame = opts.frame.unwrap_or(0);
        if frame >= frames.max(1) {
            return Err(inv(format!("frame {frame} requested, but the file has {frames} volume(s)")));
        }
        if frames > 1 {
            notes.push(format!(
                "4D file with {frames} volumes: loaded volume {frame} (choose with --frame)"
            ));
        }
        if let Some(c) = h.parse::<usize>("ElementNumberOfChannels")? {
            if c != 1 {
                return Err(Error::unsupported(
                    path,
                    format!("ElementNumberOfChannels {c} (only scalar images)"),
                ));
            }
        }
        let type_name = h.get("ElementType").ok_or_else(|| inv("no ElementType".into()))?;
        let dtype = dtype_of(type_name).map_err(|m| Error::unsupported(path, m))?;
        let msb = h
            .flag("BinaryDataByteOrderMSB")?
            .or(h.flag("ElementByteOrderMSB")?)
            .unwrap_or(false);
        let endian = if msb { Endian::Big } else { Endian::Little };
        if h.flag("BinaryData")? == Some(false) {
            return Err(Error::unsupported(path, "BinaryData = False (ASCII voxels)"));
        }
        Ok(Layout {
            ndims,
            dim_size,
            dims,
            voxels,
            frames,
            frame,
            dtype,
            type_name: type_name.to_string(),
            endian,
        })
    }

    fn frame_bytes(&self) -> u64 {
        self.voxels as u64 * self.dtype.size() as u64
    }

    /// Where the frame's bytes are, checked against the file (or what its
    /// compressed bytes can inflate to) before anything is allocated.
    fn span(&self, h: &Header, data_path: &Path, local: bool, header_len: u64) -> Result<Span, Error> {
        let (dim_size, frame_bytes) = (&self.dim_size, self.frame_bytes());
        // Checked: the 4th DimSize is not bounded by check_dims (an overflow
        // found while writing the fuzz targets: DimSize 4 3 2 18446744073709551615).
        let total = frame_bytes
            .checked_mul(self.frames.max(1) as u64)
            .ok_or_else(|| Error::invalid(&h.path, format!("DimSize {dim_size:?}: more volumes than any file can hold")))?;
        let file_len = std::fs::metadata(data_path).map_err(|e| Error::io(data_path, e))?.len();
        let compressed = h.flag("CompressedData")?.unwrap_or(false);
        let header_size: Option<i64> = h.parse("HeaderSize")?;
        let what = || format!("DimSize {dim_size:?} of {}", self.type_name);
        let skip = self.frame as u64 * frame_bytes;
        if compressed {
            let start = if local {
                header_len
            } else {
                header_size.filter(|&s| s > 0).unwrap_or(0) as u64
            };
            let stored = file_len.saturating_sub(start);
            let stored = match h.parse::<u64>("CompressedDataSize")? {
                Some(n) if n <= stored => n,
                Some(n) => {
                    return Err(Error::truncated(
                        data_path,
                        format!("CompressedDataSize {n} but only {stored} bytes follow"),
                    ))
                }
                None => stored,
            };
            if total > inflate_bound(stored) {
                return Err(Error::truncated(
                    data_path,
                    format!(
                        "{} need {total} bytes, more than {stored} compressed bytes can inflate to (zlib expands at most {DEFLATE_MAX_RATIO}×)",
                        what()
                    ),
                ));
            }
            return Ok(Span::Zlib { start, stored, skip });
        }
        let start = match (local, header_size) {
            (true, _) => header_len,
            // HeaderSize = -1: the data are the last bytes of the file.
            (false, Some(-1)) => file_len
                .checked_sub(total)
                .ok_or_else(|| Error::truncated(data_path, format!("{} need {total} bytes, the file has {file_len}", what())))?,
            (false, Some(s)) if s >= 0 => s as u64,
            (false, Some(s)) => return Err(Error::invalid(&h.path, format!("HeaderSize {s} (must be ≥ 0 or -1)"))),
            (false, None) => 0,
        };
        let start = start + skip;
        check_span(data_path, start, frame_bytes, file_len, what)?;
        Ok(Span::Raw { start })
    }
}

/// Spacing, origin and direction (see the module doc), and whether the file
/// gave an orientation.
fn geometry_of(h: &Header, ndims: usize, notes: &mut Vec<String>) -> Result<(Geometry, bool), Error> {
    let path = h.path.as_path();
    let inv = |m: String| Error::invalid(path, m);
    let n3 = ndims.min(3);
    let pad = |v: Vec<f64>, fill: f64| -> [f64; 3] { [0, 1, 2].map(|i| if i < n3 { v[i] } else { fill }) };
    let spacing = match h.list_f64_any(&["ElementSpacing", "ElementSize"], ndims)? {
        Some(v) => pad(v, 1.0),
        None => {
            notes.push("no ElementSpacing: 1 mm assumed".into());
            [1.0; 3]
        }
    };
    if let Some(i) = (0..3).find(|&i| !spacing[i].is_finite() || spacing[i] <= 0.0) {
        return Err(inv(format!("ElementSpacing {} on axis {i} (must be finite and > 0)", spacing[i])));
    }
    let origin = h
        .list_f64_any(&["Offset", "Origin", "Position"], ndims)?
        .map(|v| pad(v, 0.0))
        .unwrap_or([0.0; 3]);
    let matrix = h.list_f64_any(&["TransformMatrix", "Rotation", "Orientation"], ndims * ndims)?;
    let orientation = h.get("AnatomicalOrientation");
    let (direction, oriented) = match (matrix, orientation) {
        (Some(m), _) => {
            // Column-major: the numbers k·n .. k·n+n are the direction of axis k.
            let col = |k: usize| {
                if k < n3 {
                    Vec3::new(m[k * ndims], m[k * ndims + 1], if n3 > 2 { m[k * ndims + 2] } else { 0.0 })
                } else {
                    Vec3::new(0.0, 0.0, 1.0)
                }
            };
            (Mat3::from_cols(col(0), col(1), col(2)), true)
        }
        (None, Some(code)) if !code.starts_with('?') => {
            let d = from_orientation_code(code).map_err(inv)?;
            notes.push(format!("direction from AnatomicalOrientation {code} (no TransformMatrix)"));
            (d, true)
        }
        _ => (Mat3::IDENTITY, false),
    };
    let geometry = Geometry {
        spacing,
        origin,
        direction,
    };
    geometry.validate().map_err(|e| Error::new(path, ErrorKind::Volume(e)))?;
    Ok((geometry, oriented))
}

/// The file holding the voxels, and whether it is the header file (`LOCAL`).
fn data_path(h: &Header) -> Result<(PathBuf, bool), Error> {
    let path = h.path.as_path();
    let data_file = h.get("ElementDataFile").ok_or_else(|| Error::invalid(path, "no ElementDataFile"))?;
    if data_file.eq_ignore_ascii_case("LOCAL") {
        return Ok((path.to_path_buf(), true));
    }
    if data_file.eq_ignore_ascii_case("LIST") || data_file.contains('%') || data_file.contains(' ') {
        return Err(Error::unsupported(
            path,
            format!("ElementDataFile {data_file} (one file per slice)"),
        ));
    }
    let p = PathBuf::from(data_file);
    Ok((
        if p.is_absolute() {
            p
        } else {
            path.parent().unwrap_or(Path::new(".")).join(p)
        },
        false,
    ))
}

/// Where a frame's bytes are in the data file.
#[derive(Clone, Copy)]
enum Span {
    /// Uncompressed, from byte `start`.
    Raw { start: u64 },
    /// The zlib stream of `stored` bytes at `start`; the frame is `skip`
    /// bytes into its output.
    Zlib { start: u64, stored: u64, skip: u64 },
}

/// Inflates the zlib stream of `stored` bytes at `start` and streams the
/// `len` bytes at `skip` of its output (one frame) to `sink`.
fn inflate_frame(path: &Path, start: u64, stored: u64, skip: u64, len: u64, sink: &mut Sink<'_>) -> Result<(), Error> {
    use std::io::{Seek, SeekFrom};
    let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    f.seek(SeekFrom::Start(start)).map_err(|e| Error::io(path, e))?;
    let mut z = flate2::read::ZlibDecoder::new(std::io::BufReader::new(f.take(stored)));
    let bad = |e: std::io::Error| Error::invalid(path, format!("corrupt zlib data: {e}"));
    let skipped = std::io::copy(&mut (&mut z).take(skip), &mut std::io::sink()).map_err(bad)?;
    // A short stream is reported below, with what it held.
    let got = if skipped == skip {
        stream::pump(&mut z, len, sink).map_err(|(e, _)| bad(e))?
    } else {
        0
    };
    if skipped != skip || got != len {
        return Err(Error::truncated(
            path,
            format!(
                "the compressed data inflate to {} bytes, the header needs {}",
                skipped + got,
                skip + len
            ),
        ));
    }
    Ok(())
}

/// ITK element type names → brickcast's.
fn dtype_of(name: &str) -> Result<DType, String> {
    Ok(match name {
        "MET_UCHAR" => DType::U8,
        "MET_CHAR" => DType::I8,
        "MET_SHORT" => DType::I16,
        "MET_USHORT" => DType::U16,
        // MetaIO's LONG is 32 bits (LONG_LONG is 64).
        "MET_INT" | "MET_LONG" => DType::I32,
        "MET_UINT" | "MET_ULONG" => DType::U32,
        "MET_FLOAT" => DType::F32,
        "MET_DOUBLE" => DType::F64,
        "MET_LONG_LONG" | "MET_ULONG_LONG" => return Err(format!("ElementType {name} (64-bit integers)")),
        other => return Err(format!("ElementType {other}")),
    })
}

/// Direction columns from a code like "RAI": each letter is the side the
/// axis starts from, so the axis points to the opposite side (in LPS).
fn from_orientation_code(code: &str) -> Result<Mat3, String> {
    let axis = |c: char| -> Option<Vec3> {
        Some(match c.to_ascii_uppercase() {
            'R' => Vec3::new(1.0, 0.0, 0.0),
            'L' => Vec3::new(-1.0, 0.0, 0.0),
            'A' => Vec3::new(0.0, 1.0, 0.0),
            'P' => Vec3::new(0.0, -1.0, 0.0),
            'I' => Vec3::new(0.0, 0.0, 1.0),
            'S' => Vec3::new(0.0, 0.0, -1.0),
            _ => return None,
        })
    };
    let cols: Vec<Vec3> = code.chars().filter_map(axis).collect();
    if cols.len() != 3 || code.chars().count() != 3 {
        return Err(format!("AnatomicalOrientation {code} is not three of R/L, A/P, I/S"));
    }
    let m = Mat3::from_cols(cols[0], cols[1], cols[2]);
    if m.determinant().abs() < 0.5 {
        return Err(format!("AnatomicalOrientation {code} names an axis twice"));
    }
    Ok(m)
}

/// The `Key = Value` lines of a header, and helpers that name the key on error.
struct Header {
    path: PathBuf,
    fields: HashMap<String, String>,
}

impl Header {
    /// Reads lines up to and including `ElementDataFile` (always the last
    /// key); returns the header and its length in bytes.
    fn read(path: &Path) -> Result<(Header, u64), Error> {
        let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        let mut buf = Vec::with_capacity(4096);
        (&mut f)
            .take(MAX_HEADER as u64)
            .read_to_end(&mut buf)
            .map_err(|e| Error::io(path, e))?;
        let mut fields = HashMap::new();
        let mut pos = 0usize;
        let mut done = false;
        while pos < buf.len() {
            let end = buf[pos..]
                .iter()
                .position(|&b| b == b'\n')
                .map(|e| pos + e + 1)
                .unwrap_or(buf.len());
            let line = &buf[pos..end];
            pos = end;
            let Ok(line) = std::str::from_utf8(line) else {
                return Err(Error::invalid(path, "the header is not text (is this a MetaImage file?)"));
            };
            let line = line.trim();
            if line.is_empty() {
                continue;
            }
            let Some((k, v)) = line.split_once('=') else {
                return Err(Error::invalid(path, format!("header line without '=': {line:?}")));
            };
            // Keys are matched case-insensitively, by their usual spelling.
            let key = canonical_key(k.trim());
            fields.insert(key.clone(), v.trim().to_string());
            if key == "ElementDataFile" {
                done = true;
                break;
            }
        }
        if !done {
            return Err(Error::invalid(
                path,
                format!(
                    "no ElementDataFile line within the first {} bytes",
                    MAX_HEADER.min(buf.len().max(1))
                ),
            ));
        }
        Ok((
            Header {
                path: path.to_path_buf(),
                fields,
            },
            pos as u64,
        ))
    }

    fn get(&self, key: &str) -> Option<&str> {
        self.fields.get(key).map(String::as_str)
    }

    fn parse<T: std::str::FromStr>(&self, key: &str) -> Result<Option<T>, Error> {
        self.get(key)
            .map(|v| {
                v.parse::<T>()
                    .map_err(|_| Error::invalid(&self.path, format!("{key} = {v} is not a valid number")))
            })
            .transpose()
    }

    fn list<T: std::str::FromStr>(&self, key: &str) -> Result<Option<Vec<T>>, Error> {
        self.get(key)
            .map(|v| {
                v.split_whitespace()
                    .map(|x| {
                        x.parse::<T>()
                            .map_err(|_| Error::invalid(&self.path, format!("{key} = {v}: '{x}' is not a valid number")))
                    })
                    .collect()
            })
            .transpose()
    }

    /// The first of `keys` present, as exactly `n` finite-or-not floats.
    fn list_f64_any(&self, keys: &[&str], n: usize) -> Result<Option<Vec<f64>>, Error> {
        for k in keys {
            if let Some(v) = self.list::<f64>(k)? {
                if v.len() != n {
                    return Err(Error::invalid(&self.path, format!("{k} has {} values, expected {n}", v.len())));
                }
                return Ok(Some(v));
            }
        }
        Ok(None)
    }

    fn flag(&self, key: &str) -> Result<Option<bool>, Error> {
        self.get(key)
            .map(|v| match v.to_ascii_lowercase().as_str() {
                "true" | "1" => Ok(true),
                "false" | "0" => Ok(false),
                _ => Err(Error::invalid(&self.path, format!("{key} = {v} (expected True or False)"))),
            })
            .transpose()
    }
}

fn canonical_key(k: &str) -> String {
    const KEYS: [&str; 24] = [
        "ObjectType",
        "ObjectSubType",
        "NDims",
        "DimSize",
        "ElementType",
        "ElementSpacing",
        "ElementSize",
        "Offset",
        "Origin",
        "Position",
        "TransformMatrix",
        "Rotation",
        "Orientation",
        "AnatomicalOrientation",
        "CenterOfRotation",
        "ElementNumberOfChannels",
        "BinaryData",
        "BinaryDataByteOrderMSB",
        "ElementByteOrderMSB",
        "CompressedData",
        "CompressedDataSize",
        "HeaderSize",
        "ElementDataFile",
        "Modality",
    ];
    KEYS.iter()
        .find(|c| c.eq_ignore_ascii_case(k))
        .map_or_else(|| k.to_string(), |c| c.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orientation_codes() {
        assert_eq!(from_orientation_code("RAI").unwrap(), Mat3::IDENTITY);
        let lps = from_orientation_code("LPS").unwrap();
        assert_eq!(lps.m, [[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]);
        assert!(from_orientation_code("RRI").is_err());
        assert!(from_orientation_code("RA").is_err());
    }

    #[test]
    fn element_types() {
        assert_eq!(dtype_of("MET_SHORT").unwrap(), DType::I16);
        assert!(dtype_of("MET_LONG_LONG").is_err());
        assert!(dtype_of("MET_FOO").unwrap_err().contains("MET_FOO"));
    }
}
