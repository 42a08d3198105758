//! 04 — blend modes: compositing, MIP, MinIP and the average.
//!
//! Composite is front-to-back emission-absorption with early ray
//! termination; the projections keep the extreme (or the mean) of the
//! interpolated values along the ray and classify it once at the end, with
//! a grey ramp (`ct-gray`, the default for projections of CT).
//!
//! `cargo run --release -p brickcast-core --example 04_blend_modes`

mod common;

use brickcast_core::transfer::presets;
use brickcast_core::{phantom::phantom, reference, BlendMode, BrickShape, LayoutChoice, RenderSettings, Renderer};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let volume = phantom([80, 80, 80])?;
    let range = volume.value_range();
    let renderer = Renderer::new(&volume, LayoutChoice::Bricked(BrickShape::DEFAULT));
    println!(
        "{:<10} {:<10} {:>10} {:>10}  same as reference",
        "mode", "preset", "mean grey", "coverage"
    );
    for blend in [BlendMode::Composite, BlendMode::Mip, BlendMode::MinIp, BlendMode::Average] {
        let name = presets::default_for(Some("CT"), range, blend);
        let tf = presets::preset(name, range)?;
        let settings = RenderSettings {
            width: 96,
            height: 96,
            blend,
            ..Default::default()
        };
        let image = renderer.render(&tf, &settings)?;
        let same = image == reference::render(&volume, &tf, &settings)?;
        let grey = common::mean_rgb(&image).iter().sum::<f32>() / 3.0;
        println!(
            "{:<10} {name:<10} {grey:>10.3} {:>9.1}%  {same}",
            format!("{blend:?}"),
            100.0 * common::coverage(&image)
        );
        if blend == BlendMode::Mip {
            print!("{}", common::thumbnail(&image, 48));
        }
    }
    println!("MinIP keeps the air (-1000 HU) every ray passes, and air dominates the average: both dark, as they should be");
    Ok(())
}
