//! DICOM series assembly: a bag of slice headers → one regular grid.
//!
//! Invariant: after [`assemble`], slice `k` of the output is the `k`-th
//! distinct position along the slice normal `n = row × col` (sorted by
//! `ImagePositionPatient · n`, never by file name or InstanceNumber), and
//! `origin + direction · diag(spacing) · (i, j, k)` reproduces every slice's
//! ImagePositionPatient to within [`position_tolerance`]. A series that cannot
//! be put on such a grid (missing slices, uneven spacing, mixed sizes or
//! orientations) is an error that names the files involved: brickcast's
//! [`Volume`](brickcast_core::Volume) has a single spacing per axis, and
//! placing the slices after a gap at the wrong depth would be a silent lie.
//!
//! Index convention: DICOM pixel data is row after row, so the fastest voxel
//! axis `i` is the column index (it runs along the *row* direction, the first
//! triplet of ImageOrientationPatient) and `j` is the row index (along the
//! *column* direction). `PixelSpacing` is `[between rows, between columns]`,
//! so `spacing = [PixelSpacing[1], PixelSpacing[0], slice step]`.
//!
//! Gantry tilt: a tilted CT acquisition keeps axial-looking slices but shifts
//! each one sideways, so the slice-to-slice offset is not parallel to `n`.
//! Then the third direction column is the measured mean step vector
//! `(IPP_last − IPP_first) / (N − 1)` (normalized; its length is the k
//! spacing), which makes the volume sheared (a non-orthogonal direction
//! matrix) but puts every slice exactly where the scanner says it is. ITK's
//! series reader ignores the tilt and uses `n`; we keep `n` whenever the
//! sideways drift over the whole series stays within tolerance, so untilted
//! series match ITK exactly.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use brickcast_core::math::{Mat3, Vec3};
use brickcast_core::Geometry;

use crate::error::Error;

/// How stored values become data values: `value = stored * slope + intercept`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Rescale {
    pub slope: f64,
    pub intercept: f64,
}

impl Rescale {
    pub const IDENTITY: Rescale = Rescale {
        slope: 1.0,
        intercept: 0.0,
    };
}

/// The sample layout of a slice's pixel data.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct PixelFormat {
    pub transfer_syntax: String,
    pub bits_allocated: u16,
    pub bits_stored: u16,
    pub high_bit: u16,
    pub signed: bool,
    pub monochrome1: bool,
    pub number_of_frames: u32,
}

/// Keys that order several images taken at one position (4D, multi-echo).
#[derive(Clone, Debug, Default, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) struct OrderKeys {
    pub temporal_position: Option<i64>,
    /// TriggerTime in microseconds (so that it orders as an integer).
    pub trigger_time_us: Option<i64>,
    pub acquisition: Option<i64>,
    pub echo: Option<i64>,
    pub instance: Option<i64>,
    pub frame: u32,
}

/// One image plane (a single-frame file, or one frame of a multi-frame file).
#[derive(Clone, Debug)]
pub(crate) struct SliceHeader {
    pub path: PathBuf,
    /// Frame index within the file (0 for single-frame files).
    pub frame: u32,
    pub series_uid: String,
    pub sop_uid: String,
    pub rows: u16,
    pub cols: u16,
    pub position: [f64; 3],
    /// Row direction cosines, then column direction cosines.
    pub orientation: [f64; 6],
    /// `[between rows, between columns]`, as in the file.
    pub pixel_spacing: [f64; 2],
    pub rescale: Rescale,
    pub keys: OrderKeys,
    pub pixel: PixelFormat,
    /// Bytes of native pixel data the header promises but the file lacks.
    pub truncated: Option<String>,
    pub modality: Option<String>,
    pub description: Option<String>,
    pub series_number: Option<i64>,
}

impl SliceHeader {
    pub fn name(&self) -> String {
        let file = self.path.display();
        if self.pixel.number_of_frames > 1 {
            format!("{file} (frame {})", self.frame + 1)
        } else {
            file.to_string()
        }
    }
}

