//! Gradient sources for the kernel: none, per cell, per block (§5.1).
//!
//! All three return the eight corner gradients of a cell computed by the
//! same estimator from the same neighbourhood ([`crate::shading::gradient`]),
//! so they are interchangeable bit for bit; they differ only in how often a
//! gradient is recomputed.

use crate::shading::gradient::gradient_at;
use crate::shading::GradientEstimator;
use crate::volume::VoxelLayout;

/// Supplies the gradients at the eight corners of cell (i, j, k).
pub trait Gradients {
    fn corners<L: VoxelLayout>(&mut self, layout: &L, i: usize, j: usize, k: usize, est: GradientEstimator) -> [[f32; 3]; 8];
    /// Like [`Self::corners`] for a caller that keeps its own memo of the
    /// last cell (the packet kernel, per lane): skips this cache's memo.
    #[inline(always)]
    fn corners_unmemoized<L: VoxelLayout>(&mut self, layout: &L, i: usize, j: usize, k: usize, est: GradientEstimator) -> [[f32; 3]; 8] {
        self.corners(layout, i, j, k, est)
    }
    /// A new ray starts (cell caches forget their cell).
    fn start_ray(&mut self) {}
    /// Processing moves to the block with voxel origin `origin`.
    fn enter_block(&mut self, _origin: [usize; 3]) {}
}

/// Estimates every corner every time.
pub struct NoGradientCache;

impl Gradients for NoGradientCache {
    #[inline(always)]
    fn corners<L: VoxelLayout>(&mut self, layout: &L, i: usize, j: usize, k: usize, est: GradientEstimator) -> [[f32; 3]; 8] {
        std::array::from_fn(|n| gradient_at(layout, i + (n & 1), j + (n >> 1 & 1), k + (n >> 2 & 1), est))
    }
}

/// Keeps the current cell's eight gradients while the ray stays in it.
pub struct CellGradientCache {
    cell: [usize; 3],
    g: [[f32; 3]; 8],
}

impl Default for CellGradientCache {
    fn default() -> Self {
        CellGradientCache {
            cell: [usize::MAX; 3],
            g: [[0.0; 3]; 8],
        }
    }
}

impl Gradients for CellGradientCache {
    #[inline(always)]
    fn corners<L: VoxelLayout>(&mut self, layout: &L, i: usize, j: usize, k: usize, est: GradientEstimator) -> [[f32; 3]; 8] {
        if self.cell != [i, j, k] {
            self.g = NoGradientCache.corners(layout, i, j, k, est);
            self.cell = [i, j, k];
        }
        self.g
    }
    fn start_ray(&mut self) {
        self.cell = [usize::MAX; 3];
    }
}

/// One gradient per grid point of the current block's cells, (Bx+1)(By+1)(Bz+1)
/// entries of three `f32`, and a presence bit per entry (§5.1). Per worker.
pub struct BlockGradientCache {
    origin: [usize; 3],
    extent: [usize; 3],
    grads: Vec<[f32; 3]>,
    present: Vec<u64>,
    /// The last cell asked for and its corners (consecutive samples of a ray
    /// often share a cell). Gradients depend only on the grid point, so
    /// this memo stays valid across rays and blocks.
    memo_cell: [usize; 3],
    memo: [[f32; 3]; 8],
}

impl BlockGradientCache {
    /// A cache for blocks of `brick` voxels.
    pub fn new(brick: [usize; 3]) -> Self {
        let extent = brick.map(|b| b + 1);
        let n = extent[0] * extent[1] * extent[2];
        BlockGradientCache {
            origin: [0; 3],
            extent,
            grads: vec![[0.0; 3]; n],
            present: vec![0; n.div_ceil(64)],
            memo_cell: [usize::MAX; 3],
            memo: [[0.0; 3]; 8],
        }
    }
    /// Bytes used (gradients and presence bits).
    pub fn size_bytes(&self) -> usize {
        self.grads.len() * 12 + self.present.len() * 8
    }
}

impl Gradients for BlockGradientCache {
    #[inline(always)]
    fn corners<L: VoxelLayout>(&mut self, layout: &L, i: usize, j: usize, k: usize, est: GradientEstimator) -> [[f32; 3]; 8] {
        if self.memo_cell == [i, j, k] {
            return self.memo;
        }
        let out = self.corners_unmemoized(layout, i, j, k, est);
        self.memo_cell = [i, j, k];
        self.memo = out;
        out
    }
    #[inline(always)]
    fn corners_unmemoized<L: VoxelLayout>(&mut self, layout: &L, i: usize, j: usize, k: usize, est: GradientEstimator) -> [[f32; 3]; 8] {
        let e = self.extent;
        let (li, lj, lk) = (
            i.wrapping_sub(self.origin[0]),
            j.wrapping_sub(self.origin[1]),
            k.wrapping_sub(self.origin[2]),
        );
        // The cell lies in the current block, so its +1 corners are inside
        // the (B+1)³ extent: checked once here instead of 16 bounds checks
        // below (BENCHMARKS.md, "instruction counts"). A cell outside the
        // block panics, as before.
        assert!(
            li + 1 < e[0] && lj + 1 < e[1] && lk + 1 < e[2],
            "cell {i},{j},{k} outside the cached block"
        );
        let base = li + e[0] * (lj + e[1] * lk);
        let mut out = [[0f32; 3]; 8];
        // A plain loop (not `array::from_fn` with a stateful closure, which
        // does not inline here).
        for (n, g) in out.iter_mut().enumerate() {
            let (di, dj, dk) = (n & 1, n >> 1 & 1, n >> 2 & 1);
            let idx = base + di + e[0] * (dj + e[1] * dk);
            debug_assert!(idx < self.grads.len());
            let (word, bit) = (idx / 64, 1u64 << (idx % 64));
            // SAFETY: idx ≤ (e0 − 1) + e0·((e1 − 1) + e1·(e2 − 1)) = e0·e1·e2 − 1
            // by the assert above, and `grads` has e0·e1·e2 entries, `present`
            // one bit for each.
            unsafe {
                if *self.present.get_unchecked(word) & bit == 0 {
                    *self.grads.get_unchecked_mut(idx) = gradient_at(layout, i + di, j + dj, k + dk, est);
                    *self.present.get_unchecked_mut(word) |= bit;
                }
                *g = *self.grads.get_unchecked(idx);
            }
        }
        out
    }
    fn enter_block(&mut self, origin: [usize; 3]) {
        self.origin = origin;
        self.present.fill(0);
    }
}
