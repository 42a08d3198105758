//! Scaled samples → [`Volume`]: `value = raw · slope + intercept`, as NIfTI's
//! `scl_slope`/`scl_inter` define it, kept exact wherever 16 bits allow.
//!
//! Invariant: for 8- and 16-bit integer samples every value is reproduced
//! exactly by the volume's [`ValueMapping`]; when the values are integers
//! that fit `i16` (CT in HU, however the file scaled them) the volume uses
//! [`ValueMapping::SIGNED16`], the same stored samples the DICOM loader makes,
//! so the same CT loads to identical voxels from every format. Wider integers
//! and floats go through [`Volume::from_f64_values`] (exact for integral data
//! spanning at most 65536 values, quantized otherwise).

use brickcast_core::volume::check_dims;
use brickcast_core::{Geometry, ValueMapping, Volume, VolumeError};

use crate::raw::{decode_samples, DType, Endian};

/// Decodes `bytes` (exactly `dims` samples of `dtype`, i fastest) and applies
/// `value = raw · slope + intercept`. The caller has checked that slope and
/// intercept are finite and the slope non-zero.
pub(crate) fn decode_scaled(
    bytes: &[u8],
    dtype: DType,
    endian: Endian,
    dims: [usize; 3],
    geometry: Geometry,
    slope: f64,
    intercept: f64,
) -> Result<Volume, VolumeError> {
    let unscaled = slope == 1.0 && intercept == 0.0;
    if unscaled && !matches!(dtype, DType::U8 | DType::I8 | DType::U16) {
        // i16 → SIGNED16 and the wide types → from_f64_values, as below.
        return decode_samples(bytes, dtype, endian, dims, geometry);
    }
    let n = check_dims(dims)?;
    if bytes.len() != n * dtype.size() {
        return Err(VolumeError::LengthMismatch {
            dims,
            expected: n,
            got: bytes.len() / dtype.size(),
        });
    }
    let raw16 = |c: &[u8]| match endian {
        Endian::Little => [c[0], c[1]],
        Endian::Big => [c[1], c[0]],
    };
    // Raw samples as i32, with the bias that makes them non-negative u16.
    let (raw, bias): (Vec<i32>, i32) = match dtype {
        DType::U8 => (bytes.iter().map(|&b| b as i32).collect(), 0),
        DType::I8 => (bytes.iter().map(|&b| b as i8 as i32).collect(), 128),
        DType::U16 => (bytes.chunks_exact(2).map(|c| u16::from_le_bytes(raw16(c)) as i32).collect(), 0),
        DType::I16 => (bytes.chunks_exact(2).map(|c| i16::from_le_bytes(raw16(c)) as i32).collect(), 32768),
        DType::U32 | DType::I32 | DType::F32 | DType::F64 => {
            let values: Vec<f64> = wide_values(bytes, dtype, endian).map(|v| v * slope + intercept).collect();
            return Volume::from_f64_values(dims, &values, geometry);
        }
    };
    let (lo, hi) = raw.iter().fold((i32::MAX, i32::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    let integral = intercept.fract() == 0.0 && intercept.abs() < 1e9;
    if slope == 1.0 && integral && lo as f64 + intercept >= -32768.0 && hi as f64 + intercept <= 32767.0 {
        let shift = intercept as i32 + 32768;
        let stored = raw.iter().map(|&v| (v + shift) as u16).collect();
        return Volume::new(dims, stored, ValueMapping::SIGNED16, geometry);
    }
    let stored = raw.iter().map(|&v| (v + bias) as u16).collect();
    let mapping = ValueMapping {
        scale: slope,
        offset: intercept - bias as f64 * slope,
    };
    Volume::new(dims, stored, mapping, geometry)
}

/// Samples of the 32- and 64-bit types as f64.
fn wide_values(bytes: &[u8], dtype: DType, endian: Endian) -> impl Iterator<Item = f64> + '_ {
    let size = dtype.size();
    bytes.chunks_exact(size).map(move |c| {
        let mut a = [0u8; 8];
        a[..size].copy_from_slice(c);
        if endian == Endian::Big {
            a[..size].reverse();
        }
        let w4 = [a[0], a[1], a[2], a[3]];
        match dtype {
            DType::U32 => u32::from_le_bytes(w4) as f64,
            DType::I32 => i32::from_le_bytes(w4) as f64,
            DType::F32 => f32::from_le_bytes(w4) as f64,
            _ => f64::from_le_bytes(a),
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn le16(v: &[i16]) -> Vec<u8> {
        v.iter().flat_map(|x| x.to_le_bytes()).collect()
    }

    #[test]
    fn integral_intercept_gives_signed16_hu() {
        // uint16 raw + scl_inter -1024 (a common NIfTI export of CT).
        let raw: Vec<u8> = [0u16, 1024, 2000, 4095, 0, 1, 2, 3].iter().flat_map(|x| x.to_le_bytes()).collect();
        let v = decode_scaled(&raw, DType::U16, Endian::Little, [2, 2, 2], Geometry::default(), 1.0, -1024.0).unwrap();
        assert_eq!(v.mapping(), ValueMapping::SIGNED16);
        assert_eq!(v.value(0, 0, 0), -1024.0);
        assert_eq!(v.value(1, 1, 0), 3071.0);
    }

    #[test]
    fn fractional_scaling_is_exact_through_the_mapping() {
        let raw = le16(&[-5, 0, 7, 100, -32768, 32767, 1, 2]);
        let v = decode_scaled(&raw, DType::I16, Endian::Little, [2, 2, 2], Geometry::default(), 0.25, 3.5).unwrap();
        for (n, r) in [-5i32, 0, 7, 100, -32768, 32767, 1, 2].iter().enumerate() {
            assert_eq!(v.value(n % 2, (n / 2) % 2, n / 4), *r as f64 * 0.25 + 3.5);
        }
        let be: Vec<u8> = [-5i16, 0, 7, 100, -32768, 32767, 1, 2]
            .iter()
            .flat_map(|x| x.to_be_bytes())
            .collect();
        let w = decode_scaled(&be, DType::I16, Endian::Big, [2, 2, 2], Geometry::default(), 0.25, 3.5).unwrap();
        assert_eq!(v.data(), w.data());
    }

    #[test]
    fn wide_types_are_scaled_then_stored() {
        let raw: Vec<u8> = [1.5f32, 2.5, 3.5, 4.5, 5.5, 6.5, 7.5, 8.5]
            .iter()
            .flat_map(|x| x.to_le_bytes())
            .collect();
        let v = decode_scaled(&raw, DType::F32, Endian::Little, [2, 2, 2], Geometry::default(), 2.0, 1.0).unwrap();
        assert_eq!(v.value(0, 0, 0), 4.0);
        assert_eq!(v.value(1, 1, 1), 18.0);
    }
}
