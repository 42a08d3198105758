//! 03 — cameras: orthographic and perspective, azimuth, elevation, zoom.
//!
//! `ViewSettings` uses VTK's words: the camera starts anterior (looking at
//! the patient's face, head up), `azimuth` turns it about the view-up axis,
//! `elevation` about the right axis (positive looks from above), `zoom`
//! magnifies, `dolly` moves the eye towards the focal point.
//!
//! `cargo run --release -p brickcast-core --example 03_cameras`

mod common;

use brickcast_core::transfer::presets;
use brickcast_core::{phantom::phantom, BrickShape, LayoutChoice, Projection, RenderSettings, Renderer, ViewSettings};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let volume = phantom([80, 80, 80])?;
    let tf = presets::preset("skin", volume.value_range())?;
    let renderer = Renderer::new(&volume, LayoutChoice::Bricked(BrickShape::DEFAULT));
    let views = [
        ("anterior", ViewSettings::default()),
        (
            "left side (azimuth 90)",
            ViewSettings {
                azimuth: 90.0,
                ..Default::default()
            },
        ),
        (
            "from above (elevation 60)",
            ViewSettings {
                elevation: 60.0,
                ..Default::default()
            },
        ),
        (
            "zoom 2",
            ViewSettings {
                zoom: 2.0,
                ..Default::default()
            },
        ),
        (
            "perspective",
            ViewSettings {
                projection: Projection::Perspective,
                ..Default::default()
            },
        ),
        (
            "perspective, dolly 1.3",
            ViewSettings {
                projection: Projection::Perspective,
                dolly: 1.3,
                ..Default::default()
            },
        ),
    ];
    println!("{:<28} {:>22}", "view", "opaque extent (px)");
    for (i, (name, view)) in views.iter().enumerate() {
        let settings = RenderSettings {
            width: 96,
            height: 96,
            view: *view,
            ..Default::default()
        };
        let image = renderer.render(&tf, &settings)?;
        let extent = match common::extent(&image) {
            Some([x0, y0, x1, y1]) => format!("{} x {} at ({x0}, {y0})", x1 - x0 + 1, y1 - y0 + 1),
            None => "empty".into(),
        };
        println!("{name:<28} {extent:>22}");
        if i == 1 {
            print!("{}", common::thumbnail(&image, 48));
        }
    }
    Ok(())
}
