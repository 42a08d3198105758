//! The label march: the reference's rays and CT samples, with label
//! surfaces composited where a ray crosses a label boundary.
//!
//! Per sample at CT voxel position `p`, each layer is looked up at
//! `q = A·p` in its own voxel space (`A` = label `voxel_from_world` ∘ CT
//! `world_from_voxel`, one affine for the frame: no resampled copy). The
//! sample's label is the visible label whose trilinear indicator at `q` is
//! ≥ ½ (see the module doc of [`crate::labels`]); indicators of a cell's
//! labels sum to at most 1, so at most one label passes except on the
//! boundary itself, where the higher indicator (then the lower value) wins.
//! Hidden labels are not candidates, which changes no other label's region.
//!
//! When a layer's label changes between two samples the ray crossed a
//! surface: leaving label `a` and entering label `b` composites `a`'s back
//! face and `b`'s front face, each with the label's colour and opacity
//! (once per crossing: a surface is not a volume, so its opacity does not
//! depend on the sample distance), lit by Blinn–Phong with the indicator's
//! gradient as the normal (mapped to CT voxel space by `Aᵀ`, then shaded
//! exactly as a CT sample). In [`LabelMode::Fused`] the CT sample follows
//! at the same step, as the reference composites it; [`LabelMode::Colorize`]
//! draws no surfaces and recolours CT samples inside visible labels.
//! Every pixel's arithmetic is its own, so the image does not depend on the
//! thread count.
//!
//! Skipping: label lookups in macro cells without a visible label and CT
//! samples in macro cells without a visible value are skipped, exactly
//! ([`super::cells`]). Not yet: the bricked layout, empty-space leaps over
//! runs of samples, threads per block and SIMD of the fast renderer; every
//! sample position is still visited.

use std::borrow::Borrow;
use std::ops::ControlFlow;

use rayon::prelude::*;

use super::cells::{CtCells, Grid, LayerCells};
use super::{world_box, LabelError, LabelMap, LabelMode, LabelTable};
use crate::composite::{self, BlendMode};
use crate::math::{Affine, Mat3, Point3, Vec3};
use crate::ray::{locate, Ray};
use crate::reference::{cell_gradient, resample};
use crate::render::{Frame, Image, RenderSettings, VolumeInfo};
use crate::scheduler::{ParallelError, Parallelism, Pool};
use crate::shading::lighting::shade;
use crate::transfer::visibility::OpacitySat;
use crate::transfer::TransferFunction;
use crate::volume::Volume;

/// Renders `volume` with `labels` drawn as `table` says, in `mode` (one
/// frame: [`LabelScene`] keeps the skipping structures between frames).
pub fn render(
    volume: &Volume,
    tf: &TransferFunction,
    settings: &RenderSettings,
    labels: &LabelMap,
    table: &LabelTable,
    mode: LabelMode,
) -> Result<Image, LabelError> {
    LabelScene::new(volume, labels)?.render(tf, settings, table, mode)
}

/// A CT and a label map, with the macro cells that let the march skip
/// ([`super::cells`]), built once for many frames.
///
/// It holds the volume and the map as `V` and `L`: borrowed
/// (`LabelScene::new(&volume, &map)`, for one command) or owned or shared
/// (`Volume`, `Arc<Volume>`, …, for a viewer that keeps the scene for
/// as long as it serves).
pub struct LabelScene<V: Borrow<Volume>, L: Borrow<LabelMap>> {
    volume: V,
    labels: L,
    ct: CtCells,
    layers: Vec<LayerCells>,
    skip: bool,
    /// Workers of [`LabelScene::with_parallelism`]; `None`: rayon's global pool.
    pool: Option<Pool>,
}

impl<V: Borrow<Volume>, L: Borrow<LabelMap>> LabelScene<V, L> {
    /// Checks that the label map overlaps the CT and builds the macro cells
    /// (one pass over each).
    pub fn new(volume: V, labels: L) -> Result<Self, LabelError> {
        let (v, l) = (volume.borrow(), labels.borrow());
        check_overlap(&VolumeInfo::of(v), l)?;
        let ct = CtCells::new(v);
        let layers = l.layers().iter().map(|layer| LayerCells::new(l.dims(), layer)).collect();
        Ok(LabelScene {
            volume,
            labels,
            ct,
            layers,
            skip: true,
            pool: None,
        })
    }

