//! The header-only pass: one DICOM file → its image planes, or why it is not one.
//!
//! Invariant: a file becomes [`SliceHeader`]s only if it is a single-channel
//! image with a position and orientation in patient space (per frame for
//! multi-frame files); everything else (DICOMDIR, reports, structure sets,
//! presentation states, colour or projection images, non-DICOM files) is a
//! [`Scanned::Skipped`] with the reason, never an image. Nothing here reads
//! pixel data: the file is parsed up to, not including, the pixel data
//! elements.

use std::path::Path;

use dicom_core::Tag;
use dicom_dictionary_std::tags;
use dicom_encoding::TransferSyntaxIndex;
use dicom_object::mem::InMemElement;
use dicom_object::{InMemDicomObject, OpenFileOptions};
use dicom_transfer_syntax_registry::TransferSyntaxRegistry;

use super::series::{OrderKeys, PixelFormat, Rescale, SliceHeader};
use super::shield::shielded;

/// What the header pass learnt about one file.
#[derive(Debug)]
pub(crate) enum Scanned {
    /// Image planes (one per frame), all of one series.
    Slices(Vec<SliceHeader>),
    /// Not an image slice; the reason, for the notes.
    Skipped(SkipReason),
}

/// Why a file was not used, grouped for the notes.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) enum SkipReason {
    NotDicom(String),
    Malformed(String),
    Dicomdir,
    NotImage(String),
    NotVolumeSlice(String),
    Unsupported(String),
}

impl SkipReason {
    /// The reason without the file-specific detail, for counting.
    pub fn category(&self) -> &'static str {
        match self {
            SkipReason::NotDicom(_) => "not DICOM files",
            SkipReason::Malformed(_) => "malformed DICOM files",
            SkipReason::Dicomdir => "DICOMDIR index files (not images)",
            SkipReason::NotImage(_) => "DICOM objects without an image (reports, structure sets, plans, …)",
            SkipReason::NotVolumeSlice(_) => "images without a position in patient space (not slices of a volume)",
            SkipReason::Unsupported(_) => "images brickcast cannot use",
        }
    }
    pub fn detail(&self) -> &str {
        match self {
            SkipReason::NotDicom(s)
            | SkipReason::Malformed(s)
            | SkipReason::NotImage(s)
            | SkipReason::NotVolumeSlice(s)
            | SkipReason::Unsupported(s) => s,
            SkipReason::Dicomdir => "DICOMDIR",
        }
    }
}

/// Media Storage Directory Storage: a DICOMDIR.
const DICOMDIR_SOP_CLASS: &str = "1.2.840.10008.1.3.10";

/// Reads one file's header (everything before the pixel data).
pub(crate) fn scan_file(path: &Path) -> Scanned {
    let scanned = shielded(path, "the DICOM parser", || Ok(scan_file_unshielded(path)));
    scanned.unwrap_or_else(|e| Scanned::Skipped(SkipReason::Malformed(e.kind.to_string())))
}

fn scan_file_unshielded(path: &Path) -> Scanned {
    // Pixel data running past the end of the file is a truncated slice (an
    // error if its series is loaded); any other overrun makes the header
    // itself untrustworthy.
    let (truncated, data_end) = match super::guard::check_lengths(path) {
        Ok(end) => (None, end),
        Err(o) if o.in_pixel_data => (Some(o.message), None),
        Err(o) => return Scanned::Skipped(SkipReason::Malformed(o.message)),
    };
    // Stop before ExtendedOffsetTable (7FE0,0001), so that neither PixelData
    // nor Float/DoubleFloatPixelData (7FE0,0008/9) is read in this pass.
    let options = OpenFileOptions::new().read_until(tags::EXTENDED_OFFSET_TABLE);
    let obj = match super::guard::open(options, path, data_end) {
        Ok(o) => o,
        Err(e) => return Scanned::Skipped(SkipReason::NotDicom(first_line(&e))),
    };
    let meta = obj.meta();
    let sop_class = trim(meta.media_storage_sop_class_uid());
    if sop_class == DICOMDIR_SOP_CLASS || obj.get(tags::DIRECTORY_RECORD_SEQUENCE).is_some() {
        return Scanned::Skipped(SkipReason::Dicomdir);
    }
    let transfer_syntax = trim(meta.transfer_syntax()).to_string();
    let file_len = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    match slices_of(&obj, path, transfer_syntax, file_len, truncated) {
        Ok(v) => Scanned::Slices(v),
        Err(r) => Scanned::Skipped(r),
    }
}

