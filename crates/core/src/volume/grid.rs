//! The brick grid (paper §3.1–3.3, §5.2): which brick a voxel lies in, where
//! a brick starts, and which min-max octree node holds a cell.
//!
//! A volume of `dims` voxels in bricks of `2^log2` voxels per axis is padded
//! to whole bricks, numbered x fastest. Every part of the renderer that maps
//! voxels to bricks or nodes (the bricked layout and its §3.2 tables, the
//! octree, node skipping, entry points, the kernels, the scheduler) asks
//! this one type, so they cannot disagree.
//!
//! Octree nodes (§5.2): level 0 is the whole brick, level `l` has `8^l`
//! nodes of `B >> l` cells per axis; nodes are stored per brick level by
//! level ([`level_offset`]), inside a level by eq. (3) ([`node_index`]).

use super::brick::BrickShape;

/// Distance inside node faces within which a sample is not trusted to lie
/// in the node (voxels): far above `f32` position error (~1e-4 voxel for a
/// 4096-voxel axis), far below a cell. Node skipping shrinks invisible nodes
/// by it; entry points dilate visible nodes by it.
pub const FACE_MARGIN: f64 = 0.01;

/// First node of level `l` within a block (1 + 8 + … + 8^(l−1)).
#[inline(always)]
pub const fn level_offset(l: u32) -> usize {
    ((1usize << (3 * l)) - 1) / 7
}

/// Eq. (3): the index inside level `l` of the node with per-axis node
/// coordinates `c` (each in `0..2^l`): the octant digits of `c`, root first.
#[inline(always)]
pub fn node_index(c: [usize; 3], l: u32) -> usize {
    let mut index = 0;
    for i in 0..l {
        let bit = l - 1 - i;
        let octant = (c[0] >> bit & 1) | (c[1] >> bit & 1) << 1 | (c[2] >> bit & 1) << 2;
        index = index * 8 + octant;
    }
    index
}

/// Per-axis address steps in the bricked layout (what the §3.2 tables are
/// built from).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AddressSteps {
    /// +1 along the axis, staying inside the brick.
    pub inner: [isize; 3],
    /// +1 along the axis from the last local position into the next brick.
    pub cross: [isize; 3],
}

/// A grid of bricks of one [`BrickShape`] covering a volume.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BrickGrid {
    shape: BrickShape,
    bricks: [usize; 3],
}

impl BrickGrid {
    /// The bricks of `shape` covering `dims` voxels (the last ones padded).
    pub const fn new(dims: [usize; 3], shape: BrickShape) -> Self {
        let l = shape.log2();
        BrickGrid {
            shape,
            bricks: [
                dims[0].div_ceil(1 << l[0]),
                dims[1].div_ceil(1 << l[1]),
                dims[2].div_ceil(1 << l[2]),
            ],
        }
    }

    #[inline(always)]
    pub fn shape(&self) -> BrickShape {
        self.shape
    }
    /// log2 of the brick edge per axis.
    #[inline(always)]
    pub fn log2(&self) -> [u32; 3] {
        self.shape.log2()
    }
    /// Bricks per axis.
    #[inline(always)]
    pub fn bricks(&self) -> [usize; 3] {
        self.bricks
    }
    /// Number of bricks.
    #[inline(always)]
    pub fn count(&self) -> usize {
        self.bricks[0] * self.bricks[1] * self.bricks[2]
    }

