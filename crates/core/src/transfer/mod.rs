//! Transfer functions: piecewise-linear colour and opacity over data values
//! (HU for CT), with opacity given per unit distance in millimetres.
//!
//! Semantics are VTK's `vtkVolumeProperty` with a scalar-opacity unit
//! distance: an opacity `α` holds for a path of `unit_distance` mm, and a
//! sample taken every `Δs` mm gets `α' = 1 − (1 − α)^(Δs / unit_distance)`,
//! so the image does not change (beyond sampling error) with the sample
//! distance. Outside the first and last control points the functions are
//! clamped.
//!
//! Every change bumps [`TransferFunction::revision`]; caches derived from a
//! transfer function (classification table, block visibility, cell
//! invisibility cache) are valid while the revision is unchanged.

pub mod presets;
pub mod visibility;

use std::sync::atomic::{AtomicU64, Ordering};

use crate::volume::{ValueMapping, Volume};

static NEXT_REVISION: AtomicU64 = AtomicU64::new(1);

fn next_revision() -> u64 {
    NEXT_REVISION.fetch_add(1, Ordering::Relaxed)
}

/// Errors from building or parsing a transfer function.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TransferError {
    #[error("transfer function needs at least one {0} point")]
    Empty(&'static str),
    #[error("{what} point {index}: {problem}")]
    BadPoint { what: &'static str, index: usize, problem: String },
    #[error("unit_distance must be finite and > 0, got {0:?}")]
    BadUnitDistance(f64),
    #[error("invalid transfer-function JSON: {0}")]
    Json(String),
    #[error("unknown preset '{0}' (known: {1})")]
    UnknownPreset(String, String),
}

/// A 1D transfer function over data values.
#[derive(Clone, Debug, PartialEq)]
pub struct TransferFunction {
    /// `(value, [r, g, b])`, values non-decreasing, components in [0, 1].
    colors: Vec<(f64, [f32; 3])>,
    /// `(value, alpha)`, values non-decreasing, alpha in [0, 1] per unit distance.
    opacities: Vec<(f64, f32)>,
    /// Millimetres over which `alpha` holds.
    unit_distance: f64,
    revision: u64,
}

#[derive(serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct TransferJson {
    colors: Vec<[f64; 4]>,
    opacities: Vec<[f64; 2]>,
    #[serde(default = "one")]
    unit_distance: f64,
}

fn one() -> f64 {
    1.0
}

impl TransferFunction {
    /// Validates and builds. Values must be finite and non-decreasing,
    /// colour components and alphas in [0, 1].
    pub fn new(colors: Vec<(f64, [f32; 3])>, opacities: Vec<(f64, f32)>, unit_distance: f64) -> Result<Self, TransferError> {
        if colors.is_empty() {
            return Err(TransferError::Empty("color"));
        }
        if opacities.is_empty() {
            return Err(TransferError::Empty("opacity"));
        }
        if !unit_distance.is_finite() || unit_distance <= 0.0 {
            return Err(TransferError::BadUnitDistance(unit_distance));
        }
        let unit = |x: f32| x.is_finite() && (0.0..=1.0).contains(&x);
        let mut prev = f64::NEG_INFINITY;
        for (index, (v, c)) in colors.iter().enumerate() {
            let bad = |problem: String| TransferError::BadPoint {
                what: "color",
                index,
                problem,
            };
            if !v.is_finite() || *v < prev {
                return Err(bad(format!("value {v} is not finite or not sorted")));
            }
            if !c.iter().all(|&x| unit(x)) {
                return Err(bad(format!("rgb {c:?} outside [0, 1]")));
            }
            prev = *v;
        }
        prev = f64::NEG_INFINITY;
        for (index, (v, a)) in opacities.iter().enumerate() {
            let bad = |problem: String| TransferError::BadPoint {
                what: "opacity",
                index,
                problem,
            };
            if !v.is_finite() || *v < prev {
                return Err(bad(format!("value {v} is not finite or not sorted")));
            }
            if !unit(*a) {
                return Err(bad(format!("alpha {a} outside [0, 1]")));
            }
            prev = *v;
        }
        Ok(TransferFunction {
            colors,
            opacities,
            unit_distance,
            revision: next_revision(),
        })
    }

