//! DICOM Segmentation (SEG) objects as label maps (`--labels seg.dcm`):
//! what highdicom, dcmqi, 3D Slicer's QuantitativeReporting and
//! TotalSegmentator's `--output_type dicom` write.
//!
//! A SEG is one multi-frame file. Each frame is one plane of one segment
//! (BINARY: 1 bit a pixel, packed across frames; FRACTIONAL: 8 bits, inside
//! where the value is at least half of MaximumFractionalValue) or, in a
//! LABELMAP SEG, one plane of segment numbers (8 or 16 bits). The frame's
//! segment is its ReferencedSegmentNumber and its plane its
//! ImagePositionPatient, in the per-frame functional groups; orientation and
//! pixel spacing are in the shared groups (or per frame, then they must
//! agree). Writers omit empty frames, so the grid spans the planes present
//! at their smallest gap (or SpacingBetweenSlices when given), and every
//! frame must lie on it.
//!
//! Segments become labels with their SegmentNumber as value, SegmentLabel as
//! name and RecommendedDisplayCIELabValue as colour (CIE L\*a\*b\*, D65, to
//! sRGB). Overlapping segments (allowed in BINARY and FRACTIONAL SEGs) go to
//! separate layers: each segment joins the first layer where none of its
//! voxels is taken.
//!
//! Untrusted numbers: the file passes the length guard before it is read
//! (`dicom::guard`); the pixel bytes the header implies must be present;
//! the grid is checked by `check_dims` and bounded by the planes present
//! (at most 64 (`MAX_PLANES_PER_FRAME`) planes per frame in the file), so a
//! lying position cannot size an allocation.

use std::collections::BTreeMap;
use std::path::Path;

use brickcast_core::labels::{palette, Label, LabelMap, LabelTable, MAX_LAYERS};
use brickcast_core::math::{Mat3, Vec3};
use brickcast_core::volume::check_dims;
use brickcast_core::Geometry;
use dicom_dictionary_std::tags;
use dicom_object::{InMemDicomObject, OpenFileOptions};

use super::header::{first_item, int, string};
use super::shield::shielded;
use crate::error::{Error, ErrorKind};
use crate::labels::LoadedLabels;

/// Segmentation Storage.
pub const SEG_SOP_CLASS: &str = "1.2.840.10008.5.1.4.1.1.66.4";

/// Most grid planes per frame present (sparse SEGs leave gaps between
/// segments; a plane count far beyond the frames is a lying position).
const MAX_PLANES_PER_FRAME: usize = 64;

/// Loads `path` as a label map if it is a DICOM Segmentation; `None` if
/// it is not one (or not DICOM: the loader it falls to then says why).
///
/// The length guard walks the file once, before anything is parsed (a
/// lying length in the first elements would otherwise size an allocation,
/// as fuzzing found); the SOP class is then read from the meta and first
/// elements, and a SEG's whole object read within the guard's bounds.
pub fn load_if_seg(path: &Path) -> Option<Result<LoadedLabels, Error>> {
    let (end, truncated) = match super::guard::check_lengths(path) {
        Ok(end) => (end, None),
        Err(o) if o.in_pixel_data => (None, Some(o.message)),
        Err(_) => return None,
    };
    let sop_class = shielded(path, "the DICOM parser", || {
        let options = OpenFileOptions::new().read_until(tags::PATIENT_NAME);
        let obj = super::guard::open(options, path, end).map_err(|e| Error::invalid(path, e))?;
        Ok(obj.meta().media_storage_sop_class_uid().trim_end_matches(['\0', ' ']).to_string())
    });
    if sop_class.ok()? != SEG_SOP_CLASS {
        return None;
    }
    Some(match truncated {
        Some(m) => Err(Error::new(path, ErrorKind::Truncated(m))),
        None => shielded(path, "the DICOM SEG reader", || load_guarded(path, end)),
    })
}

