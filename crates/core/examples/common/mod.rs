//! What the tutorial examples share: a terminal thumbnail of an image and a
//! few numbers that say what is in it. Examples write no files.

// Each example uses some of these helpers, not all.
#![allow(dead_code)]

use brickcast_core::Image;

/// Luminance ramp, dark to bright.
const RAMP: &[u8] = b" .:-=+*#%@";

/// The image as `cols` columns of text (two image rows per text row, as
/// terminal cells are about twice as tall as wide), composited over black.
pub fn thumbnail(image: &Image, cols: usize) -> String {
    let (w, h) = (image.width, image.height);
    let rows = (h * cols / w / 2).max(1);
    let mut out = String::new();
    for r in 0..rows {
        for c in 0..cols {
            let p = image.pixels[(r * h / rows) * w + c * w / cols];
            // Premultiplied colour over black is the colour itself.
            let y = (0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2]).clamp(0.0, 1.0);
            out.push(RAMP[(y * (RAMP.len() - 1) as f32).round() as usize] as char);
        }
        out.push('\n');
    }
    out
}

/// Fraction of pixels at least half opaque.
pub fn coverage(image: &Image) -> f64 {
    image.pixels.iter().filter(|p| p[3] >= 0.5).count() as f64 / image.pixels.len() as f64
}

/// Mean premultiplied RGB over the image.
pub fn mean_rgb(image: &Image) -> [f32; 3] {
    let n = image.pixels.len() as f32;
    let sum = image
        .pixels
        .iter()
        .fold([0.0f32; 3], |s, p| [s[0] + p[0], s[1] + p[1], s[2] + p[2]]);
    sum.map(|c| c / n)
}

/// Pixel bounding box `[x0, y0, x1, y1]` of what is at least 10% opaque.
pub fn extent(image: &Image) -> Option<[usize; 4]> {
    let mut b: Option<[usize; 4]> = None;
    for (i, p) in image.pixels.iter().enumerate() {
        if p[3] < 0.1 {
            continue;
        }
        let (x, y) = (i % image.width, i / image.width);
        b = Some(match b {
            None => [x, y, x, y],
            Some([x0, y0, x1, y1]) => [x0.min(x), y0.min(y), x1.max(x), y1.max(y)],
        });
    }
    b
}
