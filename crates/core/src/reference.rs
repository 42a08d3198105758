//! The reference raycaster: plain, readable, on the linear layout.
//!
//! This is the specification. Every optimized renderer (bricked layout, LUT
//! addressing, block-wise traversal, threads, caches, skipping, SIMD) must
//! produce this image — bit for bit where the arithmetic is the same, within
//! a tolerance stated in its test otherwise. It reads voxels straight from
//! [`Volume`] with clamped indices, one ray at a time, one sample at a time:
//!
//! 1. ray setup ([`crate::ray`]): samples every `Δs` mm, clipped to the box
//!    of voxel centres;
//! 2. trilinear resampling of the eight voxels of the sample's cell;
//! 3. classification by the baked transfer function (opacity corrected for
//!    `Δs`);
//! 4. for visible samples, gradients at the cell's eight grid points
//!    (central differences or the 26-neighbour Sobel operator), interpolated
//!    trilinearly, for the gradient opacity (the opacity times a function of
//!    the gradient magnitude, [`crate::transfer::gradient_opacity`]) and
//!    shading (Blinn–Phong with a headlight), [`Frame::light`];
//! 5. front-to-back compositing with early ray termination (or MIP / MinIP /
//!    average).

use crate::composite::{self, BlendMode};
use crate::interpolate::{fractions, trilinear, trilinear3, widen};
use crate::ray::locate;
use crate::render::{Frame, Image, RenderError, RenderSettings, VolumeInfo};
use crate::shading::gradient::gradient;
use crate::transfer::preintegrated::PreIntegrated;
use crate::transfer::TransferFunction;
use crate::volume::Volume;
use rayon::prelude::*;

/// One sample of a debugged ray (`brickcast render --debug-pixel`).
#[derive(Clone, Debug, serde::Serialize)]
pub struct DebugSample {
    /// Sample index along the ray (0 = first inside the volume).
    pub m: u32,
    /// Voxel-space position.
    pub position: [f32; 3],
    /// Base voxel of the cell.
    pub cell: [usize; 3],
    /// Interpolated data value (e.g. HU).
    pub value: f64,
    /// Classified colour and opacity (corrected for the sample distance), after shading.
    pub rgba: [f32; 4],
    /// Accumulated opacity after this sample.
    pub accumulated_alpha: f32,
}

impl DebugSample {
    fn new(volume: &Volume, m: u32, position: [f32; 3], cell: [usize; 3], stored: f32, rgba: [f32; 4], accumulated_alpha: f32) -> Self {
        DebugSample {
            m,
            position,
            cell,
            value: volume.mapping().to_value(stored as f64),
            rgba,
            accumulated_alpha,
        }
    }
}

/// Renders `volume` with the reference raycaster (rows in parallel; each
/// pixel's arithmetic is independent of the thread count).
pub fn render(volume: &Volume, tf: &TransferFunction, settings: &RenderSettings) -> Result<Image, RenderError> {
    let info = VolumeInfo::of(volume);
    let frame = Frame::new(&info, tf, settings)?;
    let mut image = Image::try_new(settings.width, settings.height)?;
    let w = settings.width;
    image.pixels.par_chunks_mut(w).enumerate().for_each(|(py, row)| {
        for (px, out) in row.iter_mut().enumerate() {
            *out = render_pixel(volume, &frame, px, py, None);
        }
    });
    Ok(image)
}

/// Renders one pixel, optionally recording every sample.
pub fn render_pixel(volume: &Volume, frame: &Frame, px: usize, py: usize, debug: Option<&mut Vec<DebugSample>>) -> [f32; 4] {
    if let Some(pi) = &frame.preintegrated {
        return render_pixel_preintegrated(volume, frame, pi, px, py, debug);
    }
    let ray = frame.rays.ray(px, py);
    let mut debug = debug;
    let mut acc = composite::initial(frame.blend);
    for m in 0..ray.count {
        let p = ray.position(m);
        let (cell, f, value) = resample(volume, frame, p);
        let mut rgba = [0.0f32; 4];
        if frame.blend == BlendMode::Composite {
            rgba = frame.table.classify(value);
            if rgba[3] > 0.0 {
                if frame.needs_gradients() {
                    rgba = frame.light(rgba, cell_gradient(volume, frame, cell, f), ray.to_eye);
                }
                composite::over(&mut acc, [rgba[0], rgba[1], rgba[2]], rgba[3]);
            }
        } else {
            composite::project(&mut acc, value, frame.blend);
        }
        if let Some(d) = debug.as_deref_mut() {
            d.push(DebugSample::new(volume, m, p, cell, value, rgba, acc[3]));
        }
        if frame.blend == BlendMode::Composite && composite::terminated(acc[3], frame.ert_threshold) {
            break;
        }
    }
    composite::finish(acc, frame.blend, &frame.table)
}