fn bad(path: &Path, m: impl Into<String>) -> Error {
    Error::new(path, ErrorKind::NotLabels(m.into()))
}

/// One frame: its segment (0 in a LABELMAP) and plane position.
struct FrameInfo {
    segment: u16,
    position: [f64; 3],
}

/// How the pixels of a frame are read.
#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Binary,
    /// Inside where the value is at least this.
    Fractional(u16),
    LabelMap {
        bits: u16,
    },
}

/// Reads a SEG that passed the length guard (`end`: where its data set ends).
fn load_guarded(path: &Path, end: Option<u64>) -> Result<LoadedLabels, Error> {
    let obj = super::guard::open(OpenFileOptions::new(), path, end).map_err(|e| Error::invalid(path, e))?;
    let ts = obj.meta().transfer_syntax().trim_end_matches(['\0', ' ']).to_string();
    super::pixels::check_transfer_syntax(path, &ts)?;
    let (rows, cols) = (
        int(&obj, tags::ROWS).unwrap_or(0) as usize,
        int(&obj, tags::COLUMNS).unwrap_or(0) as usize,
    );
    let n_frames = int(&obj, tags::NUMBER_OF_FRAMES).unwrap_or(1);
    if rows == 0 || cols == 0 || !(1..=1 << 24).contains(&n_frames) {
        return Err(bad(
            path,
            format!("a SEG needs Rows, Columns and NumberOfFrames; got {rows}, {cols}, {n_frames}"),
        ));
    }
    let n_frames = n_frames as usize;
    let kind = kind_of(path, &obj)?;
    let pixels = pixel_bytes(path, &obj, kind, rows * cols, n_frames)?;
    let (frames, plane) = frames_of(path, &obj, n_frames, kind)?;
    let grid = grid_of(path, &frames, &plane, [cols, rows])?;
    let table = table_of(path, &obj, kind)?;
    let layers = fill_layers(path, &pixels, kind, &frames, &grid.slices, grid.dims, [cols, rows], &table)?;
    let map = LabelMap::new(grid.dims, layers, grid.geometry).map_err(|e| bad(path, e.to_string()))?;
    let notes = vec![format!(
        "DICOM SEG: {} segment(s), {} frame(s), {} layer(s)",
        table.len(),
        n_frames,
        map.layers().len()
    )];
    Ok(LoadedLabels {
        map,
        table,
        format: "DICOM SEG".into(),
        notes,
    })
}

fn kind_of(path: &Path, obj: &InMemDicomObject) -> Result<Kind, Error> {
    let bits = int(obj, tags::BITS_ALLOCATED).unwrap_or(0);
    let ty = string(obj, tags::SEGMENTATION_TYPE).unwrap_or_default();
    match (ty.as_str(), bits) {
        ("BINARY", 1) => Ok(Kind::Binary),
        ("FRACTIONAL", 8) => {
            let max = int(obj, tags::MAXIMUM_FRACTIONAL_VALUE).unwrap_or(255).clamp(1, 255) as u16;
            Ok(Kind::Fractional(max.div_ceil(2)))
        }
        ("LABELMAP", 8 | 16) => Ok(Kind::LabelMap { bits: bits as u16 }),
        _ => Err(bad(
            path,
            format!(
                "SegmentationType '{ty}' with BitsAllocated {bits} is not a SEG brickcast reads (BINARY 1, FRACTIONAL 8, LABELMAP 8 or 16)"
            ),
        )),
    }
}

