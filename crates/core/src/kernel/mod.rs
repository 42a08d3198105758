//! The per-ray march: the only hot code.
//!
//! Same steps, same arithmetic and same order as [`crate::reference`], but
//! over any [`VoxelLayout`] (monomorphized: no `dyn`, no allocation, and no
//! branch on the layout per sample; the bricked layout reaches neighbours
//! through the §3.2 tables). A march can stop when the ray's cell leaves the
//! current block ([`BlockBound`]), which is how the block-wise traversal
//! (§3.3) moves rays from one block's list to the next.

use crate::composite::{self, BlendMode};
use crate::interpolate::{trilinear, trilinear3, widen};
use crate::ray::{locate, Ray};
use crate::render::Frame;
use crate::shading::gradient::{gradient, neighbourhood};
use crate::shading::lighting::shade;
use crate::volume::VoxelLayout;

/// The state of one ray between marches (see `traversal` for its size).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayState {
    pub ray: Ray,
    /// Next sample index; once the ray is done, the number of samples taken.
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
    /// The next sample's cell lies in another block: continue there.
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

/// Block-wise marching in a grid of blocks of `2^log2` voxels.
pub struct InBlock {
    pub log2: [u32; 3],
    pub blocks: [usize; 3],
    pub current: usize,
}
impl BlockBound for InBlock {
    #[inline(always)]
    fn left(&self, i: usize, j: usize, k: usize) -> Option<usize> {
        let b = (i >> self.log2[0]) + self.blocks[0] * ((j >> self.log2[1]) + self.blocks[1] * (k >> self.log2[2]));
        (b != self.current).then_some(b)
    }
}

/// Marches `s` from sample `s.m` until it finishes or leaves the block.
#[inline]
pub fn march<L: VoxelLayout, B: BlockBound>(layout: &L, frame: &Frame, s: &mut RayState, bound: &B) -> Exit {
    match frame.blend {
        BlendMode::Composite => march_composite(layout, frame, s, bound),
        mode => march_projection(layout, frame, s, bound, mode),
    }
}

#[inline(always)]
fn march_composite<L: VoxelLayout, B: BlockBound>(layout: &L, frame: &Frame, s: &mut RayState, bound: &B) -> Exit {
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
            break Exit::Left(b);
        }
        let f = [fx, fy, fz];
        let value = trilinear(widen(layout.cell(i, j, k)), f);
        let rgba = frame.table.classify(value);
        if rgba[3] > 0.0 {
            let mut rgb = [rgba[0], rgba[1], rgba[2]];
            if frame.shading {
                let grads: [[f32; 3]; 8] = std::array::from_fn(|n| {
                    let nbh = neighbourhood(layout, i + (n & 1), j + (n >> 1 & 1), k + (n >> 2 & 1));
                    gradient(&nbh, frame.gradient)
                });
                let g = trilinear3(&grads, f);
                rgb = shade(rgb, g, &frame.rays.normal_from_gradient, ray.to_eye, &frame.lighting);
            }
            composite::over(&mut acc, rgb, rgba[3]);
            if composite::terminated(acc[3], frame.ert_threshold) {
                // `m` counts the samples taken; a finished ray is never marched again.
                m += 1;
                break Exit::Done;
            }
        }
        m += 1;
    };
    s.acc = acc;
    s.m = m;
    exit
}

#[inline(always)]
fn march_projection<L: VoxelLayout, B: BlockBound>(layout: &L, frame: &Frame, s: &mut RayState, bound: &B, mode: BlendMode) -> Exit {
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
            break Exit::Left(b);
        }
        let value = trilinear(widen(layout.cell(i, j, k)), [fx, fy, fz]);
        composite::project(&mut acc, value, mode);
        m += 1;
    };
    let _ = frame;
    s.acc = acc;
    s.m = m;
    exit
}
