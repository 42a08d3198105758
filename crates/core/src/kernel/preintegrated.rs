//! The pre-integrated march: issue 13's `--quality high` in the scalar
//! kernel, with [`crate::reference::render_pixel`]'s pre-integrated branch
//! as its specification (bit for bit, as the point-sampling march is to
//! the reference).
//!
//! Samples are taken as by the point-sampling march, but each sample `m >
//! 0` classifies the *segment* from sample `m − 1` (its front value)
//! through the value halfway to `m` ([`PreIntegrated::segment_through`],
//! the segment's length being the step), shaded with the gradient at that
//! midpoint. The first sample's segment is the half step before it and the
//! last sample adds the half step after it, constant at their values (so a
//! ray covers what point sampling covers: `crate::reference`).
//!
//! The skipping structures stay exact with segments, with one change each:
//!
//! - **Node skipping** (§5.2): a node is invisible when no value in its
//!   range `[lo, hi]` is visible. The values of two samples whose cells lie
//!   in the node are in `[lo, hi]`, so is the value at their midpoint (the
//!   node's box, shrunk by the jump's face margin, is convex) and every
//!   value of the two linear pieces between them, and the segment is
//!   transparent (`α` is exactly 0: every extinction crossed is 0). So
//!   when sample `m`'s cell lies in an invisible node, the segment ending
//!   at `m` (whose front may be visible) is composited, the march jumps to
//!   the first sample `n` past the node as before, and the front of
//!   segment `n` is read at `n − 1`, which the jump (`skip_past`) leaves
//!   inside the node, when that segment is not skipped itself.
//! - **Block hand-over** (§3.3): a ray that resumes in another block at
//!   sample `m > 0` reads its front value at `m − 1` (in any block: the
//!   layout reaches every cell) when its first segment needs it, so
//!   [`super::RayState`] stays 64 bytes. The entry-point buffer's start
//!   sample and a sort-last part's first sample are handled the same way.
//! - **The cell invisibility cache** (§5.3) skips a segment, not a sample:
//!   one invisible cell says nothing of a segment that leaves it towards a
//!   visible value. But when the cells of samples `m − 1` and `m` differ
//!   by at most one on every axis, every cell between them — the
//!   midpoint's too — holds their common corner voxel, so the three cells'
//!   value ranges overlap pairwise through it and their union is one
//!   interval. If all three cells are invisible (the cache or the SAT
//!   says so), the TF is transparent over that whole interval, which holds
//!   every value of the segment: its `α` is exactly 0, as the reference
//!   computes it, and sample `m` is not resampled (its value is read later
//!   as a front, if the next segment needs it). The first sample's segment
//!   is transparent when its cell is. These cache look-ups are not traced
//!   (a composited sample's cell may be looked up too); a skipped segment
//!   is, as [`super::TraceEvent::TransparentSegment`].
//!
//! Re-reading a front value, or reading a midpoint's, is not counted as a
//! sample (it is no new sample of the ray), so a pixel trace's samples
//! still add up to the frame's count.
//!
//! The gradient halfway along a segment that ends in an invisible node or
//! whose midpoint lies in another block comes from the layout directly
//! ([`NoGradientCache`]): the block cache holds only the current block.
//! The gradients are the same numbers from any source.

use super::{jump, Exit, Gradients, MarchCtx, NoGradientCache, NoTrace, RayState, Skip, Trace, TraceEvent};
use crate::composite;
use crate::interpolate::{fractions, trilinear, trilinear3, widen};
use crate::ray::{locate, Ray};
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

/// Composites the segment from `front` through `mid` to `value`, lit with
/// the gradient `grad` gives (asked only when a visible segment needs one);
/// returns the segment's shaded `rgba` (without the last sample's tail, as
/// the reference's debug samples). A NaN `front` marks the ray's first
/// sample, whose segment is the half step before it, constant at `value`;
/// the last sample (`last`) adds the half step after it, so a ray covers
/// what point sampling covers (the module doc).
#[inline(always)]
fn segment(
    frame: &Frame,
    pi: &PreIntegrated,
    acc: &mut [f32; 4],
    (front, mid, value): (f32, f32, f32),
    last: bool,
    to_eye: [f32; 3],
    grad: impl FnOnce() -> [f32; 3],
) -> [f32; 4] {
    let d = frame.sample_distance_mm;
    let mut rgba = match front.is_nan() {
        true => pi.segment(value, value, 0.5 * d),
        false => pi.segment_through(front, mid, value, d),
    };
    let mut tail = match last {
        true => pi.segment(value, value, 0.5 * d),
        false => [0.0; 4],
    };
    if rgba[3] > 0.0 || tail[3] > 0.0 {
        if frame.needs_gradients() {
            let g = grad();
            rgba = frame.light(rgba, g, to_eye);
            if tail[3] > 0.0 {
                tail = frame.light(tail, g, to_eye);
            }
        }
        for s in [rgba, tail] {
            if s[3] > 0.0 {
                composite::over(acc, [s[0], s[1], s[2]], s[3]);
            }
        }
    }
    rgba
}

