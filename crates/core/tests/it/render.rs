//! Integration tests of the renderers against the reference raycaster and
//! against known answers on procedural volumes.

use brickcast_core::camera::ViewSettings;
use brickcast_core::interpolate::Interpolation;
use brickcast_core::math::Mat3;
use brickcast_core::shading::GradientEstimator;
use brickcast_core::*;
use proptest::prelude::*;

fn geometry(spacing: [f64; 3]) -> Geometry {
    Geometry {
        spacing,
        origin: [0.0; 3],
        direction: Mat3::IDENTITY,
    }
}

/// A random-ish smooth volume with structure at all scales (deterministic in `seed`).
pub fn random_volume(dims: [usize; 3], seed: u64, spacing: [f64; 3]) -> Volume {
    let mut state = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    let mut next = move || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (state >> 33) as f64 / (1u64 << 31) as f64
    };
    let blobs: Vec<([f64; 3], f64, f64)> = (0..6)
        .map(|_| ([next(), next(), next()], 0.1 + 0.3 * next(), 400.0 + 1600.0 * next()))
        .collect();
    let noise_amp = 200.0 * next();
    let n = dims[0] * dims[1] * dims[2];
    let mut data = Vec::with_capacity(n);
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                let u = [i as f64 / dims[0] as f64, j as f64 / dims[1] as f64, k as f64 / dims[2] as f64];
                let mut v = -1000.0;
                for (c, r, h) in &blobs {
                    let d2: f64 = (0..3).map(|a| (u[a] - c[a]).powi(2)).sum();
                    v += h * (-d2 / (r * r)).exp();
                }
                v += noise_amp * next();
                data.push(v.clamp(-1024.0, 3071.0) as i16);
            }
        }
    }
    Volume::from_i16(dims, &data, geometry(spacing)).unwrap()
}

pub fn random_tf(seed: u64) -> TransferFunction {
    let mut s = seed;
    let mut next = move || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 33) as f32 / (1u64 << 31) as f32
    };
    let mut xs: Vec<f64> = (0..5).map(|_| -1000.0 + 3000.0 * next() as f64).collect();
    xs.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let colors = xs.iter().map(|&x| (x, [next(), next(), next()])).collect();
    let opacities = xs.iter().map(|&x| (x, if next() < 0.3 { 0.0 } else { next() })).collect();
    TransferFunction::new(colors, opacities, 0.5 + 2.0 * next() as f64).unwrap()
}

/// `tf` with a random gradient opacity: a factor ramp over random
/// magnitudes in 0–400 HU/mm (the random volumes reach a few hundred).
fn with_random_gradient_opacity(tf: TransferFunction, seed: u64) -> TransferFunction {
    let mut s = seed ^ 0x5eed;
    let mut next = move || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 33) as f32 / (1u64 << 31) as f32
    };
    let mut m: Vec<f64> = (0..3).map(|_| 400.0 * next() as f64).collect();
    m.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let points = vec![(m[0], next() * 0.5), (m[1], next()), (m[2], 1.0)];
    tf.with_gradient_opacity(points).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, .. ProptestConfig::default() })]

    /// bricked == linear == reference, bit for bit, for random volumes, brick
    /// shapes, views, transfer functions and blend modes.
    #[test]
    fn fast_renderers_equal_the_reference(
        seed in 0u64..1_000_000,
        dims in prop::array::uniform3(5usize..40),
        brick in prop::array::uniform3(1u32..6),
        az in -180.0f64..180.0, el in -89.0f64..89.0, roll in -180.0f64..180.0,
        zoom in 0.5f64..3.0,
        persp in any::<bool>(),
        mode in 0usize..4,
        shading in any::<bool>(),
        sobel in any::<bool>(),
        ert in prop::sample::select(vec![0.9f32, 0.99, 1.0]),
        spacing in prop::array::uniform3(0.5f64..2.5),
        power in prop::sample::select(vec![24.0f32, 10.0, 0.0, 1.0, 7.5, 128.0, 200.0]),
        isa in prop::sample::select(brickcast_core::simd::Isa::available()),
        gradient_opacity in any::<bool>(),
        nearest in any::<bool>(),
    ) {
        let volume = random_volume(dims, seed, spacing);
        let mut tf = random_tf(seed ^ 0xabcdef);
        if gradient_opacity {
            tf = with_random_gradient_opacity(tf, seed);
        }
        let settings = RenderSettings {
            width: 24, height: 20,
            blend: [BlendMode::Composite, BlendMode::Mip, BlendMode::MinIp, BlendMode::Average][mode],
            shading,
            gradient: if sobel { GradientEstimator::Sobel26 } else { GradientEstimator::CentralDifference },
            interpolation: if nearest { Interpolation::Nearest } else { Interpolation::Linear },
            ert_threshold: ert,
            // Whole powers take the lanes' powi, others powf per lane.
            lighting: brickcast_core::shading::lighting::Lighting { specular_power: power, ..Default::default() },
            view: ViewSettings { azimuth: az, elevation: el, roll, zoom, projection: if persp { Projection::Perspective } else { Projection::Orthographic }, ..Default::default() },
            ..Default::default()
        };
        let want = reference::render(&volume, &tf, &settings).unwrap();
        let shape = BrickShape::new(brick.map(|l| 1usize << l)).unwrap();
        let mut r = Renderer::new(&volume, LayoutChoice::Bricked(shape));
        r.set_isa(isa).unwrap();
        let bricked = r.render(&tf, &settings).unwrap();
        prop_assert_eq!(&bricked, &want, "bricked {} {}", shape, isa);
        let linear = Renderer::new(&volume, LayoutChoice::Linear).render(&tf, &settings).unwrap();
        prop_assert_eq!(&linear, &want);
    }
}

