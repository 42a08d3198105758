//! Sort-last rendering in parts: the volume's brick grid split into convex
//! parts, each rendered on its own into a partial image, the partial images
//! composited in visibility order. Beyond the paper (which renders on one
//! shared-memory machine, §4); this is what ParaView's IceT, VisIt and
//! OSPRay's MPI module do across machines, and what `mpirun -np N
//! brickcast` builds on.
//!
//! # Parts
//!
//! [`Partition::kd`] splits the grid of bricks by a k-d tree into `n`
//! boxes of whole bricks, each split on the box's longest axis where the
//! brick weights (e.g. the bricks that hold a visible value) divide in the
//! ratio of the ranks on each side. A [`Part`] is a half-open box of
//! *cells* (cell `i` lies between voxels `i` and `i + 1`); the parts tile
//! the volume's cells.
//!
//! # Same samples
//!
//! A part does not move a sample: its rays are the whole frame's rays
//! ([`crate::ray`]), with the same sample positions `o + m·d` in `f32`, cut
//! to the index range `[m_start, m_end)` whose cells lie in the part
//! ([`Part::sample_range`]). A sample belongs to the part of its cell, as
//! computed by [`locate`] (the kernels' own rule), so every sample of the
//! frame is taken by exactly one part. Each coordinate of `o + m·d` is
//! monotone in `m` (float rounding is monotone), so the cell index along
//! each axis is too, and the samples of a convex part are one contiguous
//! range: found by bisection on the exact position function, not by a
//! float clip that could disagree with it. A pre-integrated segment
//! (`--quality high`) is its back sample's: the part that takes sample
//! `m` reads the front at `m − 1` wherever it lies, and only the part
//! holding the ray's last sample adds the half step after it.
//!
//! # Compositing, and the error bound
//!
//! In the order [`Partition::order`] gives (a k-d tree orders convex parts
//! for any viewpoint: at each split the side holding the eye, or for
//! parallel rays the side they come from, goes first; no ray crosses a
//! split plane twice), the partial accumulators combine as the ray would
//! have: premultiplied "over" for compositing, max / min for MIP / MinIP,
//! sums of values and counts for the average ([`composite()`]); projections
//! are classified once at the end ([`finish`]), as in one pass.
//!
//! * **MIP and MinIP** take the same samples and the same extreme: the
//!   image is the one-pass image exactly.
//! * **Compositing without early termination**: "over" is associative in
//!   exact arithmetic, so the parts' image differs from the one-pass image
//!   by float rounding only (a few ulps of the accumulator: far below
//!   1/255). The average's sums differ in order too, and its mean may
//!   then round to the neighbouring classification-table entry: within
//!   one step of the table (tested).
//! * **With early ray termination at threshold θ** a part cannot know the
//!   opacity in front of it, so it stops on its own accumulated opacity.
//!   A part's own opacity never exceeds the ray's accumulated opacity, so
//!   no part stops before the sample `k` at which one pass stops: up to
//!   `k` the parts take exactly the one-pass samples, composited alike.
//!   After `k` one pass adds nothing, and the parts add the rest of the
//!   ray (or of what they did not stop on) weighted by the transparency
//!   left at `k`, `T ≤ 1 − θ`: at most `T · L` per premultiplied channel,
//!   where `L = max(1, ambient + diffuse + specular)` is the brightest
//!   shaded colour (shading does not clamp), and `T` in opacity. So
//!   `0 ≤ parts − one pass ≤ (1 − θ) · L`: 0.013 at the default θ = 0.99
//!   and lighting (L = 1.3), 3.3/255. Over an opaque background the
//!   difference is `Σ w (c − bg)` over the same added weights, bounded the
//!   same way. In 8 bits: the bound plus one level of rounding (tested).

use crate::composite::{self, BlendMode};
use crate::ray::{locate, Ray};
use crate::render::Image;
use crate::transfer::ClassificationTable;
use crate::volume::{BrickGrid, BrickShape};

/// A box of cells `[lo, hi)` per axis (cell `i` between voxels `i` and
/// `i + 1`) of a volume of `dims` voxels; possibly empty.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Part {
    pub cells: [[usize; 2]; 3],
    pub dims: [usize; 3],
}

