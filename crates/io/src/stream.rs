//! Sample bytes → stored `u16` samples, streamed: the one place where element
//! types become stored values, shared by every loader except DICOM.
//!
//! A loader describes its data as a *pass*: a function that reads the sample
//! bytes once, from the file or through a decompressor, in bounded chunks
//! ([`chunk_bytes`], 1 MiB), and hands each chunk to a sink. [`decode`] runs
//! the pass and converts every chunk straight into the volume's preallocated
//! sample buffer, so the file's bytes are never all in memory next to the
//! volume. Chunks may end anywhere, also inside a sample: the bytes of a
//! sample split between two chunks are carried over.
//!
//! Stored values and mappings per element type ([`Values::Plain`], the raw
//! and NRRD loaders):
//!
//! | dtype | stored | mapping |
//! | --- | --- | --- |
//! | u8, u16 | the value | [`ValueMapping::IDENTITY`] |
//! | i16 | value + 32768 | [`ValueMapping::SIGNED16`] (as [`Volume::from_i16`]: HU exact) |
//! | i8 | value + 128 | scale 1, offset −128 (exact) |
//! | u32, i32, f32, f64 | as [`Volume::from_f64_values`] | exact for integral data spanning ≤ 65536 values, quantized otherwise |
//!
//! [`Values::Scaled`] (NIfTI's `scl_slope`/`scl_inter`, MetaImage) applies
//! `value = raw · slope + intercept` with the rules of [`crate::scaled`].
//!
//! Peak memory: the volume (2 bytes a voxel) plus one chunk. The 8- and
//! 16-bit types take one pass. The wide types (u32, i32, f32, f64) need
//! their value range before the first sample can be stored, so they take two
//! passes: a scan for the range, then the conversion (the file is read twice,
//! a compressed one decompressed twice; the peak stays the volume plus one
//! chunk).

use std::cell::Cell;
use std::io::{self, Read};
use std::path::Path;

use brickcast_core::volume::{check_dims, RangeScan};
use brickcast_core::{Geometry, ValueMapping, Volume, VolumeError};

use crate::error::{Error, ErrorKind};
use crate::raw::{DType, Endian};

/// Bytes read per chunk: big enough for full-speed reads and inflation,
/// small next to any volume worth streaming (and it stays in L2).
pub(crate) const CHUNK_BYTES: usize = 1 << 20;

thread_local! {
    static CHUNK: Cell<usize> = const { Cell::new(CHUNK_BYTES) };
}

/// The chunk size in force on this thread ([`CHUNK_BYTES`] unless a test
/// changed it).
pub(crate) fn chunk_bytes() -> usize {
    CHUNK.with(Cell::get)
}

/// Runs `f` with reads of at most `n` bytes (≥ 1), so tests can put chunk
/// boundaries anywhere, also inside samples.
#[cfg(test)]
pub(crate) fn with_chunk_bytes<T>(n: usize, f: impl FnOnce() -> T) -> T {
    let old = CHUNK.with(|c| c.replace(n.max(1)));
    let r = f();
    CHUNK.with(|c| c.set(old));
    r
}

/// Receives the sample bytes of one pass, in order, in chunks of any size.
pub(crate) type Sink<'a> = dyn FnMut(&[u8]) + 'a;

/// Reads up to `len` bytes from `r`, at most [`chunk_bytes`] at a time, and
/// hands every read to `sink`. Returns the bytes read: fewer than `len` only
/// when the input ends first. A read error comes with the bytes read before it.
pub(crate) fn pump(r: &mut dyn Read, len: u64, sink: &mut Sink<'_>) -> Result<u64, (io::Error, u64)> {
    let size = (chunk_bytes() as u64).min(len).max(1) as usize;
    let mut buf = vec![0u8; size];
    let mut got = 0u64;
    while got < len {
        let want = (len - got).min(size as u64) as usize;
        match r.read(&mut buf[..want]) {
            Ok(0) => break,
            Ok(n) => {
                sink(&buf[..n]);
                got += n as u64;
            }
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err((e, got)),
        }
    }
    Ok(got)
}

/// Hands `bytes` to `sink` in chunks of [`chunk_bytes`] (for data that is
/// already in memory, such as decoded NRRD text).
pub(crate) fn feed(bytes: &[u8], sink: &mut Sink<'_>) {
    bytes.chunks(chunk_bytes()).for_each(sink);
}

