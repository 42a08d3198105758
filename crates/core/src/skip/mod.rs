//! Skipping what the transfer function makes invisible (paper §5.2–5.3).
//!
//! * [`NodeVisibility`]: every node of every block's min-max octree,
//!   classified through the opacity SAT — one bit per node (the linearized
//!   octree bit encoding; we store every level in full, 585 bits = 74 bytes
//!   per block, instead of the paper's hierarchy-compressed 66: a fixed
//!   offset per node makes the per-sample test one load, and the 8 bytes
//!   don't matter). Rebuilt whenever the classification changes: a few
//!   milliseconds for a 512³ volume.
//! * [`InvisibilityCache`]: one bit per cell, set the first time a ray finds
//!   the cell invisible (§5.3); cleared when the classification changes, so
//!   it fills up again as the user looks around.
//!
//! Skipping is exact: only samples whose cell's eight voxels lie in a range
//! with no visible value are skipped, and such samples add nothing to the
//! composite (they are not even shaded in the reference). So every switch
//! combination renders the reference image bit for bit — in `Composite`
//! mode. MIP, MinIP and average read every sample; there, skipping is off.

pub mod entry;

use std::sync::atomic::{AtomicU64, Ordering};

use rayon::prelude::*;

use crate::memory::{self, OutOfMemory};
use crate::transfer::visibility::OpacitySat;
use crate::volume::minmax::MinMaxOctree;

/// Which acceleration structures a frame uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AccelSettings {
    /// Jump over fully transparent blocks (block-granularity min/max).
    pub skip_blocks: bool,
    /// Jump over transparent min-max octree nodes inside visible blocks.
    pub skip_octree: bool,
    /// Cell invisibility cache (§5.3).
    pub invisibility_cache: bool,
    /// Gradient caching (§5.1).
    pub gradient_cache: GradientCache,
    /// Start rays at the entry-point buffer's depth (orthographic views, §5.2),
    /// at the granularity of the node levels skipped above.
    pub entry_points: bool,
}

/// Where gradients are cached (paper Figure 6).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GradientCache {
    /// Eight gradients estimated for every shaded sample.
    None,
    /// The eight corner gradients of the current cell, reused while the ray stays in it.
    Cell,
    /// One gradient per grid point of the current block, per worker (§5.1);
    /// falls back to `Cell` for ray-by-ray traversal.
    #[default]
    Block,
}

impl Default for AccelSettings {
    fn default() -> Self {
        Self::ALL
    }
}

impl AccelSettings {
    pub const ALL: AccelSettings = AccelSettings {
        skip_blocks: true,
        skip_octree: true,
        invisibility_cache: true,
        gradient_cache: GradientCache::Block,
        entry_points: true,
    };
    pub const NONE: AccelSettings = AccelSettings {
        skip_blocks: false,
        skip_octree: false,
        invisibility_cache: false,
        gradient_cache: GradientCache::None,
        entry_points: false,
    };
}

/// One visibility bit per octree node of every block.
#[derive(Clone, Debug)]
pub struct NodeVisibility {
    nodes_per_block: usize,
    bits: Vec<u64>,
}

impl NodeVisibility {
    /// Classifies every node of `octree` with `sat`; [`OutOfMemory`] when
    /// the bits cannot be allocated.
    pub fn classify(octree: &MinMaxOctree, sat: &OpacitySat, blocks: usize) -> Result<Self, OutOfMemory> {
        let npb = octree.nodes_per_block();
        let words_per_block = npb.div_ceil(64);
        let mut bits = memory::zeroed(words_per_block * blocks, || format!("the node visibility of {blocks} bricks"))?;
        bits.par_chunks_mut(words_per_block).enumerate().for_each(|(b, w)| {
            for n in 0..npb {
                let [lo, hi] = octree.range(b, n);
                if sat.any_visible(lo, hi) {
                    w[n / 64] |= 1 << (n % 64);
                }
            }
        });
        Ok(NodeVisibility {
            nodes_per_block: words_per_block * 64,
            bits,
        })
    }

    /// Whether node `node` (level-major index) of `block` may hold a visible sample.
    #[inline(always)]
    pub fn visible(&self, block: usize, node: usize) -> bool {
        let n = block * self.nodes_per_block + node;
        self.bits[n / 64] >> (n % 64) & 1 == 1
    }

    pub fn size_bytes(&self) -> usize {
        self.bits.len() * 8
    }
    /// Bits per block (node `n` of block `b` is bit `b · nodes_per_block + n`).
    pub fn nodes_per_block(&self) -> usize {
        self.nodes_per_block
    }
    /// The visibility bits, 64 per word, least significant first.
    pub fn words(&self) -> &[u64] {
        &self.bits
    }
}

/// One bit per cell, addressed like the samples of the bricked layout (so a
/// block's bits are contiguous: 4 KiB for a 32³ block). Set bits are final
/// until [`InvisibilityCache::clear`]; workers set them with a relaxed atomic
/// OR, which needs no lock and loses nothing.
#[derive(Debug)]
pub struct InvisibilityCache {
    bits: Vec<AtomicU64>,
}

impl InvisibilityCache {
    /// A cache for `cells` cell addresses, all unknown; [`OutOfMemory`]
    /// when its bits cannot be allocated.
    pub fn new(cells: usize) -> Result<Self, OutOfMemory> {
        Ok(InvisibilityCache {
            bits: memory::zeroed(cells.div_ceil(64), || format!("the invisibility cache of {cells} cells"))?,
        })
    }
    #[inline(always)]
    pub fn is_invisible(&self, address: usize) -> bool {
        self.bits[address / 64].load(Ordering::Relaxed) >> (address % 64) & 1 == 1
    }
    #[inline(always)]
    pub fn mark_invisible(&self, address: usize) {
        self.bits[address / 64].fetch_or(1 << (address % 64), Ordering::Relaxed);
    }
    /// Forgets everything (the classification changed).
    pub fn clear(&self) {
        self.bits.par_iter().for_each(|w| w.store(0, Ordering::Relaxed));
    }
    /// Cells currently known invisible.
    pub fn count(&self) -> u64 {
        self.bits.iter().map(|w| w.load(Ordering::Relaxed).count_ones() as u64).sum()
    }
    pub fn size_bytes(&self) -> usize {
        self.bits.len() * 8
    }
}
