//! Headerless raw volumes, and the sample decoder every format shares.
//!
//! A raw file is `header_offset` bytes of anything, then
//! `dims[0] · dims[1] · dims[2]` samples of one [`DType`] in one [`Endian`]
//! byte order, i fastest. Nothing in the file describes it, so the caller
//! supplies [`RawOptions`] and this module checks them against the real file
//! size before allocating anything.
//!
//! The samples are streamed into the volume in chunks by
//! `stream::decode` (`crates/io/src/stream.rs`), which the NRRD, MetaImage and NIfTI loaders
//! share, so that every format maps element types to stored values the same
//! way and no loader holds the file's bytes next to the volume.

use std::fmt;
use std::fs::File;
use std::io::{Seek, SeekFrom};
use std::path::Path;
use std::str::FromStr;

use brickcast_core::volume::check_dims;
use brickcast_core::Geometry;

use crate::error::{Error, ErrorKind};
use crate::stream::{self, Sink, Values};
use crate::{Loaded, SourceInfo};

/// Element type of the samples in a file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DType {
    U8,
    I8,
    U16,
    I16,
    U32,
    I32,
    F32,
    F64,
}

impl DType {
    /// Every element type, in the order of the enum.
    pub const ALL: [DType; 8] = [
        DType::U8,
        DType::I8,
        DType::U16,
        DType::I16,
        DType::U32,
        DType::I32,
        DType::F32,
        DType::F64,
    ];

    /// Bytes per sample.
    pub fn size(self) -> usize {
        match self {
            DType::U8 | DType::I8 => 1,
            DType::U16 | DType::I16 => 2,
            DType::U32 | DType::I32 | DType::F32 => 4,
            DType::F64 => 8,
        }
    }

    /// The long name ("uint8", "int16", "float32", …), as in [`SourceInfo::dtype`].
    pub fn name(self) -> &'static str {
        match self {
            DType::U8 => "uint8",
            DType::I8 => "int8",
            DType::U16 => "uint16",
            DType::I16 => "int16",
            DType::U32 => "uint32",
            DType::I32 => "int32",
            DType::F32 => "float32",
            DType::F64 => "float64",
        }
    }

    /// The short name ("u8", "i16", "f32", …).
    pub fn short_name(self) -> &'static str {
        match self {
            DType::U8 => "u8",
            DType::I8 => "i8",
            DType::U16 => "u16",
            DType::I16 => "i16",
            DType::U32 => "u32",
            DType::I32 => "i32",
            DType::F32 => "f32",
            DType::F64 => "f64",
        }
    }
}

impl fmt::Display for DType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A string that names no [`DType`].
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown data type '{0}' (expected uint8, int8, uint16, int16, uint32, int32, float32 or float64, or u8, i16, f32, …)")]
pub struct ParseDTypeError(pub String);

impl FromStr for DType {
    type Err = ParseDTypeError;

    /// Accepts the long names ("uint8" … "float64") and the short ones
    /// ("u8" … "f64"), in any case.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let t = s.trim().to_ascii_lowercase();
        DType::ALL
            .into_iter()
            .find(|d| d.name() == t || d.short_name() == t)
            .ok_or_else(|| ParseDTypeError(s.to_string()))
    }
}

/// Byte order of multi-byte samples.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Endian {
    #[default]
    Little,
    Big,
}

impl fmt::Display for Endian {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Endian::Little => "little",
            Endian::Big => "big",
        })
    }
}

/// A string that names no [`Endian`].
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown byte order '{0}' (expected little or big)")]
pub struct ParseEndianError(pub String);

impl FromStr for Endian {
    type Err = ParseEndianError;

    /// Accepts "little"/"le" and "big"/"be", in any case.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "little" | "le" => Ok(Endian::Little),
            "big" | "be" => Ok(Endian::Big),
            _ => Err(ParseEndianError(s.to_string())),
        }
    }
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

