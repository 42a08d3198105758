//! Acceleration structures (§5): every switch combination renders the
//! reference image bit for bit, tested adversarially — thin one-voxel
//! features on brick and octree-node borders, transfer functions with
//! narrow visible windows, values exactly at window edges, diagonal views —
//! and transfer-function changes reset what depends on them.

use brickcast_core::camera::ViewSettings;
use brickcast_core::math::Mat3;
use brickcast_core::skip::{AccelSettings, GradientCache};
use brickcast_core::*;
use proptest::prelude::*;

fn geometry() -> Geometry {
    Geometry {
        spacing: [1.0, 0.9, 1.3],
        origin: [0.0; 3],
        direction: Mat3::IDENTITY,
    }
}

/// Air with one-voxel-thin sheets and rods of `value` on brick and node borders
/// (coordinates ≡ 0, 3, 4, 7 mod 8 and mod 32) and single bright voxels.
fn thin_features(dims: [usize; 3], value: i16, seed: u64) -> Volume {
    let n = dims[0] * dims[1] * dims[2];
    let mut data = vec![-1000i16; n];
    let mut s = seed | 1;
    let mut rnd = |m: usize| {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s % m as u64) as usize
    };
    let borders = [0usize, 3, 4, 7, 8, 15, 16, 31, 32];
    for _ in 0..4 {
        // A sheet x = const on a border.
        let x = borders[rnd(borders.len())].min(dims[0] - 1);
        for k in 0..dims[2] {
            for j in rnd(dims[1])..dims[1] {
                data[x + dims[0] * (j + dims[1] * k)] = value;
            }
        }
        // A rod along z at a border corner.
        let (x, y) = (
            borders[rnd(borders.len())].min(dims[0] - 1),
            borders[rnd(borders.len())].min(dims[1] - 1),
        );
        for k in 0..dims[2] {
            data[x + dims[0] * (y + dims[1] * k)] = value;
        }
        // Isolated voxels.
        for _ in 0..20 {
            let (i, j, k) = (rnd(dims[0]), rnd(dims[1]), rnd(dims[2]));
            data[i + dims[0] * (j + dims[1] * k)] = value;
        }
    }
    Volume::from_i16(dims, &data, geometry()).unwrap()
}

/// A narrow visible window [lo, hi] HU with hard edges (opacity 0 outside).
fn window(lo: f64, hi: f64) -> TransferFunction {
    TransferFunction::new(
        vec![(lo, [1.0, 0.3, 0.2]), (hi, [0.2, 0.5, 1.0])],
        vec![(lo - 0.5, 0.0), (lo, 0.6), (hi, 0.6), (hi + 0.5, 0.0)],
        1.0,
    )
    .unwrap()
}

fn all_switches() -> Vec<AccelSettings> {
    let mut v = Vec::new();
    for bits in 0..16 {
        for gc in [GradientCache::None, GradientCache::Cell, GradientCache::Block] {
            v.push(AccelSettings {
                skip_blocks: bits & 1 == 1,
                skip_octree: bits & 2 == 2,
                invisibility_cache: bits & 4 == 4,
                entry_points: bits & 8 == 8,
                gradient_cache: gc,
            });
        }
    }
    v
}

fn settings(az: f64, el: f64, projection: Projection, accel: AccelSettings) -> RenderSettings {
    RenderSettings {
        width: 36,
        height: 30,
        accel,
        ert_threshold: 0.95,
        view: ViewSettings {
            azimuth: az,
            elevation: el,
            zoom: 1.4,
            projection,
            ..Default::default()
        },
        ..Default::default()
    }
}

