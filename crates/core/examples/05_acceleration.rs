//! 05 — acceleration switches, kernel levels and frame statistics.
//!
//! The paper's §5 structures (block and octree skipping, the cell
//! invisibility cache, entry points, gradient caches) change how much work
//! a frame does, never the image. Every SIMD kernel level renders the same
//! image as the scalar one. `render_with_stats` counts the samples taken.
//!
//! `cargo run --release -p brickcast-core --example 05_acceleration`

use std::time::Instant;

use brickcast_core::settings::{AccelBase, AccelOptions};
use brickcast_core::simd::Isa;
use brickcast_core::skip::GradientCache;
use brickcast_core::transfer::presets;
use brickcast_core::{phantom::phantom, BrickShape, LayoutChoice, Parallelism, RenderSettings, Renderer, RendererOptions, Traversal};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let volume = phantom([96, 96, 96])?;
    let tf = presets::preset("bone", volume.value_range())?;
    let par = Parallelism::detect();
    println!("{} cores x {} threads per core", par.cores(), par.smt());
    let options = RendererOptions {
        layout: LayoutChoice::Bricked(BrickShape::DEFAULT),
        parallelism: par,
        traversal: Traversal::Auto,
        isa: Isa::selected(),
    };
    let mut renderer = Renderer::with_options(&volume, options)?;
    let base = RenderSettings {
        width: 128,
        height: 128,
        ..Default::default()
    };

    let switches = [
        ("all", AccelOptions::default()),
        (
            "none",
            AccelOptions {
                base: AccelBase::None,
                ..Default::default()
            },
        ),
        (
            "only block skipping",
            AccelOptions {
                base: AccelBase::None,
                skip_blocks: Some(true),
                ..Default::default()
            },
        ),
        (
            "all, cell gradient cache",
            AccelOptions {
                gradient_cache: Some(GradientCache::Cell),
                ..Default::default()
            },
        ),
    ];
    let first = renderer.render(&tf, &base)?;
    println!("{:<26} {:>10} {:>9}  same image", "acceleration", "samples", "ms");
    for (name, accel) in switches {
        let settings = RenderSettings {
            accel: accel.settings(),
            ..base.clone()
        };
        let t = Instant::now();
        let (image, stats) = renderer.render_with_stats(&tf, &settings)?;
        let ms = t.elapsed().as_secs_f64() * 1e3;
        println!("{name:<26} {:>10} {ms:>9.1}  {}", stats.samples(), image == first);
    }

    println!("{:<9} {:>5} {:>9}  same image", "level", "lanes", "ms");
    for isa in Isa::available() {
        renderer.set_isa(isa)?;
        let t = Instant::now();
        let image = renderer.render(&tf, &base)?;
        let ms = t.elapsed().as_secs_f64() * 1e3;
        println!("{:<9} {:>5} {ms:>9.1}  {}", isa.name(), isa.lanes(), image == first);
    }
    Ok(())
}
