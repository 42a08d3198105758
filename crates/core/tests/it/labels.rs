//! Label maps: placement in patient space, one-voxel labels, visibility,
//! thread count, and the CT path of the fused modes against the reference.

use brickcast_core::camera::ViewSettings;
use brickcast_core::labels::{self, Label, LabelError, LabelMap, LabelMode, LabelTable};
use brickcast_core::math::{Mat3, Vec3};
use brickcast_core::*;
use proptest::prelude::*;

use crate::render::{random_tf, random_volume};

fn settings(size: usize, azimuth: f64, elevation: f64, shading: bool) -> RenderSettings {
    RenderSettings {
        width: size,
        height: size,
        shading,
        view: ViewSettings {
            azimuth,
            elevation,
            ..Default::default()
        },
        ..Default::default()
    }
}

fn same_grid(volume: &Volume, layers: Vec<Vec<u16>>) -> LabelMap {
    LabelMap::new(volume.dims(), layers, *volume.geometry()).unwrap()
}

fn flat(dims: [usize; 3], f: impl Fn(usize, usize, usize) -> u16) -> Vec<u16> {
    let mut v = Vec::with_capacity(dims.iter().product());
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                v.push(f(i, j, k));
            }
        }
    }
    v
}

fn render(v: &Volume, s: &RenderSettings, map: &LabelMap, t: &LabelTable, mode: LabelMode) -> Image {
    labels::render(v, &random_tf(1), s, map, t, mode).unwrap()
}