/// The slices of one volume in grid order, with the grid's geometry.
#[derive(Debug)]
pub(crate) struct Assembled {
    pub slices: Vec<SliceHeader>,
    pub dims: [usize; 3],
    pub geometry: Geometry,
    pub notes: Vec<String>,
}

/// Largest deviation (mm) of a slice from its grid position that is accepted.
///
/// 0.01 mm absorbs the rounding of positions written with two decimals; 5 %
/// of the step is far below what a reader could see (a twentieth of a voxel).
pub(crate) fn position_tolerance(step: f64) -> f64 {
    (0.05 * step.abs()).max(0.01)
}

/// Largest per-component difference in direction cosines treated as "the same
/// orientation" (scanners write 6–10 significant digits).
const ORIENTATION_TOLERANCE: f64 = 1e-4;

/// Puts the slices of one series on a grid. `frame` picks the volume when
/// every position holds the same number of images (4D or multi-echo series).
pub(crate) fn assemble(mut slices: Vec<SliceHeader>, frame: Option<usize>, dir: &Path) -> Result<Assembled, Error> {
    let mut notes = Vec::new();
    let err = |msg: String| Error::invalid(dir, msg);
    drop_duplicates(&mut slices, &mut notes);
    let plane = Plane::common_to(&slices, &mut notes).map_err(err)?;

    // Sort along the normal; ties (one position, several images) by the keys.
    let depth = |s: &SliceHeader| Vec3::from_array(s.position).dot(plane.normal);
    if let Some(s) = slices.iter().find(|s| s.position.iter().any(|v| !v.is_finite())) {
        return Err(err(format!("{}: ImagePositionPatient {:?} is not finite", s.name(), s.position)));
    }
    slices.sort_by(|a, b| depth(a).total_cmp(&depth(b)).then_with(|| a.keys.cmp(&b.keys)));
    let slices = one_per_position(slices, frame, &depth, &mut notes).map_err(err)?;
    let n = slices.len();
    if n < 2 {
        return Err(err(format!(
            "only one slice position ({}): a volume needs at least 2 slices",
            slices[0].name()
        )));
    }
    let depths: Vec<f64> = slices.iter().map(depth).collect();
    let steps = even_steps(&slices, &depths).map_err(err)?;
    let (slice_dir, slice_spacing) = slice_axis(&slices, &steps, plane.normal, &mut notes).map_err(err)?;
    let ps = plane.pixel_spacing;
    let geometry = Geometry {
        spacing: [ps[1], ps[0], slice_spacing],
        origin: slices[0].position,
        direction: Mat3::from_cols(plane.row_dir, plane.col_dir, slice_dir),
    };
    geometry.validate().map_err(|e| err(format!("{} (from the slice headers)", e)))?;
    Ok(Assembled {
        dims: [plane.cols as usize, plane.rows as usize, n],
        slices,
        geometry,
        notes,
    })
}

/// The same image twice (a copied file) is not a second slice.
fn drop_duplicates(slices: &mut Vec<SliceHeader>, notes: &mut Vec<String>) {
    let before = slices.len();
    let mut seen = std::collections::HashSet::new();
    slices.retain(|s| s.sop_uid.is_empty() || seen.insert((s.sop_uid.clone(), s.frame)));
    if slices.len() < before {
        notes.push(format!(
            "{} duplicate file(s) with the same SOPInstanceUID ignored",
            before - slices.len()
        ));
    }
}

/// What every slice of a series shares: size, orientation, pixel spacing.
struct Plane {
    rows: u16,
    cols: u16,
    /// `[between rows, between columns]`, as in the files.
    pixel_spacing: [f64; 2],
    row_dir: Vec3,
    col_dir: Vec3,
    /// `row_dir × col_dir`, normalized.
    normal: Vec3,
}