/// The pixel data, checked to hold every frame.
fn pixel_bytes(path: &Path, obj: &InMemDicomObject, kind: Kind, plane: usize, frames: usize) -> Result<Vec<u8>, Error> {
    let e = obj.get(tags::PIXEL_DATA).ok_or_else(|| bad(path, "the SEG has no PixelData"))?;
    let bytes = e
        .to_bytes()
        .map_err(|_| Error::new(path, ErrorKind::Unsupported("encapsulated (compressed) SEG pixel data".into())))?;
    let bits_per = match kind {
        Kind::Binary => 1,
        Kind::Fractional(_) => 8,
        Kind::LabelMap { bits } => bits as usize,
    };
    let need = (plane * frames * bits_per).div_ceil(8);
    if bytes.len() < need {
        return Err(Error::new(
            path,
            ErrorKind::Truncated(format!(
                "{frames} frames of {plane} pixels need {need} bytes of PixelData, the file has {}",
                bytes.len()
            )),
        ));
    }
    Ok(bytes.into_owned())
}

/// Shared orientation and spacing: `(row direction, column direction, [col spacing, row spacing], slice spacing)`.
struct Plane {
    dirs: [[f64; 3]; 2],
    spacing: [f64; 2],
    between: Option<f64>,
}

fn frames_of(path: &Path, obj: &InMemDicomObject, n: usize, kind: Kind) -> Result<(Vec<FrameInfo>, Plane), Error> {
    let shared = first_item(obj, tags::SHARED_FUNCTIONAL_GROUPS_SEQUENCE);
    let per: Vec<&InMemDicomObject> = obj
        .get(tags::PER_FRAME_FUNCTIONAL_GROUPS_SEQUENCE)
        .and_then(|e| e.items())
        .map(|items| items.iter().collect())
        .unwrap_or_default();
    if per.len() != n {
        return Err(bad(path, format!("{n} frames but {} per-frame functional groups", per.len())));
    }
    let lookup = |frame: &InMemDicomObject, seq, tag| {
        first_item(frame, seq)
            .and_then(|i| floats(i, tag))
            .or_else(|| shared.and_then(|s| first_item(s, seq)).and_then(|i| floats(i, tag)))
    };
    let mut plane: Option<Plane> = None;
    let mut frames = Vec::with_capacity(n);
    for (f, item) in per.iter().enumerate() {
        let pos = lookup(item, tags::PLANE_POSITION_SEQUENCE, tags::IMAGE_POSITION_PATIENT);
        let iop = lookup(item, tags::PLANE_ORIENTATION_SEQUENCE, tags::IMAGE_ORIENTATION_PATIENT);
        let ps = lookup(item, tags::PIXEL_MEASURES_SEQUENCE, tags::PIXEL_SPACING);
        let (Some(pos), Some(iop), Some(ps)) = (pos, iop, ps) else {
            return Err(bad(
                path,
                format!("frame {}: no ImagePositionPatient, ImageOrientationPatient or PixelSpacing", f + 1),
            ));
        };
        if pos.len() != 3 || iop.len() != 6 || ps.len() != 2 || ps.iter().any(|&s| s <= 0.0) {
            return Err(bad(
                path,
                format!("frame {}: malformed position, orientation or pixel spacing", f + 1),
            ));
        }
        let between = first_item(item, tags::PIXEL_MEASURES_SEQUENCE)
            .or_else(|| shared.and_then(|s| first_item(s, tags::PIXEL_MEASURES_SEQUENCE)))
            .and_then(|i| floats(i, tags::SPACING_BETWEEN_SLICES))
            .and_then(|v| v.first().copied())
            .filter(|&s| s > 0.0);
        let this = Plane {
            dirs: [[iop[0], iop[1], iop[2]], [iop[3], iop[4], iop[5]]],
            spacing: [ps[1], ps[0]],
            between,
        };
        match &plane {
            None => plane = Some(this),
            Some(p) => {
                let same = (0..2).all(|r| (0..3).all(|c| (p.dirs[r][c] - this.dirs[r][c]).abs() < 1e-4))
                    && (0..2).all(|a| (p.spacing[a] - this.spacing[a]).abs() < 1e-4 * p.spacing[a]);
                if !same {
                    return Err(bad(
                        path,
                        format!("frame {} has another orientation or pixel spacing than frame 1", f + 1),
                    ));
                }
            }
        }
        let segment = match kind {
            Kind::LabelMap { .. } => 0,
            _ => first_item(item, tags::SEGMENT_IDENTIFICATION_SEQUENCE)
                .and_then(|i| int(i, tags::REFERENCED_SEGMENT_NUMBER))
                .filter(|&s| (1..=u16::MAX as i64).contains(&s))
                .ok_or_else(|| bad(path, format!("frame {}: no ReferencedSegmentNumber in 1..65535", f + 1)))? as u16,
        };
        frames.push(FrameInfo {
            segment,
            position: [pos[0], pos[1], pos[2]],
        });
    }
    let plane = plane.ok_or_else(|| bad(path, "the SEG has no frames"))?;
    Ok((frames, plane))
}