fn homogeneous(dims: [usize; 3], hu: i16, spacing: [f64; 3]) -> Volume {
    Volume::from_i16(dims, &vec![hu; dims[0] * dims[1] * dims[2]], geometry(spacing)).unwrap()
}

/// A homogeneous cube seen along an axis composites to Beer–Lambert:
/// 1 − (1 − α)^(d / unit), d the path length in mm, within 1/255.
#[test]
fn homogeneous_cube_composites_to_beer_lambert() {
    let spacing = [1.0, 1.0, 1.0];
    let v = homogeneous([33, 33, 33], 100, spacing);
    let mut checked_continuous = 0;
    for (alpha, unit, sd) in [
        (0.05f32, 1.0, 0.5),
        (0.02, 2.0, 0.25),
        (0.1, 1.0, 1.0),
        (0.01, 0.5, 0.3),
        (0.05, 1.0, 2.0),
        (0.2, 4.0, 4.0),
    ] {
        let tf = TransferFunction::new(vec![(0.0, [1.0, 1.0, 1.0])], vec![(0.0, alpha)], unit).unwrap();
        let s = RenderSettings {
            width: 9,
            height: 9,
            shading: false,
            ert_threshold: 1.0,
            jitter: false,
            sample_distance: Some(sd),
            view: ViewSettings {
                zoom: 4.0,
                ..Default::default()
            },
            ..Default::default()
        };
        let img = reference::render(&v, &tf, &s).unwrap();
        let center = img.pixels[4 * 9 + 4];
        // The ray crosses the 32 mm box of voxel centres; it takes N samples,
        // N = 32/sd or one more depending on where the sample grid falls.
        let info = VolumeInfo::of(&v);
        let n = brickcast_core::render::Frame::new(&info, &tf, &s).unwrap().rays.ray(4, 4).count as f64;
        assert!((n * sd - 32.0).abs() <= sd + 1e-9, "N = {n}");
        // Beer–Lambert for the N·sd mm the samples stand for.
        let want = 1.0 - (1.0 - alpha as f64).powf(n * sd / unit);
        assert!(
            (center[3] as f64 - want).abs() < 1e-4,
            "alpha {alpha} unit {unit} sd {sd}: got {} want {want}",
            center[3]
        );
        // And for the continuous 32 mm path, within 1/255 when N·sd = 32.
        if (n * sd - 32.0).abs() < 1e-9 {
            let cont = 1.0 - (1.0 - alpha as f64).powf(32.0 / unit);
            assert!((center[3] as f64 - cont).abs() < 1.0 / 255.0, "continuous {cont}");
            checked_continuous += 1;
        }
    }
    assert!(checked_continuous >= 2, "the continuous comparison ran {checked_continuous} times");
}