impl Plane {
    /// One size, one orientation, one pixel spacing, or an error naming two
    /// slices that differ.
    fn common_to(slices: &[SliceHeader], notes: &mut Vec<String>) -> Result<Plane, String> {
        let Some(first) = slices.first() else {
            return Err("the series has no image slices".into());
        };
        let (rows, cols) = (first.rows, first.cols);
        if let Some(s) = slices.iter().find(|s| (s.rows, s.cols) != (rows, cols)) {
            return Err(format!(
                "slices of different sizes in one series: {} is {}×{} (columns×rows) but {} is {}×{}",
                first.name(),
                cols,
                rows,
                s.name(),
                s.cols,
                s.rows
            ));
        }
        let orientation = first.orientation;
        if let Some(s) = slices.iter().find(|s| {
            s.orientation
                .iter()
                .zip(orientation.iter())
                .any(|(a, b)| (a - b).abs() > ORIENTATION_TOLERANCE)
        }) {
            return Err(format!(
                "slices with different ImageOrientationPatient in one series: {} has {:?} but {} has {:?}",
                first.name(),
                orientation,
                s.name(),
                s.orientation
            ));
        }
        let ps = first.pixel_spacing;
        let ps = if ps.iter().all(|v| v.is_nan()) {
            notes.push("no PixelSpacing in the headers: 1 mm × 1 mm assumed (as ITK and 3D Slicer do)".into());
            [1.0, 1.0]
        } else {
            ps
        };
        if let Some(s) = slices.iter().find(|s| {
            s.pixel_spacing
                .iter()
                .zip(ps.iter())
                .any(|(a, b)| (a - b).abs() > 1e-4 * b.abs().max(1.0))
        }) {
            return Err(format!(
                "slices with different PixelSpacing in one series: {} has {:?} but {} has {:?}",
                first.name(),
                ps,
                s.name(),
                s.pixel_spacing
            ));
        }
        if ps.iter().any(|v| !v.is_finite() || *v <= 0.0) {
            return Err(format!("{}: PixelSpacing {:?} must be finite and > 0", first.name(), ps));
        }
        let (row_dir, col_dir) = unit_axes(&orientation).map_err(|m| format!("{}: {m}", first.name()))?;
        Ok(Plane {
            rows,
            cols,
            pixel_spacing: ps,
            row_dir,
            col_dir,
            normal: row_dir.cross(col_dir).normalized(),
        })
    }
}

/// Groups the sorted slices by position and keeps one image per position:
/// `frame` of each group when every position holds the same number.
fn one_per_position(
    slices: Vec<SliceHeader>,
    frame: Option<usize>,
    depth: &dyn Fn(&SliceHeader) -> f64,
    notes: &mut Vec<String>,
) -> Result<Vec<SliceHeader>, String> {
    // "Same" is well below any real slice step (the thinnest clinical
    // slices are ~0.5 mm).
    const SAME_POSITION: f64 = 1e-3;
    let mut groups: Vec<Vec<SliceHeader>> = Vec::new();
    for s in slices {
        match groups.last_mut() {
            Some(g) if (depth(&s) - depth(&g[0])).abs() < SAME_POSITION => g.push(s),
            _ => groups.push(vec![s]),
        }
    }
    let per_position = groups[0].len();
    if let Some(g) = groups.iter().find(|g| g.len() != per_position) {
        let (small, big) = if g.len() > per_position { (&groups[0], g) } else { (g, &groups[0]) };
        return Err(format!(
            "duplicate slice positions: {} images share the position of {} ({} and {}), but only {} sit at the position of {}; \
             the series mixes acquisitions (pick another series, or remove the extra files)",
            big.len(),
            big[0].name(),
            big[0].name(),
            big[1].name(),
            small.len(),
            small[0].name()
        ));
    }
    if per_position == 1 {
        if frame.is_some_and(|f| f > 0) {
            return Err(format!(
                "frame {} requested, but the series holds a single volume",
                frame.unwrap_or(0)
            ));
        }
        return Ok(groups.into_iter().map(|mut g| g.swap_remove(0)).collect());
    }
    let f = frame.unwrap_or(0);
    if f >= per_position {
        return Err(format!(
            "frame {f} requested, but the series has {per_position} images at each of {} positions (frames 0..={})",
            groups.len(),
            per_position - 1
        ));
    }
    notes.push(format!(
        "the series holds {per_position} volumes (4D or multi-echo: {per_position} images at each of {} positions); \
         loaded volume {f} (choose with --frame)",
        groups.len()
    ));
    Ok(groups.into_iter().map(|mut g| g.swap_remove(f)).collect())
}

