//! Trilinear interpolation: the one formula every renderer uses, so that
//! layouts which fetch the same eight values give the same sample.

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
    std::array::from_fn(|a| trilinear(std::array::from_fn(|n| g[n][a]), f))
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
}
