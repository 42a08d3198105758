//! The pixel pass: one DICOM file's frames → stored samples of the volume.
//!
//! Invariant: every output sample is `raw + bias`, where `raw` is the
//! *stored value* of the pixel as DICOM defines it: the `BitsStored` bits
//! ending at `HighBit`, sign-extended when `PixelRepresentation` is 1, and
//! inverted over its range for MONOCHROME1 (so that bright is high, as for
//! MONOCHROME2). `bias` is 32768 for signed and 0 for unsigned data, so every
//! raw value of ≤ 16 bits fits a `u16`. The modality LUT (RescaleSlope and
//! RescaleIntercept) is *not* applied here: the caller applies it once for
//! the whole volume so that CT stays exact in HU (see `dicom::finish`).
//!
//! Compressed transfer syntaxes are decoded by dicom-pixeldata (frame by
//! frame); native data is read straight from the PixelData element, so a
//! multi-frame file is never copied once per frame. Bit extraction is ours
//! in both cases, because dicom-pixeldata ignores HighBit and asserts (panics)
//! on a BitsStored of 0 or above 32 — inputs we reject in the header pass.

use std::path::Path;

use dicom_dictionary_std::tags;
use dicom_encoding::{Endianness, TransferSyntaxIndex};
use dicom_object::{DefaultDicomObject, OpenFileOptions};
use dicom_pixeldata::PixelDecoder;
use dicom_transfer_syntax_registry::TransferSyntaxRegistry;
use rayon::prelude::*;

use super::series::PixelFormat;
use super::shield::shielded;
use crate::error::Error;

/// Offset added to raw values so that they fit a `u16`.
pub(crate) fn bias(p: &PixelFormat) -> i32 {
    if p.signed {
        32768
    } else {
        0
    }
}

/// Smallest and largest raw value in a decoded frame.
pub(crate) type RawRange = (i32, i32);

/// Checks that this build can decode the transfer syntax; the error names it.
pub(crate) fn check_transfer_syntax(path: &Path, uid: &str) -> Result<(), Error> {
    match TransferSyntaxRegistry.get(uid) {
        None => Err(Error::unsupported(path, format!("transfer syntax {uid} is not known to brickcast"))),
        Some(ts) if !ts.can_decode_all() => Err(Error::unsupported(
            path,
            format!("transfer syntax {} ({uid}) cannot be decoded by this build", ts.name()),
        )),
        Some(_) => Ok(()),
    }
}

/// Decodes `jobs` (frame index, output slice of `rows·cols` samples) of one file.
pub(crate) fn decode_file(path: &Path, pixel: &PixelFormat, jobs: Vec<(u32, &mut [u16])>) -> Result<Vec<RawRange>, Error> {
    check_transfer_syntax(path, &pixel.transfer_syntax)?;
    let obj = shielded(path, "the DICOM parser", || {
        OpenFileOptions::new()
            .open_file(path)
            .map_err(|e| Error::invalid(path, format!("cannot read the DICOM file: {e}")))
    })?;
    let ts = TransferSyntaxRegistry
        .get(&pixel.transfer_syntax)
        .ok_or_else(|| Error::unsupported(path, format!("transfer syntax {}", pixel.transfer_syntax)))?;
    let big_endian = ts.endianness() == Endianness::Big;
    if ts.is_encapsulated_pixel_data() {
        let ts_name = ts.name();
        jobs.into_par_iter()
            .map(|(frame, out)| decode_encapsulated(&obj, path, pixel, ts_name, frame, out))
            .collect()
    } else {
        let native = native_samples(&obj, path, pixel, big_endian)?;
        let frame_len = jobs.first().map_or(0, |(_, o)| o.len());
        jobs.into_par_iter()
            .map(|(frame, out)| {
                let start = frame as usize * frame_len;
                let missing = || {
                    Error::truncated(
                        path,
                        format!("PixelData ends before frame {} of {}", frame + 1, pixel.number_of_frames),
                    )
                };
                Ok(match &native {
                    Native::Bytes8(b) => extract(
                        b.get(start..start + frame_len).ok_or_else(missing)?.iter().map(|&v| v as u16),
                        pixel,
                        out,
                    ),
                    Native::Bytes16 { bytes, big_endian } => {
                        let b = bytes.get(2 * start..2 * (start + frame_len)).ok_or_else(missing)?;
                        if *big_endian {
                            extract(b.chunks_exact(2).map(|c| u16::from_be_bytes([c[0], c[1]])), pixel, out)
                        } else {
                            extract(b.chunks_exact(2).map(|c| u16::from_le_bytes([c[0], c[1]])), pixel, out)
                        }
                    }
                    Native::Words(w) => extract(w.get(start..start + frame_len).ok_or_else(missing)?.iter().copied(), pixel, out),
                })
            })
            .collect()
    }
}

