//! Sort-last rendering in parts ([`brickcast_core::sortlast`]): the parts
//! tile the cells, every sample is taken by exactly one part, and the
//! parts' composited image is the one-pass image within the module doc's
//! bound (exact for MIP / MinIP, rounding without early termination,
//! (1 − θ) times the brightest shaded colour with it), on random volumes, transfer functions and views,
//! orthographic and perspective, the eye inside the volume too.

use brickcast_core::camera::ViewSettings;
use brickcast_core::composite;
use brickcast_core::render::Frame;
use brickcast_core::sortlast::{self, Part, Partition, Viewpoint};
use brickcast_core::*;
use proptest::prelude::*;

use crate::render::{random_tf, random_volume};

/// Renders `volume` in `n` parts and composites them; also returns the
/// one-pass image of the same renderer.
fn parts_and_whole(
    volume: &Volume,
    tf: &TransferFunction,
    settings: &RenderSettings,
    shape: BrickShape,
    n: usize,
    isa: simd::Isa,
) -> (Image, Image) {
    let mut r = Renderer::new(volume, LayoutChoice::Bricked(shape));
    r.set_isa(isa).unwrap();
    let whole = r.render(tf, settings).unwrap();
    let weights = r.brick_weights(tf, settings).unwrap();
    let partition = Partition::kd(volume.dims(), shape, &weights, n);
    assert_eq!(partition.parts().len(), n);
    let frame = Frame::new(r.info(), tf, settings).unwrap();
    let order = partition.order(frame.rays.viewpoint());
    let partials: Vec<Image> = partition
        .parts()
        .iter()
        .map(|p| r.render_part(tf, settings, p).unwrap().0)
        .collect();
    let layers: Vec<&Image> = order.iter().map(|&i| &partials[i]).collect();
    let mut image = sortlast::composite(settings.blend, &layers);
    sortlast::finish(&mut image, settings.blend, &frame.table);
    (image, whole)
}

/// The largest change of a finished average pixel between neighbouring
/// stored values: what a mean rounded to the next table entry can change.
fn table_step(volume: &Volume, tf: &TransferFunction, settings: &RenderSettings) -> f32 {
    let frame = Frame::new(&VolumeInfo::of(volume), tf, settings).unwrap();
    let (lo, hi) = volume.stored_range();
    let pixel = |s: u16| composite::finish([s as f32, 1.0, 0.0, 0.0], BlendMode::Average, &frame.table);
    (lo..hi)
        .map(|s| {
            let (p, q) = (pixel(s), pixel(s + 1));
            (0..4).map(|c| (p[c] - q[c]).abs()).fold(0.0, f32::max)
        })
        .fold(0.0, f32::max)
}

fn max_diff(a: &Image, b: &Image) -> f32 {
    a.pixels
        .iter()
        .zip(&b.pixels)
        .flat_map(|(p, q)| (0..4).map(move |c| (p[c] - q[c]).abs()))
        .fold(0.0, f32::max)
}

fn max_diff_u8(a: &Image, b: &Image) -> u8 {
    let (x, y) = (a.to_rgba8([0.1, 0.2, 0.3]), b.to_rgba8([0.1, 0.2, 0.3]));
    x.iter().zip(&y).map(|(p, q)| p.abs_diff(*q)).max().unwrap_or(0)
}

#[test]
fn parts_tile_the_cells_and_each_sample_has_one_part() {
    let dims: [usize; 3] = [37, 20, 45];
    let shape = BrickShape::new([8, 8, 8]).unwrap();
    let bricks: usize = dims.iter().map(|d| d.div_ceil(8)).product();
    for n in 1..=7 {
        let weights: Vec<u64> = (0..bricks as u64).map(|b| b % 3).collect();
        let p = Partition::kd(dims, shape, &weights, n);
        let mut count = vec![0u8; 36 * 19 * 44];
        for part in p.parts() {
            let [x, y, z] = part.cells;
            for k in z[0]..z[1] {
                for j in y[0]..y[1] {
                    for i in x[0]..x[1] {
                        count[i + 36 * (j + 19 * k)] += 1;
                    }
                }
            }
        }
        assert!(count.iter().all(|&c| c == 1), "{n} parts must tile the cells once");
        let mut order = p.order(Viewpoint::Direction([0.3, -0.5, 0.8]));
        order.sort();
        assert_eq!(order, (0..n).collect::<Vec<_>>());
    }
}

#[test]
fn weights_balance_the_parts() {
    // Weight only in the last quarter along x (the axis split first: all
    // extents are equal) of a 16×16×16-brick grid: two parts split where
    // the weight halves (x = 14 bricks), not where the volume does (8,
    // which would give 0 and 1024).
    let dims = [128, 128, 128];
    let shape = BrickShape::new([8, 8, 8]).unwrap();
    let weights: Vec<u64> = (0..16 * 16 * 16).map(|b| (b % 16 >= 12) as u64).collect();
    let p = Partition::kd(dims, shape, &weights, 2);
    let weight_of = |part: &Part| -> u64 {
        (0..4096)
            .filter(|b| {
                let c = [b % 16 * 8, b / 16 % 16 * 8, b / 256 * 8];
                (0..3).all(|a| (part.cells[a][0]..part.cells[a][1]).contains(&c[a]))
            })
            .map(|b| weights[b])
            .sum()
    };
    let w: Vec<u64> = p.parts().iter().map(weight_of).collect();
    assert_eq!(w.iter().sum::<u64>(), 1024);
    assert_eq!(w, vec![512, 512], "unbalanced {:?}", p.parts());
}

