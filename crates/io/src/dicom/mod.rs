//! DICOM in: a folder of slices (or one multi-frame file) → one [`Volume`].
//!
//! Three passes, each with its own invariant:
//!
//! 1. **Headers** (`header`): every file under the folder is parsed up to,
//!    not including, its pixel data, in parallel. Non-DICOM files, DICOMDIRs,
//!    reports and other non-image objects are skipped with a note and can
//!    never become slices.
//! 2. **Assembly** (`series`): slices are grouped by SeriesInstanceUID, one
//!    series is picked (`LoadOptions::series`, else the largest), and its
//!    slices are sorted along the slice normal and checked to lie on a
//!    regular grid; missing slices, uneven spacing, mixed sizes and mixed
//!    orientations are errors naming the files.
//! 3. **Pixels** (`pixels`): each file is decoded once, in parallel, straight
//!    into its slices of the volume's sample buffer; the modality LUT is then
//!    applied in place (`finish`), so peak memory is the volume plus one
//!    file per worker thread.
//!
//! Values: `value = stored · RescaleSlope + RescaleIntercept` (the modality
//! LUT, as pydicom's `apply_modality_lut`). When every slice has slope 1 and
//! an integral intercept and the values fit 16 bits signed (all CT in HU),
//! the volume uses [`ValueMapping::SIGNED16`], exactly as
//! [`Volume::from_i16`] would; any other shared slope/intercept is kept as an
//! exact [`ValueMapping`]; slopes or intercepts that differ between slices are
//! quantized to 65536 levels (and noted). 32-bit samples (uncompressed only:
//! RT dose, with `DoseGridScaling` as the slope) take a separate path, one
//! frame of `f64` at a time, and are quantized as [`Volume::from_f64_values`]
//! does (two passes: a range scan, then the stored values).
//!
//! dicom-object sizes each element's buffer by the length in its header
//! before reading it. Every file therefore first goes through the length
//! guard (`guard.rs`), which runs dicom-parser's own data set reader over it
//! and refuses any length beyond the bytes the file has left, so no buffer is
//! ever larger than the file.

mod guard;
mod header;
mod pixels;
pub mod seg;
mod series;
mod shield;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use brickcast_core::volume::{check_dims, RangeScan};
use brickcast_core::{ValueMapping, Volume};
use rayon::prelude::*;

use crate::error::{Error, ErrorKind, SeriesChoice};
use crate::loaded::{LoadOptions, Loaded, SourceInfo};
use header::{scan_file, Scanned, SkipReason};
use series::{assemble, group_by_series, Rescale, SliceHeader};

/// One series found in a folder (for `brickcast info` and `--series`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SeriesSummary {
    pub series_instance_uid: String,
    pub series_number: Option<i64>,
    pub modality: Option<String>,
    pub description: Option<String>,
    /// Image planes (frames of multi-frame files count one each).
    pub slices: usize,
    pub files: usize,
    /// Columns × rows of the first slice.
    pub size: [u16; 2],
}

/// Most files looked at in one folder walk (a guard against `brickcast info /`).
const MAX_FILES: usize = 1_000_000;
/// Deepest folder nesting followed.
const MAX_DEPTH: usize = 32;

/// What a DICOM load found besides the volume (for `brickcast info`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SeriesReport {
    /// Slices in the loaded volume.
    pub slices_used: usize,
    /// Files looked at and not used as images (the notes say why).
    pub files_skipped: usize,
    /// Every series found, largest first (the loaded one among them).
    pub series: Vec<SeriesSummary>,
}

/// Loads one series from a folder of DICOM files (searched recursively).
pub fn load_dir(dir: &Path, opts: &LoadOptions) -> Result<Loaded, Error> {
    load_with_report(dir, opts).map(|(l, _)| l)
}

/// Loads a single DICOM file: a multi-frame file on its own; a single-frame
/// file together with the other slices of its series in the same folder; a
/// DICOMDIR by loading the folder it indexes.
pub fn load_file(path: &Path, opts: &LoadOptions) -> Result<Loaded, Error> {
    load_with_report(path, opts).map(|(l, _)| l)
}

