//! Branch-free neighbour addressing in a bricked layout (paper §3.2).
//!
//! A resample position's cell (i, j, k) needs its 7 trilinear neighbours; a
//! grid point's gradient needs its 26 neighbours. In a bricked layout some of
//! them lie in the next (or previous) brick. Instead of an if-else per access
//! the paper classifies the position by bit operations into one of 8 (resp.
//! 27) cases and reads the neighbours' address offsets from a table shared by
//! all bricks.
//!
//! **Departure from the paper, eq. (1).** As printed, the index is
//! `(i' + j' + k') >> min(Nx, Ny, Nz)`: for cubic bricks this *sums* the axis
//! terms, so "x crosses" and "y crosses" both give index 1 and the 8 cases
//! collapse to 4 (0, 1, 2, 3 crossings). We weight the axes instead:
//! `index = (i' >> Nx) | (j' >> Ny) << 1 | (k' >> Nz) << 2`, which is exact
//! for any (also non-cubic) power-of-two brick and still branch-free.
//!
//! Eq. (2) as printed reads `... | 1 + 1`; in C precedence that is `| 2`, but
//! the text ("the previous subtraction is undone by a disjunction with 1, then
//! we add 1") means `(x | 1) + 1`, which is what we compute. The ternary digit
//! per axis is then 0 for a position inside the brick, 1 for the last
//! position (B-1) and 2 for the first (0).

use super::brick::BrickShape;
use super::grid::AddressSteps;

/// Address offsets of the 7 trilinear neighbours for each of the 8 cases.
/// Neighbour `n` (1..=7) is `(i + (n&1), j + (n>>1 & 1), k + (n>>2 & 1))`;
/// entry `[case][n - 1]`.
pub type Lut8 = [[isize; 7]; 8];
/// Address offsets of the 27 neighbours `(di, dj, dk) ∈ {-1,0,1}³` for each
/// of the 27 cases; neighbour index `9(di+1) + 3(dj+1) + (dk+1)`.
pub type Lut27 = [[isize; 27]; 27];

/// Equation (1), axis-weighted (see the module doc).
#[inline(always)]
pub fn case8(i: usize, j: usize, k: usize, log2: [u32; 3]) -> usize {
    let bx = 1usize << log2[0];
    let by = 1usize << log2[1];
    let bz = 1usize << log2[2];
    let ip = ((i & (bx - 1)) + 1) & !(bx - 1);
    let jp = ((j & (by - 1)) + 1) & !(by - 1);
    let kp = ((k & (bz - 1)) + 1) & !(bz - 1);
    (ip >> log2[0]) | ((jp >> log2[1]) << 1) | ((kp >> log2[2]) << 2)
}

/// Equation (2): ternary digit per axis (0 inside, 1 last, 2 first).
#[inline(always)]
pub fn case27(i: usize, j: usize, k: usize, log2: [u32; 3]) -> usize {
    #[inline(always)]
    fn digit(v: usize, n: u32) -> usize {
        let b = 1usize << n;
        // wrapping_sub: local 0 maps to all ones, masked to 2B-1.
        let t = (((v & (b - 1)).wrapping_sub(1) & (2 * b - 1)) | 1) + 1;
        t >> n
    }
    9 * digit(i, log2[0]) + 3 * digit(j, log2[1]) + digit(k, log2[2])
}

/// The naive classification eq. (1) replaces: does the +1 neighbour on each
/// axis leave the brick? (Spec for tests.)
pub fn case8_naive(i: usize, j: usize, k: usize, shape: BrickShape) -> usize {
    let b = shape.dims();
    let x = (i % b[0] == b[0] - 1) as usize;
    let y = (j % b[1] == b[1] - 1) as usize;
    let z = (k % b[2] == b[2] - 1) as usize;
    x | (y << 1) | (z << 2)
}

