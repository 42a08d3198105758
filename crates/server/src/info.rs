//! What the page needs to know about the volume: `GET /api/info` (geometry,
//! value range, histogram for the transfer-function editor) and
//! `GET /api/presets` (every preset's control points for this volume).

use brickcast_core::labels::{LabelMode, LabelRow};
use brickcast_core::render::VolumeInfo;
use brickcast_core::shading::Lighting;
use brickcast_core::transfer::presets;
use brickcast_core::{BlendMode, Volume};
use serde::Serialize;

use crate::protocol::{TransferJson, MAX_COEFFICIENT, MAX_EDGE, MAX_MESSAGE_BYTES, MAX_SPECULAR_POWER, SAMPLE_DISTANCE_RANGE};
use crate::Source;

/// Bins of the histogram sent to the transfer-function editor.
pub const HISTOGRAM_BINS: usize = 256;

/// Voxel counts in equal-width bins over the data-value range.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Histogram {
    /// Data value (e.g. HU) of the low edge of bin 0 and the high edge of the last bin.
    pub lo: f64,
    pub hi: f64,
    pub counts: Vec<u64>,
}

impl Histogram {
    /// One pass over the stored samples into a 65 536-entry count, then
    /// folded into `bins` equal-width bins of the stored range.
    pub fn of(volume: &Volume, bins: usize) -> Histogram {
        let mut per_stored = vec![0u64; 1 << 16];
        for &s in volume.data() {
            per_stored[s as usize] += 1;
        }
        let (slo, shi) = volume.stored_range();
        let span = (shi - slo) as usize + 1;
        let mut counts = vec![0u64; bins];
        for (s, &n) in per_stored.iter().enumerate().take(shi as usize + 1).skip(slo as usize) {
            counts[(s - slo as usize) * bins / span] += n;
        }
        let m = volume.mapping();
        // Bin edges in data values: the stored range widened by half a step
        // at each end, so each stored value sits inside its bin.
        let (a, b) = (m.to_value(slo as f64 - 0.5), m.to_value(shi as f64 + 0.5));
        Histogram {
            lo: a.min(b),
            hi: a.max(b),
            counts,
        }
    }
}

#[derive(Serialize)]
pub struct Info {
    pub name: String,
    pub modality: Option<String>,
    pub description: Option<String>,
    /// Warnings of the load (e.g. DICOM files skipped): the page must show them.
    pub warnings: Vec<String>,
    pub dims: [usize; 3],
    pub spacing: [f64; 3],
    pub origin: [f64; 3],
    /// World (LPS mm) bounding box of the voxel centres: `[lo, hi]`.
    pub world_bounds: [[f64; 3]; 2],
    pub value_range: [f64; 2],
    /// Half the smallest spacing, mm: the sample distance when none is set.
    pub default_sample_distance: f64,
    pub sample_distance_range: [f64; 2],
    /// The preset of the first frame (composite): `default_presets.composite`.
    pub default_preset: &'static str,
    /// Core's default preset per blend mode (`presets::default_for`): the
    /// viewer switches to it when the user changes the mode.
    pub default_presets: DefaultPresets,
    pub histogram: Histogram,
    /// Core's lighting when neither the user nor the transfer function sets it.
    pub default_lighting: Lighting,
    /// Largest ambient / diffuse / specular and specular power a tab may set.
    pub max_lighting: [f32; 2],
    /// Largest transfer-function file `/api/tf/import` takes, bytes.
    pub max_tf_file_bytes: usize,
    pub max_edge: usize,
    pub max_message_bytes: usize,
    pub jpeg_quality: u8,
    pub target_fps: f64,
    pub threads: usize,
    pub version: &'static str,
    /// The label map, if the viewer has one.
    pub labels: Option<LabelsInfo>,
}

/// What the label panel lists.
#[derive(Clone, Debug, Serialize)]
pub struct LabelsInfo {
    /// File name and format.
    pub name: String,
    pub format: String,
    pub dims: [usize; 3],
    pub layers: usize,
    /// The mode tabs start in.
    pub mode: LabelMode,
    /// Every label of the table, as tabs start with it.
    pub labels: Vec<LabelRow>,
}