/// Decodes 32-bit native samples (RT dose, some parametric maps) of one file
/// as raw values (`BitsStored`, sign and MONOCHROME1 as in [`extract`]),
/// one frame of `frame_len` samples at a time: `f(i, values)` gets frame
/// `frames[i]`, in that order. The caller rescales and quantizes them; only
/// one frame of `f64` is held, whatever the number of frames.
pub(crate) fn decode_file_wide(
    path: &Path,
    pixel: &PixelFormat,
    frames: &[u32],
    frame_len: usize,
    mut f: impl FnMut(usize, &[f64]),
) -> Result<(), Error> {
    use dicom_core::value::{PrimitiveValue, Value};
    check_transfer_syntax(path, &pixel.transfer_syntax)?;
    let obj = shielded(path, "the DICOM parser", || {
        OpenFileOptions::new()
            .open_file(path)
            .map_err(|e| Error::invalid(path, format!("cannot read the DICOM file: {e}")))
    })?;
    let big_endian = TransferSyntaxRegistry
        .get(&pixel.transfer_syntax)
        .is_some_and(|ts| ts.endianness() == Endianness::Big);
    let el = obj
        .get(tags::PIXEL_DATA)
        .ok_or_else(|| Error::invalid(path, "the image has no PixelData element"))?;
    let words: std::borrow::Cow<[u32]> = match el.value() {
        Value::Primitive(PrimitiveValue::U32(w)) => std::borrow::Cow::Borrowed(&w[..]),
        Value::Primitive(PrimitiveValue::I32(w)) => w.iter().map(|&v| v as u32).collect(),
        Value::Primitive(PrimitiveValue::U8(b)) => b
            .chunks_exact(4)
            .map(|c| {
                let a = [c[0], c[1], c[2], c[3]];
                if big_endian {
                    u32::from_be_bytes(a)
                } else {
                    u32::from_le_bytes(a)
                }
            })
            .collect(),
        Value::Primitive(PrimitiveValue::U16(w)) => w
            .chunks_exact(2)
            .map(|c| {
                if big_endian {
                    (c[0] as u32) << 16 | c[1] as u32
                } else {
                    (c[1] as u32) << 16 | c[0] as u32
                }
            })
            .collect(),
        _ => return Err(Error::unsupported(path, "32-bit PixelData in an unexpected form")),
    };
    let bits = pixel.bits_stored as u32;
    let shift = (pixel.high_bit + 1 - pixel.bits_stored) as u32;
    let mask = if bits >= 32 { u32::MAX as u64 } else { (1u64 << bits) - 1 };
    let sign = 1i64 << (bits - 1);
    let (lo, hi) = if pixel.signed { (-sign, sign - 1) } else { (0, mask as i64) };
    let mut out = vec![0f64; frame_len];
    for (i, &frame) in frames.iter().enumerate() {
        let start = frame as usize * frame_len;
        let src = words.get(start..start + frame_len).ok_or_else(|| {
            Error::truncated(
                path,
                format!("PixelData ends before frame {} of {}", frame + 1, pixel.number_of_frames),
            )
        })?;
        for (o, &w) in out.iter_mut().zip(src) {
            let mut v = ((w >> shift) as u64 & mask) as i64;
            if pixel.signed && v & sign != 0 {
                v -= sign << 1;
            }
            if pixel.monochrome1 {
                v = lo + hi - v;
            }
            *o = v as f64;
        }
        f(i, &out);
    }
    Ok(())
}

