//! The per-ray march: the only hot code.
//!
//! Same steps, same arithmetic and same order as [`crate::reference`], over
//! any [`VoxelLayout`] (monomorphized: no `dyn`, no allocation, and no
//! branch on the layout per sample; the bricked layout reaches neighbours
//! through the §3.2 tables). On top of the reference's steps, per sample:
//!
//! 1. **Node skipping** (§5.2, [`Skip`]): if the sample's cell lies in a
//!    min-max octree node (or block) with no visible value, jump to the first
//!    sample past that node. Because samples are anchored to the ray
//!    (`crate::ray`), a jump never moves a sample.
//! 2. **Block bound** (§3.3, [`BlockBound`]): stop when the cell leaves the
//!    current block; the traversal moves the ray to that block's list.
//! 3. **Cell invisibility cache** (§5.3): skip cells known invisible;
//!    classify a new cell's eight voxels through the opacity SAT and
//!    remember it if invisible.
//! 4. Trilinear resampling, classification; for visible samples, gradients
//!    from a [`Gradients`] source (no cache, per cell, or per block §5.1),
//!    shading and compositing; early termination.
//!
//! Skipped samples are exactly the ones whose opacity is zero, which add
//! nothing, so the image equals the reference's bit for bit.

pub mod gradients;
pub mod packet;
pub mod preintegrated;
pub mod trace;

use crate::composite::{self, BlendMode};
use crate::interpolate::{fractions, trilinear, trilinear3, widen};
use crate::ray::{locate, Ray};
use crate::render::Frame;
use crate::skip::{InvisibilityCache, NodeVisibility};
use crate::transfer::visibility::OpacitySat;
use crate::volume::{BrickGrid, BrickShape, VoxelLayout, FACE_MARGIN};

pub use gradients::{BlockGradientCache, CellGradientCache, Gradients, NoGradientCache};
pub use trace::{NoTrace, RayTrace, Trace, TraceEvent};

/// The state of one ray between marches: 64 bytes, one cache line. The ray
/// (origin, step, count, light direction: 40 bytes) is stored rather than
/// recomputed from the pixel because perspective rays differ per pixel and
/// recomputing costs a matrix product and a box clip per block visit; the
/// accumulator is 16 bytes; the sample index and pixel 4 each.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayState {
    pub ray: Ray,
    /// Next sample index.
    pub m: u32,
    /// Pixel index `py * width + px`.
    pub pixel: u32,
    pub acc: [f32; 4],
}

/// Why a march stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Exit {
    /// The ray has left the volume or terminated early.
    Done,
    /// The next visible sample's cell lies in another block: continue there.
    Left(usize),
}

/// Decides, per sample, whether the ray has left the current block.
pub trait BlockBound {
    /// `Some(block)` when cell (i, j, k) is not in the current block.
    fn left(&self, i: usize, j: usize, k: usize) -> Option<usize>;
}

/// Ray-by-ray marching: never leaves.
pub struct Unbounded;
impl BlockBound for Unbounded {
    #[inline(always)]
    fn left(&self, _: usize, _: usize, _: usize) -> Option<usize> {
        None
    }
}

/// Block-wise marching: stop on leaving block `current` of `grid`.
pub struct InBlock {
    pub grid: BrickGrid,
    pub current: usize,
}
impl BlockBound for InBlock {
    #[inline(always)]
    fn left(&self, i: usize, j: usize, k: usize) -> Option<usize> {
        let b = self.grid.block_of(i, j, k);
        (b != self.current).then_some(b)
    }
}

/// The skipping structures a march may use (all valid for this frame's
/// classification; see [`crate::skip`]).
#[derive(Clone, Copy)]
pub struct Skip<'a> {
    /// Node visibility with the levels to test, `[coarsest, finest]`
    /// (0 = the block); `None`: no node skipping.
    pub nodes: Option<(&'a NodeVisibility, u32, u32)>,
    pub cells: Option<&'a InvisibilityCache>,
    pub sat: Option<&'a OpacitySat>,
    /// The brick grid the node bits are indexed by.
    pub grid: BrickGrid,
}

