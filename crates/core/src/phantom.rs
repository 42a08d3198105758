//! A deterministic procedural CT phantom of a head and neck, in HU.
//!
//! Air (−1000), skin and subcutaneous fat, soft tissue (~40), a skull
//! (cortical ~1400 around diploë ~600) closed below by a skull base with a
//! foramen magnum, orbits, brain with ventricles, eyes, a nose on the
//! anterior side (−y in LPS, so the default anterior view shows the face)
//! over an air-filled nasal cavity, cheekbones, a mandible with teeth
//! (~2000) inside a chin of soft tissue, cervical vertebrae, contrast-filled
//! carotid arteries (~350) and a ring of intracranial vessels, plus ±15 HU
//! of deterministic noise.
//!
//! Tissues are layered with soft edges about two voxels wide (a smoothstep of
//! an approximate signed distance), as partial-volume averaging blurs real
//! CT; hard binary edges would alias into staircases. The patient's extent is
//! 256 mm along each axis whatever the dims, so unequal dims give anisotropic
//! spacing.

use rayon::prelude::*;

use crate::math::Mat3;
use crate::volume::{Geometry, Volume, VolumeError};

/// Physical extent of the phantom along each axis (mm).
pub const EXTENT_MM: f64 = 256.0;

fn sq(v: f64) -> f64 {
    v * v
}

/// Approximate signed distance to an axis-aligned ellipsoid (normalized units).
fn ellipsoid(u: [f64; 3], c: [f64; 3], r: [f64; 3]) -> f64 {
    let k = (sq((u[0] - c[0]) / r[0]) + sq((u[1] - c[1]) / r[1]) + sq((u[2] - c[2]) / r[2])).sqrt();
    (k - 1.0) * r[0].min(r[1]).min(r[2])
}

/// Signed distance to an infinite elliptic cylinder along z, cut to z in [z0, z1].
fn cylinder(u: [f64; 3], c: [f64; 2], r: [f64; 2], z0: f64, z1: f64) -> f64 {
    let k = (sq((u[0] - c[0]) / r[0]) + sq((u[1] - c[1]) / r[1])).sqrt();
    let radial = (k - 1.0) * r[0].min(r[1]);
    radial.max(z0 - u[2]).max(u[2] - z1)
}

/// Signed distance to a tube of radius `r` around the curve x = cx(z), y = cy(z).
fn tube(u: [f64; 3], cx: f64, cy: f64, r: f64, z0: f64, z1: f64) -> f64 {
    let radial = (sq(u[0] - cx) + sq(u[1] - cy)).sqrt() - r;
    radial.max(z0 - u[2]).max(u[2] - z1)
}

/// HU at normalized position `u` ∈ [-1, 1]³ (x: right→left, y:
/// anterior→posterior, z: inferior→superior), before noise; `w` is the
/// half-width of tissue edges in the same units.
pub fn hu_at(u: [f64; 3], w: f64) -> f64 {
    let [x, y, z] = u;
    // coverage of a region with signed distance d (negative inside)
    let cover = |d: f64| {
        let t = ((w - d) / (2.0 * w)).clamp(0.0, 1.0);
        t * t * (3.0 - 2.0 * t)
    };
    let mut hu = -1000.0;
    let mut layer = |d: f64, value: f64| {
        let c = cover(d);
        hu += (value - hu) * c;
    };
    let head_c = [0.0, 0.0, 0.22];
    let head_r = [0.70, 0.84, 0.74];
    let head = ellipsoid(u, head_c, head_r);
    let neck = cylinder(u, [0.0, 0.06], [0.38, 0.40], -1.2, 0.0);
    let nose = ellipsoid(u, [0.0, -0.84, 0.12], [0.09, 0.14, 0.16]);
    // The lower face: chin and jaw, between the head and the neck.
    let chin = ellipsoid(u, [0.0, -0.3, -0.2], [0.44, 0.5, 0.32]);
    let body = head.min(neck).min(nose).min(chin);
    layer(body, 30.0); // skin
    layer(body + 0.012, -90.0); // subcutaneous fat
    layer(body + 0.04, 40.0); // muscle and soft tissue
                              // Skull: shell between two scaled ellipsoids, cut at the skull base.
    let outer = ellipsoid(u, head_c, head_r.map(|r| r * 0.95));
    let inner = ellipsoid(u, head_c, head_r.map(|r| r * 0.86));
    let base = -0.08 - z;
    let shell = outer.max(-inner).max(base);
    let eyes = ellipsoid(u, [-0.26, -0.63, 0.26], [0.13; 3]).min(ellipsoid(u, [0.26, -0.63, 0.26], [0.13; 3]));
    layer(shell.max(-eyes), 1400.0);
    let diploe = ellipsoid(u, head_c, head_r.map(|r| r * 0.925)).max(-ellipsoid(u, head_c, head_r.map(|r| r * 0.885)));
    layer(diploe.max(base).max(-eyes), 600.0);
    face_bones(u, &mut layer);
    // Skull base: a plate closing the cranium, pierced by the foramen magnum.
    let floor = ellipsoid(u, [0.0, 0.0, -0.08], [0.6, 0.74, 0.05]);
    let magnum = cylinder(u, [0.0, 0.2], [0.1, 0.09], -0.3, 0.1);
    layer(floor.max(-magnum), 1100.0);
    layer(inner.max(base), 35.0); // brain
    let vent = ellipsoid(u, [0.09, 0.06, 0.3], [0.06, 0.24, 0.08]).min(ellipsoid(u, [-0.09, 0.06, 0.3], [0.06, 0.24, 0.08]));
    layer(vent, 5.0);
    layer(eyes, 10.0);
    // Cervical vertebrae: bodies with discs, and the arch behind the canal.
    let level = ((z + 1.0) / 0.15).rem_euclid(1.0);
    // Signed distance to the vertebra's span along z: > 0 inside a disc.
    let disc = if level < 0.2 {
        0.2 - level
    } else {
        -(level - 0.2).min(1.0 - level)
    } * 0.15;
    let vb = cylinder(u, [0.0, 0.16], [0.12, 0.1], -1.2, -0.02).max(disc);
    layer(vb, 900.0);
    layer(cylinder(u, [0.0, 0.16], [0.09, 0.07], -1.2, -0.02).max(disc), 280.0);
    let arch = cylinder(u, [0.0, 0.33], [0.09, 0.08], -1.2, -0.02).max(disc);
    layer(arch, 800.0);
    layer(cylinder(u, [0.0, 0.33], [0.06, 0.05], -1.2, 0.0), 20.0); // spinal canal
                                                                    // Carotids: curved tubes up the neck into the skull base.
    for side in [-1.0, 1.0] {
        let cx = side * (0.21 - 0.05 * sq(z + 1.0) / 1.3);
        let cy = -0.05 + 0.05 * (3.0 * z).sin();
        layer(tube(u, cx, cy, 0.034, -1.2, 0.16), 350.0);
    }
    // Ring of intracranial arteries (circle-of-Willis-like), z ≈ 0.1.
    let rr = (sq(x) + sq(y - 0.02)).sqrt();
    layer((sq(rr - 0.15) + sq(z - 0.1)).sqrt() - 0.018, 350.0);
    hu
}