/// Steps between neighbouring depths along the normal, and the tolerance
/// around their median.
struct Steps {
    steps: Vec<f64>,
    tol: f64,
}

/// The steps along the normal, or an error naming the missing slices or
/// uneven spacing (up to three places).
fn even_steps(slices: &[SliceHeader], depths: &[f64]) -> Result<Steps, String> {
    let steps: Vec<f64> = depths.windows(2).map(|w| w[1] - w[0]).collect();
    let mut sorted = steps.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    let tol = position_tolerance(median);
    let mut problems = Vec::new();
    for (k, &st) in steps.iter().enumerate() {
        if (st - median).abs() <= tol {
            continue;
        }
        let ratio = st / median;
        let missing = ratio.round();
        let what = if missing >= 2.0 && (st - missing * median).abs() <= tol * missing {
            format!("about {} slice(s) missing", missing as i64 - 1)
        } else {
            "uneven spacing".to_string()
        };
        problems.push(format!(
            "{what}: step of {st:.4} mm between {} and {} (depths {:.3} and {:.3} mm along the normal)",
            slices[k].name(),
            slices[k + 1].name(),
            depths[k],
            depths[k + 1]
        ));
    }
    if !problems.is_empty() {
        let count = problems.len();
        problems.truncate(3);
        return Err(format!(
            "the {} slices are not evenly spaced (the usual step is {median:.4} mm, tolerance {tol:.3} mm; \
             {count} irregular step(s)): {}{}",
            slices.len(),
            problems.join("; "),
            if count > 3 { "; …" } else { "" }
        ));
    }
    Ok(Steps { steps, tol })
}

/// The third axis and its spacing: the normal, unless the slices drift
/// sideways (gantry tilt; see the module doc). Every slice must sit on the
/// line `p0 + k·step` (catches in-plane jitter).
fn slice_axis(slices: &[SliceHeader], steps: &Steps, normal: Vec3, notes: &mut Vec<String>) -> Result<(Vec3, f64), String> {
    let n = slices.len();
    let tol = steps.tol;
    let p0 = Vec3::from_array(slices[0].position);
    let p_last = Vec3::from_array(slices[n - 1].position);
    let step = (p_last - p0) * (1.0 / (n - 1) as f64);
    let along = step.dot(normal);
    let sideways = step - normal * along;
    let (slice_dir, slice_spacing) = if sideways.length() * (n - 1) as f64 <= tol {
        (normal, along)
    } else {
        let angle = (along / step.length()).clamp(-1.0, 1.0).acos().to_degrees();
        notes.push(format!(
            "gantry tilt or sheared stack: the slices advance {angle:.2}° off their normal; \
             the k axis follows the measured slice step, so the volume is sheared"
        ));
        (step.normalized(), step.length())
    };
    for (k, s) in slices.iter().enumerate() {
        let ideal = p0 + step * k as f64;
        let off = (Vec3::from_array(s.position) - ideal).length();
        if off > tol {
            return Err(format!(
                "slice positions do not lie on a straight line: {} is {off:.3} mm away from where the other slices put it \
                 (tolerance {tol:.3} mm)",
                s.name()
            ));
        }
    }
    let max_dev = steps.steps.iter().map(|s| (s - along).abs()).fold(0.0, f64::max);
    if max_dev > 1e-4 {
        notes.push(format!(
            "slice steps vary by up to {max_dev:.4} mm around {slice_spacing:.4} mm (within tolerance)"
        ));
    }
    Ok((slice_dir, slice_spacing))
}

