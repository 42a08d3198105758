//! Compositing along a ray: front-to-back "over" with early ray termination,
//! and the projection modes MIP, MinIP and average.
//!
//! The accumulator is four `f32`: premultiplied RGBA for `Composite`; for
//! the projections `[extreme or sum, count, 0, 0]` of the interpolated
//! stored value, classified once at the end of the ray (with the opacity
//! *not* corrected for the sample distance, as VTK's MIP does).

use crate::transfer::ClassificationTable;

/// How samples along a ray combine.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BlendMode {
    /// Front-to-back emission-absorption ("over").
    #[default]
    Composite,
    /// Maximum intensity projection.
    #[serde(alias = "maximum")]
    Mip,
    /// Minimum intensity projection.
    #[serde(alias = "minimum")]
    MinIp,
    /// Mean value along the ray.
    Average,
}

// Names (`composite`, `mip`, …) are parsed in `settings`, with the other front-end names;
// the serde aliases above are the same aliases (a test there checks both agree).

/// Early ray termination: stop once accumulated opacity reaches `threshold`.
/// A threshold of 1.0 (or more) switches it off.
#[inline(always)]
pub fn terminated(alpha: f32, threshold: f32) -> bool {
    threshold < 1.0 && alpha >= threshold
}

/// The initial accumulator of a ray.
#[inline(always)]
pub fn initial(mode: BlendMode) -> [f32; 4] {
    match mode {
        BlendMode::MinIp => [f32::INFINITY, 0.0, 0.0, 0.0],
        BlendMode::Mip => [f32::NEG_INFINITY, 0.0, 0.0, 0.0],
        _ => [0.0; 4],
    }
}

/// One "over" step: `acc += (1 - acc.a) · α · (rgb, 1)`.
#[inline(always)]
pub fn over(acc: &mut [f32; 4], rgb: [f32; 3], alpha: f32) {
    let w = (1.0 - acc[3]) * alpha;
    acc[0] += w * rgb[0];
    acc[1] += w * rgb[1];
    acc[2] += w * rgb[2];
    acc[3] += w;
}

/// One projection step for MIP / MinIP / average.
#[inline(always)]
pub fn project(acc: &mut [f32; 4], value: f32, mode: BlendMode) {
    match mode {
        BlendMode::Mip => acc[0] = acc[0].max(value),
        BlendMode::MinIp => acc[0] = acc[0].min(value),
        _ => acc[0] += value,
    }
    acc[1] += 1.0;
}

/// Premultiplied RGBA of a finished ray.
#[inline]
pub fn finish(acc: [f32; 4], mode: BlendMode, table: &ClassificationTable) -> [f32; 4] {
    match mode {
        BlendMode::Composite => acc,
        _ => {
            if acc[1] == 0.0 {
                return [0.0; 4];
            }
            let v = if mode == BlendMode::Average { acc[0] / acc[1] } else { acc[0] };
            let c = table.classify(v);
            let a = table.raw_alpha(v);
            [c[0] * a, c[1] * a, c[2] * a, a]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn ert_threshold_one_is_off() {
        assert!(!terminated(1.0, 1.0));
        assert!(terminated(0.99, 0.99));
        assert!(!terminated(0.98, 0.99));
    }
    #[test]
    fn over_accumulates() {
        let mut a = [0.0; 4];
        over(&mut a, [1.0, 0.0, 0.0], 0.5);
        over(&mut a, [0.0, 1.0, 0.0], 0.5);
        assert_eq!(a, [0.5, 0.25, 0.0, 0.75]);
    }
}
