//! Trilinear interpolation: the one formula every renderer uses, so that
//! layouts which fetch the same eight values give the same sample; and
//! nearest-neighbour sampling ([`Interpolation::Nearest`]) as the same
//! formula at snapped fractions.
//!
//! Nearest snaps each cell fraction to 0 or 1 (`f >= 0.5` → 1: halfway
//! rounds up) and then interpolates as usual. Stored values are integers
//! below 2¹⁶, so `a + (b - a)·1 = b` and `a + (b - a)·0 = a` are exact in
//! `f32`: the sample is the nearest voxel's value exactly. Gradients go
//! through the same formula, so they are the nearest voxel's corner
//! gradient to within one rounding per axis, as in the reference. The
//! scalar march takes nearest as a const parameter; nearest frames run the
//! scalar kernel at every kernel level (the lanes stay linear-only, so
//! they test nothing for it). The sample is still one of the cell's eight
//! values, inside the cell's min-max range, so every §5 skipping structure
//! stays exact.

/// Trilinear interpolation of the 8 corners `c` (corner n at
/// `(n&1, n>>1&1, n>>2&1)`) at fractions `f` ∈ [0, 1]³.
#[inline(always)]
pub fn trilinear(c: [f32; 8], f: [f32; 3]) -> f32 {
    let x00 = c[0] + (c[1] - c[0]) * f[0];
    let x10 = c[2] + (c[3] - c[2]) * f[0];
    let x01 = c[4] + (c[5] - c[4]) * f[0];
    let x11 = c[6] + (c[7] - c[6]) * f[0];
    let y0 = x00 + (x10 - x00) * f[1];
    let y1 = x01 + (x11 - x01) * f[1];
    y0 + (y1 - y0) * f[2]
}

/// Trilinear interpolation of 8 corner gradients.
#[inline(always)]
pub fn trilinear3(g: &[[f32; 3]; 8], f: [f32; 3]) -> [f32; 3] {
    // Spelled out: nested `array::from_fn` went out of line through its
    // fallible path in the scalar march (issue 12, 181 M instructions on
    // the 128³ soft-tissue run). Same arithmetic.
    let axis = |a: usize| trilinear([g[0][a], g[1][a], g[2][a], g[3][a], g[4][a], g[5][a], g[6][a], g[7][a]], f);
    [axis(0), axis(1), axis(2)]
}

/// How samples are reconstructed between voxels.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Interpolation {
    /// Trilinear (the paper's, VTK's `LINEAR_INTERPOLATION`).
    #[default]
    Linear,
    /// The nearest voxel's value: true voxels, as VTK's `NEAREST_INTERPOLATION`.
    Nearest,
}

/// Fraction `f` ∈ [0, 1] snapped to the nearest corner (0 or 1; 0.5 → 1).
#[inline(always)]
pub fn snap(f: f32) -> f32 {
    if f >= 0.5 {
        1.0
    } else {
        0.0
    }
}

/// The fractions a sample at cell fractions `f` interpolates at.
#[inline(always)]
pub fn fractions(f: [f32; 3], nearest: bool) -> [f32; 3] {
    if nearest {
        f.map(snap)
    } else {
        f
    }
}

/// Widens 8 stored values.
#[inline(always)]
pub fn widen(c: [u16; 8]) -> [f32; 8] {
    c.map(|v| v as f32)
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn trilinear_of_a_ramp_is_exact() {
        // v = 2x + 3y + 5z + 7 at the corners of a unit cell.
        let c: [f32; 8] = std::array::from_fn(|n| 7.0 + 2.0 * (n & 1) as f32 + 3.0 * (n >> 1 & 1) as f32 + 5.0 * (n >> 2 & 1) as f32);
        for f in [[0.25, 0.5, 0.75], [0.0, 1.0, 0.125], [0.5, 0.5, 0.5]] {
            assert_eq!(trilinear(c, f), 7.0 + 2.0 * f[0] + 3.0 * f[1] + 5.0 * f[2]);
        }
    }

    #[test]
    fn snapped_fractions_give_the_nearest_corner_exactly() {
        // Extreme stored values: the exactness argument needs b - a exact.
        let c: [f32; 8] = [0.0, 65535.0, 1.0, 65534.0, 32768.0, 7.0, 12345.0, 54321.0];
        for n in 0..8 {
            for (lo, hi) in [(0.0, 0.5), (0.4999, 0.75), (0.25, 0.999)] {
                let f: [f32; 3] = std::array::from_fn(|a| if n >> a & 1 == 1 { hi } else { lo });
                assert_eq!(trilinear(c, fractions(f, true)), c[n], "corner {n} at {f:?}");
            }
        }
        assert_eq!(fractions([0.3, 0.5, 0.7], false), [0.3, 0.5, 0.7]);
    }
}
