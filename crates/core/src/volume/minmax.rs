//! Per-block min-max octree (paper §5.2).
//!
//! For every block, the minimum and maximum stored value over each node of
//! an octree of depth `D = min(3, log2 of the smallest brick edge)`: level 0
//! is the whole block, level `l` has `8^l` nodes of `B >> l` cells per axis.
//! A node covers *cells* `[o, o + size)`, so its range is taken over the
//! voxels `[o, o + size]` — a cell's trilinear samples read its +1
//! neighbours, which may lie in the next node or block. (A node's range is
//! therefore a superset of every value a sample in it can interpolate to:
//! what makes skipping exact.)
//!
//! Nodes are stored per block level by level (1 + 8 + 64 + 512 = 585 for
//! depth 3: 2340 bytes per block, as in the paper); inside a level, node
//! `index = Σᵢ octantᵢ · 8^(l−i−1)` (eq. 3), `octantᵢ` being the child
//! octant (`x | y<<1 | z<<2`) taken at depth i. Both index rules live in
//! [`super::grid`] with the rest of the brick grid.

use rayon::prelude::*;

use super::grid::BrickGrid;
pub use super::grid::{level_offset, node_index};
use super::layout::{BrickedLayout, VoxelLayout};
use crate::memory::{self, OutOfMemory};

/// Min-max octrees of all blocks of a bricked layout.
#[derive(Clone, Debug)]
pub struct MinMaxOctree {
    depth: u32,
    nodes_per_block: usize,
    /// `[min, max]` per node, block-major.
    ranges: Vec<[u16; 2]>,
}

impl MinMaxOctree {
    /// Builds the octrees (blocks in parallel); [`OutOfMemory`] when their
    /// ranges cannot be allocated.
    pub fn build(layout: &BrickedLayout) -> Result<Self, OutOfMemory> {
        let grid = layout.grid();
        let depth = 3.min(*grid.log2().iter().min().expect("3 axes"));
        let nodes_per_block = level_offset(depth + 1);
        let dims = layout.dims();
        let leaf = grid.node_edge(depth);
        let mut ranges = memory::filled(nodes_per_block * grid.count(), [u16::MAX, 0u16], || {
            format!("the min-max octree of {} bricks", grid.count())
        })?;
        ranges.par_chunks_mut(nodes_per_block).enumerate().for_each(|(block, nodes)| {
            let origin = grid.origin(block);
            let n = 1usize << depth;
            // Leaves first: voxels [o, o + leaf] clamped to the volume.
            for lz in 0..n {
                for ly in 0..n {
                    for lx in 0..n {
                        let lo = [origin[0] + lx * leaf[0], origin[1] + ly * leaf[1], origin[2] + lz * leaf[2]];
                        let (mut mn, mut mx) = (u16::MAX, 0u16);
                        if lo.iter().zip(&dims).all(|(l, d)| *l < *d) {
                            for k in lo[2]..=(lo[2] + leaf[2]).min(dims[2] - 1) {
                                for j in lo[1]..=(lo[1] + leaf[1]).min(dims[1] - 1) {
                                    for i in lo[0]..=(lo[0] + leaf[0]).min(dims[0] - 1) {
                                        let v = layout.samples()[layout.address(i, j, k)];
                                        mn = mn.min(v);
                                        mx = mx.max(v);
                                    }
                                }
                            }
                        }
                        nodes[BrickGrid::node(depth, [lx, ly, lz])] = [mn, mx];
                    }
                }
            }
            // Inner levels from their children.
            for l in (0..depth).rev() {
                let n = 1usize << l;
                for cz in 0..n {
                    for cy in 0..n {
                        for cx in 0..n {
                            let mut r = [u16::MAX, 0u16];
                            for o in 0..8 {
                                let c = [2 * cx + (o & 1), 2 * cy + (o >> 1 & 1), 2 * cz + (o >> 2 & 1)];
                                let child = nodes[BrickGrid::node(l + 1, c)];
                                r = [r[0].min(child[0]), r[1].max(child[1])];
                            }
                            nodes[BrickGrid::node(l, [cx, cy, cz])] = r;
                        }
                    }
                }
            }
        });
        Ok(MinMaxOctree {
            depth,
            nodes_per_block,
            ranges,
        })
    }

    pub fn depth(&self) -> u32 {
        self.depth
    }
    pub fn nodes_per_block(&self) -> usize {
        self.nodes_per_block
    }
    /// `[min, max]` of node `node` (level-major index) of `block`; empty
    /// nodes (entirely outside the volume) have `min > max`.
    #[inline]
    pub fn range(&self, block: usize, node: usize) -> [u16; 2] {
        self.ranges[block * self.nodes_per_block + node]
    }
    /// Bytes used (2 × u16 per node).
    pub fn size_bytes(&self) -> usize {
        self.ranges.len() * 4
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::{BrickShape, Geometry, ValueMapping, Volume};

    /// Every node's range equals the brute-force range over its voxels.
    #[test]
    fn ranges_match_brute_force() {
        let dims = [37, 20, 45];
        let n = dims[0] * dims[1] * dims[2];
        let data: Vec<u16> = (0..n).map(|i| ((i * 7919) % 65521) as u16).collect();
        let v = Volume::new(dims, data, ValueMapping::IDENTITY, Geometry::default()).unwrap();
        for shape in [[16, 16, 16], [8, 32, 4], [2, 4, 8]] {
            let layout = BrickedLayout::new(&v, BrickShape::new(shape).unwrap()).unwrap();
            let oct = MinMaxOctree::build(&layout).unwrap();
            let d = oct.depth();
            let grid = layout.grid();
            for block in 0..grid.count() {
                let origin = grid.origin(block);
                for l in 0..=d {
                    let size = grid.node_edge(l);
                    for c in 0..1usize << (3 * l) {
                        let cc = [c % (1 << l), (c >> l) % (1 << l), c >> (2 * l)];
                        let lo = grid.node_origin(origin, l, cc);
                        let (mut mn, mut mx) = (u16::MAX, 0);
                        if (0..3).all(|a| lo[a] < dims[a]) {
                            for k in lo[2]..=(lo[2] + size[2]).min(dims[2] - 1) {
                                for j in lo[1]..=(lo[1] + size[1]).min(dims[1] - 1) {
                                    for i in lo[0]..=(lo[0] + size[0]).min(dims[0] - 1) {
                                        mn = mn.min(v.get(i, j, k));
                                        mx = mx.max(v.get(i, j, k));
                                    }
                                }
                            }
                        }
                        assert_eq!(
                            oct.range(block, BrickGrid::node(l, cc)),
                            [mn, mx],
                            "block {block} level {l} node {cc:?}"
                        );
                    }
                }
            }
        }
    }
}