/// [`render_pixel`] for a [`crate::Quality::High`] frame: step 3 classifies
/// the segment from each sample's predecessor through the value halfway
/// ([`crate::ray::Ray::midpoint`]) to it ([`PreIntegrated::segment_through`],
/// one step long), shaded with the gradient at that midpoint (the midpoint
/// rule, where the sample's own gradient would shift the shading by half a
/// step). The first sample contributes the half step before it and the
/// last the half step after it, constant at their values: so a ray of `n`
/// samples covers the `n` steps point sampling covers, from half a step
/// before its first sample to half a step after its last.
fn render_pixel_preintegrated(
    volume: &Volume,
    frame: &Frame,
    pi: &PreIntegrated,
    px: usize,
    py: usize,
    mut debug: Option<&mut Vec<DebugSample>>,
) -> [f32; 4] {
    let ray = frame.rays.ray(px, py);
    let mut acc = composite::initial(frame.blend);
    let mut front = 0.0f32;
    for m in 0..ray.count {
        let p = ray.position(m);
        let (cell, _, value) = resample(volume, frame, p);
        let (mid, fm, mid_value) = resample(volume, frame, ray.midpoint(m));
        // The first sample's segment is the half step before it, and the
        // last sample adds the half step after it, constant at its value.
        let d = frame.sample_distance_mm;
        let mut rgba = match m {
            0 => pi.segment(value, value, 0.5 * d),
            _ => pi.segment_through(front, mid_value, value, d),
        };
        let mut tail = if m + 1 == ray.count {
            pi.segment(value, value, 0.5 * d)
        } else {
            [0.0; 4]
        };
        if rgba[3] > 0.0 || tail[3] > 0.0 {
            if frame.needs_gradients() {
                let g = cell_gradient(volume, frame, mid, fm);
                rgba = frame.light(rgba, g, ray.to_eye);
                if tail[3] > 0.0 {
                    tail = frame.light(tail, g, ray.to_eye);
                }
            }
            for s in [rgba, tail] {
                if s[3] > 0.0 {
                    composite::over(&mut acc, [s[0], s[1], s[2]], s[3]);
                }
            }
        }
        front = value;
        if let Some(d) = debug.as_deref_mut() {
            d.push(DebugSample::new(volume, m, p, cell, value, rgba, acc[3]));
        }
        if rgba[3] > 0.0 && composite::terminated(acc[3], frame.ert_threshold) {
            break;
        }
    }
    composite::finish(acc, frame.blend, &frame.table)
}

/// Steps 1–2 at voxel position `p`: the sample's cell (base voxel), its
/// interpolation fractions and the trilinear value.
#[inline]
pub(crate) fn resample(volume: &Volume, frame: &Frame, p: [f32; 3]) -> ([usize; 3], [f32; 3], f32) {
    let dims = volume.dims();
    let (i, fx) = locate(p[0], dims[0]);
    let (j, fy) = locate(p[1], dims[1]);
    let (k, fz) = locate(p[2], dims[2]);
    let f = fractions([fx, fy, fz], frame.nearest);
    let corners: [u16; 8] = std::array::from_fn(|n| volume.get(i + (n & 1), j + (n >> 1 & 1), k + (n >> 2 & 1)));
    ([i, j, k], f, trilinear(widen(corners), f))
}

/// Step 4: the gradient at fractions `f` of `cell`, interpolated from its
/// eight grid points' gradients.
#[inline]
pub(crate) fn cell_gradient(volume: &Volume, frame: &Frame, cell: [usize; 3], f: [f32; 3]) -> [f32; 3] {
    let [i, j, k] = cell;
    let grads: [[f32; 3]; 8] = std::array::from_fn(|n| {
        let nbh = neighbourhood(volume, i + (n & 1), j + (n >> 1 & 1), k + (n >> 2 & 1));
        gradient(&nbh, frame.gradient)
    });
    trilinear3(&grads, f)
}

/// The 27 stored values around grid point (i, j, k), indices clamped to the volume.
pub fn neighbourhood(volume: &Volume, i: usize, j: usize, k: usize) -> [u16; 27] {
    let d = volume.dims();
    let c = |v: usize, dv: i64, n: usize| (v as i64 + dv).clamp(0, n as i64 - 1) as usize;
    std::array::from_fn(|n| {
        let (di, dj, dk) = ((n / 9) as i64 - 1, ((n / 3) % 3) as i64 - 1, (n % 3) as i64 - 1);
        volume.get(c(i, di, d[0]), c(j, dj, d[1]), c(k, dk, d[2]))
    })
}