    /// Parses `{"colors": [[v, r, g, b], ...], "opacities": [[v, a], ...], "unit_distance": 1.0}`.
    pub fn from_json(text: &str) -> Result<Self, TransferError> {
        let j: TransferJson = serde_json::from_str(text).map_err(|e| TransferError::Json(e.to_string()))?;
        Self::new(
            j.colors.iter().map(|c| (c[0], [c[1] as f32, c[2] as f32, c[3] as f32])).collect(),
            j.opacities.iter().map(|o| (o[0], o[1] as f32)).collect(),
            j.unit_distance,
        )
    }

    pub fn to_json(&self) -> String {
        let j = TransferJson {
            colors: self
                .colors
                .iter()
                .map(|(v, c)| [*v, c[0] as f64, c[1] as f64, c[2] as f64])
                .collect(),
            opacities: self.opacities.iter().map(|(v, a)| [*v, *a as f64]).collect(),
            unit_distance: self.unit_distance,
        };
        serde_json::to_string_pretty(&j).expect("plain numbers serialize")
    }

    pub fn colors(&self) -> &[(f64, [f32; 3])] {
        &self.colors
    }
    pub fn opacities(&self) -> &[(f64, f32)] {
        &self.opacities
    }
    pub fn unit_distance(&self) -> f64 {
        self.unit_distance
    }
    /// Changes whenever the function changes; caches key on it.
    pub fn revision(&self) -> u64 {
        self.revision
    }

    /// Colour at a data value (piecewise linear, clamped).
    pub fn color(&self, v: f64) -> [f32; 3] {
        let c = &self.colors;
        if v <= c[0].0 {
            return c[0].1;
        }
        if v >= c[c.len() - 1].0 {
            return c[c.len() - 1].1;
        }
        let i = c.partition_point(|p| p.0 <= v);
        let (v0, c0) = c[i - 1];
        let (v1, c1) = c[i];
        let t = if v1 > v0 { ((v - v0) / (v1 - v0)) as f32 } else { 1.0 };
        std::array::from_fn(|k| c0[k] + (c1[k] - c0[k]) * t)
    }

    /// Opacity per unit distance at a data value (piecewise linear, clamped).
    pub fn opacity(&self, v: f64) -> f32 {
        let o = &self.opacities;
        if v <= o[0].0 {
            return o[0].1;
        }
        if v >= o[o.len() - 1].0 {
            return o[o.len() - 1].1;
        }
        let i = o.partition_point(|p| p.0 <= v);
        let (v0, a0) = o[i - 1];
        let (v1, a1) = o[i];
        let t = if v1 > v0 { ((v - v0) / (v1 - v0)) as f32 } else { 1.0 };
        a0 + (a1 - a0) * t
    }
}

/// The transfer function baked for one volume and sample distance: one
/// entry per stored value in the volume's range. The per-sample
/// classification is one table read.
#[derive(Clone, Debug)]
pub struct ClassificationTable {
    lo: i32,
    /// `[r, g, b, α']`: colour and opacity corrected for the sample distance.
    entries: Vec<[f32; 4]>,
    /// Opacity per unit distance, uncorrected (MIP/MinIP/average use it).
    raw_alpha: Vec<f32>,
    revision: u64,
}

impl ClassificationTable {
    /// Bakes `tf` over the stored range of `volume` for samples every
    /// `sample_distance_mm`.
    pub fn new(tf: &TransferFunction, volume: &Volume, sample_distance_mm: f64) -> Self {
        let (lo, hi) = volume.stored_range();
        Self::for_range(tf, volume.mapping(), lo, hi, sample_distance_mm)
    }

