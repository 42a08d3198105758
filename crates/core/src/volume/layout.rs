//! Memory layouts of the samples (paper §3.1–3.2) behind one sampling
//! interface.
//!
//! * [`LinearLayout`]: slices one after the other; neighbour offsets are
//!   constant.
//! * [`BrickedLayout`]: the volume padded to whole bricks, each brick stored
//!   contiguously (x fastest inside, bricks x fastest too). Neighbours are
//!   reached through the 8-case / 27-case tables of [`super::addressing`]; no
//!   branch decides whether a neighbour lies in another brick.
//!
//! Both give, for a cell (i, j, k) with `i <= dims-2` (and so on), the same
//! eight stored values; that equality is what makes the bricked renderer's
//! image equal the reference's bit for bit. Padding voxels (beyond `dims-1`)
//! repeat the last slice; no cell of a ray inside `[0, dims-1]` reads them.

use super::addressing::{build_lut27, build_lut8, case27, case8, Lut27, Lut8};
use super::brick::BrickShape;
use super::grid::BrickGrid;
use super::Volume;
use crate::memory::{self, OutOfMemory};

/// One sampling interface over the layouts. Implementations are monomorphized
/// into the kernel: no `dyn` on the per-sample path.
pub trait VoxelLayout: Sync + Send {
    /// Volume dims (not padded).
    fn dims(&self) -> [usize; 3];
    /// Address of voxel (i, j, k) in [`Self::samples`].
    fn address(&self, i: usize, j: usize, k: usize) -> usize;
    /// The stored samples in layout order.
    fn samples(&self) -> &[u16];
    /// Stored values at the 8 corners of cell (i, j, k), corner `n` being
    /// `(i + (n&1), j + (n>>1&1), k + (n>>2&1))`. Requires `i+1 < dims[0]`…
    fn cell(&self, i: usize, j: usize, k: usize) -> [u16; 8];
    /// Stored values of the 26-neighbourhood of grid point (i, j, k) plus the
    /// point itself, index `9(di+1) + 3(dj+1) + (dk+1)`. Requires
    /// `1 <= i <= dims-2` on every axis.
    fn neighbourhood(&self, i: usize, j: usize, k: usize) -> [u16; 27];
    /// The six face neighbours of interior grid point (i, j, k): −x, +x, −y,
    /// +y, −z, +z (what central differences read). Same requirement as
    /// [`Self::neighbourhood`].
    #[inline(always)]
    fn neighbours6(&self, i: usize, j: usize, k: usize) -> [u16; 6] {
        let n = self.neighbourhood(i, j, k);
        [n[4], n[22], n[10], n[16], n[12], n[14]]
    }
    /// Bytes of sample storage, padding included.
    fn size_bytes(&self) -> usize {
        self.samples().len() * 2
    }
}

/// Slices in order, i fastest: the "common raycaster" layout.
#[derive(Clone, Debug)]
pub struct LinearLayout {
    dims: [usize; 3],
    data: Vec<u16>,
    off8: [usize; 7],
    off27: [isize; 27],
}

impl LinearLayout {
    pub fn new(volume: &Volume) -> Self {
        Self::from_volume(volume.clone())
    }

    /// Takes the volume's samples as they are (no copy).
    pub fn from_volume(volume: Volume) -> Self {
        let dims = volume.dims();
        let sx = 1isize;
        let sy = dims[0] as isize;
        let sz = (dims[0] * dims[1]) as isize;
        let mut off8 = [0usize; 7];
        for n in 1..8 {
            off8[n - 1] = ((n & 1) as isize * sx + (n >> 1 & 1) as isize * sy + (n >> 2 & 1) as isize * sz) as usize;
        }
        let mut off27 = [0isize; 27];
        for n in 0..27 {
            off27[n] = (n / 9) as isize * sx - sx + ((n / 3) % 3) as isize * sy - sy + (n % 3) as isize * sz - sz;
        }
        LinearLayout {
            dims,
            data: volume.into_data(),
            off8,
            off27,
        }
    }
}

impl VoxelLayout for LinearLayout {
    fn dims(&self) -> [usize; 3] {
        self.dims
    }
    #[inline(always)]
    fn address(&self, i: usize, j: usize, k: usize) -> usize {
        i + self.dims[0] * (j + self.dims[1] * k)
    }
    fn samples(&self) -> &[u16] {
        &self.data
    }
    #[inline(always)]
    fn cell(&self, i: usize, j: usize, k: usize) -> [u16; 8] {
        let base = self.address(i, j, k);
        let d = &self.data;
        let o = &self.off8;
        [
            d[base],
            d[base + o[0]],
            d[base + o[1]],
            d[base + o[2]],
            d[base + o[3]],
            d[base + o[4]],
            d[base + o[5]],
            d[base + o[6]],
        ]
    }
    #[inline(always)]
    fn neighbourhood(&self, i: usize, j: usize, k: usize) -> [u16; 27] {
        let base = self.address(i, j, k) as isize;
        std::array::from_fn(|n| self.data[(base + self.off27[n]) as usize])
    }
}

