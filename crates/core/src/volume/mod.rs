//! The scalar volume (paper §3.1): dims, spacing, placement in patient space,
//! and 16-bit samples.
//!
//! Samples are stored as `u16` *stored values*; the data value a user sees
//! (Hounsfield units for CT) is `stored * mapping.scale + mapping.offset`.
//! Signed 16-bit CT is stored with `offset = -32768, scale = 1`, so every HU
//! round-trips exactly; 8-bit and unsigned 16-bit inputs keep `offset = 0`;
//! wider integers and floats are quantized into 0..=65535 and the mapping
//! records how ([`Volume::from_f32`]). One representation for all inputs
//! keeps the transfer-function table indexed by an integer.
//!
//! Geometry follows DICOM/ITK: voxel `(i, j, k)` (i fastest in memory) sits at
//! `world = origin + direction · diag(spacing) · (i, j, k)` in patient LPS
//! millimetres. Rays are clipped to the box spanned by the first and last
//! voxel centres, `[0, dims-1]` on each axis (as VTK does).

pub mod addressing;
pub mod brick;
pub mod grid;
pub mod layout;
pub mod minmax;
pub mod quantize;

use crate::math::{Affine, Mat3, Point3, Vec3};

pub use brick::BrickShape;
pub use grid::{BrickGrid, FACE_MARGIN};
pub use layout::{BrickedLayout, LinearLayout, VoxelLayout};
pub use quantize::{Quantizer, RangeScan, ValueMapping};

/// Largest number of voxels accepted along one axis. Larger dims are an error
/// at the boundary (a lying header must not size an allocation).
pub const MAX_DIM: usize = 1 << 15;
/// Largest total voxel count accepted (8 Gi voxels = 16 GiB of `u16`).
pub const MAX_VOXELS: usize = 1 << 33;

/// Largest origin coordinate accepted, in mm (see `Geometry::validate`).
pub const MAX_ORIGIN_MM: f64 = 1e12;

/// Errors from building or validating a volume.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum VolumeError {
    #[error("dims {0:?} are invalid: every axis needs at least 2 voxels")]
    TooSmall([usize; 3]),
    #[error("dims {0:?} are too large (at most {MAX_DIM} per axis and {MAX_VOXELS} voxels)")]
    TooLarge([usize; 3]),
    #[error("sample count {got} does not match dims {dims:?} ({expected} voxels)")]
    LengthMismatch { dims: [usize; 3], expected: usize, got: usize },
    #[error("spacing {0:?} is invalid: each value must be finite and > 0, and not so small or large that the voxel-to-world transform cannot be inverted")]
    BadSpacing([f64; 3]),
    #[error("origin {0:?} is not finite or beyond ±1e12 mm")]
    BadOrigin([f64; 3]),
    #[error("direction matrix is singular or not finite")]
    BadDirection,
    #[error("brick dimensions {0:?} are invalid: each must be a power of two between 2 and 4096")]
    BadBrick([usize; 3]),
    #[error("value mapping is invalid: scale must be finite and non-zero, and map every stored value to a finite value")]
    BadMapping,
}

/// Where a volume sits in patient space.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Geometry {
    /// Millimetres between voxel centres along i, j, k.
    pub spacing: [f64; 3],
    /// World (LPS, mm) position of voxel (0, 0, 0).
    pub origin: [f64; 3],
    /// Columns are the world directions of the i, j, k axes (unit vectors).
    pub direction: Mat3,
}

impl Default for Geometry {
    fn default() -> Self {
        Geometry {
            spacing: [1.0; 3],
            origin: [0.0; 3],
            direction: Mat3::IDENTITY,
        }
    }
}

impl Geometry {
    pub fn validate(&self) -> Result<(), VolumeError> {
        // No voxel is a million km wide either (see MAX_ORIGIN_MM).
        if self.spacing.iter().any(|s| !s.is_finite() || *s <= 0.0 || *s > MAX_ORIGIN_MM) {
            return Err(VolumeError::BadSpacing(self.spacing));
        }
        // Beyond 1e12 mm (a million km) nothing is a patient, and the
        // world-to-voxel transform has no precision left (an origin of 1e300
        // made every ray infinitely long).
        if self.origin.iter().any(|s| !s.is_finite() || s.abs() > MAX_ORIGIN_MM) {
            return Err(VolumeError::BadOrigin(self.origin));
        }
        let d = self.direction.determinant();
        if !d.is_finite() || d.abs() < 1e-6 || self.direction.m.iter().flatten().any(|v| !v.is_finite()) {
            return Err(VolumeError::BadDirection);
        }
        // voxel_from_world must exist: spacings whose product is below
        // Mat3::inverse's threshold (1e-5 mm on every axis) or overflows
        // are refused here, not left to panic in the renderer (found by fuzzing).
        let finite = |a: &Affine| a.linear.m.iter().flatten().chain(&a.translation.to_array()).all(|v| v.is_finite());
        if !self.world_from_voxel().inverse().is_some_and(|a| finite(&a)) {
            return Err(VolumeError::BadSpacing(self.spacing));
        }
        Ok(())
    }

