//! numpy array → [`Volume`]: the one copy on the way in.
//!
//! Axis convention: a 3D array is indexed `[z, y, x]` (`[k, j, i]`), as
//! SimpleITK's `GetArrayFromImage` and a `np.stack` of DICOM slices give, so
//! `array[k, j, i]` is voxel `(i, j, k)` of the core (i fastest in memory).
//! The memory order does not change the meaning: a C-ordered array is copied
//! as a straight sweep, any other strides (Fortran order, `arr.T` of a
//! nibabel array, slices with steps, negative steps) by a cache-blocked
//! gather. Either way the samples are read once and written once, straight
//! into the stored `u16` samples the volume keeps: no intermediate buffer,
//! whatever the dtype.
//!
//! Stored values and mappings per dtype are those of the CLI's raw loader
//! (`brickcast_io`'s `stream::decode`), so an array and the same bytes read
//! by `brickcast render --raw-type` give the same volume:
//!
//! | dtype | stored | mapping |
//! | --- | --- | --- |
//! | uint8, uint16 | the value | identity |
//! | int16 | value + 32768 | `SIGNED16` (HU exact) |
//! | int8 | value + 128 | scale 1, offset −128 |
//! | uint32, int32, float32, float64 | core's [`RangeScan`] | as `Volume::from_f64_values` |

use brickcast_core::volume::{check_dims, Quantizer, RangeScan};
use brickcast_core::{Geometry, ValueMapping, Volume, VolumeError};
use numpy::ndarray::ArrayView3;

/// Edge of the cubic tiles of the blocked gather: 32³ `u16` outputs (64 KiB)
/// and the input lines they touch stay in L2 whatever the input strides.
const TILE: usize = 32;

/// Copies `view` (indexed `[k, j, i]`) into linear core order (i fastest),
/// converting each sample with `f`.
pub fn gather<T: Copy>(view: &ArrayView3<'_, T>, f: impl Fn(T) -> u16) -> Vec<u16> {
    // C order: memory order is core order; one sweep.
    if let Some(s) = view.as_slice() {
        return s.iter().map(|&v| f(v)).collect();
    }
    let (nz, ny, nx) = view.dim();
    // Zeroed pages come from the OS untouched, so this does not double the
    // resident size before the tiles fill it.
    let mut out = vec![0u16; nx * ny * nz];
    for k0 in (0..nz).step_by(TILE) {
        for j0 in (0..ny).step_by(TILE) {
            for i0 in (0..nx).step_by(TILE) {
                for k in k0..(k0 + TILE).min(nz) {
                    for j in j0..(j0 + TILE).min(ny) {
                        let row = nx * (j + ny * k);
                        for i in i0..(i0 + TILE).min(nx) {
                            out[row + i] = f(view[[k, j, i]]);
                        }
                    }
                }
            }
        }
    }
    out
}