/// Loads a headerless volume described by `opts`.
///
/// Checks, in order and before allocating: dims ([`check_dims`]), spacing,
/// and that `header_offset + voxels · dtype.size()` bytes exist. Reads only
/// that span, in chunks straight into the volume (peak: the volume plus one
/// chunk). The result has origin 0 and identity direction, since a raw file
/// carries no orientation.
pub fn load(path: &Path, opts: &RawOptions) -> Result<Loaded, Error> {
    let n = check_dims(opts.dims).map_err(|e| Error::new(path, ErrorKind::Volume(e)))?;
    let geometry = Geometry {
        spacing: opts.spacing,
        ..Geometry::default()
    };
    geometry.validate().map_err(|e| Error::new(path, ErrorKind::Volume(e)))?;

    let expected = data_bytes(n, opts.dtype);
    let file_len = std::fs::metadata(path).map_err(|e| Error::io(path, e))?.len();
    check_span(path, opts.header_offset, expected, file_len, || {
        format!("dims {:?} of {}", opts.dims, opts.dtype)
    })?;
    let volume = stream::decode(opts.dtype, opts.endian, opts.dims, geometry, Values::Plain, n, &mut |sink| {
        stream_span(path, opts.header_offset, expected, sink)
    })
    .map_err(|e| e.at(path))?;

    let mut notes = vec!["raw input has no orientation: origin 0, identity direction".to_string()];
    let trailing = file_len - opts.header_offset - expected;
    if trailing > 0 {
        notes.push(format!(
            "{trailing} bytes after the data were ignored (check --raw-dims and --raw-type)"
        ));
    }
    Ok(Loaded {
        volume,
        info: SourceInfo {
            format: "raw".into(),
            dtype: opts.dtype.name().into(),
            notes,
            ..SourceInfo::default()
        },
    })
}

/// Bytes taken by `voxels` samples of `dtype`. Cannot overflow: `voxels` has
/// passed [`check_dims`] (at most 2³³) and a sample is at most 8 bytes.
pub(crate) fn data_bytes(voxels: usize, dtype: DType) -> u64 {
    voxels as u64 * dtype.size() as u64
}

/// Checks that `expected` bytes starting at `offset` lie inside a file of
/// `file_len` bytes; the error states both sizes. `what` describes the data
/// ("dims [..] of int16") and is only built on failure.
pub(crate) fn check_span(path: &Path, offset: u64, expected: u64, file_len: u64, what: impl FnOnce() -> String) -> Result<(), Error> {
    if offset > file_len {
        return Err(Error::truncated(
            path,
            format!("data should start at byte {offset}, past the end of the file ({file_len} bytes)"),
        ));
    }
    let available = file_len - offset;
    if expected > available {
        return Err(Error::truncated(
            path,
            format!(
                "{} need {expected} bytes from byte {offset}, but the file has only {available} bytes there ({file_len} bytes in all)",
                what()
            ),
        ));
    }
    Ok(())
}