impl Skip<'_> {
    /// No skipping at all.
    pub const OFF: Skip<'static> = Skip {
        nodes: None,
        cells: None,
        sat: None,
        // Unused without node skipping.
        grid: BrickGrid::new([2; 3], BrickShape::DEFAULT),
    };

    /// The voxel box `[lo, hi]` of the coarsest invisible node holding cell
    /// (i, j, k), or `None` when the finest tested node is visible.
    #[inline(always)]
    fn invisible_node(&self, i: usize, j: usize, k: usize) -> Option<([f32; 3], [f32; 3])> {
        let (nodes, coarse, fine) = self.nodes?;
        let g = &self.grid;
        let block = g.block_of(i, j, k);
        let local = g.local(i, j, k);
        let node_at = |l: u32| {
            let c = g.node_coords(local, l);
            (BrickGrid::node(l, c), c)
        };
        if nodes.visible(block, node_at(fine).0) {
            return None;
        }
        // The coarsest invisible level: the longest jump.
        let mut level = fine;
        for l in coarse..fine {
            if !nodes.visible(block, node_at(l).0) {
                level = l;
                break;
            }
        }
        let (_, c) = node_at(level);
        let node = g.node_origin([i - local[0], j - local[1], k - local[2]], level, c);
        let edge = g.node_edge(level);
        let lo: [f32; 3] = std::array::from_fn(|a| node[a] as f32);
        let hi: [f32; 3] = std::array::from_fn(|a| lo[a] + edge[a] as f32);
        Some((lo, hi))
    }

    /// §5.3: whether cell `c` (its `corners`) is invisible: in the cell
    /// cache, or found so by the opacity SAT and cached now. `false`
    /// without the cache.
    #[inline(always)]
    fn invisible_cell<L: VoxelLayout, T: Trace>(&self, layout: &L, c: [usize; 3], corners: &[u16; 8], m: u32, trace: &mut T) -> bool {
        let (Some(cells), Some(sat)) = (self.cells, self.sat) else {
            return false;
        };
        let address = layout.address(c[0], c[1], c[2]);
        if cells.is_invisible(address) {
            if T::ON {
                trace.event(TraceEvent::CachedInvisible { m, cell: c });
            }
            return true;
        }
        let (lo, hi) = corners.iter().fold((u16::MAX, 0u16), |(a, b), &v| (a.min(v), b.max(v)));
        if sat.any_visible(lo, hi) {
            return false;
        }
        cells.mark_invisible(address);
        if T::ON {
            trace.event(TraceEvent::SatInvisible { m, cell: c });
        }
        true
    }

    /// The octree level of an invisible node `[lo, hi]` (0 = the block),
    /// from its edge: for traces only, so [`Self::invisible_node`] keeps
    /// the frame's return value.
    fn node_level(&self, lo: [f32; 3], hi: [f32; 3]) -> u32 {
        self.grid.log2()[0] - ((hi[0] - lo[0]) as usize).trailing_zeros()
    }
}

/// The next sample to process after sample `m`, whose cell lies in the
/// invisible node `[lo, hi]`: past every sample that lies inside the node
/// shrunk by [`FACE_MARGIN`] (those cannot round into another cell), or just
/// `m + 1` when sample `m` itself is near a face.
#[inline]
fn skip_past(ray: &Ray, m: u32, lo: [f32; 3], hi: [f32; 3]) -> u32 {
    let mut t_in = f64::NEG_INFINITY;
    let mut t_out = f64::INFINITY;
    for a in 0..3 {
        let (o, d) = (ray.o[a] as f64, ray.d[a] as f64);
        let (l, h) = (lo[a] as f64 + FACE_MARGIN, hi[a] as f64 - FACE_MARGIN);
        if d == 0.0 {
            if o < l || o > h {
                return m + 1;
            }
        } else {
            let (ta, tb) = ((l - o) / d, (h - o) / d);
            t_in = t_in.max(ta.min(tb));
            t_out = t_out.min(ta.max(tb));
        }
    }
    if (m as f64) < t_in || t_out < m as f64 {
        return m + 1;
    }
    let next = (t_out.floor() + 1.0).min(ray.count as f64);
    (next as u32).max(m + 1)
}

/// The jump past the invisible node `[lo, hi]` holding sample `from`'s
/// cell (§5.2, [`skip_past`]), traced.
#[inline(always)]
fn jump<T: Trace>(ray: &Ray, skip: &Skip<'_>, from: u32, (lo, hi): ([f32; 3], [f32; 3]), trace: &mut T) -> u32 {
    let to = skip_past(ray, from, lo, hi);
    if T::ON {
        let level = skip.node_level(lo, hi);
        trace.event(TraceEvent::NodeSkip { from, to, level, lo, hi });
    }
    to
}

/// What a march works with besides the ray: the frame's skipping
/// structures, a gradient source, the sample counter and a trace sink.
pub struct MarchCtx<'a, 's, G, T> {
    pub skip: &'a Skip<'s>,
    pub grads: &'a mut G,
    /// Increased by the samples actually resampled (skipped ones are not counted).
    pub processed: &'a mut u64,
    pub trace: &'a mut T,
}