fn slices_of(
    obj: &InMemDicomObject,
    path: &Path,
    transfer_syntax: String,
    file_len: u64,
    overrun: Option<String>,
) -> Result<Vec<SliceHeader>, SkipReason> {
    let modality = string(obj, tags::MODALITY).unwrap_or_default();
    let (rows, cols, pixel) = pixel_format(obj, &modality, transfer_syntax)?;
    let (planes, truncated) = planes_in_file(&pixel, rows, cols, file_len, overrun);
    let frames = pixel.number_of_frames;
    let common = SliceHeader {
        path: path.to_path_buf(),
        frame: 0,
        series_uid: string(obj, tags::SERIES_INSTANCE_UID).unwrap_or_default(),
        sop_uid: string(obj, tags::SOP_INSTANCE_UID).unwrap_or_default(),
        rows,
        cols,
        position: [0.0; 3],
        orientation: [0.0; 6],
        pixel_spacing: [f64::NAN; 2],
        rescale: Rescale::IDENTITY,
        keys: OrderKeys {
            temporal_position: int(obj, tags::TEMPORAL_POSITION_IDENTIFIER),
            trigger_time_us: float(obj, tags::TRIGGER_TIME).map(|t| (t * 1000.0).round() as i64),
            acquisition: int(obj, tags::ACQUISITION_NUMBER),
            echo: int(obj, tags::ECHO_NUMBERS),
            instance: int(obj, tags::INSTANCE_NUMBER),
            frame: 0,
        },
        pixel,
        truncated,
        modality: (!modality.is_empty()).then(|| modality.clone()),
        description: string(obj, tags::SERIES_DESCRIPTION),
        series_number: int(obj, tags::SERIES_NUMBER),
    };
    let planes_of = Planes::of(obj);
    let mut out = Vec::with_capacity(planes.min(4096) as usize);
    for f in 0..planes {
        out.push(planes_of.plane(f, frames, &modality, &common)?);
    }
    Ok(out)
}

/// Size and sample layout, checked: what brickcast reads is one scalar
/// sample of 8 or 16 bits (32 uncompressed), monochrome.
fn pixel_format(obj: &InMemDicomObject, modality: &str, transfer_syntax: String) -> Result<(u16, u16, PixelFormat), SkipReason> {
    let (Some(rows), Some(cols)) = (int(obj, tags::ROWS), int(obj, tags::COLUMNS)) else {
        let what = if modality.is_empty() {
            "no Rows/Columns".to_string()
        } else {
            format!("modality {modality}, no Rows/Columns")
        };
        return Err(SkipReason::NotImage(what));
    };
    let in_range = |v: i64| (1..=u16::MAX as i64).contains(&v);
    if !in_range(rows) || !in_range(cols) {
        return Err(SkipReason::Unsupported(format!("Rows {rows} × Columns {cols} out of range")));
    }
    let spp = int(obj, tags::SAMPLES_PER_PIXEL).unwrap_or(1);
    if spp != 1 {
        return Err(SkipReason::Unsupported(format!(
            "{spp} samples per pixel (colour images are not volumes of one scalar)"
        )));
    }
    let bits_allocated = int(obj, tags::BITS_ALLOCATED).unwrap_or(16);
    let bits_stored = int(obj, tags::BITS_STORED).unwrap_or(bits_allocated);
    let high_bit = int(obj, tags::HIGH_BIT).unwrap_or(bits_stored - 1);
    let native = TransferSyntaxRegistry
        .get(&transfer_syntax)
        .is_some_and(|ts| !ts.is_encapsulated_pixel_data());
    if !(matches!(bits_allocated, 8 | 16) || (bits_allocated == 32 && native)) {
        return Err(SkipReason::Unsupported(format!(
            "BitsAllocated {bits_allocated}{} (8 and 16 are read, and 32 uncompressed)",
            if native { "" } else { " with a compressed transfer syntax" }
        )));
    }
    if bits_stored < 1 || bits_stored > bits_allocated || high_bit < bits_stored - 1 || high_bit >= bits_allocated {
        return Err(SkipReason::Unsupported(format!(
            "inconsistent BitsAllocated {bits_allocated} / BitsStored {bits_stored} / HighBit {high_bit}"
        )));
    }
    let photometric = string(obj, tags::PHOTOMETRIC_INTERPRETATION).unwrap_or_else(|| "MONOCHROME2".into());
    if !photometric.starts_with("MONOCHROME") {
        return Err(SkipReason::Unsupported(format!("photometric interpretation {photometric}")));
    }
    let frames = int(obj, tags::NUMBER_OF_FRAMES).unwrap_or(1).max(1);
    let frames = u32::try_from(frames).map_err(|_| SkipReason::Unsupported(format!("NumberOfFrames {frames}")))?;
    let pixel = PixelFormat {
        transfer_syntax,
        bits_allocated: bits_allocated as u16,
        bits_stored: bits_stored as u16,
        high_bit: high_bit as u16,
        signed: int(obj, tags::PIXEL_REPRESENTATION) == Some(1),
        monochrome1: photometric == "MONOCHROME1",
        number_of_frames: frames,
    };
    Ok((rows as u16, cols as u16, pixel))
}

