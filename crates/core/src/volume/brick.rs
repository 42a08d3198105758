//! Brick shape (paper §3.1): power-of-two block dimensions per axis.
//!
//! `BrickShape::new` is the only way to make one, so "every brick dimension
//! is a power of two" is a fact the addressing code may rely on.

use super::VolumeError;

/// Largest brick edge accepted: a single brick of 4096 per axis holds any
/// volume up to 4096 voxels along that axis (the linear layout as a brick).
pub const MAX_BRICK_EDGE: usize = 4096;

/// Dimensions of one brick, `B = 2^N` per axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct BrickShape {
    log2: [u32; 3],
}

impl BrickShape {
    /// The paper's default: 32×32×32 (64 KiB of 16-bit samples).
    pub const DEFAULT: BrickShape = BrickShape { log2: [5, 5, 5] };

    /// Validates that every edge is a power of two in `2..=4096`.
    pub fn new(dims: [usize; 3]) -> Result<Self, VolumeError> {
        let mut log2 = [0u32; 3];
        for a in 0..3 {
            let d = dims[a];
            if !(2..=MAX_BRICK_EDGE).contains(&d) || !d.is_power_of_two() {
                return Err(VolumeError::BadBrick(dims));
            }
            log2[a] = d.trailing_zeros();
        }
        Ok(BrickShape { log2 })
    }

    /// A cubic brick of edge `n`.
    pub fn cubic(n: usize) -> Result<Self, VolumeError> {
        Self::new([n; 3])
    }

    /// Smallest power-of-two brick that holds the whole volume: the linear
    /// layout expressed as a bricked one (paper §6).
    pub fn whole_volume(dims: [usize; 3]) -> Result<Self, VolumeError> {
        Self::new(dims.map(|d| d.max(2).next_power_of_two()))
    }

    /// This shape with each edge clamped to the smallest power of two that
    /// holds the volume's extent `dims` along that axis: a larger brick only
    /// adds padding (`--brick 4096` on a 256³ volume asked for 128 GiB), and
    /// the image is the same for every brick shape.
    pub fn clamped_to(self, dims: [usize; 3]) -> Self {
        let mut log2 = self.log2;
        for a in 0..3 {
            let need = dims[a].clamp(2, MAX_BRICK_EDGE).next_power_of_two().trailing_zeros();
            log2[a] = log2[a].min(need);
        }
        BrickShape { log2 }
    }

    #[inline]
    pub const fn log2(&self) -> [u32; 3] {
        self.log2
    }
    #[inline]
    pub fn dims(&self) -> [usize; 3] {
        self.log2.map(|l| 1usize << l)
    }
    /// Samples in one brick.
    #[inline]
    pub fn voxels(&self) -> usize {
        1usize << (self.log2[0] + self.log2[1] + self.log2[2])
    }
}

impl Default for BrickShape {
    fn default() -> Self {
        Self::DEFAULT
    }
}

impl std::fmt::Display for BrickShape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let d = self.dims();
        write!(f, "{}x{}x{}", d[0], d[1], d[2])
    }
}

#[cfg(test)]
mod tests {

    #[test]
    fn brick_larger_than_the_volume_is_clamped_to_its_padded_size() {
        let b = BrickShape::new([4096, 16, 2]).unwrap().clamped_to([300, 100, 7]);
        assert_eq!(b.dims(), [512, 16, 2]);
        assert_eq!(BrickShape::DEFAULT.clamped_to([2, 2, 2]).dims(), [2, 2, 2]);
        assert_eq!(BrickShape::DEFAULT.clamped_to([512, 512, 512]), BrickShape::DEFAULT);
    }

    use super::*;
    #[test]
    fn validates_powers_of_two() {
        assert!(BrickShape::new([16, 32, 8]).is_ok());
        assert!(BrickShape::new([24, 32, 8]).is_err());
        assert!(BrickShape::new([1, 32, 8]).is_err());
        assert!(BrickShape::new([0, 32, 8]).is_err());
        assert!(BrickShape::new([8192, 32, 8]).is_err());
        assert_eq!(BrickShape::new([16, 32, 8]).unwrap().voxels(), 4096);
        assert_eq!(BrickShape::whole_volume([587, 341, 100]).unwrap().dims(), [1024, 512, 128]);
    }
}
