//! Gradient estimators over the 26-neighbourhood of a grid point (§3.2, §5.1).
//!
//! Both estimators read the 27 values of [`VoxelLayout::neighbourhood`]
//! (index `9(di+1) + 3(dj+1) + (dk+1)`), which the bricked layout serves
//! through the 27-case LUT. At the volume's border the neighbourhood is
//! clamped to the edge ([`clamped_neighbourhood`]); that path has a branch,
//! taken only for grid points on the outer faces.
//!
//! [`VoxelLayout::neighbourhood`]: crate::volume::VoxelLayout::neighbourhood

use crate::volume::VoxelLayout;

/// How gradients are estimated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GradientEstimator {
    /// Central differences: 6 neighbours. Fast, the default.
    #[default]
    CentralDifference,
    /// 3D Sobel-type operator over all 26 neighbours (weights 1-2-1 across
    /// the derivative axis, normalized): smoother normals on noisy CT.
    Sobel26,
}

/// Index of neighbour (di, dj, dk) ∈ {-1, 0, 1}³ in a 27-neighbourhood.
#[inline(always)]
pub const fn nb(di: i32, dj: i32, dk: i32) -> usize {
    (9 * (di + 1) + 3 * (dj + 1) + (dk + 1)) as usize
}

/// Gradient (in stored units per voxel, voxel axes) from a neighbourhood.
#[inline(always)]
pub fn gradient(n: &[u16; 27], est: GradientEstimator) -> [f32; 3] {
    let v = |i: usize| n[i] as f32;
    match est {
        GradientEstimator::CentralDifference => [
            (v(nb(1, 0, 0)) - v(nb(-1, 0, 0))) * 0.5,
            (v(nb(0, 1, 0)) - v(nb(0, -1, 0))) * 0.5,
            (v(nb(0, 0, 1)) - v(nb(0, 0, -1))) * 0.5,
        ],
        GradientEstimator::Sobel26 => {
            // Weight 2 on the axis-aligned ring, 1 on the diagonals; the
            // smoothing kernel (1 2 1)⊗(1 2 1) sums to 16, the difference
            // spans 2 voxels: divide by 32.
            let w = |a: i32| if a == 0 { 2.0f32 } else { 1.0 };
            let mut g = [0f32; 3];
            for a in -1..=1 {
                for b in -1..=1 {
                    let wab = w(a) * w(b);
                    g[0] += wab * (v(nb(1, a, b)) - v(nb(-1, a, b)));
                    g[1] += wab * (v(nb(a, 1, b)) - v(nb(a, -1, b)));
                    g[2] += wab * (v(nb(a, b, 1)) - v(nb(a, b, -1)));
                }
            }
            [g[0] / 32.0, g[1] / 32.0, g[2] / 32.0]
        }
    }
}

/// The neighbourhood with indices clamped to the volume (any grid point).
pub fn clamped_neighbourhood<L: VoxelLayout + ?Sized>(layout: &L, i: usize, j: usize, k: usize) -> [u16; 27] {
    let d = layout.dims();
    let s = layout.samples();
    let c = |v: usize, dv: i32, n: usize| (v as i64 + dv as i64).clamp(0, n as i64 - 1) as usize;
    std::array::from_fn(|n| {
        let (di, dj, dk) = ((n / 9) as i32 - 1, ((n / 3) % 3) as i32 - 1, (n % 3) as i32 - 1);
        s[layout.address(c(i, di, d[0]), c(j, dj, d[1]), c(k, dk, d[2]))]
    })
}

/// The six face neighbours `[−x, +x, −y, +y, −z, +z]` with indices clamped
/// to the volume: [`clamped_neighbourhood`]'s entries 4, 22, 10, 16, 12 and
/// 14, read without the other 21.
#[inline]
pub fn clamped_neighbours6<L: VoxelLayout + ?Sized>(layout: &L, i: usize, j: usize, k: usize) -> [u16; 6] {
    let d = layout.dims();
    let s = layout.samples();
    let (lo, hi) = (|v: usize| v.saturating_sub(1), |v: usize, n: usize| (v + 1).min(n - 1));
    [
        s[layout.address(lo(i), j, k)],
        s[layout.address(hi(i, d[0]), j, k)],
        s[layout.address(i, lo(j), k)],
        s[layout.address(i, hi(j, d[1]), k)],
        s[layout.address(i, j, lo(k))],
        s[layout.address(i, j, hi(k, d[2]))],
    ]
}

/// The gradient at any grid point, reading only what the estimator needs
/// (six face neighbours for central differences, all 26 for Sobel); equal
/// bit for bit to `gradient` of the full (LUT or clamped) neighbourhood.
#[inline(always)]
pub fn gradient_at<L: VoxelLayout + ?Sized>(layout: &L, i: usize, j: usize, k: usize, est: GradientEstimator) -> [f32; 3] {
    let d = layout.dims();
    let interior = i >= 1 && j >= 1 && k >= 1 && i + 1 < d[0] && j + 1 < d[1] && k + 1 < d[2];
    match (est, interior) {
        (GradientEstimator::CentralDifference, _) => {
            // On the faces too: 6 clamped reads, not 27 (issue 12: the
            // 27-read path, inlined, cost LIDC's soft tissue 3 % of its instructions).
            let n = if interior {
                layout.neighbours6(i, j, k)
            } else {
                clamped_neighbours6(layout, i, j, k)
            };
            let n = n.map(|v| v as f32);
            [(n[1] - n[0]) * 0.5, (n[3] - n[2]) * 0.5, (n[5] - n[4]) * 0.5]
        }
        (_, true) => gradient(&layout.neighbourhood(i, j, k), est),
        (_, false) => gradient(&clamped_neighbourhood(layout, i, j, k), est),
    }
}

/// The world-space gradient `m · g` and its squared length, in the order
/// of operations every renderer uses (so that shading and gradient opacity
/// see the same numbers in the reference and on lanes).
#[inline(always)]
pub fn world_gradient(m: &[[f32; 3]; 3], g: [f32; 3]) -> ([f32; 3], f32) {
    let n = [
        m[0][0] * g[0] + m[0][1] * g[1] + m[0][2] * g[2],
        m[1][0] * g[0] + m[1][1] * g[1] + m[1][2] * g[2],
        m[2][0] * g[0] + m[2][1] * g[1] + m[2][2] * g[2],
    ];
    (n, n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gradient_of_a_ramp_is_constant() {
        // v = 3i + 5j + 7k + 100
        let n: [u16; 27] = std::array::from_fn(|n| {
            let (i, j, k) = ((n / 9) as i32, ((n / 3) % 3) as i32, (n % 3) as i32);
            (100 + 3 * i + 5 * j + 7 * k) as u16
        });
        for est in [GradientEstimator::CentralDifference, GradientEstimator::Sobel26] {
            assert_eq!(gradient(&n, est), [3.0, 5.0, 7.0], "{est:?}");
        }
    }
}
