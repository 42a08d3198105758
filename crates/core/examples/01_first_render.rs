//! 01 — render the procedural CT phantom and check it against the reference.
//!
//! The smallest complete program: make a volume (no file: `phantom` builds
//! a head-and-neck CT in Hounsfield units), pick a transfer function, render
//! with the fast bricked renderer, and compare with the plain reference
//! raycaster, the specification every fast path must match bit for bit.
//!
//! `cargo run --release -p brickcast-core --example 01_first_render`

mod common;

use brickcast_core::transfer::presets;
use brickcast_core::{phantom::phantom, reference, BrickShape, LayoutChoice, RenderSettings, Renderer};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let volume = phantom([96, 96, 96])?;
    let (lo, hi) = volume.value_range();
    println!(
        "phantom {:?} voxels, spacing {:?} mm, values {lo} .. {hi} HU",
        volume.dims(),
        volume.geometry().spacing
    );

    let tf = presets::preset("bone", volume.value_range())?;
    let settings = RenderSettings {
        width: 160,
        height: 160,
        ..Default::default()
    };
    // The fast renderer copies the samples into 32³ bricks (paper §3.1).
    let renderer = Renderer::new(&volume, LayoutChoice::Bricked(BrickShape::DEFAULT));
    let t = std::time::Instant::now();
    let (image, stats) = renderer.render_with_stats(&tf, &settings)?;
    let fast_ms = t.elapsed().as_secs_f64() * 1e3;
    let t = std::time::Instant::now();
    let spec = reference::render(&volume, &tf, &settings)?;
    let reference_ms = t.elapsed().as_secs_f64() * 1e3;

    print!("{}", common::thumbnail(&image, 64));
    println!("{} samples; fast {fast_ms:.1} ms, reference {reference_ms:.1} ms", stats.samples());
    println!("{:.1}% of the pixels at least half opaque", 100.0 * common::coverage(&image));
    println!("identical to the reference: {}", image == spec);
    assert_eq!(image, spec, "the fast renderer must match the reference bit for bit");
    Ok(())
}