    /// `world = origin + direction · diag(spacing) · ijk`.
    pub fn world_from_voxel(&self) -> Affine {
        Affine {
            linear: self.direction * Mat3::diag(self.spacing),
            translation: Vec3::from_array(self.origin),
        }
    }

    /// World-space bounding box (min, max corners) of the voxel centres of a
    /// grid of `dims` voxels.
    pub fn world_bounds(&self, dims: [usize; 3]) -> (Point3, Point3) {
        let w = self.world_from_voxel();
        let mut lo = Point3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY);
        let mut hi = Point3::new(f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
        for c in 0..8 {
            let p = [0, 1, 2].map(|a| if c >> a & 1 == 1 { (dims[a] - 1) as f64 } else { 0.0 });
            let q = w.apply_point(Point3::from_array(p));
            lo = Point3::new(lo.x.min(q.x), lo.y.min(q.y), lo.z.min(q.z));
            hi = Point3::new(hi.x.max(q.x), hi.y.max(q.y), hi.z.max(q.z));
        }
        (lo, hi)
    }

    /// Inverse of [`Self::world_from_voxel`]; always exists for a validated geometry.
    pub fn voxel_from_world(&self) -> Affine {
        self.world_from_voxel()
            .inverse()
            .expect("validated geometry has an invertible direction")
    }
}

/// A scalar volume with 16-bit stored samples in linear order (i fastest).
#[derive(Clone, Debug)]
pub struct Volume {
    dims: [usize; 3],
    data: Vec<u16>,
    mapping: ValueMapping,
    geometry: Geometry,
    range: (u16, u16),
}

/// Checks dims before anything is allocated from them.
pub fn check_dims(dims: [usize; 3]) -> Result<usize, VolumeError> {
    if dims.iter().any(|&d| d < 2) {
        return Err(VolumeError::TooSmall(dims));
    }
    if dims.iter().any(|&d| d > MAX_DIM) {
        return Err(VolumeError::TooLarge(dims));
    }
    let n = dims[0]
        .checked_mul(dims[1])
        .and_then(|v| v.checked_mul(dims[2]))
        .filter(|&n| n <= MAX_VOXELS)
        .ok_or(VolumeError::TooLarge(dims))?;
    Ok(n)
}

impl Volume {
    /// A volume from stored `u16` samples (i fastest, then j, then k).
    pub fn new(dims: [usize; 3], data: Vec<u16>, mapping: ValueMapping, geometry: Geometry) -> Result<Self, VolumeError> {
        let n = check_dims(dims)?;
        if data.len() != n {
            return Err(VolumeError::LengthMismatch {
                dims,
                expected: n,
                got: data.len(),
            });
        }
        if !mapping.scale.is_finite() || mapping.scale == 0.0 || !mapping.offset.is_finite() {
            return Err(VolumeError::BadMapping);
        }
        geometry.validate()?;
        let range = value_range(&data);
        // Every stored value must map to a finite data value: f64 samples
        // near ±f64::MAX gave a scale whose product overflowed (found by fuzzing).
        if !(mapping.to_value(range.0 as f64).is_finite() && mapping.to_value(range.1 as f64).is_finite()) {
            return Err(VolumeError::BadMapping);
        }
        Ok(Volume {
            dims,
            data,
            mapping,
            geometry,
            range,
        })
    }

    /// Signed 16-bit samples (e.g. CT in HU); values round-trip exactly.
    pub fn from_i16(dims: [usize; 3], data: &[i16], geometry: Geometry) -> Result<Self, VolumeError> {
        let stored = data.iter().map(|&v| (v as i32 + 32768) as u16).collect();
        Self::new(dims, stored, ValueMapping::SIGNED16, geometry)
    }

    /// Unsigned 8-bit samples, widened.
    pub fn from_u8(dims: [usize; 3], data: &[u8], geometry: Geometry) -> Result<Self, VolumeError> {
        Self::new(dims, data.iter().map(|&v| v as u16).collect(), ValueMapping::IDENTITY, geometry)
    }

    /// Real-valued samples (floats, or integers wider than 16 bits): integral
    /// data whose range fits in 65536 steps is stored exactly (offset = min,
    /// scale = 1); anything else is quantized linearly over [min, max] and
    /// the mapping records the step. NaN is stored as the minimum. The rule
    /// is [`RangeScan`]'s, which loaders also run on streamed data.
    pub fn from_f64_values(dims: [usize; 3], data: &[f64], geometry: Geometry) -> Result<Self, VolumeError> {
        let q = RangeScan::scan(data.iter().copied());
        let stored = data.iter().map(|&v| q.stored(v)).collect();
        Self::new(dims, stored, q.mapping(), geometry)
    }