/// Gradient opacity reads the world-space gradient in HU per mm: a ramp of
/// 10 HU per voxel is 5 HU/mm at 2 mm spacing and 2.5 HU/mm at 4 mm, so a
/// factor that is 0 below 4 HU/mm and 1 above 4.5 keeps the first and
/// hides the second; a homogeneous volume (zero gradient) disappears.
#[test]
fn gradient_opacity_follows_the_gradient_magnitude_in_hu_per_mm() {
    let dims = [24, 24, 24];
    let ramp: Vec<i16> = (0..dims[0] * dims[1] * dims[2]).map(|n| (10 * (n % dims[0])) as i16).collect();
    let tf = TransferFunction::new(vec![(0.0, [1.0; 3])], vec![(0.0, 0.3)], 1.0)
        .unwrap()
        .with_gradient_opacity(vec![(4.0, 0.0), (4.5, 1.0)])
        .unwrap();
    let s = RenderSettings {
        width: 8,
        height: 8,
        shading: false,
        jitter: false,
        ..Default::default()
    };
    let alpha = |v: &Volume| {
        let want = reference::render(v, &tf, &s).unwrap();
        let fast = Renderer::new(v, LayoutChoice::Bricked(BrickShape::DEFAULT))
            .render(&tf, &s)
            .unwrap();
        assert_eq!(fast, want);
        want.pixels[4 * 8 + 4][3]
    };
    let at = |spacing: f64| Volume::from_i16(dims, &ramp, geometry([spacing; 3])).unwrap();
    assert!(alpha(&at(2.0)) > 0.5, "5 HU/mm is kept");
    assert_eq!(alpha(&at(4.0)), 0.0, "2.5 HU/mm is hidden");
    assert_eq!(alpha(&homogeneous(dims, 100, [1.0; 3])), 0.0, "no gradient, no opacity");
    // Without the gradient opacity the same homogeneous volume is seen.
    let plain = TransferFunction::new(vec![(0.0, [1.0; 3])], vec![(0.0, 0.3)], 1.0).unwrap();
    assert!(reference::render(&homogeneous(dims, 100, [1.0; 3]), &plain, &s).unwrap().pixels[36][3] > 0.5);
}

/// MIP of a volume with one bright voxel puts its value at that voxel's projection.
/// A 31³ volume of air (−1000) with one 2000 voxel at (20, 15, 9), a grey
/// ramp over that range, and the radius of its bounding sphere. Anterior
/// view: image x ↔ +i (patient left on the right), image y ↔ −k; zoom
/// 2·radius/31 shows one voxel per pixel on a 31-pixel image.
fn one_bright_voxel() -> (Volume, TransferFunction, [usize; 3], f64) {
    let mut data = vec![-1000i16; 31 * 31 * 31];
    let (bi, bj, bk) = (20usize, 15usize, 9usize);
    data[bi + 31 * (bj + 31 * bk)] = 2000;
    let v = Volume::from_i16([31; 3], &data, geometry([1.0; 3])).unwrap();
    let tf = TransferFunction::new(
        vec![(-1000.0, [0.0; 3]), (2000.0, [1.0; 3])],
        vec![(-1000.0, 0.0), (2000.0, 1.0)],
        1.0,
    )
    .unwrap();
    (v, tf, [bi, bj, bk], (3.0f64 * 30.0 * 30.0).sqrt() / 2.0)
}

#[test]
fn mip_of_one_bright_voxel() {
    let (v, tf, [bi, _, bk], radius) = one_bright_voxel();
    let s = RenderSettings {
        width: 31,
        height: 31,
        blend: BlendMode::Mip,
        view: ViewSettings {
            zoom: 2.0 * radius / 31.0,
            ..Default::default()
        },
        ..Default::default()
    };
    let img = reference::render(&v, &tf, &s).unwrap();
    let (mut best, mut at) = (0.0, 0);
    for (n, p) in img.pixels.iter().enumerate() {
        if p[3] > best {
            best = p[3];
            at = n;
        }
    }
    let (px, py) = (at % 31, at / 31);
    assert_eq!((px, py), (bi, 30 - bk), "brightest pixel");
    // Exactly on the voxel the sampled maximum is the voxel's value (up to sampling).
    assert!(best > 0.5, "peak opacity {best}");
}

