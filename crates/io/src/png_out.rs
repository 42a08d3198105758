//! PNG output for rendered images: 8-bit RGBA or RGB, written atomically.
//!
//! Fast compression (the `png` crate's fdeflate path): a rendered frame is
//! written in milliseconds, at a size close to the best level's.

use std::io;
use std::path::Path;

use crate::atomic::write_atomic;
use crate::error::Error;

/// Writes `rgba` (row-major, top row first, 4 bytes per pixel, straight
/// alpha) as an 8-bit RGBA PNG. `rgba.len()` must be `width · height · 4`.
pub fn write_png_rgba8(path: &Path, width: u32, height: u32, rgba: &[u8]) -> Result<(), Error> {
    write_png(path, width, height, rgba, png::ColorType::Rgba, 4)
}

/// Writes `rgb` (row-major, top row first, 3 bytes per pixel) as an 8-bit
/// RGB PNG. `rgb.len()` must be `width · height · 3`.
pub fn write_png_rgb8(path: &Path, width: u32, height: u32, rgb: &[u8]) -> Result<(), Error> {
    write_png(path, width, height, rgb, png::ColorType::Rgb, 3)
}

fn write_png(path: &Path, width: u32, height: u32, pixels: &[u8], color: png::ColorType, channels: usize) -> Result<(), Error> {
    if width == 0 || height == 0 {
        return Err(Error::invalid(
            path,
            format!("image size {width}×{height}: both must be at least 1"),
        ));
    }
    let expected = (width as usize)
        .checked_mul(height as usize)
        .and_then(|n| n.checked_mul(channels))
        .ok_or_else(|| Error::invalid(path, format!("image size {width}×{height} is too large")))?;
    if pixels.len() != expected {
        return Err(Error::invalid(
            path,
            format!(
                "pixel buffer holds {} bytes; a {width}×{height} image with {channels} channels needs {expected}",
                pixels.len()
            ),
        ));
    }
    write_atomic(path, |w| {
        let mut enc = png::Encoder::new(w, width, height);
        enc.set_color(color);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Fast);
        let mut writer = enc.write_header().map_err(to_io)?;
        writer.write_image_data(pixels).map_err(to_io)?;
        writer.finish().map_err(to_io)
    })
}

fn to_io(e: png::EncodingError) -> io::Error {
    match e {
        png::EncodingError::IoError(e) => e,
        other => io::Error::other(other),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_bad_buffers() {
        let p = std::env::temp_dir().join(format!("brickcast-png-{}.png", std::process::id()));
        let e = write_png_rgba8(&p, 2, 2, &[0; 15]).unwrap_err();
        assert!(e.to_string().contains("15 bytes"), "{e}");
        assert!(write_png_rgb8(&p, 0, 2, &[]).is_err());
        assert!(write_png_rgb8(&p, u32::MAX, u32::MAX, &[]).is_err());
        assert!(!p.exists());
    }
}
