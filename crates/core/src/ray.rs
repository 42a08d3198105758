//! Ray setup in voxel space, shared by every renderer so that they sample
//! exactly the same positions.
//!
//! A ray is marched in voxel index coordinates. Its samples lie at
//! `t = (n + j) · Δs` (n integer) along the world-space ray from its origin
//! (the eye for perspective, the image plane for orthographic views), where
//! `j ∈ [0, 1)` is a fixed per-pixel jitter (a hash of the pixel, or 0 with
//! jitter off). Anchoring the samples to the ray and not to the volume's
//! entry point means that skipping empty space never moves a sample; the
//! jitter turns the wood-grain rings that a common sampling depth draws on
//! sharp surfaces into fine, deterministic noise. Sample `m` of the ray (the m-th one
//! inside the volume box `[0, dims-1]`) is at `o + m·d` computed in `f32`,
//! where `o` is the first such sample and `d` the per-sample step, both
//! rounded once from `f64`. Every renderer computes positions with
//! [`Ray::position`] and nothing else.

use crate::camera::Camera;
use crate::math::{Affine, Mat3, Point3, Vec3};
use crate::volume::Geometry;

/// A ray in voxel space, as every renderer marches it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Position of sample 0 (the first inside the box), voxel coordinates.
    pub o: [f32; 3],
    /// Step between samples, voxel coordinates.
    pub d: [f32; 3],
    /// Number of samples inside the box (0: the ray misses).
    pub count: u32,
    /// Unit world-space direction towards the viewer (the headlight).
    pub to_eye: [f32; 3],
}

impl Ray {
    /// Position of sample `m`.
    #[inline(always)]
    pub fn position(&self, m: u32) -> [f32; 3] {
        let t = m as f32;
        [self.o[0] + t * self.d[0], self.o[1] + t * self.d[1], self.o[2] + t * self.d[2]]
    }

    /// Halfway between samples `m − 1` and `m` (sample 0 itself for `m =
    /// 0`): where a pre-integrated segment is shaded.
    #[inline(always)]
    pub fn midpoint(&self, m: u32) -> [f32; 3] {
        let t = if m == 0 { 0.0 } else { m as f32 - 0.5 };
        [self.o[0] + t * self.d[0], self.o[1] + t * self.d[1], self.o[2] + t * self.d[2]]
    }
}

/// Axis-aligned region of voxel space that rays are clipped to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VoxelBox {
    pub lo: [f64; 3],
    pub hi: [f64; 3],
}

/// Narrows `[t0, t1]` to where `o + t·s` lies in the box `[lo, hi]` (slab
/// test); a ray parallel to a slab and outside it gets `t1 = −∞`.
pub fn clip_to_box(o: [f64; 3], s: [f64; 3], lo: [f64; 3], hi: [f64; 3], t0: &mut f64, t1: &mut f64) {
    for a in 0..3 {
        if s[a].abs() < 1e-300 {
            if o[a] < lo[a] || o[a] > hi[a] {
                *t1 = f64::NEG_INFINITY;
            }
        } else {
            let ta = (lo[a] - o[a]) / s[a];
            let tb = (hi[a] - o[a]) / s[a];
            *t0 = t0.max(ta.min(tb));
            *t1 = t1.min(ta.max(tb));
        }
    }
}

/// Regions of world space that rays are restricted to, besides the volume.
#[derive(Clone, Copy, Debug, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Clipping {
    /// Axis-aligned crop box in world (LPS) millimetres: `[lo, hi]`.
    pub crop: Option<[[f64; 3]; 2]>,
    /// Clip plane `(point, normal)` in world mm: the half-space
    /// `(p − point)·normal ≥ 0` is kept.
    pub plane: Option<[[f64; 3]; 2]>,
}

impl Clipping {
    /// Checks for finite numbers, a non-empty box and a non-zero normal.
    pub fn validate(&self) -> Result<(), String> {
        if let Some([lo, hi]) = self.crop {
            if lo.iter().chain(&hi).any(|v| !v.is_finite()) || (0..3).any(|a| lo[a] >= hi[a]) {
                return Err(format!("crop box {lo:?}..{hi:?} must be finite with lo < hi on every axis"));
            }
        }
        if let Some([p, n]) = self.plane {
            if p.iter().chain(&n).any(|v| !v.is_finite()) || n.iter().map(|v| v * v).sum::<f64>() < 1e-18 {
                return Err("clip plane needs a finite point and a non-zero normal".into());
            }
        }
        Ok(())
    }