    pub fn for_range(tf: &TransferFunction, mapping: ValueMapping, lo: u16, hi: u16, sample_distance_mm: f64) -> Self {
        let exponent = sample_distance_mm / tf.unit_distance();
        let n = (hi as usize).saturating_sub(lo as usize) + 1;
        let mut entries = Vec::with_capacity(n);
        let mut raw_alpha = Vec::with_capacity(n);
        for s in lo as usize..lo as usize + n {
            let v = mapping.to_value(s as f64);
            let c = tf.color(v);
            let a = tf.opacity(v);
            let corrected = if a >= 1.0 {
                1.0
            } else {
                (1.0 - (1.0 - a as f64).powf(exponent)) as f32
            };
            entries.push([c[0], c[1], c[2], corrected]);
            raw_alpha.push(a);
        }
        ClassificationTable {
            lo: lo as i32,
            entries,
            raw_alpha,
            revision: tf.revision(),
        }
    }

    /// Table index of an interpolated stored value: the nearest stored
    /// integer, clamped to the table.
    #[inline(always)]
    pub fn index(&self, stored: f32) -> usize {
        let i = (stored + 0.5) as i32 - self.lo;
        i.clamp(0, self.entries.len() as i32 - 1) as usize
    }
    /// `[r, g, b, α']` at an interpolated stored value.
    #[inline(always)]
    pub fn classify(&self, stored: f32) -> [f32; 4] {
        self.entries[self.index(stored)]
    }
    /// Uncorrected opacity at an interpolated stored value.
    #[inline(always)]
    pub fn raw_alpha(&self, stored: f32) -> f32 {
        self.raw_alpha[self.index(stored)]
    }
    pub fn entries(&self) -> &[[f32; 4]] {
        &self.entries
    }
    /// Stored value of entry 0.
    pub fn lo(&self) -> i32 {
        self.lo
    }
    /// Revision of the transfer function this table was baked from.
    pub fn revision(&self) -> u64 {
        self.revision
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tf() -> TransferFunction {
        TransferFunction::new(
            vec![(0.0, [0.0, 0.0, 0.0]), (100.0, [1.0, 0.5, 0.0])],
            vec![(0.0, 0.0), (100.0, 0.5)],
            1.0,
        )
        .unwrap()
    }

    #[test]
    fn piecewise_linear_and_clamped() {
        let t = tf();
        assert_eq!(t.color(50.0), [0.5, 0.25, 0.0]);
        assert_eq!(t.color(-10.0), [0.0, 0.0, 0.0]);
        assert_eq!(t.color(1e9), [1.0, 0.5, 0.0]);
        assert_eq!(t.opacity(50.0), 0.25);
    }

    #[test]
    fn json_roundtrip_and_validation() {
        let t = tf();
        let u = TransferFunction::from_json(&t.to_json()).unwrap();
        assert_eq!(t.colors(), u.colors());
        assert_ne!(t.revision(), u.revision());
        assert!(TransferFunction::from_json(r#"{"colors": [], "opacities": [[0, 1]]}"#).is_err());
        assert!(TransferFunction::from_json(r#"{"colors": [[0,1,1,1]], "opacities": [[5, 1], [1, 1]]}"#).is_err());
        assert!(TransferFunction::from_json(r#"{"colors": [[0,2,1,1]], "opacities": [[5, 1]]}"#).is_err());
        assert!(TransferFunction::from_json(r#"{"colors": [[0,1,1,1]], "opacities": [[5, 1]], "unit_distance": 0}"#).is_err());
        assert!(TransferFunction::from_json(r#"{"colors": [[0,1,1,1]], "opacities": [[5, 1]], "bogus": 1}"#).is_err());
    }

    #[test]
    fn opacity_correction_matches_vtk_formula() {
        let t = TransferFunction::new(vec![(0.0, [1.0; 3])], vec![(0.0, 0.3)], 2.0).unwrap();
        let table = ClassificationTable::for_range(&t, ValueMapping::IDENTITY, 0, 3, 0.5);
        let want = 1.0 - (0.7f64).powf(0.25);
        assert!((table.classify(1.2)[3] as f64 - want).abs() < 1e-7);
        assert_eq!(table.index(-5.0), 0);
        assert_eq!(table.index(2.4), 2);
        assert_eq!(table.index(2.6), 3);
        assert_eq!(table.index(99.0), 3);
    }
}