/// The bricked layout with LUT addressing.
#[derive(Clone, Debug)]
pub struct BrickedLayout {
    dims: [usize; 3],
    grid: BrickGrid,
    data: Vec<u16>,
    lut8: Lut8,
    lut27: Lut27,
}

impl BrickedLayout {
    /// Copies `volume` into bricks of `shape`, padding to whole bricks;
    /// [`OutOfMemory`] when the bricks cannot be allocated.
    pub fn new(volume: &Volume, shape: BrickShape) -> Result<Self, OutOfMemory> {
        let mut layout = Self::empty(volume.dims(), shape)?;
        for bz in 0..layout.grid.bricks()[2] {
            layout.copy_slab(volume.data(), bz);
        }
        Ok(layout)
    }

    /// Moves `volume` into bricks of `shape`, freeing the source slab by
    /// slab (last slabs first, shrinking the source allocation after each),
    /// so the peak memory is one volume plus one slab of bricks rather than
    /// two volumes.
    pub fn from_volume(volume: Volume, shape: BrickShape) -> Result<Self, OutOfMemory> {
        let dims = volume.dims();
        let mut layout = Self::empty(dims, shape)?;
        let mut src = volume.into_data();
        let slice = dims[0] * dims[1];
        let bz_edge = shape.dims()[2];
        for bz in (0..layout.grid.bricks()[2]).rev() {
            layout.copy_slab(&src, bz);
            // Slabs still to copy read slices below bz·Bz only.
            src.truncate(slice * (bz * bz_edge).min(dims[2]));
            src.shrink_to_fit();
        }
        Ok(layout)
    }

    /// A layout with zeroed (not yet touched) storage.
    fn empty(dims: [usize; 3], shape: BrickShape) -> Result<Self, OutOfMemory> {
        let grid = BrickGrid::new(dims, shape);
        let total = grid.count() * shape.voxels();
        // Zeroed allocation: pages are only committed as slabs are written.
        // One sample of padding: the packet kernel's 32-bit gathers of
        // the last sample read it (see `padded_len`).
        let data = memory::zeroed(total + 1, || {
            let b = shape.dims();
            format!("the {}x{}x{} volume's {}x{}x{} bricks", dims[0], dims[1], dims[2], b[0], b[1], b[2])
        })?;
        Ok(BrickedLayout {
            dims,
            grid,
            data,
            lut8: build_lut8(grid.steps()),
            lut27: build_lut27(grid.steps()),
        })
    }

    /// Copies brick slab `bz` (all bricks with that z index) from linear
    /// samples `src` (at least the slices the slab reads), replicating the
    /// last voxel into the padding.
    fn copy_slab(&mut self, src: &[u16], bz: usize) {
        let dims = self.dims;
        let b = self.grid.shape().dims();
        let bricks = self.grid.bricks();
        let pd = [bricks[0] * b[0], bricks[1] * b[1]];
        let mut data = std::mem::take(&mut self.data);
        // Row by row along x: one address computation per row segment in a brick.
        for k in bz * b[2]..(bz + 1) * b[2] {
            let sk = k.min(dims[2] - 1);
            for j in 0..pd[1] {
                let sj = j.min(dims[1] - 1);
                let row = &src[dims[0] * (sj + dims[1] * sk)..][..dims[0]];
                for i0 in (0..pd[0]).step_by(b[0]) {
                    let dst = self.address(i0, j, k);
                    for di in 0..b[0] {
                        data[dst + di] = row[(i0 + di).min(dims[0] - 1)];
                    }
                }
            }
        }
        self.data = data;
    }

    /// The brick grid: voxel → brick, brick → origin, octree nodes.
    #[inline(always)]
    pub fn grid(&self) -> &BrickGrid {
        &self.grid
    }
    pub fn shape(&self) -> BrickShape {
        self.grid.shape()
    }
    /// Bricks per axis.
    pub fn bricks(&self) -> [usize; 3] {
        self.grid.bricks()
    }
    pub fn brick_count(&self) -> usize {
        self.grid.count()
    }
    /// Linear index of the brick holding voxel (i, j, k).
    #[inline(always)]
    pub fn brick_of(&self, i: usize, j: usize, k: usize) -> usize {
        self.grid.block_of(i, j, k)
    }
    /// Length of the sample storage including the padding sample after
    /// [`VoxelLayout::samples`] (readable, never part of a cell).
    pub fn padded_len(&self) -> usize {
        self.data.len()
    }
    pub fn lut8(&self) -> &Lut8 {
        &self.lut8
    }
    pub fn lut27(&self) -> &Lut27 {
        &self.lut27
    }
    /// The LUT case of cell (i, j, k) (for `--debug-pixel`).
    pub fn case_of(&self, i: usize, j: usize, k: usize) -> usize {
        case8(i, j, k, self.grid.log2())
    }
}

