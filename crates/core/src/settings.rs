//! Front-end options → [`RenderSettings`]: the one path from what a user says
//! (CLI flags, Python keywords, a viewer tab's state) to the settings of a
//! frame, checked once.
//!
//! [`RenderOptions`] are in the user's words: an image size, a blend mode, an
//! acceleration base (`all` / `none`, the paper's §5 structures all on or all
//! off) refined by single switches. [`RenderOptions::settings`] turns them
//! into [`RenderSettings`] and validates them against the volume, so no front
//! end builds a `RenderSettings` field by field or forgets a check. The names
//! the front ends accept (`composite`, `sobel`, `all`, …) are parsed here too,
//! with one typed error, [`UnknownName`], and so are the aliases users bring
//! from other tools: `maximum`/`minimum` (VTK's `MAXIMUM_INTENSITY_BLEND`,
//! PyVista's `blending=`) for `mip`/`minip`, `orthographic` for `ortho`.

use std::str::FromStr;

use crate::camera::{Projection, ViewSettings};
use crate::composite::BlendMode;
use crate::interpolate::Interpolation;
use crate::quality::Quality;
use crate::ray::Clipping;
use crate::render::{RenderError, RenderSettings, VolumeInfo};
use crate::shading::GradientEstimator;
use crate::skip::{AccelSettings, GradientCache};
use crate::space::Space;
use crate::transfer::{LightingOptions, TransferFunction};

/// Everything a front end lets a user set about one frame.
///
/// `Default` is every front end's default: 512×512, composite, shading,
/// central differences, early ray termination at 0.99, jitter, no clipping,
/// every acceleration structure, the anterior view.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderOptions {
    /// Image width and height in pixels.
    pub size: [usize; 2],
    pub blend: BlendMode,
    /// Millimetres between samples; `None`: half the smallest voxel spacing.
    pub sample_distance: Option<f64>,
    /// `None`: as the transfer function asks ([`crate::transfer::Material`]), else on.
    pub shading: Option<bool>,
    /// Lighting coefficients the user set; the others come from the
    /// transfer function's material, else [`crate::shading::Lighting::default`].
    pub lighting: LightingOptions,
    pub gradient: GradientEstimator,
    /// Trilinear (default) or nearest-neighbour sampling.
    pub interpolation: Interpolation,
    /// Early ray termination threshold in (0, 1]; 1 is off.
    pub ert: f32,
    pub jitter: bool,
    pub clipping: Clipping,
    pub accel: AccelOptions,
    pub view: ViewSettings,
    pub quality: Quality,
}

impl Default for RenderOptions {
    fn default() -> Self {
        let s = RenderSettings::default();
        RenderOptions {
            size: [s.width, s.height],
            blend: s.blend,
            sample_distance: s.sample_distance,
            shading: None,
            lighting: LightingOptions::default(),
            gradient: s.gradient,
            interpolation: s.interpolation,
            ert: s.ert_threshold,
            jitter: s.jitter,
            clipping: s.clipping,
            accel: AccelOptions::default(),
            view: s.view,
            quality: s.quality,
        }
    }
}

/// Errors of [`RenderOptions::settings`].
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SettingsError {
    #[error(transparent)]
    UnknownName(#[from] UnknownName),
    #[error(transparent)]
    Render(#[from] RenderError),
}

impl RenderOptions {
    /// The settings these options ask for with transfer function `tf`
    /// (whose material fills in shading and lighting the user left open),
    /// unchecked: for a caller that adjusts them further (the viewer's
    /// interactive frames) and validates the result itself.
    pub fn to_settings(&self, tf: &TransferFunction) -> RenderSettings {
        let (shading, lighting) = tf.material().resolve(self.shading, &self.lighting);
        RenderSettings {
            width: self.size[0],
            height: self.size[1],
            blend: self.blend,
            sample_distance: self.sample_distance,
            shading,
            lighting,
            gradient: self.gradient,
            interpolation: self.interpolation,
            ert_threshold: self.ert,
            jitter: self.jitter,
            clipping: self.clipping,
            accel: self.accel.settings(),
            view: self.view,
            quality: self.quality,
        }
    }

    /// The settings these options ask for with `tf`, validated against the
    /// volume they will render ([`RenderSettings::validate`]).
    pub fn settings(&self, info: &VolumeInfo, tf: &TransferFunction) -> Result<RenderSettings, SettingsError> {
        let s = self.to_settings(tf);
        s.validate(info)?;
        Ok(s)
    }
}

/// The acceleration structures as the front ends offer them: all on or all
/// off, then single switches (`None`: as the base).
///
/// Deserializes from a map of [`AccelSettings`]' field names (plus an
/// optional `base`), so a new switch needs no code in the front ends.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AccelOptions {
    pub base: AccelBase,
    pub skip_blocks: Option<bool>,
    pub skip_octree: Option<bool>,
    pub invisibility_cache: Option<bool>,
    pub entry_points: Option<bool>,
    pub gradient_cache: Option<GradientCache>,
}

/// Where [`AccelOptions`] start from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AccelBase {
    /// [`AccelSettings::ALL`].
    #[default]
    All,
    /// [`AccelSettings::NONE`].
    None,
}