    /// Renders on a pool of `par.workers()` threads of its own (default:
    /// rayon's global pool). The image is the same at any count: every
    /// pixel's arithmetic is its own.
    pub fn with_parallelism(mut self, par: Parallelism) -> Result<Self, ParallelError> {
        self.pool = Some(Pool::new(par)?);
        Ok(self)
    }

    /// Skipping on (the default) or off: the image is the same either way
    /// (tested); off is for tests and benchmarks.
    pub fn with_skipping(mut self, on: bool) -> Self {
        self.skip = on;
        self
    }

    pub fn volume(&self) -> &Volume {
        self.volume.borrow()
    }
    pub fn labels(&self) -> &LabelMap {
        self.labels.borrow()
    }

    /// One frame.
    pub fn render(
        &self,
        tf: &TransferFunction,
        settings: &RenderSettings,
        table: &LabelTable,
        mode: LabelMode,
    ) -> Result<Image, LabelError> {
        self.render_rows(tf, settings, table, mode, 0..settings.height)
    }

    /// Rows `rows` of the frame: a `settings.width` × `rows.len()` image, bit
    /// for bit those rows of [`Self::render`]'s (every ray is the same ray),
    /// so that a large still can be rendered in strips.
    pub fn render_rows(
        &self,
        tf: &TransferFunction,
        settings: &RenderSettings,
        table: &LabelTable,
        mode: LabelMode,
        rows: std::ops::Range<usize>,
    ) -> Result<Image, LabelError> {
        let mut frame = self.frame(tf, settings)?;
        frame.rays = frame
            .rays
            .with_rows(rows.clone())
            .ok_or(crate::render::RenderError::BadRows(rows, settings.height))?;
        let march = March::new(self, table, mode, &frame);
        let mut image = Image::try_new(frame.rays.width(), frame.rays.height())?;
        let volume = self.volume();
        let mut rows = || {
            image.pixels.par_chunks_mut(settings.width).enumerate().for_each(|(py, row)| {
                for (px, out) in row.iter_mut().enumerate() {
                    *out = march.pixel(volume, px, py);
                }
            })
        };
        match &self.pool {
            Some(pool) => pool.install(rows),
            None => rows(),
        }
        Ok(image)
    }

    /// The frame of `settings`: composite blend only.
    pub(super) fn frame(&self, tf: &TransferFunction, settings: &RenderSettings) -> Result<Frame, LabelError> {
        if settings.blend != BlendMode::Composite {
            return Err(LabelError::BadBlend(format!("{:?}", settings.blend).to_lowercase()));
        }
        Ok(Frame::new(&VolumeInfo::of(self.volume()), tf, settings)?)
    }
}

/// The label map's box, grown by half a label voxel, must meet the CT's.
fn check_overlap(info: &VolumeInfo, labels: &LabelMap) -> Result<(), LabelError> {
    let l = labels.world_box();
    let v = world_box(info.dims, &info.geometry);
    let half = 0.5 * labels.geometry().spacing.iter().copied().fold(0.0, f64::max);
    let meets = (0..3).all(|a| l[a][0] - half <= v[a][1] && v[a][0] <= l[a][1] + half);
    if meets {
        Ok(())
    } else {
        Err(LabelError::NoOverlap { label: l, volume: v })
    }
}

/// One frame's label state, shared read-only by every pixel.
pub(super) struct March<'a> {
    frame: &'a Frame,
    labels: &'a LabelMap,
    mode: LabelMode,
    /// `styles[v]`: colour and opacity of visible label `v`.
    styles: Vec<Option<([f32; 3], f32)>>,
    /// CT voxel → label voxel.
    to_label: Affine,
    /// Label-voxel gradient → CT-voxel gradient (`Aᵀ`).
    grad_to_ct: Mat3,
    /// Per layer and macro cell: holds a visible label (`None`: no skipping).
    label_cells: Option<(Grid, Vec<Vec<bool>>)>,
    /// Per CT macro cell: may hold a visible sample (`None`: no skipping).
    ct_cells: Option<(Grid, Vec<bool>)>,
}

