//! 06 — from a user's words to checked settings, as every front end does.
//!
//! The CLI, the Python module and the viewer's server turn what a user says
//! into `RenderOptions` (names parsed with `FromStr`, acceleration as a base
//! plus single switches) and call `settings(&info)`, which builds the
//! `RenderSettings` and validates them against the volume once, with typed
//! errors. The transfer function a user does not name is
//! `presets::default_for`.
//!
//! `cargo run --release -p brickcast-core --example 06_front_end_options`

use brickcast_core::render::VolumeInfo;
use brickcast_core::settings::{AccelOptions, RenderOptions, SettingsError};
use brickcast_core::transfer::presets;
use brickcast_core::{phantom::phantom, BlendMode, RenderError};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let volume = phantom([64, 64, 64])?;
    let info = VolumeInfo::of(&volume);

    // What `brickcast render --mode mip --gradient sobel --accel none --entry-points on` says.
    let options = RenderOptions {
        blend: "mip".parse()?,
        gradient: "sobel".parse()?,
        accel: AccelOptions {
            base: "none".parse()?,
            entry_points: Some(true),
            ..Default::default()
        },
        ..Default::default()
    };
    // The transfer function's material (shading, lighting) fills in what the options leave open.
    let tf = presets::preset("bone", volume.value_range())?;
    let settings = options.settings(&info, &tf)?;
    println!("blend {:?}, gradient {:?}", settings.blend, settings.gradient);
    println!("accel {:?}", settings.accel);
    println!(
        "sample distance {:.3} mm (half the smallest spacing)",
        settings.sample_distance_mm(&info)
    );
    println!(
        "default preset: {}",
        presets::default_for(Some("CT"), volume.value_range(), settings.blend)
    );

    // Bad words and bad values are errors a caller can branch on.
    match "xray".parse::<BlendMode>() {
        Err(e) => println!("'xray': {e}"),
        Ok(b) => println!("'xray' parsed as {b:?}?"),
    }
    let bad = RenderOptions {
        ert: 1.5,
        ..Default::default()
    };
    match bad.settings(&info, &tf) {
        Err(SettingsError::Render(RenderError::BadErt(t))) => println!("ert {t}: rejected before any rendering"),
        other => println!("unexpected: {other:?}"),
    }
    Ok(())
}