    /// Narrows `[t0, t1]` (units of `step` along `o + t·step`, world space).
    fn clip(&self, o: Point3, step: Vec3, t0: &mut f64, t1: &mut f64) {
        let (o, s) = (o.to_array(), step.to_array());
        if let Some([lo, hi]) = self.crop {
            clip_to_box(o, s, lo, hi, t0, t1);
        }
        if let Some([p, n]) = self.plane {
            // (o + t s − p)·n ≥ 0  ⇔  t (s·n) ≥ (p − o)·n
            let sn = s[0] * n[0] + s[1] * n[1] + s[2] * n[2];
            let rhs = (p[0] - o[0]) * n[0] + (p[1] - o[1]) * n[1] + (p[2] - o[2]) * n[2];
            if sn.abs() < 1e-300 {
                if rhs > 0.0 {
                    *t1 = f64::NEG_INFINITY;
                }
            } else if sn > 0.0 {
                *t0 = t0.max(rhs / sn);
            } else {
                *t1 = t1.min(rhs / sn);
            }
        }
    }
}

/// Everything needed to turn pixels into [`Ray`]s for one frame.
#[derive(Clone, Debug)]
pub struct RayGenerator {
    camera: Camera,
    voxel_from_world: Affine,
    bounds: VoxelBox,
    sample_distance: f64,
    width: usize,
    /// The frame's height (the camera's image plane).
    height: usize,
    /// The frame's rows that this generator's image covers: all of them
    /// unless [`RayGenerator::with_rows`] picked a strip.
    rows: std::ops::Range<usize>,
    jitter: bool,
    clipping: Clipping,
    /// Transposed inverse of world_from_voxel's linear part: maps a voxel-space
    /// gradient to a world-space one.
    pub normal_from_gradient: [[f32; 3]; 3],
}

impl RayGenerator {
    /// `sample_distance` in mm; `bounds` the voxel box rays are clipped to.
    pub fn new(
        camera: Camera,
        geometry: &Geometry,
        bounds: VoxelBox,
        sample_distance: f64,
        width: usize,
        height: usize,
        jitter: bool,
        clipping: Clipping,
    ) -> Self {
        let voxel_from_world = geometry.voxel_from_world();
        let nfg: Mat3 = voxel_from_world.linear.transpose();
        RayGenerator {
            camera,
            voxel_from_world,
            bounds,
            sample_distance,
            width,
            height,
            rows: 0..height,
            jitter,
            clipping,
            normal_from_gradient: nfg.to_f32(),
        }
    }

    pub fn width(&self) -> usize {
        self.width
    }
    /// The image's height: the rows covered (the frame's height unless
    /// [`Self::with_rows`] picked a strip).
    pub fn height(&self) -> usize {
        self.rows.len()
    }
    /// The frame's row that is the image's row 0.
    pub fn first_row(&self) -> usize {
        self.rows.start
    }

    /// Only the frame's rows `rows`: the image's row `y` is the frame's row
    /// `rows.start + y`, with exactly the rays (and jitter) of the whole
    /// frame. `None` when `rows` is empty or not within the frame.
    pub fn with_rows(mut self, rows: std::ops::Range<usize>) -> Option<Self> {
        if rows.is_empty() || rows.end > self.height {
            return None;
        }
        self.rows = rows;
        Some(self)
    }
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// Where this frame's rays come from, in voxel coordinates.
    pub fn viewpoint(&self) -> crate::sortlast::Viewpoint {
        use crate::sortlast::Viewpoint;
        match self.camera.projection {
            crate::camera::Projection::Orthographic => {
                Viewpoint::Direction(self.voxel_from_world.apply_vec(self.camera.direction()).to_array())
            }
            _ => Viewpoint::Eye(self.voxel_from_world.apply_point(self.camera.position).to_array()),
        }
    }

    /// The ray through pixel (px, py) of the image.
    pub fn ray(&self, px: usize, py: usize) -> Ray {
        self.ray_with_t0(px, py).0
    }

