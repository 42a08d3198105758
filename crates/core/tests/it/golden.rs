//! Golden images: every preset and blend mode on the phantom.
//!
//! Each case renders the 96³ phantom at 128×128 with the fast renderer and
//! compares with `tests/golden/<case>.png`. Tolerance: every channel within
//! 2/255, and at most 0.2% of pixels off by more than 1/255 (float
//! round-off across compilers and CPUs may flip a value). On failure the
//! test writes `<case>.actual.png` and `<case>.diff.png` (|difference| × 16)
//! to `target/golden-diff/`. Bless (re-record) with
//! `BRICKCAST_BLESS=1 cargo test -p brickcast-core --test it golden::`, then look
//! at the images before committing them.

use std::path::PathBuf;

use brickcast_core::phantom::phantom;
use brickcast_core::transfer::presets;
use brickcast_core::*;

fn golden_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

fn read_png(path: &PathBuf) -> Option<(u32, u32, Vec<u8>)> {
    let file = std::fs::File::open(path).ok()?;
    let mut dec = png::Decoder::new(std::io::BufReader::new(file)).read_info().ok()?;
    let mut buf = vec![0; dec.output_buffer_size()?];
    let info = dec.next_frame(&mut buf).ok()?;
    buf.truncate(info.buffer_size());
    Some((info.width, info.height, buf))
}

fn write_png(path: &PathBuf, w: u32, h: u32, rgb: &[u8]) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    let f = std::fs::File::create(path).unwrap();
    let mut e = png::Encoder::new(std::io::BufWriter::new(f), w, h);
    e.set_color(png::ColorType::Rgb);
    e.set_depth(png::BitDepth::Eight);
    e.write_header().unwrap().write_image_data(rgb).unwrap();
}

fn check(case: &str, rgb: &[u8], w: u32, h: u32) -> Result<(), String> {
    let path = golden_dir().join(format!("{case}.png"));
    if std::env::var_os("BRICKCAST_BLESS").is_some() {
        write_png(&path, w, h, rgb);
        return Ok(());
    }
    let Some((gw, gh, want)) = read_png(&path) else {
        return Err(format!(
            "{case}: no golden image at {} (bless with BRICKCAST_BLESS=1)",
            path.display()
        ));
    };
    if (gw, gh) != (w, h) || want.len() != rgb.len() {
        return Err(format!("{case}: size {w}x{h} != golden {gw}x{gh}"));
    }
    let diffs: Vec<u8> = rgb.iter().zip(&want).map(|(a, b)| a.abs_diff(*b)).collect();
    let max = diffs.iter().copied().max().unwrap_or(0);
    let off = diffs.chunks(3).filter(|p| p.iter().any(|&d| d > 1)).count();
    let frac = off as f64 / (w * h) as f64;
    if max > 2 || frac > 0.002 {
        let out = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../target/golden-diff");
        write_png(&out.join(format!("{case}.actual.png")), w, h, rgb);
        let amp: Vec<u8> = diffs.iter().map(|d| d.saturating_mul(16)).collect();
        write_png(&out.join(format!("{case}.diff.png")), w, h, &amp);
        return Err(format!(
            "{case}: max channel difference {max}/255, {off} pixels off by > 1; see {}",
            out.display()
        ));
    }
    Ok(())
}

#[test]
fn presets_and_blend_modes_on_the_phantom() {
    let volume = phantom([96, 96, 96]).unwrap();
    let renderer = Renderer::new(&volume, LayoutChoice::Bricked(BrickShape::DEFAULT));
    let mut cases: Vec<(String, TransferFunction, BlendMode, f64)> = presets::PRESETS
        .iter()
        .filter(|p| !p.name.contains("gray"))
        .map(|p| {
            (
                p.name.to_string(),
                presets::preset(p.name, volume.value_range()).unwrap(),
                BlendMode::Composite,
                20.0,
            )
        })
        .collect();
    let gray = presets::preset("ct-gray", volume.value_range()).unwrap();
    for (name, mode) in [
        ("mip", BlendMode::Mip),
        ("minip", BlendMode::MinIp),
        ("average", BlendMode::Average),
    ] {
        cases.push((name.to_string(), gray.clone(), mode, 0.0));
    }
    let mut failures = Vec::new();
    for (name, tf, blend, az) in cases {
        let s = RenderSettings {
            width: 128,
            height: 128,
            blend,
            view: ViewSettings {
                azimuth: az,
                elevation: 10.0,
                zoom: 1.3,
                ..Default::default()
            },
            ..Default::default()
        };
        let img = renderer.render(&tf, &s).unwrap();
        let rgb: Vec<u8> = img.to_rgba8([0.0; 3]).chunks(4).flat_map(|p| [p[0], p[1], p[2]]).collect();
        if let Err(e) = check(&name, &rgb, 128, 128) {
            failures.push(e);
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