impl AccelOptions {
    /// The base refined by the switches that are set.
    pub fn settings(&self) -> AccelSettings {
        let base = match self.base {
            AccelBase::All => AccelSettings::ALL,
            AccelBase::None => AccelSettings::NONE,
        };
        AccelSettings {
            skip_blocks: self.skip_blocks.unwrap_or(base.skip_blocks),
            skip_octree: self.skip_octree.unwrap_or(base.skip_octree),
            invisibility_cache: self.invisibility_cache.unwrap_or(base.invisibility_cache),
            entry_points: self.entry_points.unwrap_or(base.entry_points),
            gradient_cache: self.gradient_cache.unwrap_or(base.gradient_cache),
        }
    }
}

/// A name a front end does not know, with the names it does.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("unknown {what} '{name}' ({expected})")]
pub struct UnknownName {
    /// What was named: "blend mode", "gradient", …
    pub what: &'static str,
    pub name: String,
    /// The accepted names, comma-separated.
    pub expected: &'static str,
}

/// Looks `name` up in `table`.
fn by_name<T: Copy>(what: &'static str, expected: &'static str, table: &[(&str, T)], name: &str) -> Result<T, UnknownName> {
    table.iter().find(|(n, _)| *n == name).map(|(_, v)| *v).ok_or_else(|| UnknownName {
        what,
        name: name.to_string(),
        expected,
    })
}

impl FromStr for BlendMode {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, UnknownName> {
        use BlendMode::*;
        let table = [
            ("composite", Composite),
            ("mip", Mip),
            ("maximum", Mip),
            ("minip", MinIp),
            ("minimum", MinIp),
            ("average", Average),
        ];
        by_name("blend mode", "composite, mip (maximum), minip (minimum), average", &table, s)
    }
}

impl FromStr for Projection {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, UnknownName> {
        let table = [
            ("ortho", Projection::Orthographic),
            ("orthographic", Projection::Orthographic),
            ("perspective", Projection::Perspective),
        ];
        by_name("projection", "ortho (orthographic), perspective", &table, s)
    }
}

impl FromStr for Space {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, UnknownName> {
        let table = [("lps", Space::Lps), ("ras", Space::Ras)];
        by_name("space", "lps, ras", &table, s)
    }
}

impl FromStr for GradientEstimator {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, UnknownName> {
        let table = [
            ("central", GradientEstimator::CentralDifference),
            ("sobel", GradientEstimator::Sobel26),
        ];
        by_name("gradient", "central, sobel", &table, s)
    }
}

impl FromStr for Interpolation {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, UnknownName> {
        // VTK's and Slicer's names too (`trilinear`, as in VTK's docs).
        let table = [
            ("linear", Interpolation::Linear),
            ("trilinear", Interpolation::Linear),
            ("nearest", Interpolation::Nearest),
        ];
        by_name("interpolation", "linear, nearest", &table, s)
    }
}

impl FromStr for GradientCache {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, UnknownName> {
        let table = [
            ("none", GradientCache::None),
            ("cell", GradientCache::Cell),
            ("block", GradientCache::Block),
        ];
        by_name("gradient cache", "none, cell, block", &table, s)
    }
}

