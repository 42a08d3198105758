//! The pre-integrated march: issue 13's `--quality high` in the scalar
//! kernel, with [`crate::reference::render_pixel`]'s pre-integrated branch
//! as its specification (bit for bit, as the point-sampling march is to
//! the reference).
//!
//! Samples are taken as by the point-sampling march, but each sample `m >
//! 0` classifies the *segment* from sample `m − 1` (its front value) to
//! `m` ([`PreIntegrated::segment`], the segment's length being the step),
//! shaded with the gradient at `m`. The first sample of a ray only
//! starts its first segment.
//!
//! The skipping structures stay exact with segments, with one change each:
//!
//! - **Node skipping** (§5.2): a node is invisible when no value in its
//!   range `[lo, hi]` is visible. The values of two samples whose cells lie
//!   in the node are in `[lo, hi]`, so is every value of the linear ramp
//!   between them, and the segment is transparent (`α` is exactly 0: every
//!   extinction crossed is 0). So when sample `m`'s cell lies in an
//!   invisible node, the segment ending at `m` (whose front may be visible)
//!   is composited, the march jumps to the first sample `n` past the node
//!   as before, and the front of segment `n` is resampled at `n − 1`,
//!   which the jump (`skip_past`) leaves inside the node.
//! - **Block hand-over** (§3.3): a ray that resumes in another block at
//!   sample `m > 0` resamples its front value at `m − 1` (in any block:
//!   the layout reaches every cell), so [`super::RayState`] stays 64 bytes.
//!   The entry-point buffer's start sample is handled the same way.
//! - **The cell invisibility cache** (§5.3) is not used: an invisible cell
//!   says nothing of a segment that leaves it towards a visible value.
//!
//! Re-reading a front value is not counted as a sample (it is no new
//! sample of the ray), so a pixel trace's samples still add up to the
//! frame's count.
//!
//! The gradient halfway along a segment that ends in an invisible node or
//! whose midpoint lies in another block comes from the layout directly
//! ([`NoGradientCache`]): the block cache holds only the current block.
//! The gradients are the same numbers from any source.

use super::{skip_past, Exit, Gradients, MarchCtx, NoGradientCache, RayState, Trace, TraceEvent};
use crate::composite;
use crate::interpolate::{fractions, trilinear, trilinear3, widen};
use crate::ray::locate;
use crate::render::Frame;
use crate::transfer::preintegrated::PreIntegrated;
use crate::volume::VoxelLayout;

/// The cell holding voxel position `p` and the fractions within it.
#[inline(always)]
fn cell_at(dims: [usize; 3], p: [f32; 3]) -> ([usize; 3], [f32; 3]) {
    let (i, fx) = locate(p[0], dims[0]);
    let (j, fy) = locate(p[1], dims[1]);
    let (k, fz) = locate(p[2], dims[2]);
    ([i, j, k], fractions([fx, fy, fz], false))
}

/// The trilinear value at fractions `f` of `cell`.
#[inline(always)]
fn value_at<L: VoxelLayout>(layout: &L, ([i, j, k], f): ([usize; 3], [f32; 3])) -> f32 {
    trilinear(widen(layout.cell(i, j, k)), f)
}

/// Composites the segment from `front` to `value` (a NaN `front`: the
/// ray's first sample, whose segment is constant at `value`), lit with the
/// gradient `grad` gives (called only for a visible segment that needs
/// one); returns its shaded `rgba`.
#[inline(always)]
fn segment(
    frame: &Frame,
    pi: &PreIntegrated,
    acc: &mut [f32; 4],
    front: f32,
    value: f32,
    to_eye: [f32; 3],
    grad: impl FnOnce() -> [f32; 3],
) -> [f32; 4] {
    let from = if front.is_nan() { value } else { front };
    let mut rgba = pi.segment(from, value, frame.sample_distance_mm);
    if rgba[3] > 0.0 {
        if frame.needs_gradients() {
            rgba = frame.light(rgba, grad(), to_eye);
        }
        composite::over(acc, [rgba[0], rgba[1], rgba[2]], rgba[3]);
    }
    rgba
}

/// Marches `s` from sample `s.m` with pre-integrated segments until it
/// finishes or leaves the block (the rules are the module doc's).
#[inline]
pub fn march<L: VoxelLayout, B: super::BlockBound, G: Gradients, T: Trace>(
    layout: &L,
    frame: &Frame,
    pi: &PreIntegrated,
    s: &mut RayState,
    bound: &B,
    cx: MarchCtx<'_, '_, G, T>,
) -> Exit {
    let MarchCtx {
        skip,
        grads,
        processed,
        trace,
    } = cx;
    let ray = s.ray;
    let (mut acc, mut m, mut samples) = (s.acc, s.m, 0u64);
    let dims = layout.dims();
    // The value of sample `n`, for a segment's front.
    let sample_value = |n: u32| value_at(layout, cell_at(dims, ray.position(n)));
    // The front of the segment ending at `m` (NaN: `m` is the ray's first sample).
    let mut front = match m {
        0 => f32::NAN,
        _ => sample_value(m - 1),
    };
    let exit = loop {
        if m >= ray.count {
            break Exit::Done;
        }
        let p = ray.position(m);
        let (cell, f) = cell_at(dims, p);
        let [i, j, k] = cell;
        let node = skip.invisible_node(i, j, k);
        if node.is_none() {
            if let Some(b) = bound.left(i, j, k) {
                if T::ON {
                    trace.event(TraceEvent::Leave { m, to: b });
                }
                break Exit::Left(b);
            }
        }
        let value = value_at(layout, (cell, f));
        samples += 1;
        // The gradient halfway along the segment, from the block's cache when its cell is in the block.
        let grad = || {
            let (c, fm) = cell_at(dims, ray.midpoint(m));
            let corners = match node.is_none() && bound.left(c[0], c[1], c[2]).is_none() {
                true => grads.corners(layout, c[0], c[1], c[2], frame.gradient),
                false => NoGradientCache.corners(layout, c[0], c[1], c[2], frame.gradient),
            };
            trilinear3(&corners, fm)
        };
        let rgba = segment(frame, pi, &mut acc, front, value, ray.to_eye, grad);
        if T::ON {
            let e = TraceEvent::Sample {
                m,
                position: p,
                cell,
                stored: value,
                rgba,
                accumulated_alpha: acc[3],
            };
            trace.event(e);
        }
        if rgba[3] > 0.0 && composite::terminated(acc[3], frame.ert_threshold) {
            if T::ON {
                trace.event(TraceEvent::Terminated {
                    m,
                    accumulated_alpha: acc[3],
                });
            }
            m = ray.count;
            break Exit::Done;
        }
        front = value;
        m += 1;
        if let Some((lo, hi)) = node {
            let from = m - 1;
            m = skip_past(&ray, from, lo, hi);
            if m > from + 1 && m < ray.count {
                front = sample_value(m - 1);
            }
            if T::ON {
                let level = skip.node_level(lo, hi);
                trace.event(TraceEvent::NodeSkip {
                    from,
                    to: m,
                    level,
                    lo,
                    hi,
                });
            }
        }
    };
    *processed += samples;
    s.acc = acc;
    s.m = m;
    exit
}