/// [`load_dir`] or [`load_file`] (by what `path` is), with the series report.
pub fn load_with_report(path: &Path, opts: &LoadOptions) -> Result<(Loaded, SeriesReport), Error> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if meta.is_dir() {
        let files = walk(path, true)?;
        let scan = scan_files(&files);
        return load_scanned(path, scan, opts, Vec::new());
    }
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    match scan_file(path) {
        Scanned::Skipped(SkipReason::Dicomdir) => {
            let files = walk(parent, true)?;
            let note = format!("{} is a DICOMDIR: loaded the folder it sits in", path.display());
            load_scanned(parent, scan_files(&files), opts, vec![note])
        }
        Scanned::Skipped(reason) => Err(skip_error(path, &reason)),
        Scanned::Slices(slices) if slices.len() > 1 => {
            let scan = Scan {
                files: 1,
                slices,
                skipped: Vec::new(),
            };
            load_scanned(path, scan, opts, Vec::new())
        }
        Scanned::Slices(slices) => {
            let uid = slices[0].series_uid.clone();
            let files = walk(parent, false)?;
            let mut scan = scan_files(&files);
            let others = scan.slices.iter().filter(|s| s.series_uid != uid).count();
            scan.slices.retain(|s| s.series_uid == uid);
            let here = slices[0].position;
            let apart = |s: &SliceHeader| s.position.iter().zip(here).any(|(a, b)| (a - b).abs() > 1e-3);
            if !scan.slices.iter().any(apart) {
                return Err(Error::invalid(
                    path,
                    format!(
                        "a single {}×{} image, not a volume: its folder holds no other slice of its series \
                         (a volume needs at least 2 slices)",
                        slices[0].cols, slices[0].rows
                    ),
                ));
            }
            let note = format!(
                "{} is one slice: loaded its series from {} ({} slice(s){})",
                path.display(),
                parent.display(),
                scan.slices.len(),
                if others > 0 {
                    format!("; {others} slice(s) of other series ignored")
                } else {
                    String::new()
                }
            );
            let opts = LoadOptions {
                series: Some(uid),
                ..opts.clone()
            };
            load_scanned(parent, scan, &opts, vec![note])
        }
    }
}

/// The series in a folder, largest first, without decoding any pixels.
pub fn list_series(dir: &Path) -> Result<Vec<SeriesSummary>, Error> {
    let files = walk(dir, true)?;
    let scan = scan_files(&files);
    Ok(summaries(&group_by_series(scan.slices)))
}

/// Does `path` start like a DICOM file ("DICM" after the 128-byte preamble)?
pub fn looks_like_dicom(path: &Path) -> bool {
    use std::io::Read;
    let mut head = [0u8; 132];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut head))
        .map(|_| &head[128..] == b"DICM")
        .unwrap_or(false)
}

struct Scan {
    files: usize,
    slices: Vec<SliceHeader>,
    skipped: Vec<(PathBuf, SkipReason)>,
}

fn scan_files(files: &[PathBuf]) -> Scan {
    let results: Vec<Scanned> = files.par_iter().map(|p| scan_file(p)).collect();
    let mut scan = Scan {
        files: files.len(),
        slices: Vec::new(),
        skipped: Vec::new(),
    };
    for (p, r) in files.iter().zip(results) {
        match r {
            Scanned::Slices(v) => scan.slices.extend(v),
            Scanned::Skipped(why) => scan.skipped.push((p.clone(), why)),
        }
    }
    scan
}

fn skip_error(path: &Path, why: &SkipReason) -> Error {
    match why {
        SkipReason::NotDicom(d) => Error::invalid(path, format!("not a readable DICOM file: {d}")),
        SkipReason::Malformed(d) => Error::invalid(path, format!("malformed DICOM file: {d}")),
        SkipReason::Dicomdir => Error::invalid(path, "a DICOMDIR is an index, not an image"),
        SkipReason::NotImage(d) => Error::unsupported(path, format!("not an image ({d})")),
        SkipReason::NotVolumeSlice(d) => Error::unsupported(path, format!("not a slice of a volume ({d})")),
        SkipReason::Unsupported(d) => Error::unsupported(path, d.clone()),
    }
}