/// The grid the frames' planes span.
struct Grid {
    dims: [usize; 3],
    geometry: Geometry,
    /// Each frame's plane index.
    slices: Vec<usize>,
}

/// The grid spanning the frames' planes, and each frame's slice index.
fn grid_of(path: &Path, frames: &[FrameInfo], plane: &Plane, size: [usize; 2]) -> Result<Grid, Error> {
    let [r, c] = plane.dirs;
    let (rv, cv) = (Vec3::from_array(r), Vec3::from_array(c));
    let n = rv.cross(cv);
    let norm = n.dot(n).sqrt();
    if norm <= 0.5 || (rv.dot(rv) - 1.0).abs() > 1e-3 || (cv.dot(cv) - 1.0).abs() > 1e-3 {
        return Err(bad(path, "ImageOrientationPatient is not two unit vectors"));
    }
    let n = n.to_array().map(|x| x / norm);
    let depth: Vec<f64> = frames
        .iter()
        .map(|f| Vec3::from_array(f.position).dot(Vec3::from_array(n)))
        .collect();
    let mut sorted = depth.clone();
    sorted.sort_by(f64::total_cmp);
    sorted.dedup_by(|a, b| (*a - *b).abs() < 1e-3);
    let gap = match plane.between {
        Some(s) => s,
        None => sorted.windows(2).map(|w| w[1] - w[0]).fold(f64::INFINITY, f64::min),
    };
    let gap = if gap.is_finite() {
        gap
    } else {
        plane.spacing[0].min(plane.spacing[1])
    };
    let (lo, hi) = (sorted[0], *sorted.last().unwrap_or(&sorted[0]));
    let planes = ((hi - lo) / gap).round() + 1.0;
    let max = (frames.len() * MAX_PLANES_PER_FRAME).max(2) as f64;
    if !(planes.is_finite() && planes <= max) {
        return Err(bad(
            path,
            format!(
                "the frames span {planes} planes {gap} mm apart: more than the file's {} frames can fill",
                frames.len()
            ),
        ));
    }
    let nz = (planes as usize).max(2);
    let first = frames[depth.iter().position(|&d| (d - lo).abs() < 1e-3).unwrap_or(0)].position;
    let mut slices = Vec::with_capacity(frames.len());
    for (f, (fr, &d)) in frames.iter().zip(&depth).enumerate() {
        let k = (d - lo) / gap;
        let off = Vec3::from_array(fr.position) - Vec3::from_array(first);
        let in_plane = off.dot(rv).abs() + off.dot(cv).abs();
        if (k - k.round()).abs() > 0.05 || in_plane > 1e-2 * plane.spacing[0].min(plane.spacing[1]) {
            return Err(bad(
                path,
                format!("frame {} is not on the grid of the other frames (planes {gap} mm apart)", f + 1),
            ));
        }
        slices.push(k.round() as usize);
    }
    let dims = [size[0], size[1], nz];
    check_dims(dims).map_err(|e| bad(path, e.to_string()))?;
    let geometry = Geometry {
        spacing: [plane.spacing[0], plane.spacing[1], gap],
        origin: first,
        direction: Mat3 {
            m: [[r[0], c[0], n[0]], [r[1], c[1], n[1]], [r[2], c[2], n[2]]],
        },
    };
    geometry.validate().map_err(|e| bad(path, e.to_string()))?;
    Ok(Grid { dims, geometry, slices })
}

