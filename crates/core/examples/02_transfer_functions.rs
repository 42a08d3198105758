//! 02 — transfer functions: presets, the default rule, and your own.
//!
//! A transfer function maps data values (HU for CT) to colour and opacity;
//! opacity holds over `unit_distance` mm and is corrected for the sample
//! distance. The presets are named for what they show; `default_for` is the
//! one rule every front end uses when the user names none.
//!
//! `cargo run --release -p brickcast-core --example 02_transfer_functions`

mod common;

use brickcast_core::transfer::presets;
use brickcast_core::{phantom::phantom, BlendMode, BrickShape, LayoutChoice, RenderSettings, Renderer, TransferFunction};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let volume = phantom([80, 80, 80])?;
    let range = volume.value_range();
    let renderer = Renderer::new(&volume, LayoutChoice::Bricked(BrickShape::DEFAULT));
    let settings = RenderSettings {
        width: 96,
        height: 96,
        ..Default::default()
    };

    println!("{:<15} {:>9} {:>22}  description", "preset", "coverage", "mean rgb");
    for p in presets::PRESETS {
        let image = renderer.render(&presets::preset(p.name, range)?, &settings)?;
        let [r, g, b] = common::mean_rgb(&image);
        let rgb = format!("{r:.3} {g:.3} {b:.3}");
        println!(
            "{:<15} {:>8.1}% {rgb:>22}  {}",
            p.name,
            100.0 * common::coverage(&image),
            p.description
        );
    }

    // With no modality (a raw file, say), "CT-like" means values below −500.
    for blend in [BlendMode::Composite, BlendMode::Mip] {
        let name = presets::default_for(None, range, blend);
        println!("default for this volume in {blend:?}: {name}");
    }

    // Your own: soft tissue faint red, bone opaque white; the same JSON `brickcast render --tf` reads.
    let json = r#"{"colors": [[-100, 0.8, 0.3, 0.3], [300, 1, 1, 1]],
                   "opacities": [[-100, 0], [0, 0.02], [250, 0.02], [400, 0.9]], "unit_distance": 1.0}"#;
    let custom = TransferFunction::from_json(json)?;
    let image = renderer.render(&custom, &settings)?;
    println!(
        "custom: revision {}, {:.1}% covered",
        custom.revision(),
        100.0 * common::coverage(&image)
    );
    print!("{}", common::thumbnail(&image, 48));
    Ok(())
}
