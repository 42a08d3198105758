//! Block-wise traversal and the SMP/SMT scheduler (§3.3, §4): the same image
//! as the reference for every view, brick size, thread count and SMT
//! setting; and the block-list order is front to back along every ray.

use brickcast_core::camera::ViewSettings;
use brickcast_core::math::Mat3;
use brickcast_core::ray::locate;
use brickcast_core::render::Frame;
use brickcast_core::traversal::BlockLists;
use brickcast_core::volume::BrickedLayout;
use brickcast_core::*;
use proptest::prelude::*;

fn volume(dims: [usize; 3], seed: u64, spacing: [f64; 3], direction: Mat3) -> Volume {
    let mut s = seed.wrapping_add(0x9E3779B97F4A7C15);
    let n = dims[0] * dims[1] * dims[2];
    let data: Vec<i16> = (0..n)
        .map(|idx| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let (i, j, k) = (idx % dims[0], (idx / dims[0]) % dims[1], idx / (dims[0] * dims[1]));
            let smooth = ((i as f64 * 0.4).sin() + (j as f64 * 0.3).cos() + (k as f64 * 0.5).sin()) * 500.0;
            (smooth + (s % 300) as f64 - 150.0) as i16
        })
        .collect();
    Volume::from_i16(
        dims,
        &data,
        Geometry {
            spacing,
            origin: [3.0, -7.0, 11.0],
            direction,
        },
    )
    .unwrap()
}

fn tf() -> TransferFunction {
    TransferFunction::new(
        vec![(-1500.0, [0.1, 0.2, 0.9]), (0.0, [0.9, 0.3, 0.2]), (1500.0, [1.0, 1.0, 0.6])],
        vec![(-1500.0, 0.0), (-300.0, 0.0), (200.0, 0.08), (900.0, 0.4), (1500.0, 0.9)],
        1.0,
    )
    .unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 20, .. ProptestConfig::default() })]

    /// Block-wise == reference for random views, bricks, threads and SMT.
    #[test]
    fn blockwise_equals_reference(
        seed in 0u64..10_000,
        dims in prop::array::uniform3(6usize..48),
        brick in prop::array::uniform3(1u32..5),
        az in -180.0f64..180.0, el in -89.0f64..89.0,
        zoom in 0.3f64..4.0,
        persp in any::<bool>(),
        cores in 1usize..4, smt in 1usize..3,
        rot in -40.0f64..40.0,
        isa in prop::sample::select(brickcast_core::simd::Isa::available()),
    ) {
        let dir = Mat3::rotation(brickcast_core::math::Vec3::new(0.3, 1.0, 0.2), rot);
        let v = volume(dims, seed, [0.9, 1.1, 1.7], dir);
        let settings = RenderSettings {
            width: 23, height: 19,
            view: ViewSettings { azimuth: az, elevation: el, zoom, projection: if persp { Projection::Perspective } else { Projection::Orthographic }, ..Default::default() },
            ..Default::default()
        };
        let want = reference::render(&v, &tf(), &settings).unwrap();
        let shape = BrickShape::new(brick.map(|l| 1usize << l)).unwrap();
        let options = RendererOptions {
            layout: LayoutChoice::Bricked(shape),
            parallelism: Parallelism::new(cores, smt).unwrap(),
            traversal: Traversal::BlockWise,
            isa,
        };
        let r = Renderer::with_options(&v, options).unwrap();
        prop_assert_eq!(r.render(&tf(), &settings).unwrap(), want);
    }
}