/// Row and column unit vectors from ImageOrientationPatient, checked.
pub(crate) fn unit_axes(iop: &[f64; 6]) -> Result<(Vec3, Vec3), String> {
    let r = Vec3::new(iop[0], iop[1], iop[2]);
    let c = Vec3::new(iop[3], iop[4], iop[5]);
    let ok = |v: Vec3| v.to_array().iter().all(|x| x.is_finite()) && (v.length() - 1.0).abs() < 0.01;
    if !ok(r) || !ok(c) {
        return Err(format!("ImageOrientationPatient {iop:?} does not hold two unit vectors"));
    }
    let (r, c) = (r.normalized(), c.normalized());
    if r.dot(c).abs() > 1e-3 {
        return Err(format!(
            "ImageOrientationPatient {iop:?}: row and column directions are not perpendicular"
        ));
    }
    Ok((r, c))
}

/// Slices per series, for choosing one.
pub(crate) fn group_by_series(slices: Vec<SliceHeader>) -> BTreeMap<String, Vec<SliceHeader>> {
    let mut map: BTreeMap<String, Vec<SliceHeader>> = BTreeMap::new();
    for s in slices {
        map.entry(s.series_uid.clone()).or_default().push(s);
    }
    map
}

#[cfg(test)]
mod tests {
    use super::*;