/// Nearest-neighbour sampling shows true voxels: the MIP of one bright voxel
/// in air has only the two voxel values (a sharp square about the voxel),
/// where trilinear blurs it into a ramp; every renderer agrees.
#[test]
fn nearest_mip_of_one_bright_voxel_is_a_sharp_square() {
    let (v, tf, [bi, _, bk], radius) = one_bright_voxel();
    let settings = |interpolation| RenderSettings {
        // Four pixels per voxel.
        width: 124,
        height: 124,
        blend: BlendMode::Mip,
        interpolation,
        jitter: false,
        view: ViewSettings {
            zoom: 2.0 * radius / 31.0,
            ..Default::default()
        },
        ..Default::default()
    };
    let distinct = |img: &Image| {
        let mut a: Vec<u32> = img.pixels.iter().map(|p| p[3].to_bits()).collect();
        a.sort_unstable();
        a.dedup();
        a.len()
    };
    let nearest = reference::render(&v, &tf, &settings(Interpolation::Nearest)).unwrap();
    let linear = reference::render(&v, &tf, &settings(Interpolation::Linear)).unwrap();
    assert_eq!(distinct(&nearest), 2, "nearest shows only air and the voxel");
    assert!(distinct(&linear) > 10, "trilinear ramps");
    // The bright square: about one voxel (4×4 pixels) where the voxel projects.
    let bright: Vec<(usize, usize)> = (0..124 * 124)
        .filter(|&n| nearest.pixels[n][3] > 0.5)
        .map(|n| (n % 124, n / 124))
        .collect();
    assert!((9..=25).contains(&bright.len()), "{} bright pixels", bright.len());
    for &(x, y) in &bright {
        assert!(x / 4 == bi && y / 4 == 30 - bk, "bright pixel {x},{y} is not on voxel {bi},{bk}");
    }
    for layout in [LayoutChoice::Linear, LayoutChoice::Bricked(BrickShape::new([8, 8, 8]).unwrap())] {
        assert_eq!(
            Renderer::new(&v, layout).render(&tf, &settings(Interpolation::Nearest)).unwrap(),
            nearest
        );
    }
}

/// Anisotropic spacing scales the image: a cube of voxels with spacing
/// (1, 1, 2.5) looks 2.5× taller than wide from the front.
#[test]
fn anisotropic_spacing_scales_the_image() {
    let v = homogeneous([21, 21, 21], 500, [1.0, 1.0, 2.5]);
    let tf = TransferFunction::new(vec![(0.0, [1.0; 3])], vec![(0.0, 0.0), (400.0, 1.0)], 1.0).unwrap();
    let s = RenderSettings {
        width: 200,
        height: 200,
        shading: false,
        ..Default::default()
    };
    let img = reference::render(&v, &tf, &s).unwrap();
    let covered = |row: usize, col: usize| img.pixels[row * 200 + col][3] > 0.5;
    let width = (0..200).filter(|&c| covered(100, c)).count() as f64;
    let height = (0..200).filter(|&r| covered(r, 100)).count() as f64;
    let ratio = height / width;
    assert!((ratio - 2.5).abs() < 0.1, "height/width = {ratio}");
}

/// Shading off gives the unshaded classification colour; ERT 1.0 is off.
#[test]
fn shading_off_and_ert_off() {
    let v = homogeneous([17, 17, 17], 300, [1.0; 3]);
    let tf = TransferFunction::new(vec![(0.0, [0.2, 0.4, 0.8])], vec![(0.0, 1.0)], 1.0).unwrap();
    let s = RenderSettings {
        width: 5,
        height: 5,
        shading: false,
        view: ViewSettings {
            zoom: 3.0,
            ..Default::default()
        },
        ..Default::default()
    };
    let p = reference::render(&v, &tf, &s).unwrap().pixels[12];
    assert_eq!(p, [0.2, 0.4, 0.8, 1.0]);
    // With alpha 0.3 and ERT off, every sample contributes: alpha is the
    // product formula, strictly above the 0.99 threshold's early stop.
    let tf = TransferFunction::new(vec![(0.0, [1.0; 3])], vec![(0.0, 0.3)], 1.0).unwrap();
    let on = RenderSettings {
        ert_threshold: 0.99,
        ..s.clone()
    };
    let off = RenderSettings { ert_threshold: 1.0, ..s };
    let a_on = reference::render(&v, &tf, &on).unwrap().pixels[12][3];
    let a_off = reference::render(&v, &tf, &off).unwrap().pixels[12][3];
    assert!(a_on >= 0.99 && a_on < a_off, "on {a_on} off {a_off}");
}