/// What a layer holds at a sample: the label (0: none) and the interpolated
/// indicators' cell, for the normal.
#[derive(Clone, Copy)]
struct Hit {
    label: u16,
    corners: [u16; 8],
    f: [f32; 3],
}

impl Hit {
    /// No label at fractions `f`.
    fn none(f: [f32; 3]) -> Self {
        Hit {
            label: 0,
            corners: [0; 8],
            f,
        }
    }
}

impl<'a> March<'a> {
    pub(super) fn new<V: Borrow<Volume>, L: Borrow<LabelMap>>(
        scene: &'a LabelScene<V, L>,
        table: &LabelTable,
        mode: LabelMode,
        frame: &'a Frame,
    ) -> Self {
        let labels = scene.labels();
        let info = VolumeInfo::of(scene.volume());
        let styles = table.styles();
        let label_from_world = labels.geometry().voxel_from_world();
        let a = label_from_world.linear * info.geometry.world_from_voxel().linear;
        let t = label_from_world.apply_point(Point3::from_array(info.geometry.origin)).to_vec();
        let drawn = |l: u16| styles.get(l as usize).is_some_and(Option::is_some);
        let label_cells = scene
            .skip
            .then(|| (scene.layers[0].grid, scene.layers.iter().map(|c| c.visible(drawn)).collect()));
        let ct_cells = (scene.skip && mode != LabelMode::Alone).then(|| (scene.ct.grid, scene.ct.visible(&OpacitySat::new(&frame.table))));
        March {
            frame,
            labels,
            mode,
            styles,
            to_label: Affine { linear: a, translation: t },
            grad_to_ct: a.transpose(),
            label_cells,
            ct_cells,
        }
    }

    fn style(&self, v: u16) -> Option<([f32; 3], f32)> {
        self.styles.get(v as usize).copied().flatten()
    }

    /// The label of `layer` at label-voxel position `q`, and, when the
    /// sample's macro cell holds no visible label, that cell's box in label
    /// voxel space (what `q` may cross before another lookup is needed).
    fn lookup(&self, layer: usize, q: [f64; 3]) -> (Hit, Option<Bounds>) {
        let base = q.map(|x| x.floor());
        let f = [0, 1, 2].map(|a| (q[a] - base[a]) as f32);
        let b = base.map(|x| x as i64);
        if let Some((grid, visible)) = &self.label_cells {
            let dims = self.labels.dims();
            let none = Hit::none(f);
            match grid.of_base(b, dims) {
                None => return (none, None),
                Some(m) if !visible[layer][m] => {
                    let e = super::cells::EDGE as f64;
                    let c = b.map(|x| (x.max(0) as f64 / e).floor());
                    let bounds = std::array::from_fn(|a| {
                        let lo = if c[a] == 0.0 { -1.0 } else { c[a] * e };
                        [lo, (c[a] * e + e).min(dims[a] as f64)]
                    });
                    return (none, Some(bounds));
                }
                Some(_) => {}
            }
        }
        let corners: [u16; 8] = std::array::from_fn(|n| {
            self.labels
                .get(layer, b[0] + (n & 1) as i64, b[1] + (n >> 1 & 1) as i64, b[2] + (n >> 2 & 1) as i64)
        });
        let mut best = (0u16, 0.0f32);
        if corners.iter().any(|&c| c != 0) {
            for (n, &c) in corners.iter().enumerate() {
                if c == 0 || corners[..n].contains(&c) || self.style(c).is_none() {
                    continue;
                }
                let s = indicator(&corners, c, f);
                if s >= 0.5 && (s > best.1 || (s == best.1 && c < best.0)) {
                    best = (c, s);
                }
            }
        }
        (Hit { label: best.0, corners, f }, None)
    }