/// The facial skeleton, layered into `layer`: cheekbones (zygomatic
/// arches from below the orbits to the ears), the maxilla with the
/// air-filled nasal cavity above it, and the mandible (a U-shaped body
/// with two rami up to the skull base) carrying a row of teeth.
fn face_bones(u: [f64; 3], layer: &mut impl FnMut(f64, f64)) {
    let [x, y, z] = u;
    for side in [-1.0, 1.0] {
        // Cheekbone: a bar from under the orbit back to the ear.
        let t = ((y + 0.62) / 0.62).clamp(0.0, 1.0);
        let cx = side * (0.38 + 0.22 * t);
        layer((sq(x - cx) + sq(z - 0.1)).sqrt().max(-(y + 0.62)).max(y) - 0.05, 1200.0);
    }
    // Maxilla: a block under the nose, with the nasal cavity's air above.
    let maxilla = ellipsoid(u, [0.0, -0.55, -0.05], [0.3, 0.18, 0.1]);
    layer(maxilla, 1000.0);
    layer(ellipsoid(u, [0.0, -0.62, 0.12], [0.07, 0.2, 0.12]), -950.0); // nasal cavity
                                                                        // Mandible: the body is a ring (the "U") cut to its front half, at chin height.
    let r = (sq(x / 0.36) + sq((y + 0.08) / 0.55)).sqrt();
    let ring = ((r - 1.0).abs() * 0.36 - 0.035).max((z + 0.28).abs() - 0.07).max(y + 0.08);
    let ramus = |side: f64| tube(u, side * 0.36, -0.06, 0.045, -0.34, -0.08);
    let mandible = ring.min(ramus(-1.0)).min(ramus(1.0));
    layer(mandible, 1300.0);
    // Teeth: enamel on top of the ring's front.
    let teeth = ((r - 1.0).abs() * 0.36 - 0.025).max((z + 0.18).abs() - 0.035).max(y + 0.2);
    layer(teeth, 2000.0);
}

/// Deterministic noise in [-1, 1) from a voxel index (a 64-bit mix hash).
fn noise(i: usize, j: usize, k: usize) -> f64 {
    let mut h = (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (j as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ (k as u64).wrapping_mul(0x1656_67B1_9E37_79F9);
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
    // Edges two voxels wide on the coarsest axis (normalized units span 2
    // over `dims` voxels, and an edge is 2w wide): narrower edges alias into
    // terraces that shading shows as rings around the highlight.
    let w = 2.0 / *dims.iter().min().expect("3 dims") as f64;
    let mut data = vec![0i16; n];
    let slice = dims[0] * dims[1];
    data.par_chunks_mut(slice).enumerate().for_each(|(k, plane)| {
        let uz = (k as f64 + 0.5) / dims[2] as f64 * 2.0 - 1.0;
        for j in 0..dims[1] {
            let uy = (j as f64 + 0.5) / dims[1] as f64 * 2.0 - 1.0;
            for i in 0..dims[0] {
                let ux = (i as f64 + 0.5) / dims[0] as f64 * 2.0 - 1.0;
                let hu = hu_at([ux, uy, uz], w);
                let amp = if hu <= -990.0 { 10.0 } else { 15.0 };
                plane[i + dims[0] * j] = (hu + amp * noise(i, j, k)).round().clamp(-1024.0, 3071.0) as i16;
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
