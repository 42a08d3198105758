//! Patient coordinate spaces users paste coordinates in: LPS and RAS.
//!
//! brickcast's world frame is patient LPS millimetres (+x towards the
//! patient's left, +y posterior, +z superior), as DICOM, ITK and SimpleITK.
//! 3D Slicer and nibabel show RAS (+x right, +y anterior, +z superior): the
//! same point with x and y negated. Front ends convert what a user types in
//! a [`Space`] to LPS once, at the boundary, with these functions, and
//! convert LPS back for what they print; nothing inside the renderer knows
//! about RAS.

use crate::math::Mat3;

/// A patient coordinate convention.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Space {
    /// Left, posterior, superior: DICOM, ITK, SimpleITK, brickcast's world.
    #[default]
    Lps,
    /// Right, anterior, superior: 3D Slicer, nibabel, FreeSurfer.
    Ras,
}

impl Space {
    /// The name front ends accept and print: `lps` or `ras`.
    pub fn name(self) -> &'static str {
        match self {
            Space::Lps => "lps",
            Space::Ras => "ras",
        }
    }

    /// A point (or a vector: the flip is linear) typed in this space, in LPS.
    /// The map is its own inverse, so this also takes LPS to this space.
    pub fn to_lps(self, p: [f64; 3]) -> [f64; 3] {
        match self {
            Space::Lps => p,
            // `+ 0.0` keeps a negated 0 from printing as -0.
            Space::Ras => [-p[0] + 0.0, -p[1] + 0.0, p[2]],
        }
    }

    /// An LPS point (or vector) in this space.
    pub fn from_lps(self, p: [f64; 3]) -> [f64; 3] {
        self.to_lps(p)
    }

    /// An axis-aligned box (`[lo, hi]` corners) typed in this space, in LPS
    /// (or back: the map is its own inverse): the corners are flipped and
    /// re-sorted (x and y of `lo` and `hi` swap), so a box with `lo < hi` on
    /// every axis keeps it and covers the same region. A box typed unsorted
    /// stays unsorted, for `Clipping::validate` to refuse.
    pub fn box_to_lps(self, [lo, hi]: [[f64; 3]; 2]) -> [[f64; 3]; 2] {
        match self {
            Space::Lps => [lo, hi],
            Space::Ras => [self.to_lps([hi[0], hi[1], lo[2]]), self.to_lps([lo[0], lo[1], hi[2]])],
        }
    }

    /// An LPS direction matrix (columns: the voxel axes in world space) with
    /// its columns expressed in this space.
    pub fn matrix_from_lps(self, m: Mat3) -> Mat3 {
        let c = [0, 1, 2].map(|i| crate::math::Vec3::from_array(self.from_lps(m.col(i).to_array())));
        Mat3::from_cols(c[0], c[1], c[2])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ras_negates_x_and_y_and_boxes_stay_sorted() {
        assert_eq!(Space::Ras.to_lps([1.0, -2.0, 3.0]), [-1.0, 2.0, 3.0]);
        assert_eq!(Space::Lps.to_lps([1.0, -2.0, 3.0]), [1.0, -2.0, 3.0]);
        let p = [4.5, 0.0, -7.0];
        assert_eq!(Space::Ras.from_lps(Space::Ras.to_lps(p)), p);
        // Slicer's box R 10..20, A -5..5, S 0..30 is L -20..-10, P -5..5 in LPS.
        let lps = Space::Ras.box_to_lps([[10.0, -5.0, 0.0], [20.0, 5.0, 30.0]]);
        assert_eq!(lps, [[-20.0, -5.0, 0.0], [-10.0, 5.0, 30.0]]);
        let m = Space::Ras.matrix_from_lps(Mat3::IDENTITY);
        assert_eq!(m.m, [[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]]);
    }
}
