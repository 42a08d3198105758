//! PNG output for rendered images: 8- or 16-bit, RGBA or RGB, written
//! atomically.
//!
//! Fast compression (the `png` crate's fdeflate path): a rendered frame is
//! written in milliseconds, at a size close to the best level's.

use std::io::{self, Write};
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

/// Writes `pixels` (row-major, top row first, `channels` = 3 (RGB) or 4
/// (RGBA, straight alpha) values per pixel) as a 16-bit PNG, big-endian as
/// PNG stores it (converted row by row: no second image-sized buffer).
/// `pixels.len()` must be `width · height · channels`.
pub fn write_png16(path: &Path, width: u32, height: u32, channels: usize, pixels: &[u16]) -> Result<(), Error> {
    let color = match channels {
        3 => png::ColorType::Rgb,
        4 => png::ColorType::Rgba,
        _ => {
            return Err(Error::invalid(
                path,
                format!("{channels} channels: a PNG here is RGB (3) or RGBA (4)"),
            ))
        }
    };
    check_buffer(path, width, height, channels, pixels.len(), "16-bit values")?;
    let row = width as usize * channels;
    write_atomic(path, |w| {
        let mut writer = header(w, width, height, color, png::BitDepth::Sixteen)?;
        let mut stream = writer.stream_writer().map_err(to_io)?;
        let mut bytes = Vec::with_capacity(row * 2);
        for r in pixels.chunks_exact(row) {
            bytes.clear();
            bytes.extend(r.iter().flat_map(|v| v.to_be_bytes()));
            stream.write_all(&bytes)?;
        }
        stream.finish().map_err(to_io)
    })
}

fn write_png(path: &Path, width: u32, height: u32, pixels: &[u8], color: png::ColorType, channels: usize) -> Result<(), Error> {
    check_buffer(path, width, height, channels, pixels.len(), "bytes")?;
    write_atomic(path, |w| {
        let mut writer = header(w, width, height, color, png::BitDepth::Eight)?;
        writer.write_image_data(pixels).map_err(to_io)?;
        writer.finish().map_err(to_io)
    })
}

/// The PNG header of the image, fast compression.
fn header<W: io::Write>(w: W, width: u32, height: u32, color: png::ColorType, depth: png::BitDepth) -> io::Result<png::Writer<W>> {
    let mut enc = png::Encoder::new(w, width, height);
    enc.set_color(color);
    enc.set_depth(depth);
    enc.set_compression(png::Compression::Fast);
    enc.write_header().map_err(to_io)
}

/// A `width × height` image of `channels` values per pixel holds `len`
/// values (`unit`, for the message).
fn check_buffer(path: &Path, width: u32, height: u32, channels: usize, len: usize, unit: &str) -> Result<(), Error> {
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
    if len != expected {
        return Err(Error::invalid(
            path,
            format!("pixel buffer holds {len} {unit}; a {width}×{height} image with {channels} channels needs {expected}"),
        ));
    }
    Ok(())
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
        assert!(write_png16(&p, 2, 2, 4, &[0; 15]).is_err());
        assert!(write_png16(&p, 1, 1, 2, &[0; 2]).is_err());
        assert!(!p.exists());
    }

    #[test]
    fn sixteen_bit_png_round_trips() {
        let p = std::env::temp_dir().join(format!("brickcast-png16-{}.png", std::process::id()));
        let px: Vec<u16> = (0..3 * 2 * 4).map(|i| (i * 2741) as u16).collect();
        write_png16(&p, 3, 2, 4, &px).unwrap();
        let mut reader = png::Decoder::new(io::BufReader::new(std::fs::File::open(&p).unwrap()))
            .read_info()
            .unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!(
            (info.width, info.height, info.color_type, info.bit_depth),
            (3, 2, png::ColorType::Rgba, png::BitDepth::Sixteen)
        );
        let back: Vec<u16> = buf[..info.buffer_size()]
            .chunks_exact(2)
            .map(|b| u16::from_be_bytes([b[0], b[1]]))
            .collect();
        assert_eq!(back, px);
        std::fs::remove_file(&p).unwrap();
    }
}