impl Part {
    /// Every cell of a volume of `dims` voxels.
    pub fn whole(dims: [usize; 3]) -> Part {
        Part {
            cells: dims.map(|d| [0, d.saturating_sub(1).max(1)]),
            dims,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.cells.iter().any(|[lo, hi]| lo >= hi)
    }

    /// The voxels a renderer of this part reads: its cells' corners plus
    /// the one-voxel ring that central differences reach, `[lo, hi)` per
    /// axis, clamped to the volume. Point sampling (`Quality::Exact`)
    /// only: a pre-integrated segment also reads its front sample and its
    /// midpoint's gradient before the part's first sample, a step further
    /// out (every rank holds the whole volume today, so nothing reads by
    /// this box yet).
    pub fn voxels_read(&self) -> [[usize; 2]; 3] {
        std::array::from_fn(|a| {
            let [lo, hi] = self.cells[a];
            [lo.saturating_sub(1), (hi + 2).min(self.dims[a])]
        })
    }

    /// The samples `[start, end)` of `ray` whose cell (as the kernels
    /// locate it) lies in this part; `start == end` when none does.
    pub fn sample_range(&self, ray: &Ray) -> (u32, u32) {
        let (mut start, mut end) = (0u32, ray.count);
        for a in 0..3 {
            if start >= end {
                break;
            }
            let [lo, hi] = self.cells[a];
            let cell = |m: u32| locate(ray.position(m)[a], self.dims[a]).0;
            let d = ray.d[a];
            if d > 0.0 {
                // Non-decreasing: [first m with cell ≥ lo, first m with cell ≥ hi).
                start = start.max(first(start, end, |m| cell(m) >= lo));
                end = end.min(first(start, end, |m| cell(m) >= hi));
            } else if d < 0.0 {
                start = start.max(first(start, end, |m| cell(m) < hi));
                end = end.min(first(start, end, |m| cell(m) < lo));
            } else if !(lo..hi).contains(&cell(start)) {
                end = start;
            }
        }
        (start, end.max(start))
    }
}

/// The first `m` in `[lo, hi)` with `pred(m)`, for `pred` false then true
/// over the range; `hi` when it is never true.
fn first(mut lo: u32, mut hi: u32, pred: impl Fn(u32) -> bool) -> u32 {
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        if pred(mid) {
            hi = mid;
        } else {
            lo = mid + 1;
        }
    }
    lo
}

/// Where the rays of a frame come from, in voxel coordinates: what
/// [`Partition::order`] needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Viewpoint {
    /// Parallel rays with this direction (orthographic).
    Direction([f64; 3]),
    /// Rays from this eye (perspective).
    Eye([f64; 3]),
}

/// The brick grid being split and the volume's voxel dims.
struct Grid {
    grid: BrickGrid,
    dims: [usize; 3],
}

#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
enum Node {
    Leaf(usize),
    /// Split on `axis` at the cell boundary `plane` (cells below it in `lower`).
    Split {
        axis: usize,
        plane: usize,
        lower: usize,
        upper: usize,
    },
}

/// A k-d tree of parts that tile a volume's cells.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Partition {
    parts: Vec<Part>,
    nodes: Vec<Node>,
}

impl Partition {
    /// `n` parts of whole bricks of `shape` over a volume of `dims` voxels,
    /// balanced by `weights` (one per brick, in block order; all zero: by
    /// brick count). A box of one brick cannot split: with more parts than
    /// bricks some parts are empty.
    pub fn kd(dims: [usize; 3], shape: BrickShape, weights: &[u64], n: usize) -> Partition {
        let grid = BrickGrid::new(dims, shape);
        assert_eq!(weights.len(), grid.count(), "one weight per brick");
        let n = n.max(1);
        let uniform = weights.iter().all(|&w| w == 0);
        let weight = |b: usize| if uniform { 1 } else { weights[b] };
        let mut p = Partition {
            parts: Vec::with_capacity(n),
            nodes: Vec::new(),
        };
        let bricks = grid.bricks();
        let all = [[0, bricks[0]], [0, bricks[1]], [0, bricks[2]]];
        p.split(&Grid { grid, dims }, &weight, all, n);
        p
    }