fn table_of(path: &Path, obj: &InMemDicomObject, kind: Kind) -> Result<LabelTable, Error> {
    let items = obj
        .get(tags::SEGMENT_SEQUENCE)
        .and_then(|e| e.items())
        .ok_or_else(|| bad(path, "the SEG has no SegmentSequence"))?;
    let mut table = LabelTable::default();
    for (i, s) in items.iter().enumerate() {
        let v = int(s, tags::SEGMENT_NUMBER)
            .filter(|&v| (1..=u16::MAX as i64).contains(&v))
            .ok_or_else(|| bad(path, format!("segment {}: no SegmentNumber in 1..65535", i + 1)))? as u16;
        if kind == (Kind::LabelMap { bits: 8 }) && v > 255 {
            return Err(bad(path, format!("segment {v} does not fit an 8-bit LABELMAP")));
        }
        let name = string(s, tags::SEGMENT_LABEL).unwrap_or_else(|| format!("segment {v}"));
        let color = s
            .get(tags::RECOMMENDED_DISPLAY_CIE_LAB_VALUE)
            .and_then(|e| e.to_multi_int::<i64>().ok())
            .filter(|v| v.len() == 3)
            .map(|l| lab_to_srgb([l[0], l[1], l[2]].map(|x| x.clamp(0, 65535) as f64)))
            .unwrap_or_else(|| palette(v));
        if table.get(v).is_some() {
            return Err(bad(path, format!("segment number {v} appears twice")));
        }
        table
            .insert(
                v,
                Label {
                    name,
                    color,
                    opacity: 1.0,
                    visible: true,
                },
            )
            .map_err(|e| bad(path, e.to_string()))?;
    }
    Ok(table)
}

/// Whether pixel `p` of frame `f` is inside (BINARY, FRACTIONAL), or its
/// segment number (LABELMAP).
fn pixel(bytes: &[u8], kind: Kind, plane: usize, f: usize, p: usize) -> u16 {
    let i = f * plane + p;
    match kind {
        Kind::Binary => ((bytes[i / 8] >> (i % 8)) & 1) as u16,
        Kind::Fractional(t) => (bytes[i] as u16 >= t) as u16,
        Kind::LabelMap { bits: 8 } => bytes[i] as u16,
        Kind::LabelMap { .. } => u16::from_le_bytes([bytes[2 * i], bytes[2 * i + 1]]),
    }
}

