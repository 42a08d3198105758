//! Named transfer-function presets: brickcast's own and 3D Slicer's 25
//! ([`super::slicer`], with Slicer's names, shading and lighting). Names
//! are matched case-insensitively.
//!
//! brickcast's own presets, and how they differ from Slicer's nearest:
//! `bone` hides everything below 150 HU (Slicer's `CT-Bone` ramps from
//! −16 HU, so skin and muscle show as a translucent veil, slower to render
//! and busier to read); `soft-tissue` is translucent with denser bone
//! (Slicer's `CT-Soft-Tissue` is an unshaded opaque ramp from −167 HU, a
//! surface of the skin); `lung` shows parenchyma and airways translucently
//! between −950 and −400 HU (Slicer's `CT-Lung` is a flat 0.15 band from
//! −600 to −400 HU); `skin`, `vessels`, `ct-gray`, `gray` and `mr-ramp`
//! (range-relative, where Slicer's `MR-Default` assumes values 0–1024)
//! have no Slicer counterpart of the same intent. They carry no material:
//! shading on, brickcast's lighting.
//!
//! CT presets are in Hounsfield units and use a 1 mm opacity unit distance.
//! Reference HU ranges (e.g. Hounsfield scale tables in radiology texts):
//! air −1000, lung −900…−500, fat −100…−50, water 0, soft tissue 20…80,
//! contrast-filled vessels 150…400, cancellous bone 300…800, cortical bone
//! 1000…2000+. `mr-ramp` is relative to the volume's value range, since MR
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
/// `bone` in composite mode and the `ct-gray` HU ramp for the
/// projections (MIP, MinIP, average); otherwise `mr-ramp` and the
/// range-relative `gray`.
pub fn default_for(modality: Option<&str>, value_range: (f64, f64), blend: BlendMode) -> &'static str {
    let projection = blend != BlendMode::Composite;
    match (is_ct_like(modality, value_range), projection) {
        (true, false) => "bone",
        (true, true) => "ct-gray",
        (false, false) => "mr-ramp",
        (false, true) => "gray",
    }
}

/// Where a preset comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Origin {
    Brickcast,
    Slicer,
}

/// One preset: name and one-line description.
#[derive(Clone, Debug)]
pub struct PresetInfo {
    pub name: &'static str,
    pub description: std::borrow::Cow<'static, str>,
    pub origin: Origin,
}

const fn own(name: &'static str, description: &'static str) -> PresetInfo {
    PresetInfo {
        name,
        description: std::borrow::Cow::Borrowed(description),
        origin: Origin::Brickcast,
    }
}

/// Every preset: brickcast's own ([`PRESETS`]) then Slicer's, in
/// `presets.xml` order.
pub fn all() -> Vec<PresetInfo> {
    let slicer = super::slicer::builtin().iter().map(|p| {
        let (shade, l) = p.tf.material().resolve(None, &Default::default());
        let first = p.tf.opacities().iter().find(|o| o.1 > 0.0).map_or(f64::NAN, |o| o.0);
        PresetInfo {
            name: p.name.as_str(),
            description: format!(
                "3D Slicer's {}: visible above {first}, {}, ambient {} diffuse {} specular {} power {}",
                p.name,
                if shade { "shaded" } else { "unshaded" },
                l.ambient,
                l.diffuse,
                l.specular,
                l.specular_power
            )
            .into(),
            origin: Origin::Slicer,
        }
    });
    PRESETS.iter().cloned().chain(slicer).collect()
}

/// brickcast's own presets, in the order `brickcast presets` lists them.
pub const PRESETS: &[PresetInfo] = &[
    own("bone", "bone surfaces (≥ ~200 HU), ivory, soft tissue hidden"),
    own("skin", "the skin/air boundary (≈ −500 HU) as an opaque surface"),
    own("vessels", "contrast-filled vessels (150–400 HU) in red, bone in white"),
    own("soft-tissue", "translucent soft tissue (−100…100 HU) with denser bone"),
    own("lung", "lung parenchyma and airways (−950…−400 HU), translucent"),
    own("ct-gray", "grey ramp −1000…1500 HU, for MIP / MinIP / average projections"),
    own("gray", "grey ramp over the volume's value range (any modality), for projections"),
    own("mr-ramp", "generic MR: opacity ramp over the upper 80% of the value range"),
];