    /// Node of the box of bricks `b` for `n` parts; returns its index.
    fn split(&mut self, g: &Grid, weight: &impl Fn(usize) -> u64, b: [[usize; 2]; 3], n: usize) -> usize {
        let (edge, dims, bricks) = (g.grid.shape().dims(), g.dims, g.grid.bricks());
        let extent = |a: usize| (b[a][1] - b[a][0]) * edge[a];
        let axis = (0..3).filter(|&a| b[a][1] - b[a][0] >= 2).max_by_key(|&a| (extent(a), 2 - a));
        let (Some(axis), true) = (axis, n >= 2) else {
            let cells = std::array::from_fn(|a| [b[a][0] * edge[a], (b[a][1] * edge[a]).min(dims[a] - 1)]);
            // The parts beyond the first get nothing: empty boxes at the volume's end.
            let first = self.leaf(Part { cells, dims });
            let mut id = first;
            for _ in 1..n {
                let empty = self.leaf(Part { cells: [[0, 0]; 3], dims });
                id = self.push(Node::Split {
                    axis: 0,
                    plane: 0,
                    lower: id,
                    upper: empty,
                });
            }
            return id;
        };
        // Weight of each slab of bricks across `axis`.
        let mut slabs = vec![0u64; b[axis][1] - b[axis][0]];
        for z in b[2][0]..b[2][1] {
            for y in b[1][0]..b[1][1] {
                for x in b[0][0]..b[0][1] {
                    slabs[[x, y, z][axis] - b[axis][0]] += weight(x + bricks[0] * (y + bricks[1] * z));
                }
            }
        }
        let (n_lo, total) = (n / 2, slabs.iter().sum::<u64>());
        // The cut (1 ..= slabs-1 slabs below) whose weight below is closest to total·n_lo/n.
        let target = total as f64 * n_lo as f64 / n as f64;
        let mut below = 0u64;
        let mut best = (f64::INFINITY, 1);
        for (k, w) in slabs.iter().enumerate().take(slabs.len() - 1) {
            below += w;
            let miss = (below as f64 - target).abs();
            if miss < best.0 {
                best = (miss, k + 1);
            }
        }
        let cut = b[axis][0] + best.1;
        let (mut lo_box, mut hi_box) = (b, b);
        lo_box[axis][1] = cut;
        hi_box[axis][0] = cut;
        let lower = self.split(g, weight, lo_box, n_lo);
        let upper = self.split(g, weight, hi_box, n - n_lo);
        self.push(Node::Split {
            axis,
            plane: cut * edge[axis],
            lower,
            upper,
        })
    }

    fn leaf(&mut self, part: Part) -> usize {
        self.parts.push(part);
        self.push(Node::Leaf(self.parts.len() - 1))
    }

    fn push(&mut self, node: Node) -> usize {
        self.nodes.push(node);
        self.nodes.len() - 1
    }

    /// The parts, indexed as [`Self::order`] returns them (part `i` is rank `i`'s).
    pub fn parts(&self) -> &[Part] {
        &self.parts
    }

    /// The parts front to back for rays from `view`: every ray meets them
    /// in this order (see the module doc).
    pub fn order(&self, view: Viewpoint) -> Vec<usize> {
        let mut out = Vec::with_capacity(self.parts.len());
        if let Some(root) = self.nodes.len().checked_sub(1) {
            self.walk(root, view, &mut out);
        }
        out
    }

    fn walk(&self, node: usize, view: Viewpoint, out: &mut Vec<usize>) {
        match self.nodes[node] {
            Node::Leaf(p) => out.push(p),
            Node::Split { axis, plane, lower, upper } => {
                let lower_first = match view {
                    Viewpoint::Direction(d) => d[axis] >= 0.0,
                    // In f32, as the kernels place samples: an eye a hair below
                    // the plane in f64 may round onto it, and so may its samples.
                    Viewpoint::Eye(e) => (e[axis] as f32) < plane as f32,
                };
                let (a, b) = if lower_first { (lower, upper) } else { (upper, lower) };
                self.walk(a, view, out);
                self.walk(b, view, out);
            }
        }
    }
}

/// Combines partial accumulator images given front to back (all of one
/// size) into one accumulator image, as one pass would have accumulated.
pub fn composite(mode: BlendMode, front_to_back: &[&Image]) -> Image {
    let (w, h) = front_to_back.first().map_or((0, 0), |i| (i.width, i.height));
    let mut out = Image {
        width: w,
        height: h,
        pixels: vec![composite::initial(mode); w * h],
    };
    for layer in front_to_back {
        assert_eq!((layer.width, layer.height), (w, h), "partial images of one size");
        combine_into(mode, &mut out.pixels, &layer.pixels);
    }
    out
}

/// `acc ← acc ⊕ layer` per pixel, with `layer` behind `acc`. A projection
/// pixel that counted no sample is skipped whatever it holds: a ray the
/// renderer never set up (it misses the part) leaves the image's `[0; 4]`,
/// not the mode's initial accumulator.
pub fn combine_into(mode: BlendMode, acc: &mut [[f32; 4]], layer: &[[f32; 4]]) {
    for (a, l) in acc.iter_mut().zip(layer) {
        if mode != BlendMode::Composite && l[1] == 0.0 {
            continue;
        }
        match mode {
            BlendMode::Composite => {
                let t = 1.0 - a[3];
                for c in 0..4 {
                    a[c] += t * l[c];
                }
            }
            BlendMode::Mip => {
                a[0] = a[0].max(l[0]);
                a[1] += l[1];
            }
            BlendMode::MinIp => {
                a[0] = a[0].min(l[0]);
                a[1] += l[1];
            }
            BlendMode::Average => {
                a[0] += l[0];
                a[1] += l[1];
            }
        }
    }
}

/// The finished image of an accumulator image ([`composite::finish`] per pixel).
pub fn finish(acc: &mut Image, mode: BlendMode, table: &ClassificationTable) {
    for p in &mut acc.pixels {
        *p = composite::finish(*p, mode, table);
    }
}
