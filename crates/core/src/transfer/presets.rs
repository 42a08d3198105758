//! Named transfer-function presets.
//!
//! CT presets are in Hounsfield units and use a 1 mm opacity unit distance.
//! Reference HU ranges (e.g. Hounsfield scale tables in radiology texts):
//! air −1000, lung −900…−500, fat −100…−50, water 0, soft tissue 20…80,
//! contrast-filled vessels 150…400, cancellous bone 300…800, cortical bone
//! 1000…2000+. `mr-default` is relative to the volume's value range, since MR
//! intensities have no absolute unit.
//!
//! [`default_for`] is the one rule every front end (CLI, Python, the viewer
//! through `/api/info`) uses when the user names no transfer function.

use super::{TransferError, TransferFunction};
use crate::composite::BlendMode;

/// Data minimum below which a volume without a modality is taken for CT:
/// air is −1000 HU, and MR or unsigned-intensity data never go this negative.
pub const CT_LIKE_BELOW: f64 = -500.0;

/// Whether a volume looks like CT in Hounsfield units: its modality says
/// `CT` (DICOM, or the phantom), or — for formats that carry no modality,
/// like raw, NRRD or NIfTI — its smallest value lies below [`CT_LIKE_BELOW`].
pub fn is_ct_like(modality: Option<&str>, value_range: (f64, f64)) -> bool {
    modality == Some("CT") || value_range.0 < CT_LIKE_BELOW
}

/// The preset used when none is named: for CT-like data ([`is_ct_like`])
/// `ct-bone` in composite mode and the `ct-gray` HU ramp for the
/// projections (MIP, MinIP, average); otherwise `mr-default` and the
/// range-relative `gray`.
pub fn default_for(modality: Option<&str>, value_range: (f64, f64), blend: BlendMode) -> &'static str {
    let projection = blend != BlendMode::Composite;
    match (is_ct_like(modality, value_range), projection) {
        (true, false) => "ct-bone",
        (true, true) => "ct-gray",
        (false, false) => "mr-default",
        (false, true) => "gray",
    }
}

/// One preset: name and one-line description.
pub struct PresetInfo {
    pub name: &'static str,
    pub description: &'static str,
}

/// All presets, in the order `brickcast --help` lists them.
pub const PRESETS: &[PresetInfo] = &[
    PresetInfo {
        name: "ct-bone",
        description: "bone surfaces (≥ ~200 HU), ivory, soft tissue hidden",
    },
    PresetInfo {
        name: "ct-skin",
        description: "the skin/air boundary (≈ −500 HU) as an opaque surface",
    },
    PresetInfo {
        name: "ct-vessels",
        description: "contrast-filled vessels (150–400 HU) in red, bone in white",
    },
    PresetInfo {
        name: "ct-soft-tissue",
        description: "translucent soft tissue (−100…100 HU) with denser bone",
    },
    PresetInfo {
        name: "ct-lung",
        description: "lung parenchyma and airways (−950…−400 HU), translucent",
    },
    PresetInfo {
        name: "ct-gray",
        description: "grey ramp −1000…1500 HU, for MIP / MinIP / average projections",
    },
    PresetInfo {
        name: "gray",
        description: "grey ramp over the volume's value range (any modality), for projections",
    },
    PresetInfo {
        name: "mr-default",
        description: "generic MR: opacity ramp over the upper 80% of the value range",
    },
];

/// Names of all presets.
pub fn names() -> Vec<&'static str> {
    PRESETS.iter().map(|p| p.name).collect()
}