    fn slice(name: &str, pos: [f64; 3]) -> SliceHeader {
        SliceHeader {
            path: PathBuf::from(name),
            frame: 0,
            series_uid: "1.2.3".into(),
            sop_uid: format!("sop-{name}"),
            rows: 4,
            cols: 3,
            position: pos,
            orientation: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0],
            pixel_spacing: [0.5, 0.7],
            rescale: Rescale::IDENTITY,
            keys: OrderKeys::default(),
            pixel: PixelFormat {
                transfer_syntax: "1.2.840.10008.1.2.1".into(),
                bits_allocated: 16,
                bits_stored: 16,
                high_bit: 15,
                signed: true,
                monochrome1: false,
                number_of_frames: 1,
            },
            truncated: None,
            modality: Some("CT".into()),
            description: None,
            series_number: None,
        }
    }

    fn stack(zs: &[f64]) -> Vec<SliceHeader> {
        // File names deliberately in the reverse order of position.
        zs.iter()
            .enumerate()
            .map(|(n, &z)| slice(&format!("f{:03}", zs.len() - n), [10.0, 20.0, z]))
            .collect()
    }

    #[test]
    fn sorts_by_position_not_name() {
        let mut s = stack(&[5.0, 0.0, 2.5, 7.5]);
        s[0].keys.instance = Some(1);
        let a = assemble(s, None, Path::new("d")).unwrap();
        let z: Vec<f64> = a.slices.iter().map(|s| s.position[2]).collect();
        assert_eq!(z, [0.0, 2.5, 5.0, 7.5]);
        assert_eq!(a.dims, [3, 4, 4]);
        // PixelSpacing is [between rows, between columns]: i (columns) gets [1].
        assert_eq!(a.geometry.spacing, [0.7, 0.5, 2.5]);
        assert_eq!(a.geometry.origin, [10.0, 20.0, 0.0]);
        assert_eq!(a.geometry.direction, Mat3::IDENTITY);
    }

    #[test]
    fn missing_slice_is_an_error_naming_the_files() {
        let e = assemble(stack(&[0.0, 2.5, 5.0, 10.0, 12.5]), None, Path::new("d")).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("1 slice(s) missing"), "{msg}");
        assert!(msg.contains("f003") && msg.contains("f002"), "{msg}");
    }

    #[test]
    fn uneven_spacing_is_an_error() {
        let e = assemble(stack(&[0.0, 2.5, 5.0, 6.0, 8.5]), None, Path::new("d")).unwrap_err();
        assert!(e.to_string().contains("uneven spacing"), "{e}");
    }

    #[test]
    fn small_jitter_is_accepted_with_a_note() {
        let a = assemble(stack(&[0.0, 2.504, 5.0, 7.497]), None, Path::new("d")).unwrap();
        assert!(a.notes.iter().any(|n| n.contains("within tolerance")));
    }

    #[test]
    fn different_sizes_are_an_error() {
        let mut s = stack(&[0.0, 1.0, 2.0]);
        s[1].rows = 8;
        let e = assemble(s, None, Path::new("d")).unwrap_err();
        assert!(e.to_string().contains("different sizes"), "{e}");
    }

    #[test]
    fn duplicates_by_sop_uid_are_dropped_duplicate_positions_are_not() {
        let mut s = stack(&[0.0, 1.0, 2.0]);
        s.push(s[1].clone());
        let a = assemble(s.clone(), None, Path::new("d")).unwrap();
        assert_eq!(a.dims[2], 3);
        let mut other = s[1].clone();
        other.sop_uid = "another".into();
        s.push(other);
        let e = assemble(s, None, Path::new("d")).unwrap_err();
        assert!(e.to_string().contains("duplicate slice positions"), "{e}");
    }

    #[test]
    fn four_d_picks_a_frame() {
        let mut s = Vec::new();
        for t in 0..3 {
            for (k, z) in [0.0, 2.0, 4.0].iter().enumerate() {
                let mut h = slice(&format!("t{t}z{k}"), [0.0, 0.0, *z]);
                h.keys.temporal_position = Some(t);
                s.push(h);
            }
        }
        let a = assemble(s.clone(), Some(2), Path::new("d")).unwrap();
        assert!(a.slices.iter().all(|h| h.keys.temporal_position == Some(2)));
        assert_eq!(a.dims[2], 3);
        assert!(assemble(s, Some(3), Path::new("d")).is_err());
    }

    #[test]
    fn oblique_orientation_gives_rotated_direction() {
        let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
        let iop = [c, s, 0.0, 0.0, 0.0, -1.0]; // a tilted coronal-ish plane
        let (r, col) = unit_axes(&iop).unwrap();
        let n = r.cross(col);
        let mut v = Vec::new();
        for k in 0..5 {
            let mut h = slice(&format!("o{k}"), (n * (1.5 * k as f64)).to_array());
            h.orientation = iop;
            v.push(h);
        }
        v.reverse();
        let a = assemble(v, None, Path::new("d")).unwrap();
        assert!((a.geometry.spacing[2] - 1.5).abs() < 1e-12);
        let d = a.geometry.direction;
        for (col_idx, want) in [r, col, n].iter().enumerate() {
            assert!((d.col(col_idx) - *want).length() < 1e-12);
        }
    }

    #[test]
    fn gantry_tilt_uses_the_step_vector() {
        // 10° tilt: each slice moves 2 mm in z and 2·tan(10°) in y.
        let dy = 2.0 * 10f64.to_radians().tan();
        let v: Vec<_> = (0..6)
            .map(|k| slice(&format!("t{k}"), [0.0, dy * k as f64, 2.0 * k as f64]))
            .collect();
        let a = assemble(v.clone(), None, Path::new("d")).unwrap();
        assert!(a.notes.iter().any(|n| n.contains("tilt")));
        // Every slice's IPP is reproduced by the grid.
        let w = a.geometry.world_from_voxel();
        for (k, s) in a.slices.iter().enumerate() {
            let p = w.apply_point(brickcast_core::math::Point3::new(0.0, 0.0, k as f64));
            let d = Vec3::from_array(p.to_array()) - Vec3::from_array(s.position);
            assert!(d.length() < 1e-9, "slice {k} off by {}", d.length());
        }
        assert!((a.geometry.spacing[2] - (4.0 + dy * dy).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn bad_orientation_and_spacing_are_errors() {
        let mut s = stack(&[0.0, 1.0]);
        s.iter_mut().for_each(|h| h.orientation = [1.0, 0.0, 0.0, 1.0, 0.0, 0.0]);
        assert!(assemble(s, None, Path::new("d")).is_err());
        let mut s = stack(&[0.0, 1.0]);
        s.iter_mut().for_each(|h| h.pixel_spacing = [f64::NAN, 1.0]);
        assert!(assemble(s, None, Path::new("d")).is_err());
        let mut s = stack(&[0.0, 1.0]);
        s.iter_mut().for_each(|h| h.pixel_spacing = [0.0, 1.0]);
        assert!(assemble(s, None, Path::new("d")).is_err());
        assert!(assemble(stack(&[0.0]), None, Path::new("d")).is_err());
        assert!(assemble(Vec::new(), None, Path::new("d")).is_err());
    }
}