    /// The surface of `label` at `hit`, lit, composited over `acc`.
    fn surface(&self, acc: &mut [f32; 4], label: u16, hit: &Hit, to_eye: [f32; 3]) {
        let Some((color, opacity)) = self.style(label) else { return };
        let rgb = if self.frame.shading {
            let gl = indicator_gradient(&hit.corners, label, hit.f);
            let g = (self.grad_to_ct * Vec3::from_array(gl.map(f64::from))).to_f32();
            shade(color, g, &self.frame.rays.normal_from_gradient, to_eye, &self.frame.lighting)
        } else {
            color
        };
        composite::over(acc, rgb, opacity);
    }

    /// `None` when the CT sample at `p` may be visible; else the box (CT
    /// cell coordinates) of its macro cell, where no sample is.
    #[inline(always)]
    fn ct_invisible(&self, volume: &Volume, p: [f32; 3]) -> Option<Bounds> {
        let Some((grid, visible)) = &self.ct_cells else { return None };
        let d = volume.dims();
        let c = [0, 1, 2].map(|a| locate(p[a], d[a]).0 / super::cells::EDGE);
        if visible[grid.index(c)] {
            return None;
        }
        let e = super::cells::EDGE as f64;
        Some(c.map(|c| [c as f64 * e, (c + 1) as f64 * e]))
    }

    fn to_label(&self, p: [f32; 3]) -> [f64; 3] {
        self.to_label.apply_point(Point3::from_array(p.map(f64::from))).to_array()
    }

    fn pixel(&self, volume: &Volume, px: usize, py: usize) -> [f32; 4] {
        let acc = self.trace(volume, &self.frame.rays.ray(px, py), |_| ControlFlow::Continue(()));
        composite::finish(acc, BlendMode::Composite, &self.frame.table)
    }

    /// Marches `ray` and returns what it composited (not yet
    /// [`composite::finish`]ed). `enter` hears of every sample at which a
    /// layer's label changes to a visible label (in sample order, layers in
    /// order), before that label's surface is composited; `Break` ends the
    /// march there (the pick, [`super::pick`]).
    pub(super) fn trace(&self, volume: &Volume, ray: &Ray, mut enter: impl FnMut(Entry) -> ControlFlow<()>) -> [f32; 4] {
        let frame = self.frame;
        let n_layers = self.labels.layers().len();
        let mut inside = [Hit::none([0.0; 3]); super::MAX_LAYERS];
        // The ray as lines in m: CT voxels p = o + m·d, label voxels q = q0 + m·dq.
        let q0 = self.to_label(ray.o);
        let dq = self.to_label.apply_vec(Vec3::from_array(ray.d.map(f64::from)));
        let (dq, o, d) = ([dq.x, dq.y, dq.z], ray.o.map(f64::from), ray.d.map(f64::from));
        let mut acc = composite::initial(BlendMode::Composite);
        let mut m = 0;
        while m < ray.count {
            let p = ray.position(m);
            let q = self.to_label(p);
            let mut colour_of = None;
            // Where the ray may leave every box in which nothing can show
            // (`None`: something could show at this sample).
            let mut leap = Some(f64::INFINITY);
            for (layer, prev) in inside.iter_mut().enumerate().take(n_layers) {
                let (hit, empty) = self.lookup(layer, q);
                leap = leap.zip(empty).map(|(l, b)| l.min(exit(&b, q0, dq)));
                if hit.label != 0
                    && hit.label != prev.label
                    && enter(Entry {
                        label: hit.label,
                        layer,
                        m,
                    })
                    .is_break()
                {
                    return acc;
                }
                if self.mode == LabelMode::Colorize {
                    colour_of = colour_of.or((hit.label != 0).then_some(hit.label));
                } else if hit.label != prev.label {
                    if prev.label != 0 {
                        // The back face, lit where the ray was last inside.
                        self.surface(&mut acc, prev.label, prev, ray.to_eye);
                    }
                    if hit.label != 0 {
                        self.surface(&mut acc, hit.label, &hit, ray.to_eye);
                    }
                }
                *prev = hit;
            }
            if self.mode != LabelMode::Alone {
                match self.ct_invisible(volume, p) {
                    Some(b) => leap = leap.map(|l| l.min(exit(&b, o, d))),
                    None => {
                        leap = None;
                        self.ct_sample(volume, &mut acc, p, colour_of, ray.to_eye);
                    }
                }
            }
            if composite::terminated(acc[3], frame.ert_threshold) {
                break;
            }
            // Every sample before the first that may leave a box is as
            // empty as this one; one sample of margin against rounding.
            m = match leap {
                Some(e) if e >= ray.count as f64 => ray.count,
                Some(e) => (e.ceil() as u32).saturating_sub(1).max(m + 1),
                None => m + 1,
            };
        }
        acc
    }