/// How file samples become data values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Values {
    /// The element type's own values, stored per the table in the module doc.
    Plain,
    /// `u16` words that already are stored values, with this mapping (NRRD
    /// written by brickcast with a non-trivial mapping).
    Stored(ValueMapping),
    /// `value = raw · slope + intercept` ([`crate::scaled`]'s rules). The
    /// caller has checked both are finite and the slope non-zero.
    Scaled { slope: f64, intercept: f64 },
}

/// Why [`decode`] failed: the pass (an error naming its file), or the
/// samples do not make a volume.
#[derive(Debug)]
pub(crate) enum Failed {
    Read(Error),
    Volume(VolumeError),
}

impl Failed {
    /// The error, with `path` (the header's file) on volume errors.
    pub(crate) fn at(self, path: &Path) -> Error {
        match self {
            Failed::Read(e) => e,
            Failed::Volume(e) => Error::new(path, ErrorKind::Volume(e)),
        }
    }
}

/// Decodes the samples that `pass` streams (exactly `dims` samples of `dtype`
/// in `endian` order, i fastest) into a [`Volume`].
///
/// `pass` is run once, or twice for the wide types (see the module doc); each
/// run must stream the same bytes, and report a short or unreadable input
/// itself. `reserve` is the number of samples to allocate before the first
/// chunk (at most the voxel count): the voxel count when the file size has
/// vouched for it, less for compressed data, whose size bounds what it can
/// hold (the buffer then grows as samples arrive).
pub(crate) fn decode(
    dtype: DType,
    endian: Endian,
    dims: [usize; 3],
    geometry: Geometry,
    values: Values,
    reserve: usize,
    pass: &mut dyn FnMut(&mut Sink<'_>) -> Result<(), Error>,
) -> Result<Volume, Failed> {
    let n = check_dims(dims).map_err(Failed::Volume)?;
    let values = match values {
        // decode_scaled's shortcut: unscaled data other than u8, i8 and u16
        // take the plain table (i16 → SIGNED16, wide → from_f64_values).
        Values::Scaled { slope, intercept } if slope == 1.0 && intercept == 0.0 && !matches!(dtype, DType::U8 | DType::I8 | DType::U16) => {
            Values::Plain
        }
        v => v,
    };
    if let Values::Stored(_) = values {
        if dtype != DType::U16 {
            return Err(Failed::Volume(VolumeError::BadMapping));
        }
    }
    match dtype {
        DType::U8 | DType::I8 | DType::U16 | DType::I16 => {
            let mut out = Vec::with_capacity(reserve.min(n));
            let mut range = (u16::MAX, u16::MIN);
            let mut split = Splitter::new(dtype.size(), n);
            pass(&mut |bytes: &[u8]| {
                split.feed(bytes, |whole| {
                    let start = out.len();
                    append_biased(dtype, endian, whole, &mut out);
                    if matches!(values, Values::Scaled { .. }) {
                        range = out[start..].iter().fold(range, |(lo, hi), &s| (lo.min(s), hi.max(s)));
                    }
                })
            })
            .map_err(Failed::Read)?;
            split.finish(dims).map_err(Failed::Volume)?;
            let bias = bias(dtype);
            let mapping = match values {
                Values::Plain => match dtype {
                    DType::U8 | DType::U16 => ValueMapping::IDENTITY,
                    DType::I8 => ValueMapping {
                        scale: 1.0,
                        offset: -128.0,
                    },
                    _ => ValueMapping::SIGNED16,
                },
                Values::Stored(m) => m,
                Values::Scaled { slope, intercept } => {
                    // Stored values are raw + bias; decode_scaled's rule on the raw range.
                    let (lo, hi) = (range.0 as i32 - bias, range.1 as i32 - bias);
                    let integral = intercept.fract() == 0.0 && intercept.abs() < 1e9;
                    if slope == 1.0 && integral && lo as f64 + intercept >= -32768.0 && hi as f64 + intercept <= 32767.0 {
                        // raw + intercept + 32768, in range by the test above.
                        let delta = intercept as i32 + 32768 - bias;
                        if delta != 0 {
                            out.iter_mut().for_each(|s| *s = (*s as i32 + delta) as u16);
                        }
                        ValueMapping::SIGNED16
                    } else {
                        ValueMapping {
                            scale: slope,
                            offset: intercept - bias as f64 * slope,
                        }
                    }
                }
            };
            Volume::new(dims, out, mapping, geometry).map_err(Failed::Volume)
        }
        DType::U32 | DType::I32 | DType::F32 | DType::F64 => {
            let scale = match values {
                Values::Scaled { slope, intercept } => Some((slope, intercept)),
                _ => None,
            };
            // Pass 1: the range (and whether every value is an integer).
            let mut scan = RangeScan::new();
            let mut split = Splitter::new(dtype.size(), n);
            pass(&mut |bytes: &[u8]| split.feed(bytes, |whole| for_each_wide(dtype, endian, scale, whole, |v| scan.push(v))))
                .map_err(Failed::Read)?;
            split.finish(dims).map_err(Failed::Volume)?;
            let quant = scan.finish();
            // Pass 2: the stored values; the first pass vouched for the length.
            let mut out = Vec::with_capacity(n);
            let mut split = Splitter::new(dtype.size(), n);
            pass(&mut |bytes: &[u8]| {
                split.feed(bytes, |whole| {
                    for_each_wide(dtype, endian, scale, whole, |v| out.push(quant.stored(v)));
                })
            })
            .map_err(Failed::Read)?;
            split.finish(dims).map_err(Failed::Volume)?;
            Volume::new(dims, out, quant.mapping(), geometry).map_err(Failed::Volume)
        }
    }
}

/// [`decode`] of bytes already in memory, one pass of [`chunk_bytes`] chunks.
#[cfg(test)]
pub(crate) fn decode_slice(
    bytes: &[u8],
    dtype: DType,
    endian: Endian,
    dims: [usize; 3],
    geometry: Geometry,
    values: Values,
) -> Result<Volume, VolumeError> {
    let n = check_dims(dims)?;
    if bytes.len() as u64 != n as u64 * dtype.size() as u64 {
        return Err(VolumeError::LengthMismatch {
            dims,
            expected: n,
            got: bytes.len() / dtype.size(),
        });
    }
    decode(dtype, endian, dims, geometry, values, n, &mut |sink| {
        feed(bytes, sink);
        Ok(())
    })
    .map_err(|e| match e {
        Failed::Volume(v) => v,
        // Feeding a slice cannot fail.
        Failed::Read(e) => unreachable!("in-memory pass failed: {e}"),
    })
}

/// What an 8- or 16-bit raw value gets added to become its stored value:
/// the smallest value of the type maps to 0.
fn bias(dtype: DType) -> i32 {
    match dtype {
        DType::I8 => 128,
        DType::I16 => 32768,
        _ => 0,
    }
}

/// Appends the stored values `raw + bias` of whole 8/16-bit samples. For i8
/// and i16 that is the sign bit flipped (two's complement).
fn append_biased(dtype: DType, endian: Endian, bytes: &[u8], out: &mut Vec<u16>) {
    let words = |flip: u16, out: &mut Vec<u16>| {
        let c = bytes.chunks_exact(2);
        match endian {
            Endian::Little => out.extend(c.map(|c| u16::from_le_bytes([c[0], c[1]]) ^ flip)),
            Endian::Big => out.extend(c.map(|c| u16::from_be_bytes([c[0], c[1]]) ^ flip)),
        }
    };
    match dtype {
        DType::U8 => out.extend(bytes.iter().map(|&b| b as u16)),
        DType::I8 => out.extend(bytes.iter().map(|&b| (b ^ 0x80) as u16)),
        DType::U16 => words(0, out),
        DType::I16 => words(0x8000, out),
        _ => unreachable!("append_biased takes 8- and 16-bit types"),
    }
}

/// Calls `f` with each whole wide sample as f64 (`raw · slope + intercept`
/// when `scale` is given), specialised per type and byte order.
fn for_each_wide(dtype: DType, endian: Endian, scale: Option<(f64, f64)>, bytes: &[u8], mut f: impl FnMut(f64)) {
    fn each<const N: usize>(bytes: &[u8], endian: Endian, from_le: impl Fn([u8; N]) -> f64, mut f: impl FnMut(f64)) {
        for c in bytes.chunks_exact(N) {
            let mut a = [0u8; N];
            a.copy_from_slice(c);
            if endian == Endian::Big {
                a.reverse();
            }
            f(from_le(a));
        }
    }
    let mut g = |v: f64| match scale {
        Some((slope, intercept)) => f(v * slope + intercept),
        None => f(v),
    };
    match dtype {
        DType::U32 => each::<4>(bytes, endian, |b| u32::from_le_bytes(b) as f64, &mut g),
        DType::I32 => each::<4>(bytes, endian, |b| i32::from_le_bytes(b) as f64, &mut g),
        DType::F32 => each::<4>(bytes, endian, |b| f32::from_le_bytes(b) as f64, &mut g),
        DType::F64 => each::<8>(bytes, endian, f64::from_le_bytes, &mut g),
        _ => unreachable!("for_each_wide takes 32- and 64-bit types"),
    }
}

/// Cuts a byte stream into whole samples, carrying a sample split between
/// two chunks over to the next, and refusing more than `voxels` samples.
struct Splitter {
    size: usize,
    carry: [u8; 8],
    held: usize,
    /// Bytes still wanted.
    left: u64,
    /// Bytes past the last sample (dropped, reported by `finish`).
    excess: u64,
    total: u64,
}

impl Splitter {
    fn new(size: usize, voxels: usize) -> Self {
        let total = voxels as u64 * size as u64;
        Splitter {
            size,
            carry: [0; 8],
            held: 0,
            left: total,
            excess: 0,
            total,
        }
    }

    /// Hands the whole samples of `bytes` (with any carried bytes before
    /// them) to `whole`, which gets only multiples of the sample size.
    fn feed(&mut self, bytes: &[u8], mut whole: impl FnMut(&[u8])) {
        let keep = (bytes.len() as u64).min(self.left) as usize;
        self.excess += (bytes.len() - keep) as u64;
        self.left -= keep as u64;
        let mut bytes = &bytes[..keep];
        if self.held > 0 {
            let take = (self.size - self.held).min(bytes.len());
            self.carry[self.held..self.held + take].copy_from_slice(&bytes[..take]);
            self.held += take;
            bytes = &bytes[take..];
            if self.held < self.size {
                return;
            }
            whole(&self.carry[..self.size]);
            self.held = 0;
        }
        let cut = bytes.len() - bytes.len() % self.size;
        if cut > 0 {
            whole(&bytes[..cut]);
        }
        let rest = &bytes[cut..];
        self.carry[..rest.len()].copy_from_slice(rest);
        self.held = rest.len();
    }

    /// Every sample arrived, and nothing more.
    fn finish(&self, dims: [usize; 3]) -> Result<(), VolumeError> {
        if self.left == 0 && self.excess == 0 {
            return Ok(());
        }
        let got = self.total - self.left + self.excess;
        Err(VolumeError::LengthMismatch {
            dims,
            expected: (self.total / self.size as u64) as usize,
            got: (got / self.size as u64) as usize,
        })
    }
}

#[cfg(test)]
mod tests {
    use std::io::Write;
    use std::path::PathBuf;

    use super::*;
    use crate::{metaimage, nifti, nrrd, raw, LoadOptions, RawOptions};

    /// The decoders as they were before streaming (commit c6540fb:
    /// `raw::decode_samples` and `scaled::decode_scaled`, verbatim), kept as
    /// the oracle: the streamed loaders must give the same volumes.
    mod before {
        use brickcast_core::volume::check_dims;
        use brickcast_core::{Geometry, ValueMapping, Volume, VolumeError};

        use crate::raw::{DType, Endian};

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
    }

    const SCALINGS: [(f64, f64); 8] = [
        (1.0, 0.0),
        (1.0, -1024.0),
        (1.0, 40000.0),
        (1.0, 0.5),
        (0.25, 3.5),
        (-2.0, 7.0),
        (2.0, 1.0),
        (1e-3, -1e9),
    ];

    /// Deterministic pseudo-random bytes (xorshift).
    fn noise(n: usize, seed: u64) -> Vec<u8> {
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
    fn values(dtype: DType, endian: Endian, n: usize, integral: bool) -> Vec<u8> {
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
            })
            .collect()
    }

    /// Same dims, samples, mapping (to the bit) and geometry.
    #[track_caller]
    fn assert_same(got: &Volume, want: &Volume, what: &str) {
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

    #[track_caller]
    fn assert_same_result(got: Result<Volume, VolumeError>, want: Result<Volume, VolumeError>, what: &str) {
        match (got, want) {
            (Ok(g), Ok(w)) => assert_same(&g, &w, what),
            (Err(g), Err(w)) => assert_eq!(g, w, "{what}"),
            (g, w) => panic!("{what}: streamed {g:?}, before {w:?}"),
        }
    }

    /// [`decode`] fed `bytes` in chunks of `chunk` bytes.
    fn decode_in_chunks(
        bytes: &[u8],
        chunk: usize,
        dtype: DType,
        endian: Endian,
        dims: [usize; 3],
        g: Geometry,
        values: Values,
    ) -> Result<Volume, VolumeError> {
        let mut passes = 0;
        let r = decode(dtype, endian, dims, g, values, 3, &mut |sink| {
            passes += 1;
            bytes.chunks(chunk).for_each(&mut *sink);
            Ok(())
        });
        let wide = dtype.size() > 2;
        if r.is_ok() || wide && passes == 2 {
            assert_eq!(passes, if wide { 2 } else { 1 }, "{dtype}");
        }
        r.map_err(|e| match e {
            Failed::Volume(v) => v,
            Failed::Read(e) => panic!("{e}"),
        })
    }

    #[test]
    fn streamed_decoding_matches_the_decoders_before_streaming() {
        let dims = [5, 3, 7];
        let n = 105;
        let g = Geometry {
            spacing: [0.5, 0.7, 1.25],
            origin: [1.0, -2.0, 3.0],
            ..Geometry::default()
        };
        for dtype in DType::ALL {
            for endian in [Endian::Little, Endian::Big] {
                let inputs = [
                    values(dtype, endian, n, true),
                    values(dtype, endian, n, false),
                    // Any bit pattern: NaN, infinities, extremes, errors.
                    noise(n * dtype.size(), dtype.size() as u64 * 7 + endian as u64),
                ];
                for (which, bytes) in inputs.iter().enumerate() {
                    for chunk in [1, 2, 3, 5, 7, 64, CHUNK_BYTES] {
                        let what = |v: &str| format!("{dtype} {endian} input {which} chunk {chunk} {v}");
                        let got = decode_in_chunks(bytes, chunk, dtype, endian, dims, g, Values::Plain);
                        assert_same_result(got, before::decode_samples(bytes, dtype, endian, dims, g), &what("plain"));
                        for (slope, intercept) in SCALINGS {
                            let values = Values::Scaled { slope, intercept };
                            let got = decode_in_chunks(bytes, chunk, dtype, endian, dims, g, values);
                            let want = before::decode_scaled(bytes, dtype, endian, dims, g, slope, intercept);
                            assert_same_result(got, want, &what(&format!("scaled {slope} {intercept}")));
                        }
                        if dtype == DType::U16 {
                            let m = ValueMapping {
                                scale: 0.125,
                                offset: -3.0,
                            };
                            let got = decode_in_chunks(bytes, chunk, dtype, endian, dims, g, Values::Stored(m));
                            let want = Volume::new(dims, before::decode_u16(bytes, endian), m, g);
                            assert_same_result(got, want, &what("stored"));
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn wrong_lengths_are_errors_not_panics() {
        let g = Geometry::default();
        for dtype in DType::ALL {
            for len in [0, 1, 7 * dtype.size(), 8 * dtype.size() - 1, 8 * dtype.size() + 1, 9 * dtype.size()] {
                let bytes = values(dtype, Endian::Little, 9, true);
                let r = decode_in_chunks(
                    &bytes[..len.min(bytes.len())],
                    3,
                    dtype,
                    Endian::Little,
                    [2, 2, 2],
                    g,
                    Values::Plain,
                );
                assert!(
                    matches!(r, Err(VolumeError::LengthMismatch { expected: 8, .. })),
                    "{dtype} {len}: {r:?}"
                );
                let r = decode_slice(&bytes[..len.min(bytes.len())], dtype, Endian::Little, [2, 2, 2], g, Values::Plain);
                assert!(
                    matches!(r, Err(VolumeError::LengthMismatch { expected: 8, .. })),
                    "{dtype} {len}: {r:?}"
                );
            }
        }
        let r = decode_slice(&[0u8; 8], DType::U8, Endian::Little, [1_000_000; 3], g, Values::Plain);
        assert!(matches!(r, Err(VolumeError::TooLarge(_))));
        let r = decode_slice(
            &[0u8; 8],
            DType::U8,
            Endian::Little,
            [2, 2, 2],
            g,
            Values::Stored(ValueMapping::IDENTITY),
        );
        assert!(matches!(r, Err(VolumeError::BadMapping)));
    }

    // --- decode_scaled's own tests, on the streamed path ---

    fn le16(v: &[i16]) -> Vec<u8> {
        v.iter().flat_map(|x| x.to_le_bytes()).collect()
    }

    fn scaled(bytes: &[u8], dtype: DType, endian: Endian, slope: f64, intercept: f64) -> Volume {
        decode_slice(
            bytes,
            dtype,
            endian,
            [2, 2, 2],
            Geometry::default(),
            Values::Scaled { slope, intercept },
        )
        .unwrap()
    }

    #[test]
    fn integral_intercept_gives_signed16_hu() {
        // uint16 raw + scl_inter -1024 (a common NIfTI export of CT).
        let raw: Vec<u8> = [0u16, 1024, 2000, 4095, 0, 1, 2, 3].iter().flat_map(|x| x.to_le_bytes()).collect();
        let v = scaled(&raw, DType::U16, Endian::Little, 1.0, -1024.0);
        assert_eq!(v.mapping(), ValueMapping::SIGNED16);
        assert_eq!(v.value(0, 0, 0), -1024.0);
        assert_eq!(v.value(1, 1, 0), 3071.0);
    }

    #[test]
    fn fractional_scaling_is_exact_through_the_mapping() {
        let raw = le16(&[-5, 0, 7, 100, -32768, 32767, 1, 2]);
        let v = scaled(&raw, DType::I16, Endian::Little, 0.25, 3.5);
        for (n, r) in [-5i32, 0, 7, 100, -32768, 32767, 1, 2].iter().enumerate() {
            assert_eq!(v.value(n % 2, (n / 2) % 2, n / 4), *r as f64 * 0.25 + 3.5);
        }
        let be: Vec<u8> = [-5i16, 0, 7, 100, -32768, 32767, 1, 2]
            .iter()
            .flat_map(|x| x.to_be_bytes())
            .collect();
        let w = scaled(&be, DType::I16, Endian::Big, 0.25, 3.5);
        assert_eq!(v.data(), w.data());
    }

    #[test]
    fn wide_types_are_scaled_then_stored() {
        let raw: Vec<u8> = [1.5f32, 2.5, 3.5, 4.5, 5.5, 6.5, 7.5, 8.5]
            .iter()
            .flat_map(|x| x.to_le_bytes())
            .collect();
        let v = scaled(&raw, DType::F32, Endian::Little, 2.0, 1.0);
        assert_eq!(v.value(0, 0, 0), 4.0);
        assert_eq!(v.value(1, 1, 1), 18.0);
    }

    // --- every loader, with chunk boundaries anywhere ---

    fn scratch(test: &str) -> PathBuf {
        let dir = std::env::temp_dir()
            .join(format!("brickcast-io-stream-{}", std::process::id()))
            .join(test);
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn gzip(data: &[u8]) -> Vec<u8> {
        let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
        e.write_all(data).unwrap();
        e.finish().unwrap()
    }

    fn zlib(data: &[u8]) -> Vec<u8> {
        let mut e = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
        e.write_all(data).unwrap();
        e.finish().unwrap()
    }

    /// A NIfTI-1 `.nii` header (352 bytes with the extension flag) for `dims`
    /// of datatype `code`, little-endian, pixdim spacing, no sform/qform.
    fn nii_header(dims: [usize; 3], code: i16, bits: i16, slope: f32, inter: f32) -> Vec<u8> {
        let mut h = vec![0u8; 352];
        h[0..4].copy_from_slice(&348i32.to_le_bytes());
        for (i, d) in [3, dims[0], dims[1], dims[2], 1, 1, 1, 1].iter().enumerate() {
            h[40 + 2 * i..42 + 2 * i].copy_from_slice(&(*d as i16).to_le_bytes());
        }
        h[70..72].copy_from_slice(&code.to_le_bytes());
        h[72..74].copy_from_slice(&bits.to_le_bytes());
        for (i, p) in [1.0f32, 0.5, 0.75, 1.25, 1.0, 1.0, 1.0, 1.0].iter().enumerate() {
            h[76 + 4 * i..80 + 4 * i].copy_from_slice(&p.to_le_bytes());
        }
        h[108..112].copy_from_slice(&352f32.to_le_bytes());
        h[112..116].copy_from_slice(&slope.to_le_bytes());
        h[116..120].copy_from_slice(&inter.to_le_bytes());
        h[344..348].copy_from_slice(b"n+1\0");
        h
    }

    /// Loads `path` with chunks of many sizes, also 1 byte and sizes that
    /// split samples, and checks every load gives `want` (and the same notes).
    #[track_caller]
    fn check_chunked(what: &str, load: &dyn Fn() -> Result<crate::Loaded, Error>, want: &Volume) {
        let reference = load().unwrap_or_else(|e| panic!("{what}: {e}"));
        assert_same(&reference.volume, want, what);
        for chunk in [1, 2, 3, 5, 7, 13, 4093] {
            let l = with_chunk_bytes(chunk, load).unwrap_or_else(|e| panic!("{what} chunk {chunk}: {e}"));
            assert_same(&l.volume, want, &format!("{what} chunk {chunk}"));
            assert_eq!(l.info.notes, reference.info.notes, "{what} chunk {chunk}");
        }
    }

    #[test]
    fn every_loader_streams_to_the_volumes_before_streaming() {
        let dir = scratch("loaders");
        // Odd dims: rows, slices and the volume end mid-chunk.
        let dims = [7, 5, 3];
        let n = 105;
        for (dtype, nrrd_type, nii_code, met) in [
            (DType::I16, "short", 4i16, "MET_SHORT"),
            (DType::U8, "uchar", 2, "MET_UCHAR"),
            (DType::U16, "ushort", 512, "MET_USHORT"),
            (DType::F32, "float", 16, "MET_FLOAT"),
            (DType::F64, "double", 64, "MET_DOUBLE"),
            (DType::I32, "int", 8, "MET_INT"),
        ] {
            for endian in [Endian::Little, Endian::Big] {
                let data = values(dtype, endian, n, dtype != DType::F32);
                let tag = format!("{dtype}-{endian}");
                let what = |f: &str| format!("{f} {tag}");

                // raw, with a header offset that misaligns the samples.
                let p = dir.join(format!("{tag}.raw"));
                std::fs::write(&p, [&b"abc"[..], &data, b"xy"].concat()).unwrap();
                let opts = RawOptions {
                    endian,
                    header_offset: 3,
                    spacing: [0.5, 0.75, 1.25],
                    ..RawOptions::new(dims, dtype)
                };
                let want = before::decode_samples(
                    &data,
                    dtype,
                    endian,
                    dims,
                    raw::load(&p, &opts).unwrap().volume.geometry().to_owned(),
                )
                .unwrap();
                check_chunked(&what("raw"), &|| raw::load(&p, &opts), &want);

                // NRRD: raw, gzip with a byte skip, zlib, in two gzip members.
                let hdr = format!("NRRD0004\ntype: {nrrd_type}\ndimension: 3\nsizes: 7 5 3\nendian: {endian}\nspacings: 0.5 0.75 1.25\n");
                let variants: [(&str, String, Vec<u8>); 4] = [
                    ("raw", "encoding: raw\n".into(), data.clone()),
                    (
                        "gzip",
                        "encoding: gzip\nbyte skip: 5\n".into(),
                        gzip(&[&b"12345"[..], &data].concat()),
                    ),
                    ("zlib", "encoding: gzip\n".into(), zlib(&data)),
                    ("members", "encoding: gz\n".into(), [gzip(&data[..33]), gzip(&data[33..])].concat()),
                ];
                for (name, fields, body) in variants {
                    let p = dir.join(format!("{tag}-{name}.nrrd"));
                    std::fs::write(&p, [format!("{hdr}{fields}\n").into_bytes(), body].concat()).unwrap();
                    let g = nrrd::load(&p).unwrap().volume.geometry().to_owned();
                    let want = before::decode_samples(&data, dtype, endian, dims, g).unwrap();
                    check_chunked(&what(&format!("nrrd {name}")), &|| nrrd::load(&p), &want);
                }

                // NIfTI-1 .nii and .nii.gz (little-endian headers only), unscaled and scaled.
                if endian == Endian::Little {
                    for (slope, inter) in [(0.0f32, 0.0f32), (1.0, -1024.0), (0.5, 3.0)] {
                        let bits = dtype.size() as i16 * 8;
                        let file = [nii_header(dims, nii_code, bits, slope, inter), data.clone()].concat();
                        for (ext, bytes) in [("nii", file.clone()), ("nii.gz", gzip(&file))] {
                            let p = dir.join(format!("{tag}-{slope}.{ext}"));
                            std::fs::write(&p, bytes).unwrap();
                            let o = LoadOptions::default();
                            let g = nifti::load(&p, &o).unwrap().volume.geometry().to_owned();
                            let (s, i) = if slope == 0.0 { (1.0, 0.0) } else { (slope as f64, inter as f64) };
                            let want = before::decode_scaled(&data, dtype, endian, dims, g, s, i).unwrap();
                            check_chunked(&what(&format!("nifti {ext} {slope}")), &|| nifti::load(&p, &o), &want);
                        }
                    }
                }

                // MetaImage: .mha raw and zlib, .mhd + a data file.
                let msb = if endian == Endian::Big { "True" } else { "False" };
                let mhd = |compressed: Option<usize>, file: &str| {
                    format!(
                        "ObjectType = Image\nNDims = 3\nDimSize = 7 5 3\nElementSpacing = 0.5 0.75 1.25\nBinaryData = True\n\
                         BinaryDataByteOrderMSB = {msb}\nCompressedData = {}\n{}ElementType = {met}\nElementDataFile = {file}\n",
                        if compressed.is_some() { "True" } else { "False" },
                        compressed.map(|c| format!("CompressedDataSize = {c}\n")).unwrap_or_default()
                    )
                };
                let z = zlib(&data);
                std::fs::write(dir.join(format!("{tag}.zraw")), &z).unwrap();
                std::fs::write(dir.join(format!("{tag}.img")), &data).unwrap();
                let files = [
                    (format!("{tag}.mha"), [mhd(None, "LOCAL").into_bytes(), data.clone()].concat()),
                    (
                        format!("{tag}-z.mha"),
                        [mhd(Some(z.len()), "LOCAL").into_bytes(), z.clone()].concat(),
                    ),
                    (format!("{tag}-z.mhd"), mhd(Some(z.len()), &format!("{tag}.zraw")).into_bytes()),
                    (format!("{tag}.mhd"), mhd(None, &format!("{tag}.img")).into_bytes()),
                ];
                for (name, bytes) in files {
                    let p = dir.join(&name);
                    std::fs::write(&p, bytes).unwrap();
                    let o = LoadOptions::default();
                    let g = metaimage::load(&p, &o).unwrap().volume.geometry().to_owned();
                    let want = before::decode_scaled(&data, dtype, endian, dims, g, 1.0, 0.0).unwrap();
                    check_chunked(&what(&name), &|| metaimage::load(&p, &o), &want);
                }
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn splitter_carries_samples_across_chunks_and_counts_exactly() {
        let bytes: Vec<u8> = (0..40u8).collect();
        for size in [1, 2, 4, 8] {
            for cut in 1..=11 {
                let mut split = Splitter::new(size, 40 / size);
                let mut got = Vec::new();
                for c in bytes.chunks(cut) {
                    split.feed(c, |w| {
                        assert_eq!(w.len() % size, 0);
                        got.extend_from_slice(w)
                    });
                }
                assert_eq!(got, bytes, "size {size} cut {cut}");
                split.finish([2, 2, 2]).unwrap();
            }
        }
        let mut split = Splitter::new(2, 8);
        split.feed(&[0; 15], |_| {});
        assert!(matches!(
            split.finish([2, 2, 2]),
            Err(VolumeError::LengthMismatch { expected: 8, got: 7, .. })
        ));
        let mut split = Splitter::new(2, 8);
        split.feed(&[0; 20], |_| {});
        assert!(matches!(
            split.finish([2, 2, 2]),
            Err(VolumeError::LengthMismatch { expected: 8, got: 10, .. })
        ));
    }

    #[test]
    fn pump_reads_at_most_a_chunk_and_stops_at_len() {
        let data: Vec<u8> = (0..100u8).collect();
        let mut sizes = Vec::new();
        let got = with_chunk_bytes(7, || pump(&mut &data[..], 50, &mut |c: &[u8]| sizes.push(c.len()))).unwrap();
        assert_eq!(got, 50);
        assert!(sizes.iter().all(|&s| s <= 7) && sizes.iter().sum::<usize>() == 50, "{sizes:?}");
        let got = pump(&mut &data[..], 200, &mut |_: &[u8]| {}).unwrap();
        assert_eq!(got, 100);
    }
}
