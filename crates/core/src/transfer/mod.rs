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
//! A transfer function may also carry VTK's other `vtkVolumeProperty`
//! parts: a gradient-opacity function ([`gradient_opacity`]: opacity
//! multiplied by a function of the gradient magnitude) and a [`Material`]
//! (whether to shade, and the lighting coefficients), which front ends use
//! when the user sets neither. Slicer's presets carry all three
//! ([`slicer`]).
//!
//! Every change bumps [`TransferFunction::revision`]; caches derived from a
//! transfer function (classification table, block visibility, cell
//! invisibility cache) are valid while the revision is unchanged.

pub mod gradient_opacity;
pub mod preintegrated;
pub mod presets;
pub mod slicer;
pub mod visibility;

use std::sync::atomic::{AtomicU64, Ordering};

use crate::shading::Lighting;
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
    #[error("lighting coefficients must be finite and >= 0, got {0:?}")]
    BadLighting(Lighting),
    /// A Slicer volume property (`presets.xml`, `.vp`, `.vp.json`) that
    /// cannot be read: what is wrong with it.
    #[error("Slicer volume property: {0}")]
    Slicer(String),
}

/// How a transfer function asks to be lit, when the user does not say:
/// VTK's `vtkVolumeProperty` shade flag and lighting coefficients. `None`
/// leaves the choice to the front end's default (shading on, brickcast's
/// [`Lighting::default`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Material {
    pub shading: Option<bool>,
    pub lighting: Option<Lighting>,
}

impl Material {
    /// The shading switch and lighting of a frame: the user's choice where
    /// given, else this material's, else the defaults (on;
    /// [`Lighting::default`]). Each lighting coefficient is resolved on its
    /// own, so `--specular 0` keeps the preset's ambient and diffuse.
    pub fn resolve(&self, shading: Option<bool>, lighting: &LightingOptions) -> (bool, Lighting) {
        let base = self.lighting.unwrap_or_default();
        let l = Lighting {
            ambient: lighting.ambient.unwrap_or(base.ambient),
            diffuse: lighting.diffuse.unwrap_or(base.diffuse),
            specular: lighting.specular.unwrap_or(base.specular),
            specular_power: lighting.specular_power.unwrap_or(base.specular_power),
        };
        (shading.or(self.shading).unwrap_or(true), l)
    }
}

/// Lighting coefficients a user set (`None`: the transfer function's, else
/// the default); the front ends' `--ambient`, `ambient=` and so on.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LightingOptions {
    pub ambient: Option<f32>,
    pub diffuse: Option<f32>,
    pub specular: Option<f32>,
    pub specular_power: Option<f32>,
}

fn check_lighting(l: &Lighting) -> Result<(), TransferError> {
    let ok = [l.ambient, l.diffuse, l.specular, l.specular_power]
        .iter()
        .all(|x| x.is_finite() && *x >= 0.0);
    if ok {
        Ok(())
    } else {
        Err(TransferError::BadLighting(*l))
    }
}

/// A 1D transfer function over data values.
#[derive(Clone, Debug, PartialEq)]
pub struct TransferFunction {
    /// `(value, [r, g, b])`, values non-decreasing, components in [0, 1].
    colors: Vec<(f64, [f32; 3])>,
    /// `(value, alpha)`, values non-decreasing, alpha in [0, 1] per unit distance.
    opacities: Vec<(f64, f32)>,
    /// `(gradient magnitude in value units per mm, factor)`, magnitudes
    /// non-negative and non-decreasing, factors in [0, 1]; empty: none.
    gradient_opacities: Vec<(f64, f32)>,
    /// Millimetres over which `alpha` holds.
    unit_distance: f64,
    material: Material,
    revision: u64,
}

/// The transfer-function JSON (`brickcast render --tf`, the viewer's
/// messages, Python): `[value, r, g, b]` colours, `[value, alpha]`
/// opacities, optional `[magnitude, factor]` gradient opacities, shading
/// and lighting.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TransferJson {
    pub colors: Vec<[f64; 4]>,
    pub opacities: Vec<[f64; 2]>,
    #[serde(default = "one")]
    pub unit_distance: f64,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub gradient_opacities: Vec<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shading: Option<bool>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lighting: Option<Lighting>,
}

impl TransferJson {
    /// `tf` in this form (exact: the numbers are kept as they are).
    pub fn of(tf: &TransferFunction) -> Self {
        TransferJson {
            colors: tf.colors.iter().map(|(v, c)| [*v, c[0] as f64, c[1] as f64, c[2] as f64]).collect(),
            opacities: tf.opacities.iter().map(|(v, a)| [*v, *a as f64]).collect(),
            unit_distance: tf.unit_distance,
            gradient_opacities: tf.gradient_opacities.iter().map(|(v, a)| [*v, *a as f64]).collect(),
            shading: tf.material.shading,
            lighting: tf.material.lighting,
        }
    }