/// Files under `dir` (recursively if asked), sorted for a stable order.
fn walk(dir: &Path, recursive: bool) -> Result<Vec<PathBuf>, Error> {
    let mut out = Vec::new();
    let mut stack = vec![(dir.to_path_buf(), 0usize)];
    while let Some((d, depth)) = stack.pop() {
        let entries = std::fs::read_dir(&d).map_err(|e| Error::io(&d, e))?;
        for entry in entries {
            let entry = entry.map_err(|e| Error::io(&d, e))?;
            // DirEntry::file_type does not follow symlinks: linked folders are
            // not entered (no loops); linked files are read.
            let Ok(ft) = entry.file_type() else { continue };
            let p = entry.path();
            if ft.is_dir() {
                if recursive && depth < MAX_DEPTH {
                    stack.push((p, depth + 1));
                }
            } else if ft.is_file() || (ft.is_symlink() && p.is_file()) {
                out.push(p);
                if out.len() > MAX_FILES {
                    return Err(Error::invalid(
                        dir,
                        format!("more than {MAX_FILES} files under this folder; point brickcast at the series folder"),
                    ));
                }
            }
        }
    }
    out.sort();
    Ok(out)
}

fn summaries(by_series: &BTreeMap<String, Vec<SliceHeader>>) -> Vec<SeriesSummary> {
    let mut v: Vec<SeriesSummary> = by_series
        .iter()
        .map(|(uid, s)| {
            let mut files: Vec<&Path> = s.iter().map(|h| h.path.as_path()).collect();
            files.dedup();
            SeriesSummary {
                series_instance_uid: uid.clone(),
                series_number: s[0].series_number,
                modality: s[0].modality.clone(),
                description: s[0].description.clone(),
                slices: s.len(),
                files: files.len(),
                size: [s[0].cols, s[0].rows],
            }
        })
        .collect();
    v.sort_by(|a, b| {
        b.slices
            .cmp(&a.slices)
            .then_with(|| a.series_instance_uid.cmp(&b.series_instance_uid))
    });
    v
}

fn describe(s: &SeriesSummary) -> String {
    let mut d = format!("{} ({} slices", s.series_instance_uid, s.slices);
    if let Some(m) = &s.modality {
        d += &format!(", {m}");
    }
    if let Some(x) = &s.description {
        d += &format!(", \"{x}\"");
    }
    d + ")"
}

fn load_scanned(dir: &Path, scan: Scan, opts: &LoadOptions, mut notes: Vec<String>) -> Result<(Loaded, SeriesReport), Error> {
    let Scan { files, slices, skipped } = scan;
    let skipped_notes = skipped_summary(&skipped);
    if slices.is_empty() {
        return Err(Error::invalid(
            dir,
            if files == 0 {
                "no files in this folder (no DICOM images)".to_string()
            } else {
                format!("no DICOM image slices among {files} file(s): {}", skipped_notes.join("; "))
            },
        ));
    }

    let mut by_series = group_by_series(slices);
    let all = summaries(&by_series);
    let chosen = choose_series(dir, &all, opts, &mut notes)?;
    let series = by_series.remove(&chosen).unwrap_or_default();
    let other_slices: usize = by_series.values().map(Vec::len).sum();
    let first = series[0].clone();
    check_decodable(&series)?;

    let total_planes = series.len();
    let mut asm = assemble(series, opts.frame, dir)?;
    notes.append(&mut asm.notes);
    let dims = asm.dims;
    let volume = decode_series(&asm, dir, &mut notes)?;
    let used = asm.slices.len();
    notes.insert(
        0,
        format!(
            "{used} slices used ({}×{} pixels, {} file(s) read); {} file(s) skipped{}",
            dims[0],
            dims[1],
            files - skipped.len(),
            skipped.len(),
            if other_slices > 0 {
                format!("; {other_slices} slice(s) of other series not loaded")
            } else {
                String::new()
            }
        ),
    );
    if total_planes > used {
        notes.push(format!(
            "{} image(s) of the series not used (other frames/volumes)",
            total_planes - used
        ));
    }
    notes.extend(skipped_notes);
    if let Some(w) = unreadable_warning(&skipped) {
        notes.insert(0, w);
    }
    let loaded = Loaded {
        volume,
        info: SourceInfo {
            format: "dicom".into(),
            dtype: dtype_name(&first.pixel),
            modality: first.modality.clone(),
            description: first.description.clone(),
            has_patient_orientation: true,
            notes,
        },
    };
    let report = SeriesReport {
        slices_used: used,
        files_skipped: skipped.len(),
        series: all,
    };
    Ok((loaded, report))
}