/// The same image at 1, 2 and 4 threads, with SMT forced to 2 lanes per core.
#[test]
fn image_is_independent_of_threads_and_smt() {
    let v = volume([40, 36, 44], 5, [0.7, 0.7, 2.5], Mat3::IDENTITY);
    let s = RenderSettings {
        width: 64,
        height: 48,
        view: ViewSettings {
            azimuth: 33.0,
            elevation: 21.0,
            ..Default::default()
        },
        ..Default::default()
    };
    let want = reference::render(&v, &tf(), &s).unwrap();
    for (cores, smt) in [(1, 1), (2, 1), (4, 1), (1, 2), (2, 2)] {
        let r = Renderer::with_options(
            &v,
            RendererOptions {
                layout: LayoutChoice::Bricked(BrickShape::cubic(8).unwrap()),
                parallelism: Parallelism::new(cores, smt).unwrap(),
                traversal: Traversal::BlockWise,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(r.render(&tf(), &s).unwrap(), want, "{cores} cores × {smt}");
        // And the pool survives across frames.
        assert_eq!(r.render(&tf(), &s).unwrap(), want, "second frame, {cores} cores × {smt}");
    }
}

/// Rays that graze brick edges and corners: views along axes and exact
/// diagonals, where sample positions fall on brick faces.
#[test]
fn grazing_views_along_axes_and_diagonals() {
    let v = volume([32, 32, 32], 11, [1.0; 3], Mat3::IDENTITY);
    for (az, el) in [
        (0.0, 0.0),
        (90.0, 0.0),
        (45.0, 0.0),
        (45.0, 35.264389682754654),
        (0.0, 90.0),
        (180.0, -45.0),
        (-135.0, -35.26),
    ] {
        for projection in [Projection::Orthographic, Projection::Perspective] {
            let s = RenderSettings {
                width: 33,
                height: 33,
                view: ViewSettings {
                    azimuth: az,
                    elevation: el,
                    projection,
                    ..Default::default()
                },
                ..Default::default()
            };
            let want = reference::render(&v, &tf(), &s).unwrap();
            let r = Renderer::with_options(
                &v,
                RendererOptions {
                    layout: LayoutChoice::Bricked(BrickShape::cubic(8).unwrap()),
                    parallelism: Parallelism::new(2, 1).unwrap(),
                    traversal: Traversal::BlockWise,
                    ..Default::default()
                },
            )
            .unwrap();
            assert_eq!(r.render(&tf(), &s).unwrap(), want, "az {az} el {el} {projection:?}");
        }
    }
}

/// A perspective camera inside the volume: rays start inside a brick.
#[test]
fn perspective_camera_inside_the_volume() {
    let v = volume([40, 40, 40], 3, [1.0; 3], Mat3::IDENTITY);
    // Zoomed perspective at a short distance puts the eye inside the box:
    // frame distance = radius / sin(half angle); emulate by a wide view angle.
    for az in [0.0, 60.0, 200.0] {
        let s = RenderSettings {
            width: 30,
            height: 30,
            view: ViewSettings {
                azimuth: az,
                elevation: 10.0,
                projection: Projection::Perspective,
                view_angle: 60.0,
                dolly: 5.0,
                ..Default::default()
            },
            ..Default::default()
        };
        let info = VolumeInfo::of(&v);
        let frame = Frame::new(&info, &tf(), &s).unwrap();
        let eye = v.geometry().voxel_from_world().apply_point(frame.rays.camera().position);
        assert!(eye.to_array().iter().all(|&c| c > 0.0 && c < 39.0), "eye {eye:?} should be inside");
        let want = reference::render(&v, &tf(), &s).unwrap();
        let r = Renderer::with_options(
            &v,
            RendererOptions {
                layout: LayoutChoice::Bricked(BrickShape::cubic(8).unwrap()),
                parallelism: Parallelism::new(2, 2).unwrap(),
                traversal: Traversal::BlockWise,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(r.render(&tf(), &s).unwrap(), want, "az {az}");
    }
}

/// The ordering property: along every ray, the list index of the block of
/// each sample never decreases (so rays only move to later lists), for
/// orthographic octant lists and perspective eye-block lists.
#[test]
fn block_lists_are_front_to_back_along_every_ray() {
    let v = volume(
        [50, 37, 29],
        1,
        [0.8, 1.0, 1.9],
        Mat3::rotation(brickcast_core::math::Vec3::new(1.0, 0.5, 0.2), 23.0),
    );
    let shape = BrickShape::new([8, 4, 16]).unwrap();
    let layout = BrickedLayout::new(&v, shape).unwrap();
    let lists = BlockLists::new(layout.bricks());
    let info = VolumeInfo::of(&v);
    let dims = v.dims();
    let mut checked = 0usize;
    for (az, el, persp, angle) in [
        (10.0, 20.0, false, 30.0),
        (-100.0, 60.0, false, 30.0),
        (170.0, -30.0, true, 30.0),
        (45.0, 45.0, true, 150.0),
        (0.0, 0.0, true, 160.0),
        (30.0, 10.0, true, 60.0),
    ] {
        let s = RenderSettings {
            width: 40,
            height: 40,
            view: ViewSettings {
                azimuth: az,
                elevation: el,
                projection: if persp { Projection::Perspective } else { Projection::Orthographic },
                view_angle: angle,
                dolly: if angle == 60.0 { 5.0 } else { 1.0 },
                ..Default::default()
            },
            ..Default::default()
        };
        let frame = Frame::new(&info, &tf(), &s).unwrap();
        let cam = frame.rays.camera();
        let vfw = v.geometry().voxel_from_world();
        let order = if persp {
            lists.perspective(vfw.apply_point(cam.position).to_vec(), shape.log2())
        } else {
            lists.octant(vfw.apply_vec(cam.direction()).to_f32()).clone()
        };
        for py in 0..40 {
            for px in 0..40 {
                let ray = frame.rays.ray(px, py);
                let mut last = 0u32;
                for m in 0..ray.count {
                    let p = ray.position(m);
                    let b = layout.brick_of(locate(p[0], dims[0]).0, locate(p[1], dims[1]).0, locate(p[2], dims[2]).0);
                    let l = order.order[b];
                    assert!(l >= last, "ray {px},{py} sample {m}: list {l} after {last}");
                    last = l;
                    checked += 1;
                }
            }
        }
    }
    assert!(checked > 10_000);
}

/// A crop box and a clip plane are honoured by the block-wise renderer
/// exactly as by the reference, and they do remove what they should.
#[test]
fn crop_and_clip_equal_the_reference() {
    use brickcast_core::ray::Clipping;
    let v = volume([40, 40, 40], 9, [1.0; 3], Mat3::IDENTITY);
    let base = RenderSettings {
        width: 40,
        height: 40,
        view: ViewSettings {
            azimuth: 30.0,
            elevation: 20.0,
            ..Default::default()
        },
        ..Default::default()
    };
    let full = reference::render(&v, &tf(), &base).unwrap();
    let clippings = [
        Clipping {
            crop: Some([[5.0, -5.0, 12.0], [30.0, 20.0, 40.0]]),
            plane: None,
        },
        Clipping {
            crop: None,
            plane: Some([[23.0, 13.0, 30.0], [1.0, 0.5, -0.3]]),
        },
        Clipping {
            crop: Some([[3.0, -7.0, 11.0], [20.0, 30.0, 50.0]]),
            plane: Some([[23.0, 13.0, 30.0], [0.0, -1.0, 0.0]]),
        },
    ];
    for c in clippings {
        let s = RenderSettings {
            clipping: c,
            ..base.clone()
        };
        let want = reference::render(&v, &tf(), &s).unwrap();
        assert_ne!(want, full, "{c:?} should change the image");
        for (cores, smt) in [(1, 1), (2, 2)] {
            let r = Renderer::with_options(
                &v,
                RendererOptions {
                    layout: LayoutChoice::Bricked(BrickShape::cubic(8).unwrap()),
                    parallelism: Parallelism::new(cores, smt).unwrap(),
                    traversal: Traversal::BlockWise,
                    ..Default::default()
                },
            )
            .unwrap();
            assert_eq!(r.render(&tf(), &s).unwrap(), want, "{c:?}");
        }
    }
    // A crop box outside the volume leaves nothing.
    let s = RenderSettings {
        clipping: Clipping {
            crop: Some([[-100.0; 3], [-90.0; 3]]),
            plane: None,
        },
        ..base
    };
    assert!(reference::render(&v, &tf(), &s).unwrap().pixels.iter().all(|p| p[3] == 0.0));
}

/// One renderer used from several threads at once (as the server does):
/// frames queue, none deadlocks, every image is right.
#[test]
fn concurrent_frames_from_several_threads() {
    let v = volume([24, 24, 24], 2, [1.0; 3], Mat3::IDENTITY);
    let r = Renderer::with_options(
        &v,
        RendererOptions {
            layout: LayoutChoice::Bricked(BrickShape::cubic(8).unwrap()),
            parallelism: Parallelism::new(2, 1).unwrap(),
            traversal: Traversal::BlockWise,
            ..Default::default()
        },
    )
    .unwrap();
    let s = RenderSettings {
        width: 16,
        height: 16,
        ..Default::default()
    };
    let want = reference::render(&v, &tf(), &s).unwrap();
    std::thread::scope(|sc| {
        for _ in 0..4 {
            sc.spawn(|| {
                for _ in 0..5 {
                    assert_eq!(r.render(&tf(), &s).unwrap(), want);
                }
            });
        }
    });
}