/// Bad settings are errors, not panics.
#[test]
fn bad_settings_are_errors() {
    let v = homogeneous([8, 8, 8], 0, [1.0; 3]);
    let tf = TransferFunction::new(vec![(0.0, [1.0; 3])], vec![(0.0, 0.5)], 1.0).unwrap();
    let bad = [
        RenderSettings {
            width: 0,
            ..Default::default()
        },
        RenderSettings {
            sample_distance: Some(0.0),
            ..Default::default()
        },
        RenderSettings {
            sample_distance: Some(f64::NAN),
            ..Default::default()
        },
        RenderSettings {
            sample_distance: Some(1e9),
            ..Default::default()
        },
        RenderSettings {
            ert_threshold: 1.5,
            ..Default::default()
        },
        RenderSettings {
            view: ViewSettings {
                zoom: -1.0,
                ..Default::default()
            },
            ..Default::default()
        },
        RenderSettings {
            view: ViewSettings {
                azimuth: f64::INFINITY,
                ..Default::default()
            },
            ..Default::default()
        },
    ];
    for s in bad {
        assert!(reference::render(&v, &tf, &s).is_err(), "{s:?}");
    }
}

/// The bare fetch loop (benchmark floor) visits every sample of every ray at
/// every kernel level and reads the same values (sums agree up to the order
/// of f32 additions).
#[test]
fn fetch_loop_reads_the_same_samples_at_every_level() {
    let volume = random_volume([37, 29, 41], 5, [1.0, 1.2, 0.8]);
    let tf = random_tf(3);
    let settings = RenderSettings {
        width: 31,
        height: 27,
        view: ViewSettings {
            azimuth: 33.0,
            elevation: 21.0,
            ..Default::default()
        },
        ..Default::default()
    };
    let r = Renderer::new(&volume, LayoutChoice::Bricked(BrickShape::new([8, 4, 16]).unwrap()));
    let (n0, _, sum0) = r.fetch_loop(&tf, &settings, brickcast_core::simd::Isa::Scalar).unwrap();
    assert!(n0 > 10_000, "{n0}");
    for isa in brickcast_core::simd::Isa::available() {
        let (n, _, sum) = r.fetch_loop(&tf, &settings, isa).unwrap();
        assert_eq!(n, n0, "{isa}");
        assert!((sum - sum0).abs() <= 1e-5 * sum0.abs(), "{isa}: {sum} vs {sum0}");
    }
}

/// `render_rows` over the strips between `cuts` (and 0, `height`), stacked.
fn in_strips(r: &Renderer, tf: &TransferFunction, s: &RenderSettings, cuts: &[usize]) -> Image {
    let mut bounds: Vec<usize> = cuts.iter().copied().filter(|&c| 0 < c && c < s.height).collect();
    bounds.extend([0, s.height]);
    bounds.sort_unstable();
    bounds.dedup();
    let mut pixels = Vec::new();
    for w in bounds.windows(2) {
        let strip = r.render_rows(tf, s, w[0]..w[1]).unwrap();
        assert_eq!((strip.width, strip.height), (s.width, w[1] - w[0]));
        pixels.extend(strip.pixels);
    }
    Image {
        width: s.width,
        height: s.height,
        pixels,
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 16, .. ProptestConfig::default() })]

    /// A frame rendered in strips of rows is the whole frame, bit for bit,
    /// on both layouts (the viewer renders its stills so).
    #[test]
    fn strips_of_rows_equal_the_whole_frame(
        seed in 0u64..1_000_000,
        dims in prop::array::uniform3(5usize..40),
        az in -180.0f64..180.0, el in -89.0f64..89.0,
        zoom in 0.5f64..3.0,
        persp in any::<bool>(),
        mode in 0usize..4,
        cuts in prop::collection::vec(1usize..37, 0..5),
        isa in prop::sample::select(brickcast_core::simd::Isa::available()),
    ) {
        let volume = random_volume(dims, seed, [1.0, 0.8, 1.3]);
        let tf = random_tf(seed ^ 0x5a5a);
        let settings = RenderSettings {
            // 37 rows: strips that do not line up with anything.
            width: 23, height: 37,
            blend: [BlendMode::Composite, BlendMode::Mip, BlendMode::MinIp, BlendMode::Average][mode],
            view: ViewSettings { azimuth: az, elevation: el, zoom, projection: if persp { Projection::Perspective } else { Projection::Orthographic }, ..Default::default() },
            ..Default::default()
        };
        let mut bricked = Renderer::new(&volume, LayoutChoice::Bricked(BrickShape::new([8, 8, 8]).unwrap()));
        bricked.set_isa(isa).unwrap();
        for r in [&bricked, &Renderer::new(&volume, LayoutChoice::Linear)] {
            let whole = r.render(&tf, &settings).unwrap();
            prop_assert_eq!(&in_strips(r, &tf, &settings, &cuts), &whole, "cuts {:?}", &cuts);
        }
    }
}