#[test]
fn every_switch_combination_equals_the_reference_on_thin_features() {
    let v = thin_features([40, 36, 33], 300, 7);
    let views = [
        (45.0, 35.264389682754654, Projection::Orthographic),
        (0.0, 0.0, Projection::Orthographic),
        (-30.0, 60.0, Projection::Perspective),
        (135.0, -35.26, Projection::Orthographic),
    ];
    // Windows: exactly the feature value, an edge at it, and one that misses it.
    let tfs = [
        window(300.0, 300.0),
        window(-400.0, 300.0),
        window(300.0, 900.0),
        window(301.0, 400.0),
        window(-1000.0, -1000.0),
    ];
    let levels = brickcast_core::simd::Isa::available();
    for (n, (shape, par)) in [
        ([8, 8, 8], Parallelism::new(2, 1).unwrap()),
        ([32, 16, 8], Parallelism::new(1, 2).unwrap()),
        ([4, 4, 4], Parallelism::new(2, 2).unwrap()),
    ]
    .into_iter()
    .enumerate()
    {
        // Two kernel levels per brick shape (first and second frame), so
        // that the three shapes cover every level this CPU has (up to 4).
        let (isa, isa2) = (levels[n % levels.len()], levels[(n + 3) % levels.len()]);
        let options = |traversal| RendererOptions {
            layout: LayoutChoice::Bricked(BrickShape::new(shape).unwrap()),
            parallelism: par,
            traversal,
            isa,
        };
        let mut r = Renderer::with_options(&v, options(Traversal::BlockWise)).unwrap();
        let rr = Renderer::with_options(&v, options(Traversal::RayByRay)).unwrap();
        for tf in &tfs {
            for &(az, el, proj) in &views {
                let want = reference::render(&v, tf, &settings(az, el, proj, AccelSettings::NONE)).unwrap();
                for accel in all_switches() {
                    let s = settings(az, el, proj, accel);
                    assert_eq!(
                        r.render(tf, &s).unwrap(),
                        want,
                        "block-wise {isa} {shape:?} {accel:?} az {az} el {el}"
                    );
                    // Render twice: the second frame uses the filled invisibility cache
                    // (scalar kernel) and another kernel level.
                    r.set_isa(isa2).unwrap();
                    assert_eq!(r.render(tf, &s).unwrap(), want, "second frame {isa2} {shape:?} {accel:?}");
                    r.set_isa(isa).unwrap();
                    assert_eq!(rr.render(tf, &s).unwrap(), want, "ray-by-ray {shape:?} {accel:?}");
                }
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 16, .. ProptestConfig::default() })]

    /// Random smooth volumes, random narrow windows, random views and bricks.
    #[test]
    fn accel_all_equals_reference_on_random_inputs(
        seed in 0u64..100_000,
        dims in prop::array::uniform3(8usize..44),
        brick in prop::array::uniform3(1u32..6),
        lo in -900.0f64..900.0, width in 0.0f64..200.0,
        az in -180.0f64..180.0, el in -85.0f64..85.0,
        persp in any::<bool>(),
        sobel in any::<bool>(),
        isa in prop::sample::select(brickcast_core::simd::Isa::available()),
    ) {
        let n = dims[0] * dims[1] * dims[2];
        let mut s = seed | 1;
        let data: Vec<i16> = (0..n).map(|idx| {
            s ^= s << 13; s ^= s >> 7; s ^= s << 17;
            let (i, j, k) = (idx % dims[0], (idx / dims[0]) % dims[1], idx / (dims[0] * dims[1]));
            let base = 900.0 * ((i as f64 * 0.21).sin() * (j as f64 * 0.17).cos() + (k as f64 * 0.3).sin() * 0.5);
            (base + (s % 40) as f64) as i16
        }).collect();
        let v = Volume::from_i16(dims, &data, geometry()).unwrap();
        let tf = window(lo, lo + width);
        let proj = if persp { Projection::Perspective } else { Projection::Orthographic };
        let mut base = settings(az, el, proj, AccelSettings::NONE);
        if sobel { base.gradient = brickcast_core::shading::GradientEstimator::Sobel26; }
        let want = reference::render(&v, &tf, &base).unwrap();
        let shape = BrickShape::new(brick.map(|l| 1usize << l)).unwrap();
        let options = RendererOptions {
            layout: LayoutChoice::Bricked(shape),
            parallelism: Parallelism::new(2, 1).unwrap(),
            traversal: Traversal::BlockWise,
            isa,
        };
        let r = Renderer::with_options(&v, options).unwrap();
        let s = RenderSettings { accel: AccelSettings::ALL, ..base };
        prop_assert_eq!(r.render(&tf, &s).unwrap(), want.clone());
        prop_assert_eq!(r.render(&tf, &s).unwrap(), want);
    }
}

