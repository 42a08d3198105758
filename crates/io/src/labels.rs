//! Label maps from files (`--labels`): any volume brickcast reads whose
//! voxels are whole numbers 0–65535 (a NIfTI mask as TotalSegmentator
//! writes it, NRRD, MetaImage, VTI, a DICOM series), Slicer's
//! `.seg.nrrd` with its segment names, colours and layers, and DICOM
//! Segmentation objects ([`crate::dicom::seg`]).
//!
//! A `.seg.nrrd` names each segment in `SegmentN_*` header fields:
//! `_Name`, `_Color` (three numbers in [0, 1]), `_LabelValue` and `_Layer`.
//! Overlapping segments sit in different layers, which the file stores as
//! a 4-D array with the layers interleaved on axis 0; each layer is
//! streamed out of it ([`crate::nrrd::load_frame`]). With one layer the
//! labels keep the file's values; with several, segment N becomes label
//! N + 1 (the file's values repeat across layers). Files without segment
//! fields get a stable palette and names "label V".
//!
//! Refused, naming the file: values that are not whole numbers in
//! 0–65535 (an image given as labels), voxels whose value no segment of a
//! `.seg.nrrd` claims, segment fields that do not parse, and layers beyond
//! the file's.

use std::collections::BTreeMap;
use std::path::Path;

use brickcast_core::labels::{palette, Label, LabelMap, LabelTable};
use brickcast_core::Volume;

use crate::error::{Error, ErrorKind};
use crate::loaded::LoadOptions;

/// A label map, its table, and what was learnt on the way.
#[derive(Clone, Debug)]
pub struct LoadedLabels {
    pub map: LabelMap,
    pub table: LabelTable,
    /// "seg.nrrd", or the format of the volume read as labels.
    pub format: String,
    pub notes: Vec<String>,
}

/// Most bytes read from a `--label-colors` file (a table of 65535 labels is well under).
pub const MAX_COLORS_BYTES: u64 = 16 << 20;

impl LoadedLabels {
    /// Applies a `--label-colors` file: JSON edits, or a class list (CSV,
    /// Slicer colour table, ITK-SNAP label description), noting what a
    /// class list named.
    pub fn apply_colors_file(&mut self, path: &Path) -> Result<(), Error> {
        let text = crate::text::read_text_capped(path, MAX_COLORS_BYTES)?;
        let report = self
            .table
            .apply_colors(&text)
            .map_err(|e| Error::new(path, ErrorKind::Labels(Box::new(e))))?;
        if let Some(r) = report {
            self.notes.push(format!(
                "{}: named {} label(s); {} listed value(s) are not in the map",
                path.display(),
                r.applied,
                r.absent
            ));
        }
        Ok(())
    }
}

/// One `SegmentN_*` group of a `.seg.nrrd` header.
#[derive(Clone, Debug)]
struct Segment {
    name: String,
    color: Option<[f32; 3]>,
    value: u16,
    layer: usize,
}

/// Loads the label map at `path` (`opts` as for [`crate::load`]).
pub fn load_labels(path: &Path, opts: &LoadOptions) -> Result<LoadedLabels, Error> {
    let name = path.file_name().map(|n| n.to_string_lossy().to_lowercase()).unwrap_or_default();
    let is_nrrd = path.is_file() && (name.ends_with(".nrrd") || name.ends_with(".nhdr") || crate::nrrd::has_magic(path));
    if is_nrrd {
        let meta = crate::nrrd::meta(path)?;
        let segments = segments(path, &meta.keyvals)?;
        if !segments.is_empty() {
            return load_seg_nrrd(path, &segments, meta.frames);
        }
    }
    if let Some(seg) = path.is_file().then(|| crate::dicom::seg::load_if_seg(path)).flatten() {
        return seg;
    }
    let loaded = crate::load(path, opts)?;
    let values = label_values(path, &loaded.volume, None)?;
    let map =
        LabelMap::new(loaded.volume.dims(), vec![values], *loaded.volume.geometry()).map_err(|e| Error::invalid(path, e.to_string()))?;
    let table = LabelTable::with_palette(map.counts().into_keys());
    Ok(LoadedLabels {
        map,
        table,
        format: loaded.info.format,
        notes: loaded.info.notes,
    })
}