/// How many image planes the file can hold (at most NumberOfFrames), and
/// why the file is truncated, if it is (`overrun`: the length guard's finding).
fn planes_in_file(pixel: &PixelFormat, rows: u16, cols: u16, file_len: u64, overrun: Option<String>) -> (u32, Option<String>) {
    let (frames, bits_allocated) = (pixel.number_of_frames, pixel.bits_allocated);
    // A native file (no codec: not encapsulated, not deflated) must hold all the samples its header
    // promises; checked here against the file size so that a truncated file
    // fails before anything is decoded.
    let truncated = overrun.or(match TransferSyntaxRegistry.get(&pixel.transfer_syntax) {
        Some(ts) if ts.is_codec_free() => {
            let need = rows as u64 * cols as u64 * (bits_allocated as u64 / 8) * frames as u64;
            (file_len < need).then(|| {
                format!("PixelData needs {need} bytes ({cols}×{rows}×{frames} frame(s) of {bits_allocated} bits) but the file has only {file_len} bytes")
            })
        }
        _ => None,
    });
    // One header per frame is made below, and later one volume buffer sized
    // by rows × cols × frames: bound both by what the file can hold first.
    // Found while writing the fuzz targets: NumberOfFrames 2000000000 in a
    // 700-byte file with a shared position looped for minutes, and an RLE
    // file claiming far larger frames than its bytes can decode to. A file
    // claiming more is truncated, and fails as such if its series is loaded.
    let min_frame = min_frame_bytes(&pixel.transfer_syntax, rows as u64 * cols as u64, bits_allocated as u64);
    let fits = file_len / min_frame;
    let planes = frames.min(fits.clamp(1, u32::MAX as u64) as u32);
    let truncated = truncated.or_else(|| {
        (fits < frames as u64).then(|| {
            format!(
                "{frames} frame(s) of {cols}×{rows} need at least {min_frame} bytes each in this transfer syntax, \
                 but the file has only {file_len} bytes"
            )
        })
    });
    (planes, truncated)
}

/// Where each image plane's position, orientation, spacing and rescale come
/// from: the frame's functional group, the shared group, or the top level.
struct Planes<'a> {
    shared: Option<&'a InMemDicomObject>,
    per_frame: Option<&'a [InMemDicomObject]>,
    top_position: Option<Vec<f64>>,
    top_orientation: Option<Vec<f64>>,
    top_spacing: Option<Vec<f64>>,
    imager_spacing: Option<Vec<f64>>,
    top_rescale: Option<Rescale>,
    /// Old-style multi-frame (RT dose, some NM): one position, frames offset along the normal.
    grid_offsets: Option<Vec<f64>>,
}