/// The preset `name`; `value_range` is the volume's data range (used by the
/// range-relative `mr-default`).
pub fn preset(name: &str, value_range: (f64, f64)) -> Result<TransferFunction, TransferError> {
    let tf = |c: &[(f64, [f32; 3])], o: &[(f64, f32)]| TransferFunction::new(c.to_vec(), o.to_vec(), 1.0);
    match name {
        "ct-bone" => tf(
            &[
                (-1000.0, [0.0, 0.0, 0.0]),
                (150.0, [0.55, 0.25, 0.15]),
                (300.0, [0.90, 0.82, 0.62]),
                (1000.0, [1.0, 0.98, 0.90]),
                (3000.0, [1.0, 1.0, 1.0]),
            ],
            &[(-1000.0, 0.0), (150.0, 0.0), (300.0, 0.35), (700.0, 0.8), (3000.0, 0.9)],
        ),
        "ct-skin" => tf(
            &[
                (-1000.0, [0.0, 0.0, 0.0]),
                (-600.0, [0.85, 0.60, 0.50]),
                (-200.0, [0.93, 0.75, 0.65]),
                (3000.0, [1.0, 0.95, 0.90]),
            ],
            &[(-1000.0, 0.0), (-650.0, 0.0), (-450.0, 0.9), (3000.0, 1.0)],
        ),
        "ct-vessels" => tf(
            &[
                (-1000.0, [0.0, 0.0, 0.0]),
                (120.0, [0.6, 0.05, 0.05]),
                (250.0, [0.9, 0.15, 0.1]),
                (450.0, [1.0, 0.85, 0.75]),
                (3000.0, [1.0, 1.0, 1.0]),
            ],
            &[(-1000.0, 0.0), (120.0, 0.0), (220.0, 0.5), (450.0, 0.7), (3000.0, 0.85)],
        ),
        "ct-soft-tissue" => tf(
            &[
                (-1000.0, [0.0, 0.0, 0.0]),
                (-150.0, [0.75, 0.55, 0.35]),
                (40.0, [0.85, 0.35, 0.30]),
                (300.0, [0.95, 0.90, 0.80]),
                (3000.0, [1.0, 1.0, 1.0]),
            ],
            &[
                (-1000.0, 0.0),
                (-200.0, 0.0),
                (-50.0, 0.02),
                (80.0, 0.05),
                (300.0, 0.2),
                (1000.0, 0.5),
                (3000.0, 0.6),
            ],
        ),
        "ct-lung" => tf(
            &[
                (-1000.0, [0.0, 0.0, 0.0]),
                (-900.0, [0.35, 0.55, 0.85]),
                (-600.0, [0.80, 0.60, 0.55]),
                (-300.0, [0.95, 0.85, 0.80]),
                (3000.0, [1.0, 1.0, 1.0]),
            ],
            &[
                (-1000.0, 0.0),
                (-950.0, 0.0),
                (-800.0, 0.06),
                (-500.0, 0.12),
                (-400.0, 0.0),
                (3000.0, 0.0),
            ],
        ),
        "ct-gray" => tf(&[(-1000.0, [0.0; 3]), (1500.0, [1.0; 3])], &[(-1000.0, 0.0), (1500.0, 1.0)]),
        "gray" => {
            let (lo, hi) = value_range;
            let hi = if hi > lo { hi } else { lo + 1.0 };
            tf(&[(lo, [0.0; 3]), (hi, [1.0; 3])], &[(lo, 0.0), (hi, 1.0)])
        }
        "mr-default" => {
            let (lo, hi) = value_range;
            let span = if hi > lo { hi - lo } else { 1.0 };
            let at = |f: f64| lo + f * span;
            tf(
                &[
                    (at(0.0), [0.0, 0.0, 0.0]),
                    (at(0.2), [0.6, 0.45, 0.35]),
                    (at(0.6), [0.95, 0.85, 0.75]),
                    (at(1.0), [1.0, 1.0, 1.0]),
                ],
                &[(at(0.0), 0.0), (at(0.2), 0.0), (at(0.6), 0.15), (at(1.0), 0.5)],
            )
        }
        _ => Err(TransferError::UnknownPreset(name.to_string(), names().join(", "))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn every_preset_builds_and_unknown_is_an_error() {
        for p in PRESETS {
            preset(p.name, (0.0, 1000.0)).unwrap();
        }
        let e = preset("ct-bones", (0.0, 1.0)).unwrap_err().to_string();
        assert!(e.contains("ct-bone"), "{e}");
    }

    #[test]
    fn default_is_ct_by_modality_or_by_air_values() {
        let (hu, mr) = ((-1024.0, 3000.0), (0.0, 800.0));
        assert_eq!(default_for(None, hu, BlendMode::Composite), "ct-bone");
        assert_eq!(default_for(Some("CT"), mr, BlendMode::Mip), "ct-gray");
        assert_eq!(default_for(Some("MR"), mr, BlendMode::Composite), "mr-default");
        assert_eq!(default_for(None, mr, BlendMode::MinIp), "gray");
        // Every default names a preset that exists.
        for blend in [BlendMode::Composite, BlendMode::Mip, BlendMode::MinIp, BlendMode::Average] {
            for (m, r) in [(None, hu), (None, mr)] {
                preset(default_for(m, r, blend), r).unwrap();
            }
        }
    }
}