/// Whether the segment ending at sample `m`, whose cell `cell` is
/// invisible, is transparent by the cell invisibility cache (§5.3; the
/// module doc says why): for `m > 0`, sample `m − 1`'s cell (`before`, when
/// known invisible) and the midpoint's (`mid`) are invisible too, all
/// within one 2×2×2 group of cells.
#[inline(always)]
fn transparent_segment<L: VoxelLayout>(
    layout: &L,
    skip: &Skip<'_>,
    m: u32,
    before: Option<[usize; 3]>,
    cell: [usize; 3],
    mid: [usize; 3],
) -> bool {
    if m == 0 {
        return true;
    }
    let Some(before) = before else {
        return false;
    };
    if (0..3).any(|a| before[a].abs_diff(cell[a]) > 1) {
        return false;
    }
    mid == cell || mid == before || skip.invisible_cell(layout, mid, &layout.cell(mid[0], mid[1], mid[2]), m, &mut NoTrace)
}

/// Whether sample `m` is the last of its pixel's whole ray: `ray` is cut
/// short to a sort-last part's samples ([`crate::sortlast`]), so the
/// frame's own ray says whether the part's last sample is the ray's.
#[inline(always)]
pub(crate) fn is_last(frame: &Frame, pixel: u32, ray: &Ray, m: u32) -> bool {
    if m + 1 != ray.count {
        return false;
    }
    let w = frame.rays.width();
    frame.part.is_none() || frame.rays.ray(pixel as usize % w, pixel as usize / w).count == ray.count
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
    let (mut acc, mut m, mut samples, dims) = (s.acc, s.m, 0u64, layout.dims());
    // The value of sample `n`, for a segment's front.
    let sample_value = |n: u32| value_at(layout, cell_at(dims, ray.position(n)));
    // The front of the segment ending at `m` (NaN at the ray's first sample); `stale`: to be read at `m − 1`.
    let (mut front, mut stale) = (f32::NAN, m > 0);
    // The cell of sample `m − 1` when it is known invisible.
    let mut invisible_before: Option<[usize; 3]> = None;
    let exit = loop {
        if m >= ray.count {
            break Exit::Done;
        }
        let p = ray.position(m);
        let (cell, f) = cell_at(dims, p);
        let [i, j, k] = cell;
        let node = skip.invisible_node(i, j, k);
        // A cell in an invisible node may lie past the block: the jump handles it.
        if let (None, Some(b)) = (node, bound.left(i, j, k)) {
            if T::ON {
                trace.event(TraceEvent::Leave { m, to: b });
            }
            break Exit::Left(b);
        }
        let corners = layout.cell(i, j, k);
        let (c, fm) = cell_at(dims, ray.midpoint(m));
        let invisible = node.is_none() && skip.invisible_cell(layout, cell, &corners, m, &mut NoTrace);
        if invisible && transparent_segment(layout, skip, m, invisible_before, cell, c) {
            if T::ON {
                trace.event(TraceEvent::TransparentSegment { m, cell });
            }
            (stale, invisible_before) = (true, Some(cell));
            m += 1;
            continue;
        }
        invisible_before = invisible.then_some(cell);
        if std::mem::take(&mut stale) {
            front = sample_value(m - 1);
        }
        let value = trilinear(widen(corners), f);
        samples += 1;
        // The value halfway along the segment, and its gradient there (from the block's cache when its cell is in the block).
        let mid = value_at(layout, (c, fm));
        let grad = || {
            let corners = match node.is_none() && bound.left(c[0], c[1], c[2]).is_none() {
                true => grads.corners(layout, c[0], c[1], c[2], frame.gradient),
                false => NoGradientCache.corners(layout, c[0], c[1], c[2], frame.gradient),
            };
            trilinear3(&corners, fm)
        };
        let last = is_last(frame, s.pixel, &ray, m);
        let rgba = segment(frame, pi, &mut acc, (front, mid, value), last, ray.to_eye, grad);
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
        if let Some(node) = node {
            let from = m - 1;
            m = jump(&ray, skip, from, node, trace);
            // The front of segment `m` is read at `m − 1` when needed.
            stale = m > from + 1;
        }
    };
    *processed += samples;
    s.acc = acc;
    s.m = m;
    exit
}