    /// The transfer function, validated ([`TransferFunction::new`] and
    /// the `with_` checks).
    pub fn build(&self) -> Result<TransferFunction, TransferError> {
        let pairs = |p: &[[f64; 2]]| p.iter().map(|o| (o[0], o[1] as f32)).collect();
        TransferFunction::new(
            self.colors
                .iter()
                .map(|c| (c[0], [c[1] as f32, c[2] as f32, c[3] as f32]))
                .collect(),
            pairs(&self.opacities),
            self.unit_distance,
        )?
        .with_gradient_opacity(pairs(&self.gradient_opacities))?
        .with_material(Material {
            shading: self.shading,
            lighting: self.lighting,
        })
    }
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
        check_scalar_points("opacity", &opacities, f64::NEG_INFINITY)?;
        Ok(TransferFunction {
            colors,
            opacities,
            gradient_opacities: Vec::new(),
            unit_distance,
            material: Material::default(),
            revision: next_revision(),
        })
    }

    /// This function with a gradient-opacity function (VTK's
    /// `SetGradientOpacity`): `(magnitude, factor)` points, magnitudes in
    /// value units per mm, finite, ≥ 0 and sorted, factors in [0, 1]. An
    /// empty list removes it.
    pub fn with_gradient_opacity(mut self, points: Vec<(f64, f32)>) -> Result<Self, TransferError> {
        check_scalar_points("gradient opacity", &points, 0.0)?;
        self.gradient_opacities = points;
        self.revision = next_revision();
        Ok(self)
    }

    /// This function with a material (shade flag and lighting).
    pub fn with_material(mut self, material: Material) -> Result<Self, TransferError> {
        if let Some(l) = &material.lighting {
            check_lighting(l)?;
        }
        self.material = material;
        self.revision = next_revision();
        Ok(self)
    }

    /// Parses `{"colors": [[v, r, g, b], ...], "opacities": [[v, a], ...],
    /// "unit_distance": 1.0}`, optionally with `"gradient_opacities": [[g,
    /// f], ...]`, `"shading": bool` and `"lighting": {"ambient", "diffuse",
    /// "specular", "specular_power"}`. A Slicer `.vp.json` (its
    /// `volumeProperties` document) is read too ([`slicer::parse_json`]).
    pub fn from_json(text: &str) -> Result<Self, TransferError> {
        if slicer::looks_like_vp_json(text) {
            return slicer::parse_json(text).map(|p| p.tf);
        }
        let j: TransferJson = serde_json::from_str(text).map_err(|e| TransferError::Json(e.to_string()))?;
        j.build()
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(&TransferJson::of(self)).expect("plain numbers serialize")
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
    /// `(gradient magnitude, factor)` points; empty when there is none.
    pub fn gradient_opacities(&self) -> &[(f64, f32)] {
        &self.gradient_opacities
    }
    /// Whether the gradient opacity can lower any sample's opacity (some
    /// factor below 1); a function that is 1 everywhere (Slicer's presets
    /// mostly say `0 1 255 1`) changes no image and costs nothing.
    pub fn has_gradient_opacity(&self) -> bool {
        self.gradient_opacities.iter().any(|p| p.1 < 1.0)
    }
    /// The shade flag and lighting this function asks for.
    pub fn material(&self) -> &Material {
        &self.material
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
        piecewise(&self.opacities, v)
    }

    /// Gradient-opacity factor at a gradient magnitude (value units per
    /// mm; piecewise linear, clamped; 1 when there is no function).
    pub fn gradient_opacity(&self, magnitude: f64) -> f32 {
        if self.gradient_opacities.is_empty() {
            1.0
        } else {
            piecewise(&self.gradient_opacities, magnitude)
        }
    }
}

/// A piecewise-linear scalar function of sorted `(x, y)` points, clamped
/// outside them.
fn piecewise(o: &[(f64, f32)], v: f64) -> f32 {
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

/// Checks `(x, y)` points: x finite, ≥ `min` and non-decreasing, y in [0, 1].
fn check_scalar_points(what: &'static str, points: &[(f64, f32)], min: f64) -> Result<(), TransferError> {
    let mut prev = min;
    for (index, (v, a)) in points.iter().enumerate() {
        let bad = |problem: String| TransferError::BadPoint { what, index, problem };
        if !v.is_finite() || *v < prev {
            let floor = if min > f64::NEG_INFINITY {
                format!(" or below {min}")
            } else {
                String::new()
            };
            return Err(bad(format!("value {v} is not finite or not sorted{floor}")));
        }
        if !(a.is_finite() && (0.0..=1.0).contains(a)) {
            return Err(bad(format!("alpha {a} outside [0, 1]")));
        }
        prev = *v;
    }
    Ok(())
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
    /// Uncorrected opacity of every entry.
    pub fn raw_alphas(&self) -> &[f32] {
        &self.raw_alpha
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