/// Skipped files, counted by reason, with one example each.
/// A warning when files of the folder could not be read: each may be a
/// slice of this series, so this is never silent (`--strict` refuses it).
fn unreadable_warning(skipped: &[(PathBuf, SkipReason)]) -> Option<String> {
    let unreadable = skipped.iter().filter(|(_, why)| matches!(why, SkipReason::Malformed(_))).count();
    (unreadable > 0).then(|| {
        format!(
            "{}{unreadable} DICOM file(s) in the folder could not be read and were skipped: the series may be missing slices",
            crate::WARNING
        )
    })
}

fn skipped_summary(skipped: &[(PathBuf, SkipReason)]) -> Vec<String> {
    let mut by_reason: BTreeMap<&'static str, (usize, String)> = BTreeMap::new();
    for (p, why) in skipped {
        let e = by_reason
            .entry(why.category())
            .or_insert((0, format!("{}: {}", p.display(), why.detail())));
        e.0 += 1;
    }
    by_reason
        .iter()
        .map(|(what, (n, example))| format!("skipped {n} file(s): {what} (e.g. {example})"))
        .collect()
}

/// The series to load: `--series` (a UID or a unique prefix), else the
/// largest; notes the others when there are several.
fn choose_series(dir: &Path, all: &[SeriesSummary], opts: &LoadOptions, notes: &mut Vec<String>) -> Result<String, Error> {
    let chosen = match &opts.series {
        Some(want) => {
            let hits: Vec<&SeriesSummary> = all
                .iter()
                .filter(|s| s.series_instance_uid == *want || s.series_instance_uid.starts_with(want.as_str()))
                .collect();
            let exact = all.iter().find(|s| s.series_instance_uid == *want);
            let choices = |v: &mut dyn Iterator<Item = &SeriesSummary>| {
                v.map(|s| SeriesChoice {
                    uid: s.series_instance_uid.clone(),
                    summary: describe(s),
                })
                .collect()
            };
            match (exact, hits.as_slice()) {
                (Some(s), _) => s.series_instance_uid.clone(),
                (None, [s]) => s.series_instance_uid.clone(),
                (None, []) => {
                    let available = choices(&mut all.iter());
                    return Err(Error::new(
                        dir,
                        ErrorKind::NoSuchSeries {
                            wanted: want.clone(),
                            available,
                        },
                    ));
                }
                (None, many) => {
                    let matches = choices(&mut many.iter().copied());
                    return Err(Error::new(
                        dir,
                        ErrorKind::AmbiguousSeries {
                            prefix: want.clone(),
                            matches,
                        },
                    ));
                }
            }
        }
        None => all[0].series_instance_uid.clone(),
    };
    if all.len() > 1 {
        let others: Vec<String> = all.iter().filter(|s| s.series_instance_uid != chosen).map(describe).collect();
        let how = if opts.series.is_some() { "the requested" } else { "the largest" };
        let this = all
            .iter()
            .find(|s| s.series_instance_uid == chosen)
            .map(describe)
            .unwrap_or_default();
        notes.push(format!(
            "the folder holds {} series; loaded {how} one, {this}; others (choose with --series UID): {}",
            all.len(),
            others.join("; ")
        ));
    }
    Ok(chosen)
}

/// Fails before decoding anything: unknown transfer syntaxes and truncated files.
fn check_decodable(series: &[SliceHeader]) -> Result<(), Error> {
    let mut syntaxes: Vec<&str> = series.iter().map(|s| s.pixel.transfer_syntax.as_str()).collect();
    syntaxes.sort_unstable();
    syntaxes.dedup();
    for ts in syntaxes {
        let s = series.iter().find(|s| s.pixel.transfer_syntax == ts).unwrap_or(&series[0]);
        pixels::check_transfer_syntax(&s.path, ts)?;
    }
    if let Some(s) = series.iter().find(|s| s.truncated.is_some()) {
        return Err(Error::truncated(&s.path, s.truncated.clone().unwrap_or_default()));
    }
    Ok(())
}

