//! Frames to bytes: JPEG for the stream, PNG for stills.
//!
//! Both take the renderer's premultiplied image composited over the tab's
//! background, so they carry no alpha; the page paints them on its canvas.

use brickcast_core::Image;

/// Encodes `image` over `background` as a baseline JPEG at `quality` (1..=100).
pub fn jpeg(image: &Image, background: [f32; 3], quality: u8) -> Result<Vec<u8>, String> {
    let rgb = rgb8(image, background);
    let mut out = Vec::with_capacity(image.width * image.height / 4);
    let (w, h) = edges(image)?;
    jpeg_encoder::Encoder::new(&mut out, quality.clamp(1, 100))
        .encode(&rgb, w, h, jpeg_encoder::ColorType::Rgb)
        .map_err(|e| format!("JPEG encoding failed: {e}"))?;
    Ok(out)
}

/// Encodes `image` over `background` as an 8-bit RGB PNG (fast compression).
pub fn png(image: &Image, background: [f32; 3]) -> Result<Vec<u8>, String> {
    let rgb = rgb8(image, background);
    let mut out = Vec::new();
    let err = |e: png::EncodingError| format!("PNG encoding failed: {e}");
    let mut enc = png::Encoder::new(&mut out, image.width as u32, image.height as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Fast);
    let mut writer = enc.write_header().map_err(err)?;
    writer.write_image_data(&rgb).map_err(err)?;
    writer.finish().map_err(err)?;
    Ok(out)
}

fn edges(image: &Image) -> Result<(u16, u16), String> {
    let w = u16::try_from(image.width).map_err(|_| "image too wide for JPEG".to_string())?;
    let h = u16::try_from(image.height).map_err(|_| "image too tall for JPEG".to_string())?;
    Ok((w, h))
}

fn rgb8(image: &Image, background: [f32; 3]) -> Vec<u8> {
    let rgba = image.to_rgba8(background);
    let mut rgb = Vec::with_capacity(image.width * image.height * 3);
    for p in rgba.chunks_exact(4) {
        rgb.extend_from_slice(&p[..3]);
    }
    rgb
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encodes_with_the_right_magic() {
        let mut img = Image::new(17, 9);
        img.pixels[3] = [0.5, 0.25, 0.0, 0.5];
        let j = jpeg(&img, [0.1, 0.1, 0.1], 80).unwrap();
        assert_eq!(&j[..3], &[0xFF, 0xD8, 0xFF]);
        let p = png(&img, [0.0; 3]).unwrap();
        assert_eq!(&p[..8], b"\x89PNG\r\n\x1a\n");
    }
}