#[test]
fn strips_of_the_phantom_equal_the_whole_frame_and_bad_rows_are_errors() {
    // The phantom with bone: empty space, so skipping and (orthographic)
    // entry points do work; one row per strip at the edges.
    let v = phantom::phantom([48, 40, 44]).unwrap();
    let tf = transfer::presets::preset("bone", v.value_range()).unwrap();
    let r = Renderer::new(&v, LayoutChoice::Bricked(BrickShape::DEFAULT));
    for projection in [Projection::Orthographic, Projection::Perspective] {
        let s = RenderSettings {
            width: 64,
            height: 61,
            view: ViewSettings {
                azimuth: 30.0,
                elevation: 20.0,
                projection,
                ..Default::default()
            },
            ..Default::default()
        };
        let whole = r.render(&tf, &s).unwrap();
        assert!(whole.pixels.iter().any(|p| p[3] > 0.5), "the phantom is visible");
        for cuts in [&[1, 17, 32, 60][..], &[7, 14, 21, 28, 35, 42, 49, 56]] {
            assert!(in_strips(&r, &tf, &s, cuts) == whole, "{projection:?}, cuts {cuts:?}");
        }
        for bad in [0..0, 5..5, 60..62, 61..70] {
            assert_eq!(r.render_rows(&tf, &s, bad.clone()), Err(RenderError::BadRows(bad, 61)));
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, .. ProptestConfig::default() })]

    /// `trace_pixel` walks the frame's own ray: its colour is the rendered
    /// pixel bit for bit, and with the scalar kernel its samples, summed over
    /// every pixel, are the frame's count — on both layouts, both traversals,
    /// both qualities.
    #[test]
    fn a_pixel_trace_is_the_frames_ray(
        seed in 0u64..1_000_000,
        dims in prop::array::uniform3(5usize..40),
        az in -180.0f64..180.0, el in -89.0f64..89.0,
        zoom in 0.5f64..3.0,
        persp in any::<bool>(),
        mode in 0usize..4,
        shading in any::<bool>(),
        ert in prop::sample::select(vec![0.9f32, 1.0]),
        high in any::<bool>(),
    ) {
        let volume = random_volume(dims, seed, [1.0, 0.8, 1.3]);
        let tf = random_tf(seed ^ 0x7e57);
        let settings = RenderSettings {
            width: 13, height: 11,
            blend: [BlendMode::Composite, BlendMode::Mip, BlendMode::MinIp, BlendMode::Average][mode],
            shading,
            ert_threshold: ert,
            quality: if high { Quality::High } else { Quality::Exact },
            view: ViewSettings { azimuth: az, elevation: el, zoom, projection: if persp { Projection::Perspective } else { Projection::Orthographic }, ..Default::default() },
            ..Default::default()
        };
        let bricked = LayoutChoice::Bricked(BrickShape::new([8, 4, 16]).unwrap());
        for (layout, traversal) in [(bricked, Traversal::BlockWise), (bricked, Traversal::RayByRay), (LayoutChoice::Linear, Traversal::RayByRay)] {
            let options = RendererOptions { layout, traversal, isa: brickcast_core::simd::Isa::Scalar, ..Default::default() };
            let r = Renderer::with_options(&volume, options).unwrap();
            let (image, stats) = r.render_with_stats(&tf, &settings).unwrap();
            let mut samples = 0;
            for py in 0..settings.height {
                for px in 0..settings.width {
                    let t = r.trace_pixel(&tf, &settings, px, py).unwrap();
                    prop_assert_eq!(t.rgba, image.pixels[py * settings.width + px], "{:?} {:?} pixel {},{}", layout, traversal, px, py);
                    samples += t.samples() as u64;
                }
            }
            prop_assert_eq!(samples, stats.samples(), "{:?} {:?}", layout, traversal);
        }
        let r = Renderer::new(&volume, bricked);
        prop_assert!(r.trace_pixel(&tf, &settings, settings.width, 0).is_err());
    }
}