    /// The reference's CT sample at `p`, in a label's colour in colorize mode.
    #[inline(always)]
    fn ct_sample(&self, volume: &Volume, acc: &mut [f32; 4], p: [f32; 3], colour_of: Option<u16>, to_eye: [f32; 3]) {
        let frame = self.frame;
        let (cell, f, value) = resample(volume, frame, p);
        let mut rgba = frame.table.classify(value);
        if rgba[3] > 0.0 {
            if let Some((c, _)) = colour_of.and_then(|l| self.style(l)) {
                rgba = [c[0], c[1], c[2], rgba[3]];
            }
            if frame.needs_gradients() {
                rgba = frame.light(rgba, cell_gradient(volume, frame, cell, f), to_eye);
            }
            composite::over(acc, [rgba[0], rgba[1], rgba[2]], rgba[3]);
        }
    }
}

/// A ray entering a visible label: at sample `m`, in `layer`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Entry {
    pub label: u16,
    pub layer: usize,
    pub m: u32,
}

/// A box, per axis `[lo, hi)`.
type Bounds = [[f64; 2]; 3];

/// The sample index at which the line `x0 + m·dx` leaves box `b`
/// (infinite if it never does).
fn exit(b: &Bounds, x0: [f64; 3], dx: [f64; 3]) -> f64 {
    (0..3)
        .map(|a| match dx[a] {
            v if v > 0.0 => (b[a][1] - x0[a]) / v,
            v if v < 0.0 => (b[a][0] - x0[a]) / v,
            _ => f64::INFINITY,
        })
        .fold(f64::INFINITY, f64::min)
}

/// Trilinear interpolation of label `l`'s indicator over the cell `c` at `f`.
#[inline]
fn indicator(c: &[u16; 8], l: u16, f: [f32; 3]) -> f32 {
    crate::interpolate::trilinear(c.map(|v| (v == l) as u8 as f32), f)
}

/// Gradient (label voxel space) of [`indicator`], pointing into the label.
fn indicator_gradient(c: &[u16; 8], l: u16, f: [f32; 3]) -> [f32; 3] {
    let s = c.map(|v| (v == l) as u8 as f32);
    let lerp = |a: f32, b: f32, t: f32| a + (b - a) * t;
    let bilerp = |d: [f32; 4], u: f32, v: f32| lerp(lerp(d[0], d[1], u), lerp(d[2], d[3], u), v);
    [
        bilerp([s[1] - s[0], s[3] - s[2], s[5] - s[4], s[7] - s[6]], f[1], f[2]),
        bilerp([s[2] - s[0], s[3] - s[1], s[6] - s[4], s[7] - s[5]], f[0], f[2]),
        bilerp([s[4] - s[0], s[5] - s[1], s[6] - s[2], s[7] - s[3]], f[0], f[1]),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn indicator_gradient_matches_finite_differences() {
        let c = [3, 0, 3, 3, 0, 0, 3, 1];
        let f = [0.3, 0.6, 0.45];
        let g = indicator_gradient(&c, 3, f);
        for a in 0..3 {
            let (mut lo, mut hi) = (f, f);
            lo[a] -= 1e-3;
            hi[a] += 1e-3;
            let d = (indicator(&c, 3, hi) - indicator(&c, 3, lo)) / 2e-3;
            assert!((d - g[a]).abs() < 1e-2, "axis {a}: {d} vs {}", g[a]);
        }
    }
}