/// Native pixel data as dicom-object holds it in memory.
enum Native<'a> {
    /// 8-bit samples.
    Bytes8(&'a [u8]),
    /// 16-bit samples held as bytes in the file's byte order (OB, or an implicit-VR read).
    Bytes16 { bytes: &'a [u8], big_endian: bool },
    /// 16-bit samples already decoded to native integers (OW).
    Words(std::borrow::Cow<'a, [u16]>),
}

fn native_samples<'a>(obj: &'a DefaultDicomObject, path: &Path, pixel: &PixelFormat, big_endian: bool) -> Result<Native<'a>, Error> {
    use dicom_core::value::DicomValueType;
    use dicom_core::value::{PrimitiveValue, Value};
    let el = obj
        .get(tags::PIXEL_DATA)
        .ok_or_else(|| Error::invalid(path, "the image has no PixelData element"))?;
    let prim = match el.value() {
        Value::Primitive(p) => p,
        _ => return Err(Error::invalid(path, "native PixelData is encapsulated (a fragment sequence)")),
    };
    Ok(match (prim, pixel.bits_allocated) {
        (PrimitiveValue::U8(b), 8) => Native::Bytes8(b),
        (PrimitiveValue::U8(b), _) => Native::Bytes16 { bytes: b, big_endian },
        (PrimitiveValue::U16(w), 16) => Native::Words(std::borrow::Cow::Borrowed(w)),
        (PrimitiveValue::I16(w), 16) => Native::Words(w.iter().map(|&v| v as u16).collect()),
        (PrimitiveValue::U16(w), _) => {
            // 8-bit samples in an OW element: two samples per word, in file order.
            let bytes: Vec<u8> = w
                .iter()
                .flat_map(|&v| if big_endian { v.to_be_bytes() } else { v.to_le_bytes() })
                .collect();
            return Ok(Native::Words(bytes.into_iter().map(u16::from).collect()));
        }
        (other, _) => {
            return Err(Error::unsupported(
                path,
                format!(
                    "PixelData held as {:?} values with BitsAllocated {}",
                    other.value_type(),
                    pixel.bits_allocated
                ),
            ))
        }
    })
}

fn decode_encapsulated(
    obj: &DefaultDicomObject,
    path: &Path,
    pixel: &PixelFormat,
    ts_name: &str,
    frame: u32,
    out: &mut [u16],
) -> Result<RawRange, Error> {
    check_rle_header(obj, path, pixel, frame)?;
    let what = format!("the {ts_name} decoder");
    let decoded = shielded(path, &what, || {
        obj.decode_pixel_data_frame(frame).map_err(|e| {
            Error::unsupported(
                path,
                format!("cannot decode {ts_name} pixel data (frame {}): {}", frame + 1, error_chain(&e)),
            )
        })
    })?;
    let n = out.len();
    let data = decoded.data();
    match decoded.bits_allocated() {
        8 if data.len() >= n => Ok(extract(data[..n].iter().map(|&v| v as u16), pixel, out)),
        16 if data.len() >= 2 * n => Ok(extract(
            data[..2 * n].chunks_exact(2).map(|c| u16::from_ne_bytes([c[0], c[1]])),
            pixel,
            out,
        )),
        8 | 16 => Err(Error::truncated(
            path,
            format!(
                "{ts_name} frame {} decoded to {} bytes, expected {} samples",
                frame + 1,
                data.len(),
                n
            ),
        )),
        b => Err(Error::unsupported(path, format!("{ts_name} decoded to {b}-bit samples"))),
    }
}