fn load_seg_nrrd(path: &Path, segments: &[Segment], frames: usize) -> Result<LoadedLabels, Error> {
    if frames > brickcast_core::labels::MAX_LAYERS {
        return Err(Error::unsupported(
            path,
            format!("{frames} layers; brickcast reads up to {}", brickcast_core::labels::MAX_LAYERS),
        ));
    }
    if let Some(s) = segments.iter().find(|s| s.layer >= frames) {
        return Err(Error::invalid(
            path,
            format!("segment '{}' is in layer {}, but the file has {frames} layer(s)", s.name, s.layer),
        ));
    }
    let layered = frames > 1;
    // (layer, value in the file) → label.
    let mut ids = BTreeMap::new();
    let mut table = LabelTable::default();
    for (n, s) in segments.iter().enumerate() {
        let id = if layered { n as u16 + 1 } else { s.value };
        if ids.insert((s.layer, s.value), id).is_some() {
            return Err(Error::invalid(
                path,
                format!(
                    "two segments share value {} in layer {} ('{}' is the second)",
                    s.value, s.layer, s.name
                ),
            ));
        }
        let label = Label {
            name: s.name.clone(),
            color: s.color.unwrap_or_else(|| palette(id)),
            opacity: 1.0,
            visible: true,
        };
        table.insert(id, label).map_err(|e| Error::invalid(path, e.to_string()))?;
    }
    let mut layers = Vec::with_capacity(frames);
    let mut geometry = None;
    let mut dims = [0; 3];
    for layer in 0..frames {
        let loaded = crate::nrrd::load_frame(path, layered.then_some(layer))?;
        let remap = |v: u16| ids.get(&(layer, v)).copied();
        layers.push(label_values(path, &loaded.volume, Some((layer, &remap)))?);
        geometry = Some(*loaded.volume.geometry());
        dims = loaded.volume.dims();
    }
    let geometry = geometry.expect("a NRRD file has at least one frame");
    let map = LabelMap::new(dims, layers, geometry).map_err(|e| Error::invalid(path, e.to_string()))?;
    Ok(LoadedLabels {
        map,
        table,
        format: "seg.nrrd".into(),
        notes: vec![format!("{} segments in {frames} layer(s)", segments.len())],
    })
}

/// The volume's voxels as labels: each must be a whole number in 0–65535;
/// with `remap` (a `.seg.nrrd` layer), each non-zero value must belong to a
/// segment, and becomes its label.
/// A `.seg.nrrd` layer and its file value → label map.
type Remap<'a> = (usize, &'a dyn Fn(u16) -> Option<u16>);

fn label_values(path: &Path, v: &Volume, remap: Option<Remap<'_>>) -> Result<Vec<u16>, Error> {
    // Stored value → label, worked out once per stored value present.
    let mut lut: Vec<Option<u16>> = vec![None; 1 << 16];
    let mut out = Vec::with_capacity(v.data().len());
    for &s in v.data() {
        let label = match lut[s as usize] {
            Some(l) => l,
            None => {
                let x = v.mapping().to_value(s as f64);
                let r = x.round();
                if (x - r).abs() > 1e-6 || !(0.0..=65535.0).contains(&r) {
                    return Err(Error::new(
                        path,
                        ErrorKind::NotLabels(format!(
                            "voxel value {x} is not a label: labels are whole numbers 0 to 65535 (is this an image, not a segmentation?)"
                        )),
                    ));
                }
                let mut l = r as u16;
                if let (Some((layer, f)), true) = (remap, l != 0) {
                    l = f(l).ok_or_else(|| {
                        Error::new(
                            path,
                            ErrorKind::NotLabels(format!(
                                "voxels of layer {layer} hold value {l}, which no segment of the header claims"
                            )),
                        )
                    })?;
                }
                lut[s as usize] = Some(l);
                l
            }
        };
        out.push(label);
    }
    Ok(out)
}

/// The `SegmentN_*` groups of a header, in N order.
fn segments(path: &Path, keyvals: &[(String, String)]) -> Result<Vec<Segment>, Error> {
    let mut fields: BTreeMap<usize, BTreeMap<&str, &str>> = BTreeMap::new();
    for (k, v) in keyvals {
        let Some(rest) = k.strip_prefix("Segment") else { continue };
        let Some((n, field)) = rest.split_once('_') else { continue };
        let Ok(n) = n.parse::<usize>() else { continue };
        fields.entry(n).or_default().insert(field, v.trim());
    }
    let bad = |n: usize, field: &str, v: &str, why: &str| Error::invalid(path, format!("Segment{n}_{field} '{v}': {why}"));
    fields
        .iter()
        .enumerate()
        .map(|(pos, (&n, f))| {
            let value = match f.get("LabelValue") {
                Some(v) => v
                    .parse::<u16>()
                    .ok()
                    .filter(|&x| x > 0)
                    .ok_or_else(|| bad(n, "LabelValue", v, "not a label value 1 to 65535"))?,
                None => 1, // Slicer before 4.11: one binary layer per segment.
            };
            let layer = match f.get("Layer") {
                Some(v) => v.parse::<usize>().map_err(|_| bad(n, "Layer", v, "not a layer number"))?,
                None if f.contains_key("LabelValue") => 0,
                None => pos,
            };
            let color = match f.get("Color") {
                Some(v) => {
                    let c: Vec<f32> = v.split_whitespace().filter_map(|x| x.parse().ok()).collect();
                    if c.len() != 3 || !c.iter().all(|x| (0.0..=1.0).contains(x)) {
                        return Err(bad(n, "Color", v, "not three numbers in [0, 1]"));
                    }
                    Some([c[0], c[1], c[2]])
                }
                None => None,
            };
            let name = f.get("Name").map_or_else(|| format!("segment {n}"), |s| s.to_string());
            Ok(Segment { name, color, value, layer })
        })
        .collect()
}