/// The sample types accepted, named as numpy and the CLI's `--raw-type` name them.
pub enum Samples<'a> {
    U8(ArrayView3<'a, u8>),
    I8(ArrayView3<'a, i8>),
    U16(ArrayView3<'a, u16>),
    I16(ArrayView3<'a, i16>),
    U32(ArrayView3<'a, u32>),
    I32(ArrayView3<'a, i32>),
    F32(ArrayView3<'a, f32>),
    F64(ArrayView3<'a, f64>),
}

/// The core's quantizer for a view, scanned in memory order where it is
/// contiguous either way (order does not matter for a scan), in logical
/// order otherwise: one pass instead of an `f64` copy of the data (which
/// would be 8 bytes a voxel for nothing).
fn scan_values<T: Copy>(view: &ArrayView3<'_, T>, to_f64: impl Fn(T) -> f64) -> Quantizer {
    match view.as_slice_memory_order() {
        Some(s) => RangeScan::scan(s.iter().map(|&v| to_f64(v))),
        None => RangeScan::scan(view.iter().map(|&v| to_f64(v))),
    }
}

fn wide<T: Copy>(view: &ArrayView3<'_, T>, to_f64: impl Fn(T) -> f64 + Copy, geometry: Geometry) -> Result<Volume, VolumeError> {
    let q = scan_values(view, to_f64);
    let stored = gather(view, |v| q.stored(to_f64(v)));
    Volume::new(dims_of(view), stored, q.mapping(), geometry)
}

/// Core dims `[x, y, z]` of a `[z, y, x]` view.
pub fn dims_of<T>(view: &ArrayView3<'_, T>) -> [usize; 3] {
    let (nz, ny, nx) = view.dim();
    [nx, ny, nz]
}

/// Builds the volume: dims are checked before the output is allocated.
pub fn to_volume(samples: &Samples<'_>, geometry: Geometry) -> Result<Volume, VolumeError> {
    let dims = match samples {
        Samples::U8(v) => dims_of(v),
        Samples::I8(v) => dims_of(v),
        Samples::U16(v) => dims_of(v),
        Samples::I16(v) => dims_of(v),
        Samples::U32(v) => dims_of(v),
        Samples::I32(v) => dims_of(v),
        Samples::F32(v) => dims_of(v),
        Samples::F64(v) => dims_of(v),
    };
    check_dims(dims)?;
    geometry.validate()?;
    let signed8 = ValueMapping {
        scale: 1.0,
        offset: -128.0,
    };
    match samples {
        Samples::U8(v) => Volume::new(dims, gather(v, |s| s as u16), ValueMapping::IDENTITY, geometry),
        // Flipping the sign bit adds 128 (int8) or 32768 (int16) to a two's-complement value.
        Samples::I8(v) => Volume::new(dims, gather(v, |s| (s as u8 ^ 0x80) as u16), signed8, geometry),
        Samples::U16(v) => Volume::new(dims, gather(v, |s| s), ValueMapping::IDENTITY, geometry),
        Samples::I16(v) => Volume::new(dims, gather(v, |s| s as u16 ^ 0x8000), ValueMapping::SIGNED16, geometry),
        Samples::U32(v) => wide(v, |s| s as f64, geometry),
        Samples::I32(v) => wide(v, |s| s as f64, geometry),
        Samples::F32(v) => wide(v, |s| s as f64, geometry),
        Samples::F64(v) => wide(v, |s| s, geometry),
    }
}

/// Data values of the volume as `[z, y, x]`, C order, converted by `f`.
pub fn values<T>(volume: &Volume, f: impl Fn(u16) -> T) -> Vec<T> {
    volume.data().iter().map(|&s| f(s)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use numpy::ndarray::{Array3, ShapeBuilder};

    /// xorshift, so the test needs no crate.
    fn noise(n: usize, seed: u64) -> Vec<f64> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                (s % 1_000_000) as f64 / 997.0 - 300.0
            })
            .collect()
    }

    #[test]
    fn wide_types_match_from_f64_values_in_every_memory_order() {
        let (nz, ny, nx) = (3, 4, 5);
        let cases: Vec<Vec<f64>> = vec![
            noise(60, 1),
            noise(60, 2).iter().map(|v| v.round()).collect(),
            noise(60, 3).iter().map(|v| (v * 1000.0).round()).collect(),
            vec![7.0; 60],
            (0..60).map(|i| if i % 7 == 0 { f64::NAN } else { i as f64 * 0.5 }).collect(),
            vec![f64::NAN; 60],
        ];
        for values in cases {
            let want = Volume::from_f64_values([nx, ny, nz], &values, Geometry::default()).unwrap();
            let c = Array3::from_shape_vec((nz, ny, nx), values.clone()).unwrap();
            let f = Array3::from_shape_fn((nz, ny, nx).f(), |(k, j, i)| c[[k, j, i]]);
            for v in [c.view(), f.view()] {
                let got = to_volume(&Samples::F64(v), Geometry::default()).unwrap();
                assert_eq!(got.mapping(), want.mapping());
                assert_eq!(got.data(), want.data());
            }
        }
    }

    #[test]
    fn every_memory_order_gives_the_same_samples() {
        let (nz, ny, nx) = (37, 33, 70); // not multiples of the tile
        let c = Array3::from_shape_fn((nz, ny, nx), |(k, j, i)| ((i + 100 * j + 1000 * k) as i32 - 20000) as i16);
        let f = Array3::from_shape_fn((nz, ny, nx).f(), |(k, j, i)| ((i + 100 * j + 1000 * k) as i32 - 20000) as i16);
        let want = Volume::from_i16([nx, ny, nz], c.as_slice().unwrap(), Geometry::default()).unwrap();
        for v in [c.view(), f.view()] {
            let got = to_volume(&Samples::I16(v), Geometry::default()).unwrap();
            assert_eq!(got.data(), want.data());
            assert_eq!(got.mapping(), want.mapping());
        }
        // A reversed, stepped view equals its contiguous copy.
        let stepped = c.slice(numpy::ndarray::s![..;-1, ..;2, 1..;3]);
        let copy = stepped.to_owned();
        let a = to_volume(&Samples::I16(stepped), Geometry::default()).unwrap();
        let b = to_volume(&Samples::I16(copy.view()), Geometry::default()).unwrap();
        assert_eq!(a.data(), b.data());
        assert_eq!(a.dims(), [copy.dim().2, copy.dim().1, copy.dim().0]);
    }

    #[test]
    fn small_integer_types_match_the_cli_raw_rules() {
        let a = Array3::from_shape_fn((2, 2, 2), |(k, j, i)| (i as i8 - 1) * 100 + (j + 2 * k) as i8);
        let v = to_volume(&Samples::I8(a.view()), Geometry::default()).unwrap();
        for ((k, j, i), &x) in a.indexed_iter() {
            assert_eq!(v.value(i, j, k), x as f64);
        }
    }
}
