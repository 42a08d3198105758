//! Samples in files: element types ([`DType`]), byte orders ([`Endian`]),
//! byte spans inside a file, and the conversion of whole samples to stored
//! `u16` values (§3.1: one 16-bit representation for every input).
//!
//! Every loader names its data with these types, and `stream` runs the
//! conversions below on each chunk it reads, so that every format maps
//! element types to stored values the same way. Nothing here reads a file:
//! this module sits below `stream` and every format.

use std::fmt;
use std::path::Path;
use std::str::FromStr;

use brickcast_core::VolumeError;

use crate::error::Error;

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

    /// The long name ("uint8", "int16", "float32", …), as in [`SourceInfo::dtype`](crate::SourceInfo::dtype).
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

/// Bytes taken by `voxels` samples of `dtype`. Cannot overflow: `voxels` has
/// passed [`check_dims`](brickcast_core::volume::check_dims) (at most 2³³) and a sample is at most 8 bytes.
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

/// What an 8- or 16-bit raw value gets added to become its stored value:
/// the smallest value of the type maps to 0.
pub(crate) fn bias(dtype: DType) -> i32 {
    match dtype {
        DType::I8 => 128,
        DType::I16 => 32768,
        _ => 0,
    }
}

/// Appends the stored values `raw + bias` of whole 8/16-bit samples. For i8
/// and i16 that is the sign bit flipped (two's complement).
pub(crate) fn append_biased(dtype: DType, endian: Endian, bytes: &[u8], out: &mut Vec<u16>) {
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
pub(crate) fn for_each_wide(dtype: DType, endian: Endian, scale: Option<(f64, f64)>, bytes: &[u8], mut f: impl FnMut(f64)) {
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
pub(crate) struct Splitter {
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
    pub(crate) fn new(size: usize, voxels: usize) -> Self {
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
    pub(crate) fn feed(&mut self, bytes: &[u8], mut whole: impl FnMut(&[u8])) {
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
    pub(crate) fn finish(&self, dims: [usize; 3]) -> Result<(), VolumeError> {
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

/// Why [`decode_ascii`] failed; the caller names the file.
#[derive(Debug)]
pub(crate) enum TextError {
    /// Fewer values than promised.
    Truncated(String),
    /// A token that is not a value of the type, or too many values.
    Invalid(String),
}

/// Whitespace- or comma-separated numbers (NRRD `ascii`, VTK `format="ascii"`),
/// converted to exactly `expected` little-endian bytes of `dtype` so the
/// shared decoder applies. Checks the text can hold the values before allocating.
pub(crate) fn decode_ascii(text: &[u8], dtype: DType, expected: u64) -> Result<Vec<u8>, TextError> {
    let voxels = expected / dtype.size() as u64;
    // Each value takes at least one character and a separator: check
    // before allocating `expected` bytes.
    if (text.len() as u64) < (2 * voxels).saturating_sub(1) {
        return Err(TextError::Truncated(format!(
            "{} bytes of text cannot hold the {voxels} values the header promises",
            text.len()
        )));
    }
    let text = String::from_utf8_lossy(text);
    let mut out = Vec::with_capacity(expected as usize);
    let mut count = 0u64;
    for tok in text.split(|c: char| c.is_whitespace() || c == ',').filter(|t| !t.is_empty()) {
        if count == voxels {
            return Err(TextError::Invalid(format!("more than the {voxels} values the header promises")));
        }
        let bad = || TextError::Invalid(format!("value {} '{tok}' is not a valid {}", count + 1, dtype.name()));
        match dtype {
            DType::F32 => out.extend_from_slice(&tok.parse::<f32>().map_err(|_| bad())?.to_le_bytes()),
            DType::F64 => out.extend_from_slice(&tok.parse::<f64>().map_err(|_| bad())?.to_le_bytes()),
            _ => {
                let v = parse_int(tok).ok_or_else(bad)?;
                let ok = match dtype {
                    DType::U8 => u8::try_from(v).map(|x| out.push(x)).is_ok(),
                    DType::I8 => i8::try_from(v).map(|x| out.push(x as u8)).is_ok(),
                    DType::U16 => u16::try_from(v).map(|x| out.extend_from_slice(&x.to_le_bytes())).is_ok(),
                    DType::I16 => i16::try_from(v).map(|x| out.extend_from_slice(&x.to_le_bytes())).is_ok(),
                    DType::U32 => u32::try_from(v).map(|x| out.extend_from_slice(&x.to_le_bytes())).is_ok(),
                    DType::I32 => i32::try_from(v).map(|x| out.extend_from_slice(&x.to_le_bytes())).is_ok(),
                    DType::F32 | DType::F64 => false,
                };
                if !ok {
                    return Err(bad());
                }
            }
        }
        count += 1;
    }
    if count < voxels {
        return Err(TextError::Truncated(format!(
            "only {count} values of the {voxels} the header promises"
        )));
    }
    Ok(out)
}

/// An integer token; also accepts an integral decimal such as `12.0`.
fn parse_int(tok: &str) -> Option<i64> {
    tok.parse::<i64>().ok().or_else(|| {
        let f = tok.parse::<f64>().ok()?;
        (f.is_finite() && f.fract() == 0.0 && f.abs() < 9.0e15).then_some(f as i64)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