    /// The orthographic pixel grid in voxel space: the ray of the frame's
    /// pixel (px, py) is `origin + px·du + py·dv + t·step` (t in samples;
    /// `py` counts the frame's rows, from 0 whatever [`Self::first_row`] is).
    /// `None` for perspective.
    pub fn ortho_basis(&self) -> Option<OrthoBasis> {
        if self.camera.projection != crate::camera::Projection::Orthographic {
            return None;
        }
        let at = |px: usize, py: usize| {
            self.voxel_from_world
                .apply_point(self.camera.ray(px, py, self.width, self.height).0)
                .to_array()
        };
        let o = at(0, 0);
        let (x, y) = (at(1, 0), at(0, 1));
        let dw = self.camera.direction();
        Some(OrthoBasis {
            origin: o,
            du: [0, 1, 2].map(|a| x[a] - o[a]),
            dv: [0, 1, 2].map(|a| y[a] - o[a]),
            step: self.voxel_from_world.apply_vec(dw * self.sample_distance).to_array(),
        })
    }

    /// The ray through pixel (px, py) of the image and the ray parameter (in
    /// samples from the world-space origin) of its sample 0.
    pub fn ray_with_t0(&self, px: usize, py: usize) -> (Ray, f64) {
        // The frame's row: a strip's rays are those of the whole frame.
        let py = self.rows.start + py;
        let (ow, dw) = self.camera.ray(px, py, self.width, self.height);
        let o: Point3 = self.voxel_from_world.apply_point(ow);
        let step: Vec3 = self.voxel_from_world.apply_vec(dw * self.sample_distance);
        let (o, s) = (o.to_array(), step.to_array());
        // Slab test in units of samples.
        let mut t0 = f64::NEG_INFINITY;
        let mut t1 = f64::INFINITY;
        clip_to_box(o, s, self.bounds.lo, self.bounds.hi, &mut t0, &mut t1);
        // Crop box and clip plane: the same parameter t in world space.
        self.clipping.clip(ow, dw * self.sample_distance, &mut t0, &mut t1);
        // Samples at n + j, in front of the origin only (the eye may be inside the box).
        let j = if self.jitter { pixel_jitter(px, py) } else { 0.0 };
        let n0 = (t0.max(0.0) - j).ceil().max(0.0);
        let n1 = (t1 - j).floor();
        let to_eye = (-dw).to_f32();
        // NaN-safe: a ray that misses has n1 < n0 or non-finite bounds.
        if n1.partial_cmp(&n0) != Some(std::cmp::Ordering::Greater) && n1 != n0 || !n0.is_finite() {
            let miss = Ray {
                o: [0.0; 3],
                d: [0.0; 3],
                count: 0,
                to_eye,
            };
            return (miss, f64::INFINITY);
        }
        // Saturating: a degenerate geometry must not overflow (n1 - n0 may be huge).
        let count = ((n1 - n0) as u64).saturating_add(1).min(u32::MAX as u64) as u32;
        let t = n0 + j;
        let first = [o[0] + t * s[0], o[1] + t * s[1], o[2] + t * s[2]];
        let ray = Ray {
            o: first.map(|v| v as f32),
            d: s.map(|v| v as f32),
            count,
            to_eye,
        };
        (ray, t)
    }
}

/// See [`RayGenerator::ortho_basis`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrthoBasis {
    pub origin: [f64; 3],
    pub du: [f64; 3],
    pub dv: [f64; 3],
    pub step: [f64; 3],
}

/// Deterministic per-pixel offset in [0, 1) (an integer hash).
pub fn pixel_jitter(px: usize, py: usize) -> f64 {
    let mut h = (px as u64) << 32 | py as u64;
    h = (h ^ (h >> 33)).wrapping_mul(0xFF51_AFD7_ED55_8CCD);
    h = (h ^ (h >> 33)).wrapping_mul(0xC4CE_B9FE_1A85_EC53);
    h ^= h >> 33;
    (h >> 40) as f64 / (1u64 << 24) as f64
}

/// Cell index and fraction of a coordinate along an axis of `dim` voxels:
/// the base voxel `i` is clamped to `[0, dim-2]` and the fraction to [0, 1],
/// so a position rounded a hair outside the box still reads valid voxels.
#[inline(always)]
pub fn locate(x: f32, dim: usize) -> (usize, f32) {
    // Truncation is floor for x >= 0 and avoids a libm call on baseline
    // x86-64; negative x (and NaN) clamp to cell 0 either way.
    let i = (x.max(0.0) as usize).min(dim - 2);
    let f = (x - i as f32).clamp(0.0, 1.0);
    (i, f)
}