impl FromStr for AccelBase {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, UnknownName> {
        let table = [("all", AccelBase::All), ("none", AccelBase::None)];
        by_name("accel", "all, none", &table, s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::phantom::phantom;

    #[test]
    fn default_options_are_default_settings() {
        let info = VolumeInfo::of(&phantom([8, 8, 8]).unwrap());
        let tf = crate::transfer::presets::preset("bone", (-1000.0, 1000.0)).unwrap();
        assert_eq!(RenderOptions::default().settings(&info, &tf).unwrap(), RenderSettings::default());
    }

    #[test]
    fn the_user_overrides_the_transfer_functions_material_coefficient_by_coefficient() {
        let info = VolumeInfo::of(&phantom([8, 8, 8]).unwrap());
        let slicer = crate::transfer::presets::preset("CT-Soft-Tissue", (-1000.0, 1000.0)).unwrap();
        let s = RenderOptions::default().settings(&info, &slicer).unwrap();
        assert!(!s.shading, "Slicer's CT-Soft-Tissue is unshaded");
        assert_eq!((s.lighting.ambient, s.lighting.diffuse, s.lighting.specular), (0.2, 1.0, 0.0));
        let o = RenderOptions {
            shading: Some(true),
            lighting: LightingOptions {
                specular: Some(0.5),
                ..Default::default()
            },
            ..Default::default()
        };
        let s = o.settings(&info, &slicer).unwrap();
        assert!(s.shading);
        assert_eq!((s.lighting.ambient, s.lighting.specular), (0.2, 0.5));
    }

    #[test]
    fn switches_refine_the_base() {
        let a = AccelOptions {
            base: AccelBase::None,
            entry_points: Some(true),
            gradient_cache: Some(GradientCache::Cell),
            ..Default::default()
        };
        let want = AccelSettings {
            entry_points: true,
            gradient_cache: GradientCache::Cell,
            ..AccelSettings::NONE
        };
        assert_eq!(a.settings(), want);
        let from_map: AccelOptions = serde_json::from_str(r#"{"skip_blocks": false}"#).unwrap();
        assert_eq!(
            from_map.settings(),
            AccelSettings {
                skip_blocks: false,
                ..AccelSettings::ALL
            }
        );
    }

    #[test]
    fn names_parse_and_unknown_ones_list_the_known() {
        assert_eq!("minip".parse::<BlendMode>(), Ok(BlendMode::MinIp));
        assert_eq!("sobel".parse::<GradientEstimator>(), Ok(GradientEstimator::Sobel26));
        let e = "xray".parse::<BlendMode>().unwrap_err().to_string();
        assert_eq!(e, "unknown blend mode 'xray' (composite, mip (maximum), minip (minimum), average)");
    }

    #[test]
    fn aliases_from_other_tools_parse_to_the_same_settings() {
        assert_eq!("maximum".parse::<BlendMode>(), "mip".parse());
        assert_eq!("minimum".parse::<BlendMode>(), Ok(BlendMode::MinIp));
        assert_eq!("orthographic".parse::<Projection>(), "ortho".parse());
        assert_eq!("perspective".parse::<Projection>(), Ok(Projection::Perspective));
        assert_eq!("ras".parse::<Space>(), Ok(Space::Ras));
        assert!("RAS".parse::<Space>().unwrap_err().to_string().contains("lps, ras"));
        assert!("max".parse::<BlendMode>().is_err());
        // The server reads the same names through serde.
        for name in ["composite", "mip", "maximum", "minip", "minimum", "average"] {
            let via_serde: BlendMode = serde_json::from_str(&format!("\"{name}\"")).unwrap();
            assert_eq!(Ok(via_serde), name.parse(), "{name}");
        }
        for name in ["ortho", "orthographic", "perspective"] {
            let via_serde: Projection = serde_json::from_str(&format!("\"{name}\"")).unwrap();
            assert_eq!(Ok(via_serde), name.parse(), "{name}");
        }
    }

    #[test]
    fn bad_options_are_a_render_error() {
        let info = VolumeInfo::of(&phantom([8, 8, 8]).unwrap());
        let o = RenderOptions {
            ert: 0.0,
            ..Default::default()
        };
        let tf = crate::transfer::presets::preset("bone", (-1000.0, 1000.0)).unwrap();
        assert_eq!(o.settings(&info, &tf), Err(SettingsError::Render(RenderError::BadErt(0.0))));
    }
}