/// A transfer-function change resets the invisibility cache and the block
/// classification: the new image equals the reference with the new function,
/// although the old one had marked the now-visible cells invisible.
#[test]
fn transfer_function_change_resets_the_caches() {
    let v = thin_features([40, 40, 40], 300, 3);
    // 32³ bricks: leaf nodes of 4³ cells, so the cell cache has work inside visible leaves.
    let mut r = Renderer::with_options(
        &v,
        RendererOptions {
            layout: LayoutChoice::Bricked(BrickShape::cubic(32).unwrap()),
            parallelism: Parallelism::new(2, 1).unwrap(),
            traversal: Traversal::BlockWise,
            ..Default::default()
        },
    )
    .unwrap();
    // The cell invisibility cache belongs to the scalar kernel (the packet kernel leaves it out).
    r.set_isa(brickcast_core::simd::Isa::Scalar).unwrap();
    let a = window(-1000.0, -990.0); // only air visible: features' cells classified invisible... and air ones visible
    let b = window(250.0, 350.0); // only the features
    for tf in [&a, &b, &a, &b] {
        let s = settings(20.0, 10.0, Projection::Orthographic, AccelSettings::ALL);
        let want = reference::render(&v, tf, &settings(20.0, 10.0, Projection::Orthographic, AccelSettings::NONE)).unwrap();
        assert_eq!(r.render(tf, &s).unwrap(), want);
        if tf == &b {
            assert!(r.invisible_cells() > 0, "the cache fills");
        }
    }
    // Same revision, different sample distance: the classification is redone too.
    let s = RenderSettings {
        sample_distance: Some(0.3),
        ..settings(20.0, 10.0, Projection::Orthographic, AccelSettings::ALL)
    };
    assert_eq!(r.render(&b, &s).unwrap(), reference::render(&v, &b, &s).unwrap());
}

/// Skipping really skips: with `bone`-like windows on mostly-air data,
/// `--accel all` processes far fewer samples than `--accel none`.
#[test]
fn skipping_reduces_the_samples_processed() {
    let v = thin_features([64, 64, 64], 300, 5);
    let r = Renderer::with_options(
        &v,
        RendererOptions {
            layout: LayoutChoice::Bricked(BrickShape::cubic(16).unwrap()),
            parallelism: Parallelism::new(2, 1).unwrap(),
            traversal: Traversal::BlockWise,
            ..Default::default()
        },
    )
    .unwrap();
    let tf = window(250.0, 350.0);
    let none = r
        .render_with_stats(&tf, &settings(30.0, 20.0, Projection::Orthographic, AccelSettings::NONE))
        .unwrap()
        .1
        .samples();
    let all = r
        .render_with_stats(
            &tf,
            &settings(
                30.0,
                20.0,
                Projection::Orthographic,
                AccelSettings {
                    invisibility_cache: false,
                    ..AccelSettings::ALL
                },
            ),
        )
        .unwrap()
        .1
        .samples();
    assert!(all * 3 < none, "samples with skipping {all}, without {none}");
}

#[test]
fn memory_overhead_is_about_ten_percent() {
    let v = thin_features([64, 64, 64], 300, 5);
    let r = Renderer::new(&v, LayoutChoice::Bricked(BrickShape::DEFAULT));
    r.render(
        &window(250.0, 350.0),
        &settings(0.0, 0.0, Projection::Orthographic, AccelSettings::ALL),
    )
    .unwrap();
    let m = r.memory_report();
    let accel = m.min_max_octree + m.node_visibility + m.invisibility_cache;
    let ratio = accel as f64 / m.volume_samples as f64;
    assert!((0.09..0.11).contains(&ratio), "per-volume structures / samples = {ratio} ({m:?})");
}
