//! The one entry point: settings → frame → image.
//!
//! [`RenderSettings`] are plain, validated once ([`RenderSettings::validate`]);
//! [`Frame`] holds what one frame needs (rays, classification table,
//! lighting) and is shared read-only by every renderer, so the reference and
//! the fast paths start from the same numbers.

use crate::camera::{Camera, CameraError, ViewSettings};
use crate::composite::BlendMode;
use crate::interpolate::Interpolation;
use crate::math::Point3;
use crate::memory::{self, OutOfMemory};
use crate::pixels::{q8, Background};
use crate::quality::{Quality, HIGH_STEP_FACTOR};
use crate::ray::{Clipping, RayGenerator, VoxelBox};
use crate::shading::gradient::world_gradient;
use crate::shading::lighting::shade;
use crate::shading::{GradientEstimator, Lighting};
use crate::skip::AccelSettings;
use crate::transfer::gradient_opacity::GradientOpacityTable;
use crate::transfer::preintegrated::PreIntegrated;
use crate::transfer::{ClassificationTable, TransferFunction};
use crate::volume::{Geometry, ValueMapping, Volume};

/// Largest image edge accepted.
pub const MAX_IMAGE_EDGE: usize = 16384;

/// Errors in render settings.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum RenderError {
    #[error("image size {0}x{1} is invalid (each side 1..={MAX_IMAGE_EDGE})")]
    BadSize(usize, usize),
    #[error(
        "sample distance {0:?} mm is invalid: it must be finite, > 0 and between 1/64 of the smallest spacing and the volume's diagonal"
    )]
    BadSampleDistance(f64),
    #[error("early ray termination threshold {0:?} is invalid: it must be in (0, 1] (1 switches it off)")]
    BadErt(f32),
    #[error("lighting coefficients must be finite and >= 0")]
    BadLighting,
    #[error("{0}")]
    BadClipping(String),
    #[error(transparent)]
    Camera(#[from] CameraError),
    #[error("{0}")]
    Unsupported(String),
    /// [`crate::Renderer::render_rows`] was asked for rows outside the frame.
    #[error("rows {0:?} are not a non-empty range within the frame's 0..{1}")]
    BadRows(std::ops::Range<usize>, usize),
    /// [`crate::Renderer::render_part`] was given a part of another volume.
    #[error("a part of a volume of {0:?} voxels cannot be rendered from one of {1:?}")]
    BadPart([usize; 3], [usize; 3]),
    /// A buffer sized by the settings could not be allocated (names it and its size).
    #[error(transparent)]
    OutOfMemory(#[from] OutOfMemory),
}

/// Everything a user can set about one rendering.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RenderSettings {
    pub width: usize,
    pub height: usize,
    pub blend: BlendMode,
    /// Millimetres between samples; `None`: half the smallest voxel spacing.
    pub sample_distance: Option<f64>,
    pub shading: bool,
    pub gradient: GradientEstimator,
    /// Trilinear or nearest-neighbour sampling ([`crate::interpolate`]).
    pub interpolation: Interpolation,
    pub lighting: Lighting,
    /// Early ray termination threshold; 1.0 is off.
    pub ert_threshold: f32,
    /// Offset each pixel's samples by a fixed per-pixel fraction of the sample
    /// distance (see `ray`), against wood-grain artifacts.
    pub jitter: bool,
    /// Crop box and clip plane (world mm), honoured by every renderer.
    pub clipping: Clipping,
    /// Acceleration structures (§5) the fast renderer uses; the image is the same with any of them.
    pub accel: AccelSettings,
    pub view: ViewSettings,
    /// Exact point sampling or pre-integrated segments ([`Quality`]).
    pub quality: Quality,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            width: 512,
            height: 512,
            blend: BlendMode::Composite,
            sample_distance: None,
            shading: true,
            gradient: GradientEstimator::CentralDifference,
            interpolation: Interpolation::Linear,
            lighting: Lighting::default(),
            ert_threshold: 0.99,
            jitter: true,
            clipping: Clipping::default(),
            accel: AccelSettings::default(),
            view: ViewSettings::default(),
            quality: Quality::Exact,
        }
    }
}

/// What a renderer needs to know about a volume besides its samples.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VolumeInfo {
    pub dims: [usize; 3],
    pub geometry: Geometry,
    pub mapping: ValueMapping,
    pub stored_range: (u16, u16),
}