#[allow(clippy::too_many_arguments)]
fn fill_layers(
    path: &Path,
    bytes: &[u8],
    kind: Kind,
    frames: &[FrameInfo],
    slices: &[usize],
    dims: [usize; 3],
    size: [usize; 2],
    table: &LabelTable,
) -> Result<Vec<Vec<u16>>, Error> {
    let plane = size[0] * size[1];
    let total = dims.iter().product::<usize>();
    let alloc = || -> Result<Vec<u16>, Error> {
        let mut v = Vec::new();
        v.try_reserve_exact(total).map_err(|_| {
            bad(
                path,
                format!("out of memory for a {dims:?} label layer ({} MiB)", (total * 2) >> 20),
            )
        })?;
        v.resize(total, 0);
        Ok(v)
    };
    let mut layers: Vec<Vec<u16>> = Vec::new();
    if let Kind::LabelMap { .. } = kind {
        let mut layer = alloc()?;
        for (f, &k) in slices.iter().enumerate() {
            for p in 0..plane {
                let v = pixel(bytes, kind, plane, f, p);
                if v != 0 && table.get(v).is_none() {
                    return Err(bad(
                        path,
                        format!("frame {} holds {v}, which no segment of the SegmentSequence numbers", f + 1),
                    ));
                }
                if v != 0 {
                    layer[k * plane + p] = v;
                }
            }
        }
        layers.push(layer);
        return Ok(layers);
    }
    let mut by_segment: BTreeMap<u16, Vec<usize>> = BTreeMap::new();
    for (f, fr) in frames.iter().enumerate() {
        if table.get(fr.segment).is_none() {
            return Err(bad(
                path,
                format!("frame {} references segment {}, which the SegmentSequence lacks", f + 1, fr.segment),
            ));
        }
        by_segment.entry(fr.segment).or_default().push(f);
    }
    for (&seg, fs) in &by_segment {
        let voxels: Vec<usize> = fs
            .iter()
            .flat_map(|&f| {
                (0..plane)
                    .filter(move |&p| pixel(bytes, kind, plane, f, p) != 0)
                    .map(move |p| slices[f] * plane + p)
            })
            .collect();
        let layer = match layers.iter().position(|l| voxels.iter().all(|&i| l[i] == 0 || l[i] == seg)) {
            Some(l) => l,
            None if layers.len() < MAX_LAYERS => {
                layers.push(alloc()?);
                layers.len() - 1
            }
            None => return Err(bad(path, format!("the segments overlap in more than {MAX_LAYERS} layers"))),
        };
        for i in voxels {
            layers[layer][i] = seg;
        }
    }
    if layers.is_empty() {
        layers.push(alloc()?);
    }
    Ok(layers)
}

/// DICOM's CIE L\*a\*b\* (each 0–65535: L\* over 0–100, a\* and b\* over
/// −128–127) to sRGB in [0, 1], D65 white (PS3.3 C.10.7.1.1).
fn lab_to_srgb(lab: [f64; 3]) -> [f32; 3] {
    let l = lab[0] * 100.0 / 65535.0;
    let a = lab[1] * 255.0 / 65535.0 - 128.0;
    let b = lab[2] * 255.0 / 65535.0 - 128.0;
    let fy = (l + 16.0) / 116.0;
    let (fx, fz) = (fy + a / 500.0, fy - b / 200.0);
    let inv = |t: f64| {
        if t > 6.0 / 29.0 {
            t * t * t
        } else {
            3.0 * (6.0f64 / 29.0).powi(2) * (t - 4.0 / 29.0)
        }
    };
    let (x, y, z) = (0.95047 * inv(fx), inv(fy), 1.08883 * inv(fz));
    let lin = [
        3.2406 * x - 1.5372 * y - 0.4986 * z,
        -0.9689 * x + 1.8758 * y + 0.0415 * z,
        0.0557 * x - 0.2040 * y + 1.0570 * z,
    ];
    lin.map(|c| {
        let c = c.clamp(0.0, 1.0);
        let s = if c <= 0.0031308 {
            12.92 * c
        } else {
            1.055 * c.powf(1.0 / 2.4) - 0.055
        };
        s as f32
    })
}

fn floats(obj: &InMemDicomObject, tag: dicom_core::Tag) -> Option<Vec<f64>> {
    obj.get(tag)?
        .to_multi_float64()
        .ok()
        .filter(|v| !v.is_empty() && v.iter().all(|x| x.is_finite()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lab_white_black_and_red() {
        let w = lab_to_srgb([65535.0, 32896.0, 32896.0]);
        assert!(w.iter().all(|&c| (c - 1.0).abs() < 0.01), "{w:?}");
        assert_eq!(lab_to_srgb([0.0, 32896.0, 32896.0]), [0.0; 3]);
        // sRGB red is L*a*b* (53.24, 80.09, 67.20).
        let red = lab_to_srgb([
            53.24 / 100.0 * 65535.0,
            (80.09 + 128.0) / 255.0 * 65535.0,
            (67.20 + 128.0) / 255.0 * 65535.0,
        ]);
        assert!((red[0] - 1.0).abs() < 0.01 && red[1] < 0.02 && red[2] < 0.02, "{red:?}");
    }
}