impl LabelsInfo {
    pub fn of(l: &crate::Labels) -> LabelsInfo {
        LabelsInfo {
            name: l.name.clone(),
            format: l.format.clone(),
            dims: l.map.dims(),
            layers: l.map.layers().len(),
            mode: l.mode,
            labels: l.map.rows(&l.table),
        }
    }
}

impl Info {
    pub fn new(volume: &Volume, source: &Source, jpeg_quality: u8, target_fps: f64, threads: usize) -> Info {
        let vi = VolumeInfo::of(volume);
        let (lo, hi) = vi.world_bounds();
        let (vlo, vhi) = volume.value_range();
        let s = vi.min_spacing();
        Info {
            name: source.name.clone(),
            modality: source.modality.clone(),
            description: source.description.clone(),
            warnings: source.warnings.clone(),
            dims: vi.dims,
            spacing: vi.geometry.spacing,
            origin: vi.geometry.origin,
            world_bounds: [lo.to_array(), hi.to_array()],
            value_range: [vlo, vhi],
            default_sample_distance: 0.5 * s,
            sample_distance_range: [SAMPLE_DISTANCE_RANGE.0 * s, SAMPLE_DISTANCE_RANGE.1 * s],
            default_preset: default_preset(volume, source, BlendMode::Composite),
            default_presets: DefaultPresets::of(volume, source),
            histogram: Histogram::of(volume, HISTOGRAM_BINS),
            default_lighting: Lighting::default(),
            max_lighting: [MAX_COEFFICIENT, MAX_SPECULAR_POWER],
            max_tf_file_bytes: crate::tf_files::MAX_TF_FILE_BYTES,
            max_edge: MAX_EDGE,
            max_message_bytes: MAX_MESSAGE_BYTES,
            jpeg_quality,
            target_fps,
            threads,
            version: env!("CARGO_PKG_VERSION"),
            labels: None,
        }
    }
}

/// Core's default preset for this volume and blend mode.
pub fn default_preset(volume: &Volume, source: &Source, blend: BlendMode) -> &'static str {
    presets::default_for(source.modality.as_deref(), volume.value_range(), blend)
}

/// The default preset of each blend mode, named as the protocol names the modes.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DefaultPresets {
    pub composite: &'static str,
    pub mip: &'static str,
    pub minip: &'static str,
    pub average: &'static str,
}

impl DefaultPresets {
    pub fn of(volume: &Volume, source: &Source) -> Self {
        let d = |b| default_preset(volume, source, b);
        DefaultPresets {
            composite: d(BlendMode::Composite),
            mip: d(BlendMode::Mip),
            minip: d(BlendMode::MinIp),
            average: d(BlendMode::Average),
        }
    }
}

#[derive(Serialize)]
pub struct PresetJson {
    pub name: &'static str,
    pub description: String,
    pub origin: presets::Origin,
    pub tf: TransferJson,
}

/// Every preset, built for this volume's value range.
pub fn presets(volume: &Volume) -> Vec<PresetJson> {
    presets::all()
        .into_iter()
        .filter_map(|p| {
            let tf = presets::preset(p.name, volume.value_range()).ok()?;
            Some(PresetJson {
                name: p.name,
                description: p.description.into_owned(),
                origin: p.origin,
                tf: TransferJson::of(&tf),
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use brickcast_core::{Geometry, ValueMapping};

    #[test]
    fn histogram_counts_every_voxel_in_its_bin() {
        let data: Vec<u16> = (0..64).map(|i| (i % 8) as u16 * 10).collect();
        let v = Volume::new([4, 4, 4], data, ValueMapping { scale: 1.0, offset: -35.0 }, Geometry::default()).unwrap();
        let h = Histogram::of(&v, 8);
        assert_eq!(h.counts.iter().sum::<u64>(), 64);
        // Stored 0..=70 in 8 bins of 71/8 values: each value of 0, 10, …, 70 in its own bin.
        assert_eq!(h.counts, vec![8; 8]);
        assert_eq!((h.lo, h.hi), (-35.5, 35.5));
    }
}