/// Names of all presets (brickcast's, then Slicer's).
pub fn names() -> Vec<&'static str> {
    all().iter().map(|p| p.name).collect()
}

/// The preset `name` (any case); `value_range` is the volume's data range
/// (used by the range-relative `gray` and `mr-ramp`).
pub fn preset(name: &str, value_range: (f64, f64)) -> Result<TransferFunction, TransferError> {
    if let Some(p) = super::slicer::find(name) {
        return Ok(p.tf.clone());
    }
    own_preset(&name.to_ascii_lowercase(), value_range)
}

fn own_preset(name: &str, value_range: (f64, f64)) -> Result<TransferFunction, TransferError> {
    let tf = |c: &[(f64, [f32; 3])], o: &[(f64, f32)]| TransferFunction::new(c.to_vec(), o.to_vec(), 1.0);
    match name {
        "bone" => tf(
            &[
                (-1000.0, [0.0, 0.0, 0.0]),
                (150.0, [0.55, 0.25, 0.15]),
                (300.0, [0.90, 0.82, 0.62]),
                (1000.0, [1.0, 0.98, 0.90]),
                (3000.0, [1.0, 1.0, 1.0]),
            ],
            &[(-1000.0, 0.0), (150.0, 0.0), (300.0, 0.35), (700.0, 0.8), (3000.0, 0.9)],
        ),
        "skin" => tf(
            &[
                (-1000.0, [0.0, 0.0, 0.0]),
                (-600.0, [0.85, 0.60, 0.50]),
                (-200.0, [0.93, 0.75, 0.65]),
                (3000.0, [1.0, 0.95, 0.90]),
            ],
            &[(-1000.0, 0.0), (-650.0, 0.0), (-450.0, 0.9), (3000.0, 1.0)],
        ),
        "vessels" => tf(
            &[
                (-1000.0, [0.0, 0.0, 0.0]),
                (120.0, [0.6, 0.05, 0.05]),
                (250.0, [0.9, 0.15, 0.1]),
                (450.0, [1.0, 0.85, 0.75]),
                (3000.0, [1.0, 1.0, 1.0]),
            ],
            &[(-1000.0, 0.0), (120.0, 0.0), (220.0, 0.5), (450.0, 0.7), (3000.0, 0.85)],
        ),
        "soft-tissue" => tf(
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
        "lung" => tf(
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
        "mr-ramp" => {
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
        let e = preset("ct-bonez", (0.0, 1.0)).unwrap_err().to_string();
        assert!(e.contains("bone") && e.contains("CT-Bones"), "{e}");
        assert_eq!(names().len(), PRESETS.len() + 25);
        // Any case, both families; names are unique ignoring case.
        assert!(preset("BONE", (0.0, 1.0)).is_ok() && preset("ct-aaa2", (0.0, 1.0)).is_ok());
        let mut lower: Vec<String> = names().iter().map(|n| n.to_ascii_lowercase()).collect();
        lower.sort();
        lower.dedup();
        assert_eq!(lower.len(), names().len());
    }

    #[test]
    fn default_is_ct_by_modality_or_by_air_values() {
        let (hu, mr) = ((-1024.0, 3000.0), (0.0, 800.0));
        assert_eq!(default_for(None, hu, BlendMode::Composite), "bone");
        assert_eq!(default_for(Some("CT"), mr, BlendMode::Mip), "ct-gray");
        assert_eq!(default_for(Some("MR"), mr, BlendMode::Composite), "mr-ramp");
        assert_eq!(default_for(None, mr, BlendMode::MinIp), "gray");
        // Every default names a preset that exists.
        for blend in [BlendMode::Composite, BlendMode::Mip, BlendMode::MinIp, BlendMode::Average] {
            for (m, r) in [(None, hu), (None, mr)] {
                preset(default_for(m, r, blend), r).unwrap();
            }
        }
    }
}