/// Streams exactly `len` bytes at `offset` to `sink`, in chunks. The caller
/// has checked the span against the file size with [`check_span`]; a file
/// that shrinks meanwhile is reported as truncated.
pub(crate) fn stream_span(path: &Path, offset: u64, len: u64, sink: &mut Sink<'_>) -> Result<(), Error> {
    let mut file = File::open(path).map_err(|e| Error::io(path, e))?;
    file.seek(SeekFrom::Start(offset)).map_err(|e| Error::io(path, e))?;
    let got = stream::pump(&mut file, len, sink).map_err(|(e, _)| Error::io(path, e))?;
    if got != len {
        return Err(Error::truncated(
            path,
            format!("expected {len} bytes from byte {offset}, read only {got} (did the file change?)"),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use brickcast_core::{ValueMapping, Volume, VolumeError};

    /// The shared decoder on bytes in memory, as every loader calls it.
    fn decode_samples(bytes: &[u8], dtype: DType, endian: Endian, dims: [usize; 3], geometry: Geometry) -> Result<Volume, VolumeError> {
        stream::decode_slice(bytes, dtype, endian, dims, geometry, Values::Plain)
    }

    const DIMS: [usize; 3] = [2, 2, 2];

    #[test]
    fn dtype_names_parse() {
        for d in DType::ALL {
            assert_eq!(d.name().parse::<DType>(), Ok(d));
            assert_eq!(d.short_name().parse::<DType>(), Ok(d));
            assert_eq!(d.name().to_uppercase().parse::<DType>(), Ok(d));
        }
        assert_eq!("int16".parse::<DType>(), Ok(DType::I16));
        assert_eq!("f32".parse::<DType>(), Ok(DType::F32));
        assert!("int64".parse::<DType>().is_err());
        assert!("BE".parse::<Endian>() == Ok(Endian::Big));
        assert!("middle".parse::<Endian>().is_err());
    }

    #[test]
    fn i16_matches_from_i16_in_both_byte_orders() {
        let hu: [i16; 8] = [-32768, -1024, -1, 0, 1, 3071, 32767, 5];
        let reference = Volume::from_i16(DIMS, &hu, Geometry::default()).unwrap();
        let le: Vec<u8> = hu.iter().flat_map(|v| v.to_le_bytes()).collect();
        let be: Vec<u8> = hu.iter().flat_map(|v| v.to_be_bytes()).collect();
        for (bytes, endian) in [(le, Endian::Little), (be, Endian::Big)] {
            let v = decode_samples(&bytes, DType::I16, endian, DIMS, Geometry::default()).unwrap();
            assert_eq!(v.data(), reference.data());
            assert_eq!(v.mapping(), ValueMapping::SIGNED16);
        }
    }

    #[test]
    fn every_dtype_keeps_integral_values_exact() {
        let values: [f64; 8] = [-100.0, -1.0, 0.0, 1.0, 2.0, 50.0, 100.0, 127.0];
        for d in DType::ALL {
            let vals: Vec<f64> = match d {
                DType::U8 | DType::U16 | DType::U32 => values.iter().map(|v| v + 100.0).collect(),
                _ => values.to_vec(),
            };
            for endian in [Endian::Little, Endian::Big] {
                let bytes: Vec<u8> = vals.iter().flat_map(|&v| encode(v, d, endian)).collect();
                let vol = decode_samples(&bytes, d, endian, DIMS, Geometry::default()).unwrap();
                for (n, &want) in vals.iter().enumerate() {
                    let (i, j, k) = (n % 2, (n / 2) % 2, n / 4);
                    assert_eq!(vol.value(i, j, k), want, "{d} {endian} voxel {n}");
                }
            }
        }
    }

    #[test]
    fn floats_are_quantized_with_recorded_mapping() {
        let vals = [0.0f32, 0.5, 1.0, 0.25, 0.75, 0.1, 0.2, 0.3];
        let bytes: Vec<u8> = vals.iter().flat_map(|v| v.to_be_bytes()).collect();
        let vol = decode_samples(&bytes, DType::F32, Endian::Big, DIMS, Geometry::default()).unwrap();
        assert!((vol.value(1, 0, 0) - 0.5).abs() < 1e-4);
        assert!((vol.value(0, 1, 0) - 1.0).abs() < 1e-4);
    }

    #[test]
    fn wrong_length_is_an_error_not_a_panic() {
        let r = decode_samples(&[0u8; 15], DType::I16, Endian::Little, DIMS, Geometry::default());
        assert!(matches!(r, Err(VolumeError::LengthMismatch { expected: 8, got: 7, .. })));
        let r = decode_samples(&[0u8; 8], DType::U8, Endian::Little, [1_000_000; 3], Geometry::default());
        assert!(matches!(r, Err(VolumeError::TooLarge(_))));
    }

    fn encode(v: f64, d: DType, e: Endian) -> Vec<u8> {
        let le = match d {
            DType::U8 => vec![v as u8],
            DType::I8 => vec![v as i8 as u8],
            DType::U16 => (v as u16).to_le_bytes().to_vec(),
            DType::I16 => (v as i16).to_le_bytes().to_vec(),
            DType::U32 => (v as u32).to_le_bytes().to_vec(),
            DType::I32 => (v as i32).to_le_bytes().to_vec(),
            DType::F32 => (v as f32).to_le_bytes().to_vec(),
            DType::F64 => v.to_le_bytes().to_vec(),
        };
        match e {
            Endian::Little => le,
            Endian::Big => le.into_iter().rev().collect(),
        }
    }
}