impl VolumeInfo {
    pub fn of(v: &Volume) -> Self {
        VolumeInfo {
            dims: v.dims(),
            geometry: *v.geometry(),
            mapping: v.mapping(),
            stored_range: v.stored_range(),
        }
    }
    pub fn min_spacing(&self) -> f64 {
        self.geometry.spacing.iter().copied().fold(f64::INFINITY, f64::min)
    }
    /// World-space bounding box of the voxel centres.
    pub fn world_bounds(&self) -> (Point3, Point3) {
        self.geometry.world_bounds(self.dims)
    }
    pub fn voxel_box(&self) -> VoxelBox {
        VoxelBox {
            lo: [0.0; 3],
            hi: self.dims.map(|d| (d - 1) as f64),
        }
    }
}

impl RenderSettings {
    /// Checks every field against the volume it will render.
    pub fn validate(&self, info: &VolumeInfo) -> Result<(), RenderError> {
        if !(1..=MAX_IMAGE_EDGE).contains(&self.width) || !(1..=MAX_IMAGE_EDGE).contains(&self.height) {
            return Err(RenderError::BadSize(self.width, self.height));
        }
        if let Some(d) = self.sample_distance {
            let (lo, hi) = info.world_bounds();
            let diag = (hi - lo).length().max(info.min_spacing());
            if !d.is_finite() || d <= 0.0 || d < info.min_spacing() / 64.0 || d > diag {
                return Err(RenderError::BadSampleDistance(d));
            }
        }
        if !(self.ert_threshold.is_finite() && self.ert_threshold > 0.0 && self.ert_threshold <= 1.0) {
            return Err(RenderError::BadErt(self.ert_threshold));
        }
        let l = &self.lighting;
        if ![l.ambient, l.diffuse, l.specular, l.specular_power]
            .iter()
            .all(|v| v.is_finite() && *v >= 0.0)
        {
            return Err(RenderError::BadLighting);
        }
        self.view.validate()?;
        self.clipping.validate().map_err(RenderError::BadClipping)?;
        Ok(())
    }

    /// The sample distance in mm.
    pub fn sample_distance_mm(&self, info: &VolumeInfo) -> f64 {
        self.sample_distance.unwrap_or(0.5 * info.min_spacing())
    }
}

/// One frame's shared, read-only state.
#[derive(Clone, Debug)]
pub struct Frame {
    pub rays: RayGenerator,
    pub table: ClassificationTable,
    pub blend: BlendMode,
    pub shading: bool,
    pub gradient: GradientEstimator,
    /// Nearest-neighbour sampling: fractions snapped ([`crate::interpolate::fractions`]).
    pub nearest: bool,
    pub lighting: Lighting,
    /// The transfer function's gradient opacity, when it lowers any opacity.
    pub gradient_opacity: Option<GradientOpacityTable>,
    pub ert_threshold: f32,
    /// Millimetres between the rays' samples (for [`Quality::High`],
    /// [`HIGH_STEP_FACTOR`] × the requested distance).
    pub sample_distance_mm: f64,
    /// [`Quality::High`] composite frames: the pre-integrated segments
    /// every kernel classifies with instead of [`Frame::table`].
    pub preintegrated: Option<std::sync::Arc<PreIntegrated>>,
    pub accel: AccelSettings,
    /// Only the samples in this part ([`crate::sortlast`]); `None`: all.
    pub part: Option<crate::sortlast::Part>,
    /// Pixels are the rays' accumulators, unfinished (projections not yet
    /// classified), for compositing partial images.
    pub accumulators: bool,
}

