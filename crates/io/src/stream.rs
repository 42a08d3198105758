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
//! `value = raw · slope + intercept` (see [`Values::Scaled`]).
//!
//! Peak memory: the volume (2 bytes a voxel) plus one chunk. The 8- and
//! 16-bit types take one pass. The wide types (u32, i32, f32, f64) need
//! their value range before the first sample can be stored, so they take two
//! passes: a scan for the range, then the conversion (the file is read twice,
//! a compressed one decompressed twice; the peak stays the volume plus one
//! chunk).

use std::cell::Cell;
use std::fs::File;
use std::io::{self, Read, Seek, SeekFrom};
use std::path::Path;

use brickcast_core::volume::{check_dims, RangeScan};
use brickcast_core::{Geometry, ValueMapping, Volume, VolumeError};

use crate::error::{Error, ErrorKind};
use crate::sample::{append_biased, bias, for_each_wide, DType, Endian, Splitter};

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

/// Streams exactly `len` bytes at `offset` to `sink`, in chunks. The caller
/// has checked the span against the file size with [`check_span`](crate::sample::check_span); a file
/// that shrinks meanwhile is reported as truncated.
pub(crate) fn stream_span(path: &Path, offset: u64, len: u64, sink: &mut Sink<'_>) -> Result<(), Error> {
    let mut file = File::open(path).map_err(|e| Error::io(path, e))?;
    file.seek(SeekFrom::Start(offset)).map_err(|e| Error::io(path, e))?;
    let got = pump(&mut file, len, sink).map_err(|(e, _)| Error::io(path, e))?;
    if got != len {
        return Err(Error::truncated(
            path,
            format!("expected {len} bytes from byte {offset}, read only {got} (did the file change?)"),
        ));
    }
    Ok(())
}

/// How file samples become data values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Values {
    /// The element type's own values, stored per the table in the module doc.
    Plain,
    /// `u16` words that already are stored values, with this mapping (NRRD
    /// written by brickcast with a non-trivial mapping).
    Stored(ValueMapping),
    /// `value = raw · slope + intercept`, the rules of `decode`'s 8/16-bit arm. The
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::oracle::{self as before, assert_same, noise, values};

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
