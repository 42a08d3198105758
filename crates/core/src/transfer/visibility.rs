//! "Is any value in [lo, hi] visible?" in one lookup (paper §5.2, after
//! Lacroute & Levoy): a summed-area (prefix-count) table of the opacity
//! transfer function over stored values.
//!
//! Visible means a transfer-function opacity > 0 at the entry, before the
//! correction for the sample distance: a superset of what the point kernels
//! composite (a corrected opacity > 0; a tiny opacity's correction can
//! round to 0), and exactly what pre-integrated segments can make visible
//! (`preintegrated.rs` derives an extinction > 0 from no other entries).
//! Skipping a superset's complement skips only transparent samples, so
//! both stay exact. An interpolated value in `[lo, hi]` is classified by a
//! table entry in `[index(lo), index(hi)]`, so the test holds for every
//! sample whose cell's voxels lie in the range.

use super::ClassificationTable;

/// Prefix counts of visible table entries.
#[derive(Clone, Debug)]
pub struct OpacitySat {
    lo: i32,
    /// `prefix[n]` = number of visible entries among the first n.
    prefix: Vec<u32>,
    revision: u64,
}

impl OpacitySat {
    pub fn new(table: &ClassificationTable) -> Self {
        let mut prefix = Vec::with_capacity(table.entries().len() + 1);
        let mut c = 0u32;
        prefix.push(0);
        for &a in table.raw_alphas() {
            c += (a > 0.0) as u32;
            prefix.push(c);
        }
        OpacitySat {
            lo: table.lo(),
            prefix,
            revision: table.revision(),
        }
    }

    /// Whether any stored value in `[lo, hi]` classifies as visible
    /// (`lo > hi`: an empty range, never visible).
    #[inline]
    pub fn any_visible(&self, lo: u16, hi: u16) -> bool {
        if lo > hi {
            return false;
        }
        let n = self.prefix.len() as i32 - 1;
        let a = (lo as i32 - self.lo).clamp(0, n - 1) as usize;
        let b = (hi as i32 - self.lo).clamp(0, n - 1) as usize;
        self.prefix[b + 1] > self.prefix[a]
    }

    /// Stored value of table entry 0.
    pub fn lo(&self) -> i32 {
        self.lo
    }
    /// `prefix[n]`: visible entries among the first `n`.
    pub fn prefix(&self) -> &[u32] {
        &self.prefix
    }
    /// Revision of the transfer function it was built from.
    pub fn revision(&self) -> u64 {
        self.revision
    }
    pub fn size_bytes(&self) -> usize {
        self.prefix.len() * 4
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transfer::TransferFunction;
    use crate::volume::ValueMapping;

    #[test]
    fn window_edges_are_exact() {
        // Visible only at stored value 100 exactly (piecewise-linear spike).
        let tf = TransferFunction::new(vec![(0.0, [1.0; 3])], vec![(99.0, 0.0), (100.0, 0.5), (101.0, 0.0)], 1.0).unwrap();
        let table = ClassificationTable::for_range(&tf, ValueMapping::IDENTITY, 0, 300, 0.5);
        let sat = OpacitySat::new(&table);
        assert!(sat.any_visible(100, 100));
        assert!(sat.any_visible(0, 100));
        assert!(sat.any_visible(100, 300));
        assert!(!sat.any_visible(0, 99));
        assert!(!sat.any_visible(101, 300));
        assert!(!sat.any_visible(5, 4));
        // Brute force over all ranges of a coarse grid.
        for lo in (0..300).step_by(7) {
            for hi in (lo..300).step_by(11) {
                let want = (lo..=hi).any(|v| table.raw_alpha(v as f32) > 0.0);
                assert_eq!(sat.any_visible(lo, hi), want, "{lo}..{hi}");
            }
        }
    }

    #[test]
    fn a_tiny_opacity_is_visible_to_segments_though_its_point_sample_is_clear() {
        // 1e-16 at half a unit distance: (1 − a)^0.5 rounds to 1 in f64.
        let tf = TransferFunction::new(vec![(0.0, [1.0; 3])], vec![(0.0, 0.0), (50.0, 1e-16), (100.0, 0.0)], 1.0).unwrap();
        let table = ClassificationTable::for_range(&tf, ValueMapping::IDENTITY, 0, 100, 0.5);
        assert_eq!(table.classify(50.0)[3], 0.0);
        let pi = super::super::preintegrated::PreIntegrated::for_range(&tf, ValueMapping::IDENTITY, 0, 100);
        assert!(pi.segment(40.0, 60.0, 0.5)[3] > 0.0);
        assert!(OpacitySat::new(&table).any_visible(45, 55));
    }
}