    pub fn from_f32(dims: [usize; 3], data: &[f32], geometry: Geometry) -> Result<Self, VolumeError> {
        let v: Vec<f64> = data.iter().map(|&x| x as f64).collect();
        Self::from_f64_values(dims, &v, geometry)
    }

    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }
    pub fn data(&self) -> &[u16] {
        &self.data
    }
    /// The stored samples, giving up the volume (no copy).
    pub fn into_data(self) -> Vec<u16> {
        self.data
    }
    pub fn mapping(&self) -> ValueMapping {
        self.mapping
    }
    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }
    pub fn set_geometry(&mut self, g: Geometry) -> Result<(), VolumeError> {
        g.validate()?;
        self.geometry = g;
        Ok(())
    }
    /// Smallest and largest stored value.
    pub fn stored_range(&self) -> (u16, u16) {
        self.range
    }
    /// Smallest and largest data value (e.g. HU), in that order also for a
    /// mapping with a negative scale (a NIfTI `scl_slope` < 0; found by fuzzing).
    pub fn value_range(&self) -> (f64, f64) {
        let a = self.mapping.to_value(self.range.0 as f64);
        let b = self.mapping.to_value(self.range.1 as f64);
        (a.min(b), a.max(b))
    }
    /// Linear index of voxel (i, j, k).
    #[inline]
    pub fn index(&self, i: usize, j: usize, k: usize) -> usize {
        i + self.dims[0] * (j + self.dims[1] * k)
    }
    /// Stored value at voxel (i, j, k).
    #[inline]
    pub fn get(&self, i: usize, j: usize, k: usize) -> u16 {
        self.data[self.index(i, j, k)]
    }
    /// Data value (e.g. HU) at voxel (i, j, k).
    pub fn value(&self, i: usize, j: usize, k: usize) -> f64 {
        self.mapping.to_value(self.get(i, j, k) as f64)
    }
    /// Bytes of sample storage.
    pub fn size_bytes(&self) -> usize {
        self.data.len() * 2
    }
    /// World position of a voxel centre.
    pub fn world_from_index(&self, ijk: [f64; 3]) -> Point3 {
        self.geometry.world_from_voxel().apply_point(Point3::from_array(ijk))
    }
    /// Smallest spacing, the unit of the default sample distance.
    pub fn min_spacing(&self) -> f64 {
        self.geometry.spacing.iter().copied().fold(f64::INFINITY, f64::min)
    }
}

fn value_range(data: &[u16]) -> (u16, u16) {
    data.iter().fold((u16::MAX, u16::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hu_roundtrips_exactly() {
        let hu: Vec<i16> = vec![-32768, -1024, -1, 0, 1, 3071, 32767, 5];
        let v = Volume::from_i16([2, 2, 2], &hu, Geometry::default()).unwrap();
        for (n, &h) in hu.iter().enumerate() {
            let (i, j, k) = (n % 2, (n / 2) % 2, n / 4);
            assert_eq!(v.value(i, j, k), h as f64);
        }
        assert_eq!(v.value_range(), (-32768.0, 32767.0));
    }

    #[test]
    fn float_quantization_records_mapping() {
        let d = [0.0f32, 0.5, 1.0, 0.25, 0.75, 0.1, 0.2, 0.3];
        let v = Volume::from_f32([2, 2, 2], &d, Geometry::default()).unwrap();
        assert!((v.value(1, 0, 0) - 0.5).abs() < 1e-4);
        let ints = [-70000.0f32, -69990.0, -68000.0, -68000.0, -68000.0, -68000.0, -68000.0, -65000.0];
        let v = Volume::from_f32([2, 2, 2], &ints, Geometry::default()).unwrap();
        assert_eq!(v.value(0, 0, 0), -70000.0);
        assert_eq!(v.value(1, 0, 0), -69990.0);
        assert_eq!(v.value(1, 1, 1), -65000.0);
    }

    #[test]
    fn rejects_bad_dims_before_allocating() {
        assert_eq!(check_dims([1_000_000; 3]), Err(VolumeError::TooLarge([1_000_000; 3])));
        assert_eq!(check_dims([1, 4, 4]), Err(VolumeError::TooSmall([1, 4, 4])));
        assert!(matches!(
            Volume::new([2, 2, 2], vec![0; 7], ValueMapping::IDENTITY, Geometry::default()),
            Err(VolumeError::LengthMismatch { .. })
        ));
        let g = Geometry {
            spacing: [1.0, f64::NAN, 1.0],
            ..Default::default()
        };
        assert!(matches!(g.validate(), Err(VolumeError::BadSpacing(_))));
    }
}