/// RLE Lossless: dicom-rs allocates by the segment count in a frame's RLE
/// header before checking it against the fragment (found by fuzzing: 2 GB
/// for a 92-byte fragment). PS3.5 G.3.1: the header is 64 bytes and holds
/// at most 15 segments, each starting inside the fragment.
fn check_rle_header(obj: &DefaultDicomObject, path: &Path, pixel: &PixelFormat, frame: u32) -> Result<(), Error> {
    use dicom_core::value::Value;
    if pixel.transfer_syntax != "1.2.840.10008.1.2.5" {
        return Ok(());
    }
    let Some(Value::PixelSequence(seq)) = obj.get(tags::PIXEL_DATA).map(|e| e.value()) else {
        return Ok(()); // dicom-pixeldata reports a missing fragment sequence itself
    };
    let Some(fragment) = seq.fragments().get(frame as usize) else {
        return Ok(()); // and a missing frame
    };
    let word = |i: usize| u32::from_le_bytes([fragment[4 * i], fragment[4 * i + 1], fragment[4 * i + 2], fragment[4 * i + 3]]);
    let bad = |why: String| Err(Error::invalid(path, format!("RLE Lossless frame {}: {why}", frame + 1)));
    if fragment.len() < 64 {
        return bad(format!("{} bytes, shorter than the 64-byte RLE header", fragment.len()));
    }
    let segments = word(0);
    if !(1..=15).contains(&segments) {
        return bad(format!("the RLE header declares {segments} segments (1 to 15)"));
    }
    if let Some(o) = (1..=segments as usize).map(word).find(|&o| o as usize >= fragment.len()) {
        return bad(format!(
            "a segment starts at byte {o}, past the end of the {}-byte fragment",
            fragment.len()
        ));
    }
    Ok(())
}

/// Stored words → `raw + bias` (the scalar reference; the loop is the spec).
fn extract(words: impl Iterator<Item = u16>, p: &PixelFormat, out: &mut [u16]) -> RawRange {
    let bits = p.bits_stored as u32;
    let shift = (p.high_bit + 1 - p.bits_stored) as u32;
    let mask = if bits >= 32 { u32::MAX } else { (1u32 << bits) - 1 };
    let sign = 1i32 << (bits - 1);
    let (lo, hi) = if p.signed { (-sign, sign - 1) } else { (0, (mask as i32).max(0)) };
    let bias = bias(p);
    let (mut min, mut max) = (i32::MAX, i32::MIN);
    for (o, w) in out.iter_mut().zip(words) {
        let mut v = ((w as u32 >> shift) & mask) as i32;
        if p.signed && v & sign != 0 {
            v -= sign << 1;
        }
        if p.monochrome1 {
            v = lo + hi - v;
        }
        min = min.min(v);
        max = max.max(v);
        *o = (v + bias) as u16;
    }
    (min, max)
}

fn error_chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut cur = e.source();
    while let Some(c) = cur {
        let m = c.to_string();
        if !s.contains(&m) {
            s.push_str(": ");
            s.push_str(&m);
        }
        cur = c.source();
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fmt(bits_stored: u16, high_bit: u16, signed: bool, mono1: bool) -> PixelFormat {
        PixelFormat {
            transfer_syntax: String::new(),
            bits_allocated: 16,
            bits_stored,
            high_bit,
            signed,
            monochrome1: mono1,
            number_of_frames: 1,
        }
    }

    fn raw(words: &[u16], p: &PixelFormat) -> Vec<i32> {
        let mut out = vec![0u16; words.len()];
        extract(words.iter().copied(), p, &mut out);
        out.iter().map(|&s| s as i32 - bias(p)).collect()
    }

    #[test]
    fn bits_stored_and_sign_are_honoured() {
        // 12-bit signed in 16: the top nibble is garbage (e.g. overlay bits).
        let p = fmt(12, 11, true, false);
        assert_eq!(raw(&[0xF7FF, 0x0800, 0x0FFF, 0xA001], &p), [2047, -2048, -1, 1]);
        // 16-bit signed two's complement.
        let p = fmt(16, 15, true, false);
        assert_eq!(raw(&[0x8000, 0xFFFF, 0x7FFF], &p), [-32768, -1, 32767]);
        // 12 bits stored at bits 15..4 (HighBit 15).
        let p = fmt(12, 15, false, false);
        assert_eq!(raw(&[0xFFF0, 0x0010], &p), [4095, 1]);
    }

    #[test]
    fn monochrome1_is_inverted_over_the_stored_range() {
        let p = fmt(12, 11, false, true);
        assert_eq!(raw(&[0, 4095, 1000], &p), [4095, 0, 3095]);
        let p = fmt(16, 15, true, true);
        assert_eq!(raw(&[0x8000, 0x7FFF, 0], &p), [32767, -32768, -1]);
    }
}