    /// Linear index of the brick holding voxel (or cell) (i, j, k).
    #[inline(always)]
    pub fn block_of(&self, i: usize, j: usize, k: usize) -> usize {
        let l = self.log2();
        (i >> l[0]) + self.bricks[0] * ((j >> l[1]) + self.bricks[1] * (k >> l[2]))
    }
    /// Brick coordinates (per axis) of brick `block`.
    #[inline(always)]
    pub fn coords(&self, block: usize) -> [usize; 3] {
        let b = self.bricks;
        [block % b[0], (block / b[0]) % b[1], block / (b[0] * b[1])]
    }
    /// Voxel coordinates of brick `block`'s first voxel.
    #[inline(always)]
    pub fn origin(&self, block: usize) -> [usize; 3] {
        let (c, l) = (self.coords(block), self.log2());
        [c[0] << l[0], c[1] << l[1], c[2] << l[2]]
    }
    /// Position of voxel (i, j, k) inside its brick.
    #[inline(always)]
    pub fn local(&self, i: usize, j: usize, k: usize) -> [usize; 3] {
        let l = self.log2();
        [i & ((1 << l[0]) - 1), j & ((1 << l[1]) - 1), k & ((1 << l[2]) - 1)]
    }
    /// Address of voxel (i, j, k) in the bricked layout: the brick's first
    /// sample, then x fastest inside the brick.
    #[inline(always)]
    pub fn address(&self, i: usize, j: usize, k: usize) -> usize {
        // Spelt out (not via `block_of`/`local`): the hottest address
        // computation, one load of the shape.
        let (l, n) = (self.log2(), self.bricks);
        let brick = (i >> l[0]) + n[0] * ((j >> l[1]) + n[1] * (k >> l[2]));
        let local = (i & ((1 << l[0]) - 1)) | (j & ((1 << l[1]) - 1)) << l[0] | (k & ((1 << l[2]) - 1)) << (l[0] + l[1]);
        (brick << (l[0] + l[1] + l[2])) | local
    }
    /// The address steps of the bricked layout.
    pub fn steps(&self) -> AddressSteps {
        let b = self.shape.dims().map(|v| v as isize);
        let bv = self.shape.voxels() as isize;
        let nb = self.bricks.map(|v| v as isize);
        let inner = [1, b[0], b[0] * b[1]];
        let brick_stride = [bv, bv * nb[0], bv * nb[0] * nb[1]];
        let cross = [0, 1, 2].map(|a| brick_stride[a] - (b[a] - 1) * inner[a]);
        AddressSteps { inner, cross }
    }

    /// Edge of an octree node of `level` (cells per axis).
    #[inline(always)]
    pub fn node_edge(&self, level: u32) -> [usize; 3] {
        self.log2().map(|l| 1usize << (l - level))
    }
    /// Node coordinates at `level` of the cell at in-brick position `local`.
    #[inline(always)]
    pub fn node_coords(&self, local: [usize; 3], level: u32) -> [usize; 3] {
        let l = self.log2();
        [local[0] >> (l[0] - level), local[1] >> (l[1] - level), local[2] >> (l[2] - level)]
    }
    /// Voxel coordinates of the first cell of node `c` at `level` in the
    /// brick starting at `block_origin`.
    #[inline(always)]
    pub fn node_origin(&self, block_origin: [usize; 3], level: u32, c: [usize; 3]) -> [usize; 3] {
        let l = self.log2();
        [0, 1, 2].map(|a| block_origin[a] + (c[a] << (l[a] - level)))
    }
    /// The level-major index inside a brick of node `c` at `level`.
    #[inline(always)]
    pub fn node(level: u32, c: [usize; 3]) -> usize {
        level_offset(level) + node_index(c, level)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn block_of_origin_and_coords_agree() {
        let g = BrickGrid::new([37, 20, 45], BrickShape::new([8, 4, 16]).unwrap());
        assert_eq!(g.bricks(), [5, 5, 3]);
        for block in 0..g.count() {
            let o = g.origin(block);
            assert_eq!(g.block_of(o[0], o[1], o[2]), block);
            assert_eq!(g.block_of(o[0] + 7, o[1] + 3, o[2] + 15), block);
            assert_eq!(g.address(o[0], o[1], o[2]), block * 8 * 4 * 16);
            assert_eq!(g.origin(block), [0, 1, 2].map(|a| g.coords(block)[a] * [8, 4, 16][a]));
        }
    }

    #[test]
    fn node_index_follows_equation_3() {
        assert_eq!(node_index([0, 0, 0], 3), 0);
        // Root octant 1 (x), then 0, then 0: 1 · 8² = 64.
        assert_eq!(node_index([4, 0, 0], 3), 64);
        assert_eq!(node_index([7, 7, 7], 3), 511);
        assert_eq!(level_offset(3), 73);
        assert_eq!(level_offset(4), 585);
        assert_eq!(BrickGrid::node(3, [7, 7, 7]), 584);
    }
}
