//! Label maps (segmentations): organs and structures drawn in colour, alone
//! or inside the CT. Beyond the paper (it renders one scalar volume).
//!
//! A [`LabelMap`] is one or more layers of 16-bit label values on its own
//! grid in patient space: Slicer's `.seg.nrrd` stores overlapping segments
//! as several layers, a TotalSegmentator NIfTI mask is one layer. It is
//! never resampled into a copy: the march maps each sample from the CT's
//! voxel space to the label grid's through one affine
//! ([`render`]), so any spacing, extent or direction works.
//!
//! A [`LabelTable`] gives each label a name, colour, opacity and
//! visibility: from the file when it has them (`.seg.nrrd`), else from a
//! stable palette ([`palette`]); [`LabelTable::apply_json`] reads the
//! `--label-colors` overrides, [`LabelTable::apply_class_list`] a class
//! list (TotalSegmentator CSV, Slicer or ITK-SNAP colour table). Label 0 is
//! background and never drawn.
//!
//! Labels are never interpolated as numbers (the mean of "liver" and
//! "kidney" is not a label): each label's *indicator* (1 where the voxel
//! holds it, else 0) is interpolated trilinearly, and a sample is inside
//! label `L` when `L`'s interpolated indicator is at least ½ and no other
//! label's is higher. The boundary is thus the ½-isosurface of the
//! trilinear indicator, a smooth surface through the midpoints between
//! voxels of different labels, not a voxel staircase, and its normal (for
//! shading) is the indicator's gradient. A one-voxel label keeps its voxel
//! centre (indicator 1 there), so it is never lost, and no label grows past
//! the midpoint to a neighbour, so none blurs into another.
//!
//! How labels meet the CT is [`LabelMode`]. Which label is under a pixel
//! (the viewer's hover readout) is [`LabelScene::pick`], on the render's
//! own rays.

pub mod cells;
mod class_list;
mod pick;
mod render;
mod table;

pub use class_list::ClassListReport;
pub use pick::Pick;
pub use render::{render, LabelScene};
pub use table::{palette, Label, LabelTable};

use crate::volume::{check_dims, Geometry, VolumeError};

/// Most layers a label map may have (Slicer writes a handful).
pub const MAX_LAYERS: usize = 64;

/// Errors in label maps and label tables.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum LabelError {
    #[error(transparent)]
    Volume(#[from] VolumeError),
    #[error(transparent)]
    Render(#[from] crate::render::RenderError),
    #[error("a label map needs 1 to {MAX_LAYERS} layers, not {0}")]
    BadLayerCount(usize),
    #[error("layer {layer} has {got} voxels, but the grid has {want}")]
    BadLayerLength { layer: usize, got: usize, want: usize },
    #[error("the label map does not overlap the volume: its box is {label:?} mm, the volume's {volume:?} mm (world LPS)")]
    NoOverlap { label: [[f64; 2]; 3], volume: [[f64; 2]; 3] },
    #[error("label colors: {0}")]
    BadTable(String),
    #[error("labels render with the composite blend only, not {0}")]
    BadBlend(String),
    #[error("pixel ({x}, {y}) is outside the {width}x{height} frame")]
    BadPixel { x: usize, y: usize, width: usize, height: usize },
}

/// How labels are drawn with the CT.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LabelMode {
    /// Label surfaces alone, on the background (the CT only frames the view).
    Alone,
    /// The CT through its transfer function with the label surfaces inside
    /// it, composited in depth order: what Slicer shows with volume
    /// rendering and 3-D segment surfaces on together.
    #[default]
    Fused,
    /// The CT's opacity, shaded with the CT's gradient, in the label's colour
    /// wherever a visible label is (CT TF colour elsewhere): Slicer's
    /// "Colorize volume".
    Colorize,
}

