//! 07 — label maps (segmentations) with the CT, and what they cost.
//!
//! Builds the procedural CT phantom and a label map of 100 labels on its
//! grid (the body cut into a 5 × 5 × 4 grid of regions), then times, side
//! by side in one run: the CT alone with the fast renderer, and the label
//! march alone and fused, with all 100 labels visible and with 5, with and
//! without label-aware skipping (the images with and without are checked
//! identical). BENCHMARKS.md ("Labels") records its output.
//!
//! `cargo run --release -p brickcast-core --example 07_labels -- [EDGE] [FRAMES] [PRESET]`
//! (defaults 256, 3, bone; BENCHMARKS.md uses 512)

use std::time::Instant;

use brickcast_core::labels::{LabelMap, LabelMode, LabelScene, LabelTable};
use brickcast_core::transfer::presets;
use brickcast_core::{phantom::phantom, BrickShape, LayoutChoice, RenderSettings, Renderer};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let n: usize = args.first().map_or(Ok(256), |s| s.parse())?;
    let frames: usize = args.get(1).map_or(Ok(3), |s| s.parse())?;
    let preset = args.get(2).map_or("bone", String::as_str);
    let volume = phantom([n, n, n])?;
    let dims = volume.dims();
    let tf = presets::preset(preset, volume.value_range())?;
    // Body voxels (above -500 HU) labelled by region: 5 x 5 x 4 = 100 labels.
    let mut labels = Vec::with_capacity(volume.data().len());
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                let body = volume.value(i, j, k) > -500.0;
                let r = (i * 5 / dims[0]) + 5 * (j * 5 / dims[1]) + 25 * (k * 4 / dims[2]);
                labels.push(if body { r as u16 + 1 } else { 0 });
            }
        }
    }
    let map = LabelMap::new(dims, vec![labels], *volume.geometry())?;
    let all = LabelTable::with_palette(1..=100);
    let mut five = all.clone();
    five.apply_json(r#"{"*": {"visible": false}, "13": {"visible": true}, "38": {"visible": true}, "63": {"visible": true}, "64": {"visible": true}, "88": {"visible": true}}"#)?;
    let settings = RenderSettings {
        width: 512,
        height: 512,
        ..Default::default()
    };

    let t = Instant::now();
    let scene = LabelScene::new(&volume, &map)?;
    println!(
        "{n}^3 CT, 100 labels, 512x512, preset {preset}; label scene built in {:.0} ms",
        ms(t)
    );
    let plain = LabelScene::new(&volume, &map)?.with_skipping(false);
    let renderer = Renderer::new(&volume, LayoutChoice::Bricked(BrickShape::DEFAULT));
    renderer.render(&tf, &settings)?; // warm-up: the §5 structures
    let time = |f: &mut dyn FnMut()| {
        let mut v: Vec<f64> = (0..frames)
            .map(|_| {
                let t = Instant::now();
                f();
                ms(t)
            })
            .collect();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let ct = time(&mut || drop(renderer.render(&tf, &settings).unwrap()));
    println!("{:<34} {:>9.0} ms", "CT alone (fast renderer)", ct);
    println!("{:<34} {:>9} {:>9} {:>8}", "labels", "skipping", "none", "ratio");
    for (mode, mode_name) in [(LabelMode::Alone, "alone"), (LabelMode::Fused, "fused")] {
        for (table, which) in [(&all, "100 visible"), (&five, "5 visible")] {
            let a = scene.render(&tf, &settings, table, mode)?;
            assert_eq!(a, plain.render(&tf, &settings, table, mode)?, "skipping changed the image");
            let on = time(&mut || drop(scene.render(&tf, &settings, table, mode).unwrap()));
            let off = time(&mut || drop(plain.render(&tf, &settings, table, mode).unwrap()));
            println!(
                "{:<34} {on:>6.0} ms {off:>6.0} ms {:>7.2}x",
                format!("{mode_name}, {which}"),
                off / on
            );
        }
    }
    Ok(())
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1000.0
}