/// The assembled slices decoded into one volume (32-bit or 8/16-bit path).
fn decode_series(asm: &series::Assembled, dir: &Path, notes: &mut Vec<String>) -> Result<Volume, Error> {
    let n = check_dims(asm.dims).map_err(|e| Error::new(dir, e.into()))?;
    let volume = if asm.slices.iter().any(|s| s.pixel.bits_allocated == 32) {
        if let Some(s) = asm.slices.iter().find(|s| s.pixel.bits_allocated != 32) {
            return Err(Error::unsupported(&s.path, "a series mixing 32-bit and narrower slices"));
        }
        notes.push("32-bit samples: values quantized to 16 bits (the mapping records the step)".into());
        decode_wide(asm, n, dir)?
    } else {
        decode_narrow(asm, n, dir, notes)?
    };
    if asm.slices.iter().any(|s| s.pixel.monochrome1) {
        notes.push("MONOCHROME1: stored values inverted over their range so that bright is high".into());
    }
    Ok(volume)
}

/// The element type as `brickcast info` shows it ("int16 (12 bits stored)").
fn dtype_name(p: &series::PixelFormat) -> String {
    format!(
        "{}int{}{}",
        if p.signed { "" } else { "u" },
        p.bits_allocated,
        if p.bits_stored != p.bits_allocated {
            format!(" ({} bits stored)", p.bits_stored)
        } else {
            String::new()
        }
    )
}

/// The 8/16-bit path: decode into the volume's `u16` buffer, then apply
/// the modality LUT in place (peak memory: the volume + one file per worker).
fn decode_narrow(asm: &series::Assembled, n: usize, dir: &Path, notes: &mut Vec<String>) -> Result<Volume, Error> {
    let dims = asm.dims;
    let slice_len = dims[0] * dims[1];
    // Decode: each file once, straight into its slices of the buffer.
    let mut data = vec![0u16; n];
    let mut ranges = vec![(0i32, 0i32); dims[2]];
    {
        let work = file_jobs(asm, &mut data, slice_len);
        // Collecting into a Result stops the other workers at the first error.
        let decoded = work
            .into_par_iter()
            .map(|job| pixels::decode_file(job.path, job.pixel, job.outs).map(|r| (job.slices, r)))
            .collect::<Result<Vec<_>, Error>>()?;
        for (slices, rs) in decoded {
            for (k, range) in slices.into_iter().zip(rs) {
                ranges[k] = range;
            }
        }
    }

    let rescales: Vec<Rescale> = asm.slices.iter().map(|s| s.rescale).collect();
    let biases: Vec<i32> = asm.slices.iter().map(|s| pixels::bias(&s.pixel)).collect();
    let (mapping, note) = finish(&mut data, slice_len, &ranges, &rescales, &biases).map_err(|m| Error::invalid(&asm.slices[0].path, m))?;
    notes.extend(note);
    Volume::new(dims, data, mapping, asm.geometry).map_err(|e| Error::new(dir, e.into()))
}