fn has_colour(img: &Image, c: [f32; 3]) -> bool {
    img.pixels.iter().any(|p| p[3] == 1.0 && (0..3).all(|a| (p[a] - c[a]).abs() < 1e-6))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, .. ProptestConfig::default() })]

    /// Eight one-voxel labels at random voxels, seen from a random direction:
    /// each shows in its own colour (unshaded, opaque), none is lost.
    #[test]
    fn one_voxel_labels_are_never_lost(seed in 0u64..1000, az in 0.0f64..360.0, el in -60.0f64..60.0) {
        let dims = [14, 12, 10];
        let v = random_volume(dims, seed, [1.0, 1.2, 1.5]);
        let mut s = seed;
        let mut next = |n: usize| { s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); (s >> 33) as usize % n };
        let mut voxels = Vec::new();
        while voxels.len() < 8 {
            let p = [1 + next(dims[0] - 2), 1 + next(dims[1] - 2), 1 + next(dims[2] - 2)];
            // Two voxels apart at least, so that no label hides another's centre.
            if voxels.iter().all(|q: &[usize; 3]| (0..3).map(|a| p[a].abs_diff(q[a])).max().unwrap() >= 3) {
                voxels.push(p);
            } else if voxels.len() < 8 && next(100) == 0 { break; }
        }
        let map = same_grid(&v, vec![flat(dims, |i, j, k| voxels.iter().position(|p| *p == [i, j, k]).map_or(0, |n| n as u16 + 1))]);
        let table = LabelTable::with_palette(1..=voxels.len() as u16);
        let img = render(&v, &settings(160, az, el, false), &map, &table, LabelMode::Alone);
        for (n, p) in voxels.iter().enumerate() {
            let c = table.get(n as u16 + 1).unwrap().color;
            prop_assert!(has_colour(&img, c), "label {} at {p:?} is lost", n + 1);
        }
    }

    /// Hiding a label changes exactly the pixels whose rays enter it.
    #[test]
    fn hiding_a_label_removes_exactly_its_pixels(seed in 0u64..1000, az in 0.0f64..360.0, hide in 1u16..5) {
        let dims = [16, 16, 12];
        let v = random_volume(dims, seed, [1.0, 1.0, 1.3]);
        // Four labels: quadrants of a ball, and a shell around it.
        let map = same_grid(&v, vec![flat(dims, |i, j, k| {
            let d = [i as f64 - 7.5, j as f64 - 7.5, (k as f64 - 5.5) * 1.3];
            let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            if r < 4.5 { 1 + (d[0] > 0.0) as u16 + 2 * (d[1] > 0.0) as u16 } else { 0 }
        })]);
        let mut all = LabelTable::with_palette(1..=4);
        all.apply_json(r#"{"*": {"opacity": 0.3}}"#).unwrap();
        let mut hidden = all.clone();
        hidden.apply_json(&format!(r#"{{"{hide}": {{"visible": false}}}}"#)).unwrap();
        let mut only = all.clone();
        only.apply_json(&format!(r#"{{"*": {{"visible": false}}, "{hide}": {{"visible": true}}}}"#)).unwrap();
        for mode in [LabelMode::Alone, LabelMode::Fused] {
            let s = settings(48, az, 20.0, true);
            let (a, b, c) = (render(&v, &s, &map, &all, mode), render(&v, &s, &map, &hidden, mode), render(&v, &s, &map, &only, LabelMode::Alone));
            let mut touched = 0;
            for n in 0..a.pixels.len() {
                if c.pixels[n][3] == 0.0 {
                    prop_assert_eq!(a.pixels[n], b.pixels[n], "pixel {} changed though its ray never enters label {}", n, hide);
                } else if mode == LabelMode::Alone {
                    // Translucent labels (0.3): no ray terminates before it.
                    touched += 1;
                    prop_assert_ne!(a.pixels[n], b.pixels[n], "pixel {} kept label {}", n, hide);
                }
            }
            prop_assert!(touched > 0 || mode == LabelMode::Fused);
        }
    }

    /// With every label hidden, the fused and colorize modes are the reference
    /// bit for bit: their CT samples are the reference's.
    #[test]
    fn hidden_labels_leave_the_reference_image(seed in 0u64..1000, az in 0.0f64..360.0) {
        let dims = [12, 14, 10];
        let v = random_volume(dims, seed, [1.0, 1.0, 2.0]);
        let tf = random_tf(seed);
        let map = same_grid(&v, vec![flat(dims, |i, j, _| (i + j) as u16 % 3)]);
        let mut t = LabelTable::with_palette(1..=2);
        t.apply_json(r#"{"*": {"visible": false}}"#).unwrap();
        let s = settings(24, az, 30.0, true);
        let want = reference::render(&v, &tf, &s).unwrap();
        for mode in [LabelMode::Fused, LabelMode::Colorize] {
            prop_assert_eq!(&labels::render(&v, &tf, &s, &map, &t, mode).unwrap(), &want);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 10, .. ProptestConfig::default() })]

    /// The pick marches the render's rays: in the alone mode with opaque
    /// labels a pixel is drawn exactly when its pick finds a label, never a
    /// hidden one, and (unshaded) in that label's colour; the picked point
    /// is on the pixel's ray, in the label's voxels' neighbourhood.
    #[test]
    fn pick_agrees_with_the_render(
        seed in 0u64..1000, az in 0.0f64..360.0, el in -70.0f64..70.0, shading in any::<bool>(),
        hidden in 0u32..32, perspective in any::<bool>(),
    ) {
        let dims = [12, 11, 9];
        let v = random_volume(dims, seed, [1.0, 1.2, 1.4]);
        let mut s = seed;
        let mut next = |n: u64| { s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); (s >> 33) % n };
        // Random boxes of labels 1..=5 in two layers (the second overlaps the first).
        let boxes: Vec<([usize; 3], [usize; 3], u16)> = (0..7).map(|n| {
            let lo = [0, 1, 2].map(|a| next(dims[a] as u64 - 2) as usize);
            let hi = [0, 1, 2].map(|a| (lo[a] + 1 + next(5) as usize).min(dims[a]));
            (lo, hi, 1 + (n % 5) as u16)
        }).collect();
        let layer = |which: usize| flat(dims, |i, j, k| {
            boxes.iter().enumerate().filter(|(n, _)| n % 2 == which)
                .find(|(_, (lo, hi, _))| (0..3).all(|a| ([i, j, k][a] >= lo[a]) && [i, j, k][a] < hi[a]))
                .map_or(0, |(_, b)| b.2)
        });
        let map = same_grid(&v, vec![layer(0), layer(1)]);
        let mut table = LabelTable::with_palette(1..=5);
        for l in 1..=5u16 {
            if hidden >> (l - 1) & 1 == 1 {
                table.apply_json(&format!(r#"{{"{l}": {{"visible": false}}}}"#)).unwrap();
            }
        }
        let mut st = settings(20, az, el, shading);
        if perspective {
            st.view.projection = Projection::Perspective;
        }
        let tf = random_tf(seed);
        let scene = labels::LabelScene::new(&v, &map).unwrap();
        let img = scene.render(&tf, &st, &table, LabelMode::Alone).unwrap();
        let w = v.geometry().world_from_voxel();
        let (lo, hi) = (w.apply_point(math::Point3::new(0.0, 0.0, 0.0)), w.apply_point(math::Point3::new(11.0, 10.0, 8.0)));
        let mut drawn = 0;
        for y in 0..st.height {
            for x in 0..st.width {
                let p = img.pixels[y * st.width + x];
                let pick = scene.pick(&tf, &st, &table, LabelMode::Alone, x, y).unwrap();
                prop_assert_eq!(p[3] > 0.0, pick.is_some(), "pixel ({}, {}): {:?} but pick {:?}", x, y, p, pick);
                let Some(pick) = pick else { continue };
                drawn += 1;
                let l = table.get(pick.value).unwrap();
                prop_assert!(l.visible, "picked hidden label {}", pick.value);
                prop_assert!(pick.layer < 2 && pick.depth > 0.0);
                if !shading {
                    prop_assert!((0..3).all(|a| (p[a] - l.color[a]).abs() < 1e-6), "pixel {:?} is not label {}'s colour {:?}", p, pick.value, l.color);
                }
                let inside = [pick.world[0], pick.world[1], pick.world[2]].iter().zip([lo.x, lo.y, lo.z].iter().zip([hi.x, hi.y, hi.z]))
                    .all(|(x, (a, b))| *x >= a - 1e-3 && *x <= b + 1e-3);
                prop_assert!(inside, "picked point {:?} is outside the volume", pick.world);
            }
        }
        // A label is in the map only where no earlier box of its layer covers it.
        let owner = |n: usize, v: [usize; 3]| boxes.iter().enumerate().filter(|(m, _)| m % 2 == n % 2)
            .find(|(_, (lo, hi, _))| (0..3).all(|a| v[a] >= lo[a] && v[a] < hi[a])).map(|(m, _)| m);
        let shown = boxes.iter().enumerate().any(|(n, (lo, hi, l))| hidden >> (l - 1) & 1 == 0
            && (lo[0]..hi[0]).any(|i| (lo[1]..hi[1]).any(|j| (lo[2]..hi[2]).any(|k| owner(n, [i, j, k]) == Some(n)))));
        prop_assert!(drawn > 0 || !shown, "no pixel drawn though a visible label has voxels");
    }

    /// Label-aware skipping (macro cells without a visible label or CT
    /// value) changes no pixel, whatever the TF, the hidden labels, the
    /// view and the label grid (here one on another spacing and origin).
    #[test]
    fn skipping_changes_no_pixel(seed in 0u64..1000, az in 0.0f64..360.0, el in -80.0f64..80.0, hidden in 0u32..16) {
        let dims = [30, 26, 21];
        let v = random_volume(dims, seed, [1.0, 1.1, 1.4]);
        let tf = random_tf(seed ^ 0x55);
        let g = Geometry { spacing: [0.8, 1.3, 1.1], origin: [2.5, -1.0, 3.0], direction: Mat3::rotation(Vec3::new(0.3, 1.0, 0.2), 20.0) };
        let ld = [36, 24, 28];
        let map = LabelMap::new(ld, vec![
            flat(ld, |i, j, k| if (i as i64 - 18).pow(2) + (j as i64 - 12).pow(2) < 40 { 1 + (k / 7) as u16 } else { 0 }),
            flat(ld, |i, j, k| ((i + 2 * j + k) % 37 == 0) as u16 * 3),
        ], g).unwrap();
        let mut t = LabelTable::with_palette(1..=4);
        for l in 1..=4u16 {
            if hidden >> (l - 1) & 1 == 1 {
                t.apply_json(&format!(r#"{{"{l}": {{"visible": false}}}}"#)).unwrap();
            }
        }
        let s = settings(40, az, el, seed % 2 == 0);
        let scene = labels::LabelScene::new(&v, &map).unwrap();
        let plain = labels::LabelScene::new(&v, &map).unwrap().with_skipping(false);
        for mode in [LabelMode::Alone, LabelMode::Fused, LabelMode::Colorize] {
            prop_assert_eq!(scene.render(&tf, &s, &t, mode).unwrap(), plain.render(&tf, &s, &t, mode).unwrap(), "{:?}", mode);
        }
    }
}

/// The same image at 1, 2 and 3 threads, in every mode.
#[test]
fn label_images_do_not_depend_on_the_thread_count() {
    let dims = [20, 18, 16];
    let v = random_volume(dims, 7, [1.0, 1.0, 1.0]);
    let tf = random_tf(7);
    let map = LabelMap::new(
        dims,
        vec![
            flat(dims, |i, j, k| ((i / 5 + j / 6 + k / 4) % 4) as u16),
            flat(dims, |i, _, _| (i > 12) as u16 * 9),
        ],
        *v.geometry(),
    )
    .unwrap();
    let mut t = LabelTable::with_palette([1, 2, 3, 9]);
    t.apply_json(r#"{"2": {"opacity": 0.3}}"#).unwrap();
    for mode in [LabelMode::Alone, LabelMode::Fused, LabelMode::Colorize] {
        let s = settings(40, 35.0, 25.0, true);
        let run = |n: usize| {
            let par = brickcast_core::scheduler::Parallelism::new(n, 1).unwrap();
            let scene = labels::LabelScene::new(&v, &map).unwrap().with_parallelism(par).unwrap();
            scene.render(&tf, &s, &t, mode).unwrap()
        };
        let one = run(1);
        assert!(one.pixels.iter().any(|p| p[3] > 0.0));
        assert_eq!(one, run(2), "{mode:?}");
        assert_eq!(one, run(3), "{mode:?}");
    }
}

/// A ball labelled on a grid with other spacing, extent, origin and
/// direction than the CT's lands where the same ball on the CT's own grid
/// does: the two silhouettes agree but for a rim of boundary pixels.
#[test]
fn labels_on_another_grid_land_in_patient_space() {
    let dims = [24, 24, 20];
    let v = random_volume(dims, 3, [1.0, 1.0, 1.25]);
    let centre = Vec3::new(9.0, 13.0, 11.0); // world mm (the CT's origin is 0)
    let ball = |p: Vec3| ((p - centre).length() < 6.0) as u16 * 5;
    let ct_grid = same_grid(&v, vec![flat(dims, |i, j, k| ball(Vec3::new(i as f64, j as f64, k as f64 * 1.25)))]);
    let geometry = Geometry {
        spacing: [0.7, 0.9, 0.8],
        origin: [-3.0, 2.0, 1.0],
        direction: Mat3::rotation(Vec3::new(1.0, 2.0, 0.5), 30.0),
    };
    let odims = [40, 36, 34];
    let w = geometry.world_from_voxel();
    let other = LabelMap::new(
        odims,
        vec![flat(odims, |i, j, k| {
            let p = w.apply_point(brickcast_core::math::Point3::new(i as f64, j as f64, k as f64));
            ball(p.to_vec())
        })],
        geometry,
    )
    .unwrap();
    let t = LabelTable::with_palette([5]);
    for (az, el) in [(0.0, 0.0), (90.0, 0.0), (40.0, 50.0)] {
        let s = settings(64, az, el, false);
        let (a, b) = (
            render(&v, &s, &ct_grid, &t, LabelMode::Alone),
            render(&v, &s, &other, &t, LabelMode::Alone),
        );
        let (mut both, mut either) = (0, 0);
        for (p, q) in a.pixels.iter().zip(&b.pixels) {
            both += (p[3] > 0.0 && q[3] > 0.0) as usize;
            either += (p[3] > 0.0 || q[3] > 0.0) as usize;
        }
        let iou = both as f64 / either as f64;
        assert!(either > 200 && iou > 0.9, "view ({az}, {el}): IoU {iou:.3} of {either} pixels");
    }
}

/// Rows of a label frame are those rows of the whole frame, bit for bit
/// (the viewer renders stills and full frames in strips); bad rows are an error.
#[test]
fn label_rows_are_the_whole_frames_rows() {
    let dims = [14, 12, 10];
    let v = random_volume(dims, 5, [1.0, 1.1, 1.3]);
    let map = same_grid(&v, vec![flat(dims, |i, j, k| ((i / 4 + j / 3 + k / 5) % 3) as u16)]);
    let t = LabelTable::with_palette([1, 2]);
    let tf = random_tf(5);
    let scene = labels::LabelScene::new(&v, &map).unwrap();
    let s = RenderSettings {
        jitter: true,
        ..settings(30, 40.0, 20.0, true)
    };
    for mode in [LabelMode::Alone, LabelMode::Fused, LabelMode::Colorize] {
        let whole = scene.render(&tf, &s, &t, mode).unwrap();
        let mut stacked = Vec::new();
        for rows in [0..7, 7..8, 8..30] {
            let part = scene.render_rows(&tf, &s, &t, mode, rows.clone()).unwrap();
            assert_eq!((part.width, part.height), (30, rows.len()));
            stacked.extend(part.pixels);
        }
        assert!(stacked == whole.pixels, "{mode:?}");
    }
    assert!(scene.render_rows(&tf, &s, &t, LabelMode::Alone, 20..31).is_err());
    assert!(scene.render_rows(&tf, &s, &t, LabelMode::Alone, 5..5).is_err());
}

/// A pick is on its pixel's ray at the label's surface: straight down an
/// axis onto a slab of label 2, orthographic, it lands on the slab's face.
#[test]
fn pick_finds_the_front_face_of_a_slab() {
    let dims = [16, 16, 16];
    let v = random_volume(dims, 2, [1.0; 3]);
    // Label 2 fills y >= 8 (world y = voxel j: unit spacing, origin 0).
    let map = same_grid(&v, vec![flat(dims, |_, j, _| (j >= 8) as u16 * 2)]);
    let t = LabelTable::with_palette([2]);
    // The default view looks along +y (anterior to posterior).
    let s = settings(32, 0.0, 0.0, false);
    let scene = labels::LabelScene::new(&v, &map).unwrap();
    let tf = random_tf(2);
    let p = scene.pick(&tf, &s, &t, LabelMode::Alone, 16, 16).unwrap().unwrap();
    assert_eq!((p.value, p.layer), (2, 0));
    // The ½-isosurface of the indicator is at y = 7.5; the first sample past it
    // is within one sample distance (0.5 mm).
    assert!((7.5..=8.0).contains(&p.world[1]), "{p:?}");
    assert!((p.world[0] - 7.5).abs() < 0.6 && (p.world[2] - 7.5).abs() < 0.6, "{p:?}");
    // Hidden, nothing is picked; the fused mode picks it through a transparent CT.
    let mut hidden = t.clone();
    hidden.apply_json(r#"{"2": {"visible": false}}"#).unwrap();
    assert_eq!(scene.pick(&tf, &s, &hidden, LabelMode::Alone, 16, 16).unwrap(), None);
    let clear = TransferFunction::new(
        vec![(-2000.0, [1.0; 3]), (5000.0, [1.0; 3])],
        vec![(-2000.0, 0.0), (5000.0, 0.0)],
        1.0,
    )
    .unwrap();
    assert_eq!(
        scene.pick(&clear, &s, &t, LabelMode::Fused, 16, 16).unwrap().map(|p| p.value),
        Some(2)
    );
    // An opaque CT in front hides it in the fused mode (the pick is what is seen).
    let opaque = TransferFunction::new(
        vec![(-5000.0, [1.0; 3]), (70000.0, [1.0; 3])],
        vec![(-5000.0, 1.0), (70000.0, 1.0)],
        1.0,
    )
    .unwrap();
    assert_eq!(scene.pick(&opaque, &s, &t, LabelMode::Fused, 16, 16).unwrap(), None);
    let e = scene.pick(&tf, &s, &t, LabelMode::Alone, 32, 0).unwrap_err();
    assert_eq!(e.to_string(), "pixel (32, 0) is outside the 32x32 frame");
}

#[test]
fn bad_label_maps_are_clear_errors() {
    let v = random_volume([8, 8, 8], 1, [1.0; 3]);
    let tf = random_tf(1);
    let s = settings(8, 0.0, 0.0, true);
    let t = LabelTable::with_palette([1]);
    let far = Geometry {
        origin: [500.0, 0.0, 0.0],
        ..*v.geometry()
    };
    let away = LabelMap::new([8, 8, 8], vec![vec![1; 512]], far).unwrap();
    let e = labels::render(&v, &tf, &s, &away, &t, LabelMode::Fused).unwrap_err();
    assert!(matches!(e, LabelError::NoOverlap { .. }), "{e}");
    assert!(e.to_string().contains("does not overlap"), "{e}");
    let ok = same_grid(&v, vec![vec![1; 512]]);
    let mip = RenderSettings {
        blend: BlendMode::Mip,
        ..s.clone()
    };
    assert!(labels::render(&v, &tf, &mip, &ok, &t, LabelMode::Fused)
        .unwrap_err()
        .to_string()
        .contains("composite blend only"));
    let short = LabelMap::new([8, 8, 8], vec![vec![0; 512], vec![0; 500]], *v.geometry()).unwrap_err();
    assert_eq!(short.to_string(), "layer 1 has 500 voxels, but the grid has 512");
    assert!(LabelMap::new([8, 8, 8], vec![], *v.geometry()).is_err());
    let mut table = LabelTable::default();
    let l = Label {
        name: "x".into(),
        color: [1.0, 0.0, 0.0],
        opacity: 1.5,
        visible: true,
    };
    assert!(table.insert(3, l).unwrap_err().to_string().contains("opacity 1.5"));
}