/// Marches `s` from sample `s.m` until it finishes or leaves the block.
#[inline]
pub fn march<L: VoxelLayout, B: BlockBound, G: Gradients, T: Trace>(
    layout: &L,
    frame: &Frame,
    s: &mut RayState,
    bound: &B,
    cx: MarchCtx<'_, '_, G, T>,
) -> Exit {
    // Nearest-neighbour sampling is a const parameter: the linear march
    // tests nothing per sample for it.
    if let Some(pi) = &frame.preintegrated {
        return preintegrated::march(layout, frame, pi, s, bound, cx);
    }
    match (frame.blend, frame.nearest) {
        (BlendMode::Composite, false) => march_composite::<L, B, G, T, false>(layout, frame, s, bound, cx),
        (BlendMode::Composite, true) => march_composite::<L, B, G, T, true>(layout, frame, s, bound, cx),
        (mode, false) => march_projection::<L, B, T, false>(layout, s, bound, mode, cx.processed, cx.trace),
        (mode, true) => march_projection::<L, B, T, true>(layout, s, bound, mode, cx.processed, cx.trace),
    }
}

#[inline(always)]
fn march_composite<L: VoxelLayout, B: BlockBound, G: Gradients, T: Trace, const NEAREST: bool>(
    layout: &L,
    frame: &Frame,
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
    let dims = layout.dims();
    let ray = s.ray;
    let mut acc = s.acc;
    let mut m = s.m;
    // Per-frame choices, Skip and the count in locals (the loop's stores could alias them for the optimizer).
    let (needs_gradients, skip, mut samples) = (frame.needs_gradients(), *skip, 0u64);
    let exit = loop {
        if m >= ray.count {
            break Exit::Done;
        }
        let p = ray.position(m);
        let (i, fx) = locate(p[0], dims[0]);
        let (j, fy) = locate(p[1], dims[1]);
        let (k, fz) = locate(p[2], dims[2]);
        if let Some(node) = skip.invisible_node(i, j, k) {
            m = jump(&ray, &skip, m, node, trace);
            continue;
        }
        if let Some(b) = bound.left(i, j, k) {
            if T::ON {
                trace.event(TraceEvent::Leave { m, to: b });
            }
            break Exit::Left(b);
        }
        let corners = layout.cell(i, j, k);
        if skip.invisible_cell(layout, [i, j, k], &corners, m, trace) {
            m += 1;
            continue;
        }
        let f = fractions([fx, fy, fz], NEAREST);
        samples += 1;
        let value = trilinear(widen(corners), f);
        let mut rgba = frame.table.classify(value);
        // The trace's record of this sample (compiled out without a trace).
        let mut traced = |acc: &[f32; 4], rgba: [f32; 4]| {
            if T::ON {
                let e = TraceEvent::Sample {
                    m,
                    position: p,
                    cell: [i, j, k],
                    stored: value,
                    rgba,
                    accumulated_alpha: acc[3],
                };
                trace.event(e);
            }
        };
        if rgba[3] > 0.0 {
            if needs_gradients {
                let g = trilinear3(&grads.corners(layout, i, j, k, frame.gradient), f);
                rgba = frame.light(rgba, g, ray.to_eye);
            }
            composite::over(&mut acc, [rgba[0], rgba[1], rgba[2]], rgba[3]);
            traced(&acc, rgba);
            if composite::terminated(acc[3], frame.ert_threshold) {
                if T::ON {
                    trace.event(TraceEvent::Terminated {
                        m,
                        accumulated_alpha: acc[3],
                    });
                }
                m = ray.count;
                break Exit::Done;
            }
        } else {
            traced(&acc, rgba);
        }
        m += 1;
    };
    *processed += samples;
    s.acc = acc;
    s.m = m;
    exit
}

#[inline(always)]
fn march_projection<L: VoxelLayout, B: BlockBound, T: Trace, const NEAREST: bool>(
    layout: &L,
    s: &mut RayState,
    bound: &B,
    mode: BlendMode,
    processed: &mut u64,
    trace: &mut T,
) -> Exit {
    let dims = layout.dims();
    let ray = s.ray;
    let mut acc = s.acc;
    let mut m = s.m;
    let exit = loop {
        if m >= ray.count {
            break Exit::Done;
        }
        let p = ray.position(m);
        let (i, fx) = locate(p[0], dims[0]);
        let (j, fy) = locate(p[1], dims[1]);
        let (k, fz) = locate(p[2], dims[2]);
        if let Some(b) = bound.left(i, j, k) {
            if T::ON {
                trace.event(TraceEvent::Leave { m, to: b });
            }
            break Exit::Left(b);
        }
        let value = trilinear(widen(layout.cell(i, j, k)), fractions([fx, fy, fz], NEAREST));
        *processed += 1;
        composite::project(&mut acc, value, mode);
        if T::ON {
            // The accumulator after the sample stands in for the colour.
            trace.event(TraceEvent::Sample {
                m,
                position: p,
                cell: [i, j, k],
                stored: value,
                rgba: acc,
                accumulated_alpha: acc[3],
            });
        }
        m += 1;
    };
    s.acc = acc;
    s.m = m;
    exit
}