/// The 32-bit path: raw values as f64, rescaled per slice, quantized as
/// [`Volume::from_f64_values`] does. Two passes over the files, each
/// decoding one frame at a time: a range scan, then the stored values
/// straight into the volume (peak: the volume plus, per worker thread, one
/// file and one frame of `f64`; the file is decoded twice).
fn decode_wide(asm: &series::Assembled, n: usize, dir: &Path) -> Result<Volume, Error> {
    let slice_len = asm.dims[0] * asm.dims[1];
    let rescaled = |k: usize, v: f64| {
        let r = asm.slices[k].rescale;
        v * r.slope + r.intercept
    };
    // Pass 1: the range of each slice, folded in slice order below.
    let mut by_file: BTreeMap<&Path, Vec<(usize, u32)>> = BTreeMap::new();
    for (k, s) in asm.slices.iter().enumerate() {
        by_file.entry(s.path.as_path()).or_default().push((k, s.frame));
    }
    let mut scans: Vec<Option<RangeScan>> = vec![None; asm.slices.len()];
    let found = by_file
        .into_par_iter()
        .map(|(path, ks)| {
            let frames: Vec<u32> = ks.iter().map(|&(_, f)| f).collect();
            let mut out = Vec::with_capacity(ks.len());
            pixels::decode_file_wide(path, &asm.slices[ks[0].0].pixel, &frames, slice_len, |i, raw| {
                let k = ks[i].0;
                let mut scan = RangeScan::new();
                raw.iter().for_each(|&v| scan.push(rescaled(k, v)));
                out.push((k, scan));
            })
            .map(|()| out)
        })
        .collect::<Result<Vec<_>, Error>>()?;
    for (k, scan) in found.into_iter().flatten() {
        scans[k] = Some(scan);
    }
    for s in &asm.slices {
        let r = s.rescale;
        if !r.slope.is_finite() || r.slope == 0.0 || !r.intercept.is_finite() {
            return Err(Error::invalid(
                &s.path,
                format!("RescaleSlope {} / RescaleIntercept {} are not usable", r.slope, r.intercept),
            ));
        }
    }
    let quant = scans
        .into_iter()
        .fold(RangeScan::new(), |all, s| all.merge(&s.unwrap_or_else(RangeScan::new)))
        .finish();
    // Pass 2: the stored values, into each file's slices of the volume.
    let mut data = vec![0u16; n];
    {
        let work = file_jobs(asm, &mut data, slice_len);
        work.into_par_iter()
            .map(|job| {
                let frames: Vec<u32> = job.outs.iter().map(|(f, _)| *f).collect();
                let mut outs = job.outs;
                pixels::decode_file_wide(job.path, job.pixel, &frames, slice_len, |i, raw| {
                    let k = job.slices[i];
                    for (o, &v) in outs[i].1.iter_mut().zip(raw) {
                        *o = quant.stored(rescaled(k, v));
                    }
                })
            })
            .collect::<Result<Vec<()>, Error>>()?;
    }
    Volume::new(asm.dims, data, quant.mapping(), asm.geometry).map_err(|e| Error::new(dir, e.into()))
}

/// One file's share of the decode pass: its frames and where they go.
struct FileJob<'a, T> {
    path: &'a Path,
    pixel: &'a series::PixelFormat,
    /// Slice index in the volume of each entry of `outs`.
    slices: Vec<usize>,
    outs: Vec<(u32, &'a mut [T])>,
}

/// Splits `buffer` into slices and hands each file the slices it fills.
fn file_jobs<'a, T>(asm: &'a series::Assembled, buffer: &'a mut [T], slice_len: usize) -> Vec<FileJob<'a, T>> {
    let mut chunks: Vec<Option<&mut [T]>> = buffer.chunks_mut(slice_len).map(Some).collect();
    let mut by_file: BTreeMap<&Path, Vec<(usize, u32)>> = BTreeMap::new();
    for (k, s) in asm.slices.iter().enumerate() {
        by_file.entry(s.path.as_path()).or_default().push((k, s.frame));
    }
    by_file
        .into_iter()
        .map(|(path, ks)| FileJob {
            path,
            pixel: &asm.slices[ks[0].0].pixel,
            slices: ks.iter().map(|&(k, _)| k).collect(),
            outs: ks.iter().filter_map(|&(k, f)| chunks[k].take().map(|c| (f, c))).collect(),
        })
        .collect()
}