#[test]
fn sample_ranges_cut_each_ray_once() {
    let volume = random_volume([30, 26, 22], 7, [1.0, 0.8, 1.3]);
    let tf = random_tf(3);
    for persp in [false, true] {
        let settings = RenderSettings {
            width: 17,
            height: 13,
            view: ViewSettings {
                azimuth: 37.0,
                elevation: 21.0,
                projection: if persp { Projection::Perspective } else { Projection::Orthographic },
                dolly: if persp { 2.5 } else { 1.0 },
                ..Default::default()
            },
            ..Default::default()
        };
        let frame = Frame::new(&VolumeInfo::of(&volume), &tf, &settings).unwrap();
        let p = Partition::kd(volume.dims(), BrickShape::new([8, 8, 8]).unwrap(), &[0; 48], 5);
        for py in 0..13 {
            for px in 0..17 {
                let ray = frame.rays.ray(px, py);
                // Each sample of a part's range has its cell in that part.
                for part in p.parts() {
                    let (a, b) = part.sample_range(&ray);
                    for m in a..b {
                        let q = ray.position(m);
                        for ax in 0..3 {
                            let c = brickcast_core::ray::locate(q[ax], volume.dims()[ax]).0;
                            assert!((part.cells[ax][0]..part.cells[ax][1]).contains(&c), "pixel ({px}, {py}) sample {m}");
                        }
                    }
                }
                let mut ranges: Vec<(u32, u32)> = p.parts().iter().map(|part| part.sample_range(&ray)).filter(|r| r.0 < r.1).collect();
                ranges.sort();
                // The non-empty ranges are consecutive and cover every sample.
                let mut next = 0;
                for (a, b) in ranges {
                    assert_eq!(a, next, "pixel ({px}, {py})");
                    next = b;
                }
                assert_eq!(next, ray.count, "pixel ({px}, {py})");
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, .. ProptestConfig::default() })]

    /// Parts composited in order give the one-pass image: exactly for MIP
    /// and MinIP, within float rounding without early termination, within
    /// (1 − θ) · max(1, ka + kd + ks) with it; with pre-integrated
    /// segments too (each segment is its back sample's, in one part).
    #[test]
    fn composited_parts_equal_one_pass(
        seed in 0u64..1_000_000,
        dims in prop::array::uniform3(9usize..40),
        brick in prop::array::uniform3(2u32..4),
        n in 1usize..5,
        az in -180.0f64..180.0, el in -89.0f64..89.0,
        persp in any::<bool>(),
        inside in any::<bool>(),
        mode in 0usize..4,
        shading in any::<bool>(),
        ert in prop::sample::select(vec![0.9f32, 0.99, 1.0]),
        isa in prop::sample::select(brickcast_core::simd::Isa::available()),
        high in any::<bool>(),
    ) {
        let volume = random_volume(dims, seed, [1.0, 0.9, 1.2]);
        let tf = random_tf(seed ^ 0x5151);
        let blend = [BlendMode::Composite, BlendMode::Mip, BlendMode::MinIp, BlendMode::Average][mode];
        let settings = RenderSettings {
            width: 23, height: 19,
            blend,
            shading,
            ert_threshold: ert,
            quality: if high { Quality::High } else { Quality::Exact },
            view: ViewSettings {
                azimuth: az, elevation: el,
                projection: if persp { Projection::Perspective } else { Projection::Orthographic },
                // dolly 3: the perspective eye inside the volume.
                dolly: if persp && inside { 3.0 } else { 1.0 },
                ..Default::default()
            },
            ..Default::default()
        };
        let shape = BrickShape::new(brick.map(|l| 1usize << l)).unwrap();
        let (parts, whole) = parts_and_whole(&volume, &tf, &settings, shape, n, isa);
        let d = max_diff(&parts, &whole);
        match blend {
            BlendMode::Mip | BlendMode::MinIp => prop_assert!(parts == whole, "{:?}: max difference {d}", blend),
            BlendMode::Composite if ert < 1.0 => {
                // The transparency left where one pass stops, 1 − θ, times the brightest shaded channel.
                let l = settings.lighting;
                let bound = (1.0 - ert) * (l.ambient + l.diffuse + l.specular).max(1.0) + 1e-5;
                prop_assert!(d <= bound, "max difference {d} > {bound}");
                // 8 bits: the bound plus one level of rounding; 4 at θ = 0.99.
                let levels = (bound * 255.0).floor() as u8 + 1;
                prop_assert!(max_diff_u8(&parts, &whole) <= levels);
            }
            // The mean's sums differ in order: it may round to the neighbouring table entry.
            BlendMode::Average => {
                let step = table_step(&volume, &tf, &settings);
                prop_assert!(d <= step + 1e-5, "average: max difference {d} > one table step {step}");
            }
            _ => prop_assert!(d <= 1e-4, "max difference {d} without early termination"),
        }
    }
}