impl<'a> Planes<'a> {
    fn of(obj: &'a InMemDicomObject) -> Self {
        Planes {
            shared: first_item(obj, tags::SHARED_FUNCTIONAL_GROUPS_SEQUENCE),
            per_frame: obj.get(tags::PER_FRAME_FUNCTIONAL_GROUPS_SEQUENCE).and_then(|e| e.items()),
            top_position: floats(obj, tags::IMAGE_POSITION_PATIENT),
            top_orientation: floats(obj, tags::IMAGE_ORIENTATION_PATIENT),
            top_spacing: floats(obj, tags::PIXEL_SPACING),
            imager_spacing: floats(obj, tags::IMAGER_PIXEL_SPACING),
            // RT dose: value = stored × DoseGridScaling (in Gy), when no rescale is given.
            top_rescale: rescale_of(obj).or_else(|| {
                float(obj, tags::DOSE_GRID_SCALING)
                    .filter(|s| *s != 0.0)
                    .map(|slope| Rescale { slope, intercept: 0.0 })
            }),
            grid_offsets: floats(obj, tags::GRID_FRAME_OFFSET_VECTOR),
        }
    }

    /// A value from the frame's functional group, else the shared group.
    fn lookup(&self, frame_item: Option<&InMemDicomObject>, seq: Tag, tag: Tag) -> Option<Vec<f64>> {
        frame_item
            .and_then(|f| first_item(f, seq))
            .and_then(|i| floats(i, tag))
            .or_else(|| self.shared.and_then(|s| first_item(s, seq)).and_then(|i| floats(i, tag)))
    }

    /// The header of plane `f` of `frames`: `common` with this plane's own fields.
    fn plane(&self, f: u32, frames: u32, modality: &str, common: &SliceHeader) -> Result<SliceHeader, SkipReason> {
        let item = self.per_frame.and_then(|items| items.get(f as usize));
        let orientation = self
            .lookup(item, tags::PLANE_ORIENTATION_SEQUENCE, tags::IMAGE_ORIENTATION_PATIENT)
            .or_else(|| self.top_orientation.clone());
        let mut position = self.lookup(item, tags::PLANE_POSITION_SEQUENCE, tags::IMAGE_POSITION_PATIENT);
        if position.is_none() {
            position = match (&self.top_position, &self.grid_offsets, &orientation) {
                (Some(p), _, _) if frames == 1 => Some(p.clone()),
                (Some(p), Some(off), Some(o)) if off.len() == frames as usize && p.len() == 3 && o.len() == 6 => {
                    let n = [o[1] * o[5] - o[2] * o[4], o[2] * o[3] - o[0] * o[5], o[0] * o[4] - o[1] * o[3]];
                    let d = off[f as usize];
                    Some(vec![p[0] + d * n[0], p[1] + d * n[1], p[2] + d * n[2]])
                }
                _ => None,
            };
        }
        let (Some(position), Some(orientation)) = (position, orientation) else {
            let why = if frames > 1 {
                format!("modality {modality}, {frames} frames without per-frame positions")
            } else {
                format!("modality {modality}, no ImagePositionPatient/ImageOrientationPatient")
            };
            return Err(SkipReason::NotVolumeSlice(why));
        };
        let (Ok(position), Ok(orientation)) = (<[f64; 3]>::try_from(position), <[f64; 6]>::try_from(orientation)) else {
            return Err(SkipReason::Unsupported(
                "ImagePositionPatient/ImageOrientationPatient with the wrong number of values".into(),
            ));
        };
        let spacing = self
            .lookup(item, tags::PIXEL_MEASURES_SEQUENCE, tags::PIXEL_SPACING)
            .or_else(|| self.top_spacing.clone())
            .or_else(|| self.imager_spacing.clone());
        let pixel_spacing = match spacing.as_deref() {
            Some([r, c, ..]) => [*r, *c],
            // No spacing at all: 1 mm, as ITK and Slicer assume (noted later).
            _ => [f64::NAN; 2],
        };
        let rescale = item
            .and_then(|i| first_item(i, tags::PIXEL_VALUE_TRANSFORMATION_SEQUENCE))
            .and_then(rescale_of)
            .or_else(|| {
                self.shared
                    .and_then(|s| first_item(s, tags::PIXEL_VALUE_TRANSFORMATION_SEQUENCE))
                    .and_then(rescale_of)
            })
            .or(self.top_rescale)
            .unwrap_or(Rescale::IDENTITY);
        let mut keys = OrderKeys {
            frame: f,
            ..common.keys.clone()
        };
        if let Some(t) = item
            .and_then(|i| first_item(i, tags::FRAME_CONTENT_SEQUENCE))
            .and_then(|c| int(c, tags::TEMPORAL_POSITION_INDEX))
        {
            keys.temporal_position = Some(t);
        }
        Ok(SliceHeader {
            frame: f,
            position,
            orientation,
            pixel_spacing,
            rescale,
            keys,
            ..common.clone()
        })
    }
}