impl VoxelLayout for BrickedLayout {
    fn dims(&self) -> [usize; 3] {
        self.dims
    }
    #[inline(always)]
    fn address(&self, i: usize, j: usize, k: usize) -> usize {
        self.grid.address(i, j, k)
    }
    fn samples(&self) -> &[u16] {
        &self.data[..self.data.len() - 1]
    }
    #[inline(always)]
    fn cell(&self, i: usize, j: usize, k: usize) -> [u16; 8] {
        let base = self.address(i, j, k);
        let o = &self.lut8[case8(i, j, k, self.grid.log2())];
        // Every LUT8 offset is positive and the (+1, +1, +1) neighbour's is the
        // largest: one bounds check covers all eight loads.
        let last = (base as isize + o[6]) as usize;
        assert!(last < self.data.len() - 1, "cell ({i}, {j}, {k}) outside the volume");
        // SAFETY: base + o[n] <= last < len for every n (offsets positive, o[6] the largest).
        let at = |off: isize| unsafe { *self.data.get_unchecked((base as isize + off) as usize) };
        [at(0), at(o[0]), at(o[1]), at(o[2]), at(o[3]), at(o[4]), at(o[5]), at(o[6])]
    }
    #[inline(always)]
    fn neighbourhood(&self, i: usize, j: usize, k: usize) -> [u16; 27] {
        let base = self.address(i, j, k) as isize;
        let o = &self.lut27[case27(i, j, k, self.grid.log2())];
        std::array::from_fn(|n| self.data[(base + o[n]) as usize])
    }
    #[inline(always)]
    fn neighbours6(&self, i: usize, j: usize, k: usize) -> [u16; 6] {
        let base = self.address(i, j, k) as isize;
        let o = &self.lut27[case27(i, j, k, self.grid.log2())];
        let at = |n: usize| self.data[(base + o[n]) as usize];
        [at(4), at(22), at(10), at(16), at(12), at(14)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::{Geometry, ValueMapping};

    fn numbered(dims: [usize; 3]) -> Volume {
        let n = dims[0] * dims[1] * dims[2];
        // Each voxel holds its own linear index, so a fetched value names the voxel.
        Volume::new(
            dims,
            (0..n).map(|v| v as u16).collect(),
            ValueMapping::IDENTITY,
            Geometry::default(),
        )
        .unwrap()
    }

    /// Exhaustive: for every cell and every interior grid point of small
    /// volumes, LUT addressing reaches exactly the voxels naive addressing does,
    /// for cubic, non-cubic and larger-than-the-volume bricks.
    #[test]
    fn lut_addressing_reaches_the_naive_voxels() {
        let shapes = [[2, 2, 2], [4, 4, 4], [16, 32, 8], [2, 8, 4], [8, 2, 16], [64, 64, 64], [4, 16, 2]];
        for dims in [[9, 7, 11], [16, 16, 16], [5, 33, 3], [2, 2, 2], [40, 3, 17]] {
            let v = numbered(dims);
            for s in shapes {
                let s = BrickShape::new(s).unwrap();
                let b = BrickedLayout::new(&v, s).unwrap();
                let lin = LinearLayout::new(&v);
                for k in 0..dims[2] - 1 {
                    for j in 0..dims[1] - 1 {
                        for i in 0..dims[0] - 1 {
                            let want: [u16; 8] = std::array::from_fn(|n| v.get(i + (n & 1), j + (n >> 1 & 1), k + (n >> 2 & 1)));
                            assert_eq!(b.cell(i, j, k), want, "cell {i},{j},{k} dims {dims:?} brick {s}");
                            assert_eq!(lin.cell(i, j, k), want);
                        }
                    }
                }
                for k in 1..dims[2].saturating_sub(1) {
                    for j in 1..dims[1].saturating_sub(1) {
                        for i in 1..dims[0].saturating_sub(1) {
                            let want: [u16; 27] = std::array::from_fn(|n| v.get(i + n / 9 - 1, j + (n / 3) % 3 - 1, k + n % 3 - 1));
                            assert_eq!(b.neighbourhood(i, j, k), want, "point {i},{j},{k} dims {dims:?} brick {s}");
                            assert_eq!(lin.neighbourhood(i, j, k), want);
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn moving_bricking_equals_copying() {
        for dims in [[9, 7, 11], [40, 3, 17], [16, 16, 64]] {
            let v = numbered(dims);
            for s in [[4, 4, 4], [8, 2, 16], [64, 64, 64]] {
                let s = BrickShape::new(s).unwrap();
                let a = BrickedLayout::new(&v, s).unwrap();
                let b = BrickedLayout::from_volume(v.clone(), s).unwrap();
                assert_eq!(a.samples(), b.samples(), "{dims:?} {s}");
            }
        }
    }

    #[test]
    fn whole_volume_brick_is_one_brick() {
        let v = numbered([9, 7, 11]);
        let b = BrickedLayout::new(&v, BrickShape::whole_volume(v.dims()).unwrap()).unwrap();
        assert_eq!(b.brick_count(), 1);
    }
}