/// Applies the modality LUT to `raw + bias` samples in place and returns the
/// volume's mapping (see the module doc for the three cases).
fn finish(
    data: &mut [u16],
    slice_len: usize,
    ranges: &[pixels::RawRange],
    rescales: &[Rescale],
    biases: &[i32],
) -> Result<(ValueMapping, Option<String>), String> {
    if let Some(r) = rescales
        .iter()
        .find(|r| !r.slope.is_finite() || r.slope == 0.0 || !r.intercept.is_finite())
    {
        return Err(format!(
            "RescaleSlope {} / RescaleIntercept {} are not usable",
            r.slope, r.intercept
        ));
    }
    let integral = |v: f64| v.fract() == 0.0 && v.abs() < 1e9;
    let value_range = |k: usize| {
        let (r, (lo, hi)) = (rescales[k], ranges[k]);
        let (a, b) = (lo as f64 * r.slope + r.intercept, hi as f64 * r.slope + r.intercept);
        (a.min(b), a.max(b))
    };
    let (lo, hi) = (0..ranges.len())
        .map(value_range)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (c, d)| (a.min(c), b.max(d)));
    let same = rescales.iter().all(|r| r == &rescales[0]) && biases.iter().all(|b| *b == biases[0]);

    // Integer values that fit i16 (CT in HU): stored = value + 32768, exactly.
    if rescales.iter().all(|r| r.slope == 1.0 && integral(r.intercept)) && lo >= -32768.0 && hi <= 32767.0 {
        data.par_chunks_mut(slice_len).enumerate().for_each(|(k, s)| {
            let shift = rescales[k].intercept as i32 + 32768 - biases[k];
            if shift != 0 {
                s.iter_mut().for_each(|v| *v = (*v as i32 + shift) as u16);
            }
        });
        return Ok((ValueMapping::SIGNED16, None));
    }
    // One slope and intercept for all: keep the stored values, record the map.
    if same {
        let r = rescales[0];
        let mapping = ValueMapping {
            scale: r.slope,
            offset: r.intercept - biases[0] as f64 * r.slope,
        };
        return Ok((mapping, None));
    }
    // Per-slice rescale: requantize onto one scale (exact if it is integral).
    let exact = rescales.iter().all(|r| integral(r.slope) && integral(r.intercept)) && hi - lo <= 65535.0;
    let step = if exact || hi <= lo { 1.0 } else { (hi - lo) / 65535.0 };
    data.par_chunks_mut(slice_len).enumerate().for_each(|(k, s)| {
        let (r, b) = (rescales[k], biases[k]);
        s.iter_mut().for_each(|v| {
            let value = (*v as i32 - b) as f64 * r.slope + r.intercept;
            *v = ((value - lo) / step).round().clamp(0.0, 65535.0) as u16;
        });
    });
    let note =
        (!exact).then(|| format!("RescaleSlope/RescaleIntercept differ between slices: values quantized to 65536 levels of {step:.6}"));
    Ok((ValueMapping { scale: step, offset: lo }, note))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn r(slope: f64, intercept: f64) -> Rescale {
        Rescale { slope, intercept }
    }

    #[test]
    fn ct_rescale_is_exact_signed16() {
        // Two slices of signed raw values (bias 32768), intercept -1024.
        let raw = [-1024i32, 0, 1000, 3071 + 1024];
        let mut data: Vec<u16> = raw.iter().map(|&v| (v + 32768) as u16).collect();
        let (m, note) = finish(&mut data, 2, &[(-1024, 0), (1000, 4095)], &[r(1.0, -1024.0); 2], &[32768; 2]).unwrap();
        assert_eq!(m, ValueMapping::SIGNED16);
        assert!(note.is_none());
        let hu: Vec<f64> = data.iter().map(|&s| m.to_value(s as f64)).collect();
        assert_eq!(hu, [-2048.0, -1024.0, -24.0, 3071.0]);
    }

    #[test]
    fn shared_fractional_rescale_keeps_stored_values() {
        let mut data = vec![0u16, 10, 20, 4095];
        let (m, _) = finish(&mut data, 2, &[(0, 10), (20, 4095)], &[r(0.5, -3.25); 2], &[0; 2]).unwrap();
        assert_eq!(data, [0, 10, 20, 4095]);
        assert_eq!(m.to_value(4095.0), 4095.0 * 0.5 - 3.25);
    }

    #[test]
    fn per_slice_rescale_is_requantized() {
        let mut data = vec![0u16, 100, 0, 100];
        let (m, note) = finish(&mut data, 2, &[(0, 100), (0, 100)], &[r(0.1, 0.0), r(0.2, 5.0)], &[0; 2]).unwrap();
        assert!(note.is_some());
        let v: Vec<f64> = data.iter().map(|&s| m.to_value(s as f64)).collect();
        for (got, want) in v.iter().zip([0.0, 10.0, 5.0, 25.0]) {
            assert!((got - want).abs() <= m.scale, "{got} vs {want}");
        }
        assert!(finish(&mut data, 2, &[(0, 1); 2], &[r(0.0, 0.0); 2], &[0; 2]).is_err());
    }
}