/// The fewest bytes one frame of `pixels` samples of `bits` bits can take
/// in the transfer syntax `ts`: what its coding cannot go below.
///
/// - native: every sample; deflated: deflate expands at most 1032×;
/// - RLE Lossless: the 64-byte header, and a PackBits replicate run turns
///   2 bytes into at most 128 (PS3.5 G.3.1);
/// - JPEG lossless (processes 14, 14 SV1): at least 1 bit per sample;
/// - JPEG baseline and extended: at least 2 bits (a DC code and an EOB) per
///   8×8 block;
/// - JPEG-LS, JPEG 2000 and anything else: their run modes and empty code
///   blocks have no such floor; 4096:1 is assumed (a blank 512×512 16-bit
///   frame is a few hundred bytes in either, about 2000:1).
pub(crate) fn min_frame_bytes(ts: &str, pixels: u64, bits: u64) -> u64 {
    let raw = pixels * (bits / 8).max(1);
    let floor = match ts {
        _ if TransferSyntaxRegistry.get(ts).is_some_and(|t| t.is_codec_free()) => raw,
        "1.2.840.10008.1.2.1.99" | "1.2.840.10008.1.2.8.1" => raw / 1032,
        "1.2.840.10008.1.2.5" => 64 + raw / 64,
        "1.2.840.10008.1.2.4.57" | "1.2.840.10008.1.2.4.70" => pixels / 8,
        "1.2.840.10008.1.2.4.50" | "1.2.840.10008.1.2.4.51" => pixels / 64 / 4,
        _ => raw / 4096,
    };
    floor.max(8)
}

fn rescale_of(obj: &InMemDicomObject) -> Option<Rescale> {
    let slope = float(obj, tags::RESCALE_SLOPE);
    let intercept = float(obj, tags::RESCALE_INTERCEPT);
    if slope.is_none() && intercept.is_none() {
        return None;
    }
    Some(Rescale {
        slope: slope.unwrap_or(1.0),
        intercept: intercept.unwrap_or(0.0),
    })
}

fn element(obj: &InMemDicomObject, tag: Tag) -> Option<&InMemElement> {
    obj.get(tag).filter(|e| e.value().primitive().is_none_or(|p| p.multiplicity() != 0))
}

pub(crate) fn string(obj: &InMemDicomObject, tag: Tag) -> Option<String> {
    let s = element(obj, tag)?.to_str().ok()?;
    let s = trim(&s);
    (!s.is_empty()).then(|| s.to_string())
}

pub(crate) fn int(obj: &InMemDicomObject, tag: Tag) -> Option<i64> {
    element(obj, tag)?.to_int::<i64>().ok()
}

fn float(obj: &InMemDicomObject, tag: Tag) -> Option<f64> {
    element(obj, tag)?.to_float64().ok().filter(|v| v.is_finite())
}

fn floats(obj: &InMemDicomObject, tag: Tag) -> Option<Vec<f64>> {
    element(obj, tag)?.to_multi_float64().ok().filter(|v| !v.is_empty())
}

pub(crate) fn first_item(obj: &InMemDicomObject, tag: Tag) -> Option<&InMemDicomObject> {
    obj.get(tag)?.items()?.first()
}

fn trim(s: &str) -> &str {
    s.trim_matches(|c: char| c == '\0' || c.is_whitespace())
}

fn first_line(s: &str) -> String {
    s.lines().next().unwrap_or("").to_string()
}
