//! A deterministic procedural CT phantom of a head and neck, in HU.
//!
//! Air (−1000), skin and subcutaneous fat, soft tissue (~40), a skull-like
//! bone shell (cortical ~1400 around diploë ~600) open at the base, brain with
//! ventricles, eyes, a nose on the anterior side (−y in LPS, so the default
//! anterior view shows the face), cervical vertebrae, contrast-filled carotid
//! arteries (~350) and a ring of intracranial vessels, plus ±15 HU of
//! deterministic noise. The patient's extent is ~256 mm along each axis
//! whatever the dims, so unequal dims give anisotropic spacing.

use rayon::prelude::*;

use crate::math::Mat3;
use crate::volume::{Geometry, Volume, VolumeError};

/// Physical extent of the phantom along each axis (mm).
pub const EXTENT_MM: f64 = 256.0;

/// HU of the phantom at normalized position `u` ∈ [-1, 1]³ (x: right→left,
/// y: anterior→posterior, z: inferior→superior), before noise.
pub fn hu_at(u: [f64; 3]) -> f64 {
    let [x, y, z] = u;
    let sq = |v: f64| v * v;
    // Ellipsoid "radius": < 1 inside.
    let ell = |c: [f64; 3], r: [f64; 3]| (sq((x - c[0]) / r[0]) + sq((y - c[1]) / r[1]) + sq((z - c[2]) / r[2])).sqrt();
    let head_c = [0.0, 0.0, 0.25];
    let head_r = [0.55, 0.66, 0.62];
    let head = ell(head_c, head_r);
    let neck = (sq(x / 0.3) + sq((y - 0.05) / 0.32)).sqrt();
    let nose = ell([0.0, -0.66, 0.18], [0.07, 0.12, 0.13]);
    let in_neck = neck < 1.0 && z < 0.0;
    let body = head < 1.0 || in_neck || nose < 1.0;
    if !body {
        return -1000.0;
    }
    // Distance-like depth below the surface (0 at the skin).
    let depth = if head < 1.0 { 1.0 - head } else if in_neck { 1.0 - neck } else { 1.0 - nose };
    let mut hu = if depth < 0.012 {
        30.0 // skin
    } else if depth < 0.04 {
        -90.0 // subcutaneous fat
    } else {
        40.0 // muscle / soft tissue
    };
    // Skull: ellipsoidal shell, open below the skull base.
    if (0.86..0.95).contains(&head) && z > -0.02 {
        let mid = (head - 0.905).abs();
        hu = if mid < 0.02 { 600.0 } else { 1400.0 };
    }
    if head < 0.86 && z > -0.02 {
        hu = 35.0; // brain
        let vent = ell([0.07, 0.05, 0.32], [0.05, 0.2, 0.07]).min(ell([-0.07, 0.05, 0.32], [0.05, 0.2, 0.07]));
        if vent < 1.0 {
            hu = 5.0;
        }
    }
    // Eyes (anterior, above the nose).
    for ex in [-0.2, 0.2] {
        if ell([ex, -0.5, 0.3], [0.1, 0.1, 0.1]) < 1.0 {
            hu = 10.0;
        }
    }
    // Cervical vertebrae: bodies stacked along z with discs between them.
    if z < 0.05 {
        let r = (sq(x / 0.09) + sq((y - 0.12) / 0.08)).sqrt();
        let level = (z + 1.0) / 0.13;
        let in_disc = level.fract() < 0.18;
        if r < 1.0 && !in_disc {
            hu = if r > 0.75 { 900.0 } else { 280.0 };
        }
        // Spinal canal behind the body, ring of bone (the arch).
        let rc = (sq(x / 0.07) + sq((y - 0.26) / 0.06)).sqrt();
        if rc < 1.0 && !in_disc {
            hu = if rc > 0.7 { 800.0 } else { 20.0 };
        }
    }
    // Carotids: curved tubes up the neck into the skull base.
    for side in [-1.0, 1.0] {
        if (-1.0..0.15).contains(&z) {
            let cx = side * (0.16 - 0.04 * (z + 1.0) * (z + 1.0) / 1.3);
            let cy = -0.04 + 0.05 * (3.0 * z).sin();
            if sq(x - cx) + sq(y - cy) < sq(0.028) {
                hu = 350.0;
            }
        }
    }
    // Ring of intracranial arteries (circle-of-Willis-like), z ≈ 0.12.
    let rr = (sq(x) + sq(y - 0.02)).sqrt();
    if sq(rr - 0.12) + sq(z - 0.12) < sq(0.014) {
        hu = 350.0;
    }
    hu
}

/// Deterministic noise in [-1, 1) from a voxel index (a 64-bit mix hash).
fn noise(i: usize, j: usize, k: usize) -> f64 {
    let mut h = (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (j as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F) ^ (k as u64).wrapping_mul(0x1656_67B1_9E37_79F9);
    h ^= h >> 31;
    h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h ^= h >> 29;
    (h >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

/// The phantom at `dims`, HU stored exactly (signed 16-bit mapping).
pub fn phantom(dims: [usize; 3]) -> Result<Volume, VolumeError> {
    let n = crate::volume::check_dims(dims)?;
    let spacing = dims.map(|d| EXTENT_MM / d as f64);
    let origin = [0, 1, 2].map(|a| -EXTENT_MM / 2.0 + spacing[a] / 2.0);
    let mut data = vec![0i16; n];
    let slice = dims[0] * dims[1];
    data.par_chunks_mut(slice).enumerate().for_each(|(k, plane)| {
        let uz = (k as f64 + 0.5) / dims[2] as f64 * 2.0 - 1.0;
        for j in 0..dims[1] {
            let uy = (j as f64 + 0.5) / dims[1] as f64 * 2.0 - 1.0;
            for i in 0..dims[0] {
                let ux = (i as f64 + 0.5) / dims[0] as f64 * 2.0 - 1.0;
                let hu = hu_at([ux, uy, uz]);
                let v = if hu <= -1000.0 { hu + 10.0 * noise(i, j, k) } else { hu + 15.0 * noise(i, j, k) };
                plane[i + dims[0] * j] = v.round().clamp(-1024.0, 3071.0) as i16;
            }
        }
    });
    Volume::from_i16(
        dims,
        &data,
        Geometry {
            spacing,
            origin,
            direction: Mat3::IDENTITY,
        },
    )
}
