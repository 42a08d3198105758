//! Test oracles for the sample decoders (`stream`): the decoders as they
//! were before streaming (commit c6540fb: `raw::decode_samples` and
//! `scaled::decode_scaled`, verbatim), and deterministic sample data. The
//! streamed decoder and every loader must give the same volumes, to the bit.

use brickcast_core::volume::check_dims;
use brickcast_core::{Geometry, ValueMapping, Volume, VolumeError};

use crate::sample::{DType, Endian};

pub(crate) fn decode_samples(
    bytes: &[u8],
    dtype: DType,
    endian: Endian,
    dims: [usize; 3],
    geometry: Geometry,
) -> Result<Volume, VolumeError> {
    let n = check_dims(dims)?;
    if bytes.len() != n * dtype.size() {
        return Err(VolumeError::LengthMismatch {
            dims,
            expected: n,
            got: bytes.len() / dtype.size(),
        });
    }
    match dtype {
        DType::U8 => Volume::from_u8(dims, bytes, geometry),
        DType::I8 => {
            // Flipping the sign bit adds 128 to a two's-complement byte.
            let stored = bytes.iter().map(|&b| (b ^ 0x80) as u16).collect();
            Volume::new(
                dims,
                stored,
                ValueMapping {
                    scale: 1.0,
                    offset: -128.0,
                },
                geometry,
            )
        }
        DType::U16 => Volume::new(dims, decode_u16(bytes, endian), ValueMapping::IDENTITY, geometry),
        DType::I16 => {
            // Same stored values as `Volume::from_i16` ((v as i32 + 32768) as u16
            // == bits ^ 0x8000), without an intermediate `Vec<i16>`.
            let mut stored = decode_u16(bytes, endian);
            stored.iter_mut().for_each(|s| *s ^= 0x8000);
            Volume::new(dims, stored, ValueMapping::SIGNED16, geometry)
        }
        DType::U32 => Volume::from_f64_values(dims, &wide::<4>(bytes, endian, |b| u32::from_le_bytes(b) as f64), geometry),
        DType::I32 => Volume::from_f64_values(dims, &wide::<4>(bytes, endian, |b| i32::from_le_bytes(b) as f64), geometry),
        DType::F32 => Volume::from_f64_values(dims, &wide::<4>(bytes, endian, |b| f32::from_le_bytes(b) as f64), geometry),
        DType::F64 => Volume::from_f64_values(dims, &wide::<8>(bytes, endian, f64::from_le_bytes), geometry),
    }
}

/// 16-bit words of `bytes` in `endian` order.
pub(crate) fn decode_u16(bytes: &[u8], endian: Endian) -> Vec<u16> {
    let chunks = bytes.chunks_exact(2);
    match endian {
        Endian::Little => chunks.map(|c| u16::from_le_bytes([c[0], c[1]])).collect(),
        Endian::Big => chunks.map(|c| u16::from_be_bytes([c[0], c[1]])).collect(),
    }
}

/// `N`-byte samples as f64: each chunk is put in little-endian order, then
/// `from_le` reads it.
fn wide<const N: usize>(bytes: &[u8], endian: Endian, from_le: impl Fn([u8; N]) -> f64) -> Vec<f64> {
    bytes
        .chunks_exact(N)
        .map(|c| {
            let mut a = [0u8; N];
            a.copy_from_slice(c);
            if endian == Endian::Big {
                a.reverse();
            }
            from_le(a)
        })
        .collect()
}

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

/// Deterministic pseudo-random bytes (xorshift).
pub(crate) fn noise(n: usize, seed: u64) -> Vec<u8> {
    let mut x = seed | 1;
    (0..n)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 24) as u8
        })
        .collect()
}

/// `n` samples of `dtype` in `endian` order: integral HU-like values
/// (`integral`) or fractional ones, within every type's range.
pub(crate) fn values(dtype: DType, endian: Endian, n: usize, integral: bool) -> Vec<u8> {
    let r = noise(n * 2, 99 + n as u64);
    (0..n)
        .flat_map(|i| {
            let u = u16::from_le_bytes([r[2 * i], r[2 * i + 1]]) as f64;
            let v = if integral { u % 4000.0 - 1000.0 } else { u / 37.0 - 700.0 };
            let v = match dtype {
                DType::U8 => u % 256.0,
                DType::I8 => u % 256.0 - 128.0,
                DType::U16 => u,
                DType::U32 => v + 1000.0,
                _ => v,
            };
            encode(v, dtype, endian)
        })
        .collect()
}

/// One sample `v` of `dtype` (cast as `as` casts) in `endian` byte order.
pub(crate) fn encode(v: f64, dtype: DType, endian: Endian) -> Vec<u8> {
    let le = match dtype {
        DType::U8 => vec![v as u8],
        DType::I8 => vec![v as i8 as u8],
        DType::U16 => (v as u16).to_le_bytes().to_vec(),
        DType::I16 => (v as i16).to_le_bytes().to_vec(),
        DType::U32 => (v as u32).to_le_bytes().to_vec(),
        DType::I32 => (v as i32).to_le_bytes().to_vec(),
        DType::F32 => (v as f32).to_le_bytes().to_vec(),
        DType::F64 => v.to_le_bytes().to_vec(),
    };
    match endian {
        Endian::Little => le,
        Endian::Big => le.into_iter().rev().collect(),
    }
}

/// Same dims, samples, mapping (to the bit) and geometry.
#[track_caller]
pub(crate) fn assert_same(got: &Volume, want: &Volume, what: &str) {
    assert_eq!(got.dims(), want.dims(), "{what}");
    assert_eq!(
        got.mapping().scale.to_bits(),
        want.mapping().scale.to_bits(),
        "{what}: {:?} vs {:?}",
        got.mapping(),
        want.mapping()
    );
    assert_eq!(
        got.mapping().offset.to_bits(),
        want.mapping().offset.to_bits(),
        "{what}: {:?} vs {:?}",
        got.mapping(),
        want.mapping()
    );
    assert_eq!(got.geometry(), want.geometry(), "{what}");
    assert!(got.data() == want.data(), "{what}: samples differ");
}
