//! Block-wise thrashless traversal (paper §3.3).
//!
//! Blocks (bricks) are grouped into *block lists* such that no ray meets two
//! blocks of one list; the lists are processed front to back, the blocks of
//! one list in any order or in parallel, and each block holds the rays whose
//! current sample lies in it.
//!
//! **The order.** Give every block `b` the list index `L(b) = Σₐ |bₐ − eₐ|`,
//! where `e` is the block holding the eye. Along a ray every coordinate moves
//! monotonically *away from the eye*, so each term is non-decreasing and at
//! least one grows when the ray changes block: `L` strictly increases along
//! every ray, and two blocks with the same `L` never share a ray.
//! * Orthographic: the eye is at infinity behind the view; `eₐ = 0` when the
//!   ray direction's component a is ≥ 0, else `nₐ − 1`. `L` depends only on
//!   the viewing octant, so the eight cases are precomputed once per volume
//!   ([`BlockLists::octant`]).
//! * Perspective: `e` is the block containing the eye, clamped to the grid
//!   (an eye outside the grid behaves as if it were on the nearest face);
//!   lists are rebuilt per frame by a counting sort ([`BlockLists::perspective`]).
//!
//! **Rounding.** Sample positions are `f32`; in rare cases rounding could
//! make a ray step "backwards" across a block face relative to the eye. A
//! ray is never queued for a block whose list is not later than the current
//! one: the scheduler keeps such a *stray* and marches it in that block
//! right after the current block (samples come from the global layout, so
//! the image is unchanged; only cache locality suffers).
//! So the guarantee the image depends on — every sample of every ray is
//! taken exactly once, in order — holds unconditionally; the ordering
//! property is a performance property, tested in `tests/traversal.rs`.

use crate::math::Vec3;

/// Block lists for one view: `order[b]` is block b's list index; `lists[L]`
/// the blocks of list L.
#[derive(Clone, Debug, PartialEq)]
pub struct BlockOrder {
    pub order: Vec<u32>,
    pub lists: Vec<Vec<u32>>,
}

impl BlockOrder {
    /// Lists for eye block `e` (may be any grid position, including corners).
    pub fn for_eye_block(blocks: [usize; 3], e: [usize; 3]) -> Self {
        let n = blocks[0] * blocks[1] * blocks[2];
        let mut order = Vec::with_capacity(n);
        let d = |b: usize, e: usize| b.abs_diff(e) as u32;
        for bz in 0..blocks[2] {
            for by in 0..blocks[1] {
                for bx in 0..blocks[0] {
                    order.push(d(bx, e[0]) + d(by, e[1]) + d(bz, e[2]));
                }
            }
        }
        let count = order.iter().copied().max().unwrap_or(0) as usize + 1;
        let mut lists = vec![Vec::new(); count];
        for (b, &l) in order.iter().enumerate() {
            lists[l as usize].push(b as u32);
        }
        BlockOrder { order, lists }
    }
}

/// The precomputed octant lists of a block grid.
#[derive(Clone, Debug)]
pub struct BlockLists {
    blocks: [usize; 3],
    octants: Vec<BlockOrder>,
}

impl BlockLists {
    /// Precomputes the eight orthographic cases.
    pub fn new(blocks: [usize; 3]) -> Self {
        let octants = (0..8)
            .map(|o| {
                let e = [0, 1, 2].map(|a| if o >> a & 1 == 0 { 0 } else { blocks[a] - 1 });
                BlockOrder::for_eye_block(blocks, e)
            })
            .collect();
        BlockLists { blocks, octants }
    }

    /// Octant of a voxel-space direction: bit a set when component a < 0.
    pub fn octant_of(dir: [f32; 3]) -> usize {
        (0..3).map(|a| ((dir[a] < 0.0) as usize) << a).sum()
    }

    /// Lists for an orthographic view with voxel-space ray direction `dir`.
    pub fn octant(&self, dir: [f32; 3]) -> &BlockOrder {
        &self.octants[Self::octant_of(dir)]
    }

    /// Lists for a perspective view with the eye at voxel position `eye`.
    pub fn perspective(&self, eye: Vec3, log2: [u32; 3]) -> BlockOrder {
        let e = [eye.x, eye.y, eye.z];
        let eb = [0, 1, 2].map(|a| {
            let b = (e[a].max(0.0).floor() as u64 >> log2[a]) as usize;
            b.min(self.blocks[a] - 1)
        });
        BlockOrder::for_eye_block(self.blocks, eb)
    }

    pub fn blocks(&self) -> [usize; 3] {
        self.blocks
    }

    /// Bytes of the eight precomputed orders.
    pub fn size_bytes(&self) -> usize {
        self.octants.iter().map(|o| o.order.len() * 4 * 2).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn octant_lists_are_front_to_back() {
        let bl = BlockLists::new([3, 4, 2]);
        let o = bl.octant([1.0, -1.0, 0.5]);
        // Block (0, 3, 0) is the nearest for +x, −y, +z.
        assert_eq!(o.order[3 * 3], 0);
        assert_eq!(o.lists.len(), 3 + 4 + 2 - 2);
        assert_eq!(o.lists.iter().map(Vec::len).sum::<usize>(), 24);
    }
}
