//! Label-aware skipping (the §5.2 idea applied to labels): macro cells of
//! [`EDGE`]³ cells, each knowing which labels its voxels hold and the CT's
//! min-max range, so the march skips the label lookups and the CT samples
//! that cannot contribute.
//!
//! A sample's lookup reads the eight voxels `base..=base + 1` of its cell
//! (`base` = the cell's lowest voxel), so macro cell `c` covers the voxels
//! `EDGE·c ..= EDGE·c + EDGE` of each axis (one voxel of overlap with the
//! next), and a sample looks in the macro cell of its `base`. Both tests are
//! exact: a label absent from a macro cell cannot be among a sample's
//! corners, and a CT sample interpolates its corners, so it lies in their
//! min-max range, where [`OpacitySat::any_visible`] says no value is
//! visible (the same argument as the renderer's §5 skipping). The image is
//! therefore the one without skipping, bit for bit.
//!
//! Built once per volume and label map ([`super::LabelScene`]); per frame
//! only the visibility of each macro cell is worked out, from its label
//! list and its CT range, so toggling a label or editing the transfer
//! function costs one pass over the macro cells (1/512 of the voxels), as
//! a transfer-function change does in the fast renderer.

use rayon::prelude::*;

use crate::transfer::visibility::OpacitySat;
use crate::volume::Volume;

/// Cells per macro-cell edge.
pub const EDGE: usize = 8;

/// Macro cells over a grid of `dims` voxels: `ceil(d / EDGE)` per axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Grid {
    pub n: [usize; 3],
}

impl Grid {
    pub fn over(dims: [usize; 3]) -> Self {
        Grid {
            n: dims.map(|d| d.div_ceil(EDGE)),
        }
    }
    fn len(&self) -> usize {
        self.n.iter().product()
    }
    /// Index of the macro cell `c`.
    #[inline(always)]
    pub fn index(&self, c: [usize; 3]) -> usize {
        c[0] + self.n[0] * (c[1] + self.n[1] * c[2])
    }
    /// The macro cell of a sample whose cell starts at voxel `base`
    /// (`-1` allowed: its upper corners are voxel 0); `None` when none of
    /// its corners is in the grid.
    #[inline(always)]
    pub fn of_base(&self, base: [i64; 3], dims: [usize; 3]) -> Option<usize> {
        let mut c = [0; 3];
        for a in 0..3 {
            if base[a] < -1 || base[a] >= dims[a] as i64 {
                return None;
            }
            c[a] = base[a].max(0) as usize / EDGE;
        }
        Some(self.index(c))
    }
    /// Voxel range (inclusive) macro cell `c` covers along an axis of `d` voxels.
    fn span(c: usize, d: usize) -> std::ops::RangeInclusive<usize> {
        EDGE * c..=(EDGE * c + EDGE).min(d - 1)
    }
    /// Runs `f(index, [x, y, z] spans)` for every macro cell, in parallel over z.
    fn for_each<T: Send>(&self, dims: [usize; 3], f: impl Fn([std::ops::RangeInclusive<usize>; 3]) -> T + Sync) -> Vec<T> {
        let n = self.n;
        (0..self.len())
            .into_par_iter()
            .map(|idx| {
                let c = [idx % n[0], idx / n[0] % n[1], idx / (n[0] * n[1])];
                f([0, 1, 2].map(|a| Self::span(c[a], dims[a])))
            })
            .collect()
    }
}

/// The labels of every macro cell of one layer, as compressed rows.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct LayerCells {
    pub grid: Grid,
    /// Labels of macro cell `m`: `labels[offsets[m]..offsets[m + 1]]`, sorted.
    offsets: Vec<u32>,
    labels: Vec<u16>,
}

impl LayerCells {
    pub fn new(dims: [usize; 3], layer: &[u16]) -> Self {
        let grid = Grid::over(dims);
        let at = |i: usize, j: usize, k: usize| layer[i + dims[0] * (j + dims[1] * k)];
        let per_cell = grid.for_each(dims, |[xs, ys, zs]| {
            let mut set = Vec::new();
            for k in zs {
                for j in ys.clone() {
                    for i in xs.clone() {
                        let v = at(i, j, k);
                        if v != 0 && !set.contains(&v) {
                            set.push(v);
                        }
                    }
                }
            }
            set.sort_unstable();
            set
        });
        let mut offsets = Vec::with_capacity(per_cell.len() + 1);
        let mut labels = Vec::new();
        offsets.push(0);
        for s in per_cell {
            labels.extend(s);
            offsets.push(labels.len() as u32);
        }
        LayerCells { grid, offsets, labels }
    }

    /// Per macro cell: holds any label `visible` says is drawn.
    pub fn visible(&self, visible: impl Fn(u16) -> bool) -> Vec<bool> {
        self.offsets
            .windows(2)
            .map(|w| self.labels[w[0] as usize..w[1] as usize].iter().any(|&l| visible(l)))
            .collect()
    }
}

/// The CT's stored min-max range of every macro cell.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct CtCells {
    pub grid: Grid,
    ranges: Vec<(u16, u16)>,
}

impl CtCells {
    pub fn new(v: &Volume) -> Self {
        // The CT's cells start at voxels 0..=d-2 (`ray::locate`).
        let dims = v.dims();
        let grid = Grid::over(dims.map(|d| d - 1));
        let ranges = grid.for_each(dims, |[xs, ys, zs]| {
            let (mut lo, mut hi) = (u16::MAX, 0);
            for k in zs {
                for j in ys.clone() {
                    let row = v.index(*xs.start(), j, k);
                    for &s in &v.data()[row..=row + (xs.end() - xs.start())] {
                        lo = lo.min(s);
                        hi = hi.max(s);
                    }
                }
            }
            (lo, hi)
        });
        CtCells { grid, ranges }
    }

    /// Per macro cell: could any of its samples be visible.
    pub fn visible(&self, sat: &OpacitySat) -> Vec<bool> {
        self.ranges.iter().map(|&(lo, hi)| sat.any_visible(lo, hi)).collect()
    }
}