impl Frame {
    pub fn new(info: &VolumeInfo, tf: &TransferFunction, settings: &RenderSettings) -> Result<Frame, RenderError> {
        settings.validate(info)?;
        let (lo, hi) = info.world_bounds();
        let camera = Camera::frame(lo, hi, &settings.view);
        // Pre-integration needs a linear value between samples: trilinear composite frames only.
        let preintegrate =
            settings.quality == Quality::High && settings.blend == BlendMode::Composite && settings.interpolation == Interpolation::Linear;
        let dist = match preintegrate {
            true => settings.sample_distance_mm(info) * HIGH_STEP_FACTOR,
            false => settings.sample_distance_mm(info),
        };
        let (s_lo, s_hi) = info.stored_range;
        let preintegrated = preintegrate.then(|| std::sync::Arc::new(PreIntegrated::for_range(tf, info.mapping, s_lo, s_hi)));
        let rays = RayGenerator::new(
            camera,
            &info.geometry,
            info.voxel_box(),
            dist,
            settings.width,
            settings.height,
            settings.jitter,
            settings.clipping,
        );
        let table = ClassificationTable::for_range(tf, info.mapping, info.stored_range.0, info.stored_range.1, dist);
        Ok(Frame {
            rays,
            table,
            blend: settings.blend,
            shading: settings.shading,
            gradient: settings.gradient,
            nearest: settings.interpolation == Interpolation::Nearest,
            lighting: settings.lighting,
            gradient_opacity: GradientOpacityTable::new(tf, info.mapping),
            ert_threshold: settings.ert_threshold,
            sample_distance_mm: dist,
            preintegrated,
            accel: settings.accel,
            part: None,
            accumulators: false,
        })
    }
}

impl Frame {
    /// A finished ray's pixel: its accumulator finished
    /// ([`crate::composite::finish`]), or as it is for [`Frame::accumulators`].
    #[inline]
    pub fn pixel(&self, acc: [f32; 4]) -> [f32; 4] {
        if self.accumulators {
            acc
        } else {
            crate::composite::finish(acc, self.blend, &self.table)
        }
    }

    /// Whether visible composite samples need their gradient: for shading
    /// or for the gradient opacity.
    #[inline(always)]
    pub fn needs_gradients(&self) -> bool {
        self.shading || self.gradient_opacity.is_some()
    }

    /// A visible sample's colour and opacity after the gradient opacity and
    /// shading, from its classified `rgba` and interpolated voxel-space
    /// gradient `g` (every scalar renderer calls this; the lanes repeat its
    /// operations in the same order).
    #[inline(always)]
    pub fn light(&self, rgba: [f32; 4], g: [f32; 3], to_eye: [f32; 3]) -> [f32; 4] {
        let mut a = rgba[3];
        if let Some(go) = &self.gradient_opacity {
            a *= go.factor(world_gradient(&self.rays.normal_from_gradient, g).1);
        }
        let mut rgb = [rgba[0], rgba[1], rgba[2]];
        if self.shading {
            rgb = shade(rgb, g, &self.rays.normal_from_gradient, to_eye, &self.lighting);
        }
        [rgb[0], rgb[1], rgb[2], a]
    }
}

/// A rendered image: premultiplied RGBA in `f32`, row 0 at the top.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    pub width: usize,
    pub height: usize,
    pub pixels: Vec<[f32; 4]>,
}

impl Image {
    /// A transparent image; aborts when the memory cannot be had (use
    /// [`Image::try_new`] for sizes that come from a user).
    pub fn new(width: usize, height: usize) -> Self {
        Image {
            width,
            height,
            pixels: vec![[0.0; 4]; width * height],
        }
    }
    /// A transparent image, or [`RenderError::OutOfMemory`] when its buffer
    /// cannot be allocated (a 16384² image is 4 GiB).
    pub fn try_new(width: usize, height: usize) -> Result<Self, RenderError> {
        let n = width.checked_mul(height).ok_or(RenderError::BadSize(width, height))?;
        let pixels = memory::zeroed(n, || format!("the {width}x{height} image"))?;
        Ok(Image { width, height, pixels })
    }
    /// 8-bit RGB composited over an opaque `background`, as [`Image::to_rgba8`]
    /// without alpha; [`RenderError::OutOfMemory`] when the buffer cannot be had.
    pub fn try_to_rgb8(&self, background: [f32; 3]) -> Result<Vec<u8>, RenderError> {
        self.try_to_u8(Background::Opaque(background))
    }
    /// 8-bit RGBA composited over an opaque `background` (alpha 255).
    pub fn to_rgba8(&self, background: [f32; 3]) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.pixels.len() * 4);
        for p in &self.pixels {
            let t = 1.0 - p[3].clamp(0.0, 1.0);
            out.extend_from_slice(&[
                q8(p[0] + t * background[0]),
                q8(p[1] + t * background[1]),
                q8(p[2] + t * background[2]),
                255,
            ]);
        }
        out
    }
}