/// The naive classification eq. (2) replaces. (Spec for tests.)
pub fn case27_naive(i: usize, j: usize, k: usize, shape: BrickShape) -> usize {
    let b = shape.dims();
    let d = |v: usize, b: usize| {
        if v.is_multiple_of(b) {
            2
        } else if v % b == b - 1 {
            1
        } else {
            0
        }
    };
    9 * d(i, b[0]) + 3 * d(j, b[1]) + d(k, b[2])
}

/// Builds the 8-case table from a grid's address steps
/// ([`BrickGrid::steps`](super::grid::BrickGrid::steps)).
pub fn build_lut8(s: AddressSteps) -> Lut8 {
    let mut lut = [[0isize; 7]; 8];
    for case in 0..8 {
        for n in 1..8 {
            let mut off = 0;
            for a in 0..3 {
                if n >> a & 1 == 1 {
                    off += if case >> a & 1 == 1 { s.cross[a] } else { s.inner[a] };
                }
            }
            lut[case][n - 1] = off;
        }
    }
    lut
}

/// Builds the 27-case table from a grid's address steps.
pub fn build_lut27(s: AddressSteps) -> Lut27 {
    let mut lut = [[0isize; 27]; 27];
    for case in 0..27 {
        let digits = [case / 9, (case / 3) % 3, case % 3];
        for n in 0..27 {
            let d = [n / 9, (n / 3) % 3, n % 3];
            let mut off = 0;
            for a in 0..3 {
                off += match (d[a], digits[a]) {
                    (1, _) => 0,
                    (2, 1) => s.cross[a],  // +1 from the last position
                    (2, _) => s.inner[a],  // +1 inside
                    (0, 2) => -s.cross[a], // -1 from the first position
                    _ => -s.inner[a],      // -1 inside
                };
            }
            lut[case][n] = off;
        }
    }
    lut
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bit_cases_match_naive_for_all_local_positions() {
        for shape in [[2, 2, 2], [16, 32, 8], [4, 2, 64], [32, 32, 32], [8, 8, 2]] {
            let s = BrickShape::new(shape).unwrap();
            for k in 0..2 * shape[2] {
                for j in 0..2 * shape[1] {
                    for i in 0..2 * shape[0] {
                        assert_eq!(case8(i, j, k, s.log2()), case8_naive(i, j, k, s));
                        assert_eq!(case27(i, j, k, s.log2()), case27_naive(i, j, k, s));
                    }
                }
            }
        }
    }

    /// `BrickedLayout::cell` relies on this: one bounds check covers all eight loads.
    #[test]
    fn lut8_offsets_are_positive_and_the_last_is_largest() {
        for shape in [[2, 2, 2], [16, 32, 8], [4, 2, 64], [32, 32, 32], [4096, 2, 2]] {
            for bricks in [[1, 1, 1], [3, 5, 2], [40, 1, 7]] {
                let dims = [0, 1, 2].map(|a| bricks[a] * shape[a]);
                let grid = crate::volume::grid::BrickGrid::new(dims, BrickShape::new(shape).unwrap());
                assert_eq!(grid.bricks(), bricks);
                let lut = build_lut8(grid.steps());
                for case in lut {
                    assert!(case.iter().all(|&o| o > 0 && o <= case[6]), "{shape:?} {bricks:?} {case:?}");
                }
            }
        }
    }

    #[test]
    fn printed_equation_one_collapses_cases() {
        // The printed form (sum, then shift) gives the same index for the x and
        // y crossings of a cubic brick: the reason for the departure above.
        let printed = |i: usize, j: usize, k: usize| {
            let b = 8usize;
            let f = |v: usize| ((v & (b - 1)) + 1) & !(b - 1);
            (f(i) + f(j) + f(k)) >> 3
        };
        assert_eq!(printed(7, 0, 0), printed(0, 7, 0));
        assert_ne!(case8(7, 0, 0, [3, 3, 3]), case8(0, 7, 0, [3, 3, 3]));
    }
}
