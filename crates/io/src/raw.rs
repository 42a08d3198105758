//! Headerless raw volumes.
//!
//! A raw file is `header_offset` bytes of anything, then
//! `dims[0] · dims[1] · dims[2]` samples of one [`DType`](crate::DType) in one [`Endian`](crate::Endian)
//! byte order, i fastest. Nothing in the file describes it, so the caller
//! supplies [`RawOptions`] and this module checks them against the real file
//! size before allocating anything.
//!
//! The samples are streamed into the volume in chunks by
//! `stream::decode` (`crates/io/src/stream.rs`), which the NRRD, MetaImage and NIfTI loaders
//! share, so that every format maps element types to stored values the same
//! way and no loader holds the file's bytes next to the volume.

use std::path::Path;

use brickcast_core::volume::check_dims;
use brickcast_core::Geometry;

use crate::error::{Error, ErrorKind};
use crate::loaded::{Loaded, RawOptions, SourceInfo};
use crate::sample::{check_span, data_bytes};
use crate::stream::{self, stream_span, Values};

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::oracle::encode;
    use crate::sample::{DType, Endian};
    use brickcast_core::{ValueMapping, Volume, VolumeError};

    /// The shared decoder on bytes in memory, as every loader calls it.
    fn decode_samples(bytes: &[u8], dtype: DType, endian: Endian, dims: [usize; 3], geometry: Geometry) -> Result<Volume, VolumeError> {
        stream::decode_slice(bytes, dtype, endian, dims, geometry, Values::Plain)
    }

    const DIMS: [usize; 3] = [2, 2, 2];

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
}
