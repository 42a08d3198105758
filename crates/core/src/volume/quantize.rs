//! Stored values ↔ data values: the [`ValueMapping`], and the quantizer that
//! chooses one for real-valued samples (§3.1: the volume keeps one 16-bit
//! sample per voxel, whatever the input type).
//!
//! The one rule every front end uses for floats and integers wider than 16
//! bits ([`Volume::from_f64_values`](super::Volume::from_f64_values), the
//! file loaders, the Python bindings): a [`RangeScan`] over the values finds
//! the finite range and whether every finite value is an integer; its
//! [`Quantizer`] then holds the [`ValueMapping`] and gives each sample its
//! stored value. Integral data spanning at most 65536 values are stored
//! exactly (offset = min, scale = 1); anything else is spread linearly over
//! `[min, max]`. NaN and ±inf are stored as 0 (the minimum).
//!
//! Split in two so that a loader can scan data it streams (a file read
//! twice, slices scanned in parallel and [`RangeScan::merge`]d) without
//! holding an `f64` copy of the volume.

/// `data value = stored * scale + offset`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ValueMapping {
    pub scale: f64,
    pub offset: f64,
}

impl ValueMapping {
    /// Unsigned data stored as is.
    pub const IDENTITY: ValueMapping = ValueMapping { scale: 1.0, offset: 0.0 };
    /// Signed 16-bit data (CT in HU): stored = value + 32768.
    pub const SIGNED16: ValueMapping = ValueMapping {
        scale: 1.0,
        offset: -32768.0,
    };
    pub fn to_value(&self, stored: f64) -> f64 {
        stored * self.scale + self.offset
    }
    pub fn to_stored(&self, value: f64) -> f64 {
        (value - self.offset) / self.scale
    }
}

/// Finite range of the values seen so far, and whether all of them are integers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RangeScan {
    lo: f64,
    hi: f64,
    integral: bool,
}

/// Stored values for the mapping a [`RangeScan`] chose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quantizer {
    mapping: ValueMapping,
}

impl Default for RangeScan {
    fn default() -> Self {
        Self::new()
    }
}

impl RangeScan {
    /// A scan that has seen nothing (it finishes as the identity on 0).
    pub fn new() -> Self {
        RangeScan {
            lo: f64::INFINITY,
            hi: f64::NEG_INFINITY,
            integral: true,
        }
    }

    /// The quantizer for `values`, scanned in order.
    pub fn scan(values: impl IntoIterator<Item = f64>) -> Quantizer {
        let mut s = Self::new();
        values.into_iter().for_each(|v| s.push(v));
        s.finish()
    }

    /// Adds one value; NaN and ±inf take no part in the range.
    #[inline]
    pub fn push(&mut self, v: f64) {
        if v.is_finite() {
            self.lo = self.lo.min(v);
            self.hi = self.hi.max(v);
            self.integral &= v.fract() == 0.0;
        }
    }

    /// This scan followed by `later` (the values `later` saw come after).
    pub fn merge(&self, later: &RangeScan) -> RangeScan {
        RangeScan {
            lo: self.lo.min(later.lo),
            hi: self.hi.max(later.hi),
            integral: self.integral && later.integral,
        }
    }

    /// The mapping for the values seen (see the module doc).
    pub fn finish(&self) -> Quantizer {
        let (lo, hi) = if self.lo.is_finite() { (self.lo, self.hi) } else { (0.0, 0.0) };
        let mapping = if self.integral && hi - lo <= 65535.0 {
            ValueMapping { scale: 1.0, offset: lo }
        } else {
            let scale = if hi > lo { (hi - lo) / 65535.0 } else { 1.0 };
            ValueMapping { scale, offset: lo }
        };
        Quantizer { mapping }
    }
}

impl Quantizer {
    pub fn mapping(&self) -> ValueMapping {
        self.mapping
    }

    /// The stored value of `v`: rounded to the nearest step and clamped;
    /// NaN and ±inf give 0 (the minimum).
    #[inline]
    pub fn stored(&self, v: f64) -> u16 {
        if v.is_finite() {
            self.mapping.to_stored(v).round().clamp(0.0, 65535.0) as u16
        } else {
            0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `Volume::from_f64_values` as it was before the quantizer existed
    /// (verbatim, over a slice), kept as the oracle.
    fn before(data: &[f64]) -> (ValueMapping, Vec<u16>) {
        let finite = data.iter().copied().filter(|v| v.is_finite());
        let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
        let (lo, hi) = if lo.is_finite() { (lo, hi) } else { (0.0, 0.0) };
        let integral = data.iter().all(|v| !v.is_finite() || v.fract() == 0.0);
        let mapping = if integral && hi - lo <= 65535.0 {
            ValueMapping { scale: 1.0, offset: lo }
        } else {
            let scale = if hi > lo { (hi - lo) / 65535.0 } else { 1.0 };
            ValueMapping { scale, offset: lo }
        };
        let stored = data
            .iter()
            .map(|&v| {
                if v.is_finite() {
                    mapping.to_stored(v).round().clamp(0.0, 65535.0) as u16
                } else {
                    0
                }
            })
            .collect();
        (mapping, stored)
    }

    #[test]
    fn scan_matches_the_rule_before_it_and_merges_in_order() {
        let cases: Vec<Vec<f64>> = vec![
            vec![0.0, 0.5, 1.0, 0.25, 0.75, 0.1, 0.2, 0.3],
            vec![-70000.0, -69990.0, -68000.0, -68000.0, -68000.0, -68000.0, -68000.0, -65000.0],
            vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1.0, 2.0, 3.0, -0.0, 0.0],
            vec![f64::NAN; 8],
            vec![7.0; 8],
            vec![-1e300, 1e300, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0],
            vec![0.0, 65535.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
            vec![0.0, 65536.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
            vec![-0.0, -0.0, -0.0, -0.0, -0.0, -0.0, -0.0, 1.5],
        ];
        let bits = |m: ValueMapping| (m.scale.to_bits(), m.offset.to_bits());
        for values in cases {
            let (mapping, stored) = before(&values);
            let q = RangeScan::scan(values.iter().copied());
            assert_eq!(bits(q.mapping()), bits(mapping), "{values:?}");
            assert_eq!(values.iter().map(|&v| q.stored(v)).collect::<Vec<_>>(), stored, "{values:?}");
            // Scans of parts, merged in order, find the same mapping.
            for cut in 0..=values.len() {
                let (mut a, mut b) = (RangeScan::new(), RangeScan::new());
                values[..cut].iter().for_each(|&v| a.push(v));
                values[cut..].iter().for_each(|&v| b.push(v));
                assert_eq!(bits(a.merge(&b).finish().mapping()), bits(mapping), "{values:?} cut {cut}");
            }
        }
    }
}
