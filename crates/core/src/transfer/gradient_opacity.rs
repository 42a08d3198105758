//! Gradient opacity (VTK's `vtkVolumeProperty::SetGradientOpacity`): a
//! sample's opacity is multiplied by a function of its gradient magnitude,
//! so homogeneous regions fade and boundaries stand out.
//!
//! **Semantics.** The magnitude is that of the world-space gradient in the
//! data's value units per millimetre (HU/mm for CT): the voxel-space
//! gradient of the stored values (the same one shading uses, trilinearly
//! interpolated from the cell corners, [`crate::shading::gradient`]) mapped
//! through `normal_from_gradient` (the inverse transpose of the voxel→world
//! map) and scaled by the value mapping's `|scale|`. As in VTK's GPU ray
//! caster the factor multiplies the opacity after the correction for the
//! sample distance: `α = α'(v) · g(|∇v|)`.
//!
//! **The table.** Per sample the function is one table read: `TABLE_SIZE`
//! entries over magnitudes `[0, m_max]` (`m_max` the last control point),
//! entry `i` the function at `i · m_max / (TABLE_SIZE − 1)`, looked up at
//! the nearest entry and clamped beyond `m_max` (where the function is
//! constant). Error bound: for a function with largest slope `L` (factor
//! per value unit per mm) the table differs from the piecewise-linear
//! function by at most `L · m_max / (2 (TABLE_SIZE − 1))`; with 4096
//! entries that is 1.2·10⁻⁴ for a ramp over the whole range, below one
//! 8-bit level. The reference uses the same table, so the fast renderers
//! stay bit-exact with it.
//!
//! **Acceleration stays exact.** Factors are in [0, 1], so a sample's
//! opacity can only fall: every structure that skips what the scalar
//! opacity makes invisible (§5.2–5.3: block and octree skipping, the cell
//! invisibility cache, entry points) skips nothing that could be seen.

use super::TransferFunction;
use crate::volume::ValueMapping;

/// Entries of the baked table.
pub const TABLE_SIZE: usize = 4096;

/// A transfer function's gradient opacity baked for one volume.
#[derive(Clone, Debug, PartialEq)]
pub struct GradientOpacityTable {
    /// Entries per (stored unit per mm) of magnitude.
    scale: f32,
    entries: Vec<f32>,
}

impl GradientOpacityTable {
    /// The table of `tf`'s gradient opacity for a volume stored through
    /// `mapping`, or `None` when the function lowers no opacity (absent,
    /// or 1 everywhere): the frame then skips it entirely.
    pub fn new(tf: &TransferFunction, mapping: ValueMapping) -> Option<Self> {
        if !tf.has_gradient_opacity() {
            return None;
        }
        let points = tf.gradient_opacities();
        let m_max = points[points.len() - 1].0;
        if m_max <= 0.0 {
            // One magnitude: the function is a constant.
            return Some(GradientOpacityTable {
                scale: 0.0,
                entries: vec![points[points.len() - 1].1],
            });
        }
        let step = m_max / (TABLE_SIZE - 1) as f64;
        let entries = (0..TABLE_SIZE).map(|i| tf.gradient_opacity(i as f64 * step)).collect();
        // Magnitudes arrive in stored units per mm: value = |scale| · stored.
        let scale = (mapping.scale.abs() / step) as f32;
        Some(GradientOpacityTable { scale, entries })
    }

    /// The factor for a world-space gradient of squared length `len2`
    /// (stored units per mm, squared).
    #[inline(always)]
    pub fn factor(&self, len2: f32) -> f32 {
        self.entries[self.index(len2)]
    }

    /// Table index for a squared magnitude: nearest entry, clamped (in
    /// floating point before the conversion, as the lanes do it).
    #[inline(always)]
    pub fn index(&self, len2: f32) -> usize {
        (len2.sqrt() * self.scale + 0.5).min(self.last()) as usize
    }

    /// The last index, as a float.
    #[inline(always)]
    pub fn last(&self) -> f32 {
        (self.entries.len() - 1) as f32
    }

    pub fn entries(&self) -> &[f32] {
        &self.entries
    }
    /// Entries per stored unit per mm of magnitude.
    pub fn scale(&self) -> f32 {
        self.scale
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tf(points: Vec<(f64, f32)>) -> TransferFunction {
        TransferFunction::new(vec![(0.0, [1.0; 3])], vec![(0.0, 1.0)], 1.0)
            .unwrap()
            .with_gradient_opacity(points)
            .unwrap()
    }

    #[test]
    fn all_ones_or_absent_is_no_table() {
        assert!(GradientOpacityTable::new(&tf(vec![]), ValueMapping::IDENTITY).is_none());
        assert!(GradientOpacityTable::new(&tf(vec![(0.0, 1.0), (255.0, 1.0)]), ValueMapping::IDENTITY).is_none());
    }

    #[test]
    fn table_is_within_its_stated_bound_of_the_function() {
        // A ramp 0 → 1 over [10, 110] HU/mm, stored with scale 2 (values = 2 · stored).
        let t = tf(vec![(0.0, 0.0), (10.0, 0.0), (110.0, 1.0), (200.0, 1.0)]);
        let mapping = ValueMapping { scale: 2.0, offset: 0.0 };
        let table = GradientOpacityTable::new(&t, mapping).unwrap();
        let slope = 1.0 / 100.0;
        let bound = slope * 200.0 / (2.0 * (TABLE_SIZE - 1) as f64) + 1e-6;
        for k in 0..5000 {
            let stored_mag = k as f32 * 0.03; // 0 … 150 stored/mm = 0 … 300 HU/mm
            let want = t.gradient_opacity(2.0 * stored_mag as f64) as f64;
            let got = table.factor(stored_mag * stored_mag) as f64;
            assert!((got - want).abs() <= bound, "at {stored_mag}: {got} vs {want}");
        }
        assert_eq!(table.factor(1e12), 1.0);
        assert_eq!(table.factor(0.0), 0.0);
    }

    #[test]
    fn bad_points_are_refused() {
        let base = || TransferFunction::new(vec![(0.0, [1.0; 3])], vec![(0.0, 1.0)], 1.0).unwrap();
        assert!(base().with_gradient_opacity(vec![(-1.0, 0.5)]).is_err());
        assert!(base().with_gradient_opacity(vec![(5.0, 0.5), (1.0, 0.5)]).is_err());
        assert!(base().with_gradient_opacity(vec![(5.0, 1.5)]).is_err());
        assert!(base().with_gradient_opacity(vec![(f64::NAN, 0.5)]).is_err());
    }
}