impl std::str::FromStr for LabelMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "alone" => Ok(LabelMode::Alone),
            "fused" => Ok(LabelMode::Fused),
            "colorize" => Ok(LabelMode::Colorize),
            _ => Err(format!("unknown label mode '{s}' (alone, fused, colorize)")),
        }
    }
}

/// Layers of label values on one grid (i fastest, as [`crate::Volume`]).
#[derive(Clone, Debug, PartialEq)]
pub struct LabelMap {
    dims: [usize; 3],
    layers: Vec<Vec<u16>>,
    geometry: Geometry,
}

impl LabelMap {
    /// Checks the grid, the geometry and every layer's length.
    pub fn new(dims: [usize; 3], layers: Vec<Vec<u16>>, geometry: Geometry) -> Result<Self, LabelError> {
        let n = check_dims(dims)?;
        geometry.validate()?;
        if layers.is_empty() || layers.len() > MAX_LAYERS {
            return Err(LabelError::BadLayerCount(layers.len()));
        }
        if let Some((layer, l)) = layers.iter().enumerate().find(|(_, l)| l.len() != n) {
            return Err(LabelError::BadLayerLength {
                layer,
                got: l.len(),
                want: n,
            });
        }
        Ok(LabelMap { dims, layers, geometry })
    }
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }
    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }
    pub fn layers(&self) -> &[Vec<u16>] {
        &self.layers
    }
    /// Label of voxel (i, j, k) of `layer`; 0 outside the grid.
    #[inline(always)]
    pub fn get(&self, layer: usize, i: i64, j: i64, k: i64) -> u16 {
        let d = self.dims;
        if i < 0 || j < 0 || k < 0 || i >= d[0] as i64 || j >= d[1] as i64 || k >= d[2] as i64 {
            return 0;
        }
        self.layers[layer][i as usize + d[0] * (j as usize + d[1] * k as usize)]
    }
    /// Voxel count of every label present (label 0 excluded), summed over layers.
    pub fn counts(&self) -> std::collections::BTreeMap<u16, u64> {
        let mut hist = vec![0u64; 1 << 16];
        for l in &self.layers {
            for &v in l {
                hist[v as usize] += 1;
            }
        }
        hist.iter()
            .enumerate()
            .skip(1)
            .filter(|(_, &c)| c > 0)
            .map(|(v, &c)| (v as u16, c))
            .collect()
    }
    /// Volume of one voxel in mL (spacing product / 1000).
    pub fn voxel_ml(&self) -> f64 {
        self.geometry.spacing.iter().product::<f64>() / 1000.0
    }
    /// One row per label of `table`, in value order, with its voxel count
    /// and volume in this map (0 voxels: in the table, not in the map).
    pub fn rows(&self, table: &LabelTable) -> Vec<LabelRow> {
        let counts = self.counts();
        let ml = self.voxel_ml();
        table
            .iter()
            .map(|(value, label)| {
                let voxels = counts.get(&value).copied().unwrap_or(0);
                LabelRow {
                    value,
                    label: label.clone(),
                    voxels,
                    ml: voxels as f64 * ml,
                }
            })
            .collect()
    }
    /// World (LPS, mm) box of the voxel centres, per axis `[lo, hi]`.
    pub fn world_box(&self) -> [[f64; 2]; 3] {
        world_box(self.dims, &self.geometry)
    }
}

/// A label as `info --labels` and the viewer's label panel list it: the
/// table's entry, with how much of the map it fills.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct LabelRow {
    pub value: u16,
    #[serde(flatten)]
    pub label: Label,
    pub voxels: u64,
    /// Volume in millilitres.
    pub ml: f64,
}

/// World box of the voxel centres of a grid, per axis `[lo, hi]`.
pub(crate) fn world_box(dims: [usize; 3], g: &Geometry) -> [[f64; 2]; 3] {
    let (lo, hi) = g.world_bounds(dims);
    let (lo, hi) = (lo.to_array(), hi.to_array());
    [0, 1, 2].map(|a| [lo[a], hi[a]])
}
