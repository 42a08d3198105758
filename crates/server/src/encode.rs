//! Frames to bytes: JPEG for the stream, PNG for stills.
//!
//! Both take the renderer's premultiplied image composited over the tab's
//! background, so they carry no alpha; the page paints them on its canvas.
//!
//! The byte buffers (RGB scratch, encoded bytes) come from [`Buffers`],
//! which keeps a few for the next frames of a drag but never a buffer of a
//! huge still: after a burst of 4096² stills the memory goes back to the OS.

use std::sync::Mutex;

use brickcast_core::Image;

/// Encodes `image` over `background` as a baseline JPEG at `quality` (1..=100).
pub fn jpeg(image: &Image, background: [f32; 3], quality: u8, buffers: &Buffers) -> Result<Vec<u8>, String> {
    let (w, h) = edges(image)?;
    let rgb = rgb8(image, background, buffers.take());
    let mut out = buffers.take();
    out.reserve(image.width * image.height / 4);
    let done = jpeg_encoder::Encoder::new(&mut out, quality.clamp(1, 100))
        .encode(&rgb, w, h, jpeg_encoder::ColorType::Rgb)
        .map_err(|e| format!("JPEG encoding failed: {e}"));
    buffers.give(rgb);
    done.map(|()| out)
}

/// Encodes `image` over `background` as an 8-bit RGB PNG (fast compression).
pub fn png(image: &Image, background: [f32; 3], buffers: &Buffers) -> Result<Vec<u8>, String> {
    let rgb = rgb8(image, background, buffers.take());
    let out = png_of(image, &rgb, buffers.take());
    buffers.give(rgb);
    out
}

fn png_of(image: &Image, rgb: &[u8], mut out: Vec<u8>) -> Result<Vec<u8>, String> {
    let err = |e: png::EncodingError| format!("PNG encoding failed: {e}");
    let mut enc = png::Encoder::new(&mut out, image.width as u32, image.height as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Fast);
    let mut writer = enc.write_header().map_err(err)?;
    writer.write_image_data(rgb).map_err(err)?;
    writer.finish().map_err(err)?;
    Ok(out)
}

fn edges(image: &Image) -> Result<(u16, u16), String> {
    let w = u16::try_from(image.width).map_err(|_| "image too wide for JPEG".to_string())?;
    let h = u16::try_from(image.height).map_err(|_| "image too tall for JPEG".to_string())?;
    Ok((w, h))
}

fn rgb8(image: &Image, background: [f32; 3], mut rgb: Vec<u8>) -> Vec<u8> {
    let rgba = image.to_rgba8(background);
    rgb.reserve(image.width * image.height * 3);
    for p in rgba.chunks_exact(4) {
        rgb.extend_from_slice(&p[..3]);
    }
    rgb
}

/// Byte buffers kept from frame to frame, within a bound.
#[derive(Debug, Default)]
pub struct Buffers {
    free: Mutex<Vec<Vec<u8>>>,
}

impl Buffers {
    /// A kept buffer holds at most this (a 1920×1200 frame's RGBA): larger
    /// ones, of stills, are freed at once.
    pub const MAX_KEPT_CAPACITY: usize = 1920 * 1200 * 4;
    /// Buffers kept (the two of one frame, twice).
    pub const MAX_KEPT: usize = 4;

    /// An empty buffer, with room when one was kept.
    pub fn take(&self) -> Vec<u8> {
        self.free.lock().unwrap_or_else(|p| p.into_inner()).pop().unwrap_or_default()
    }

    /// Hands `buf` back: kept if small and few are kept, else freed; freeing
    /// a large one also returns the allocator's free memory to the OS.
    pub fn give(&self, mut buf: Vec<u8>) {
        if buf.capacity() > Self::MAX_KEPT_CAPACITY {
            drop(buf);
            trim();
            return;
        }
        buf.clear();
        let mut free = self.free.lock().unwrap_or_else(|p| p.into_inner());
        if free.len() < Self::MAX_KEPT {
            free.push(buf);
        }
    }

    /// Bytes held by kept buffers.
    pub fn kept_bytes(&self) -> usize {
        self.free.lock().unwrap_or_else(|p| p.into_inner()).iter().map(Vec::capacity).sum()
    }
}

/// Returns the allocator's free pages to the OS. A huge frame's ray queues
/// and scratch are freed into glibc's per-thread arenas, which keep them
/// (RSS stayed at 415 MB after a burst of 4096² stills); elsewhere a no-op.
fn trim() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: malloc_trim takes no pointers and only walks the allocator's
    // own arenas under their locks; any thread may call it at any time.
    unsafe {
        libc::malloc_trim(0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encodes_with_the_right_magic() {
        let mut img = Image::new(17, 9);
        img.pixels[3] = [0.5, 0.25, 0.0, 0.5];
        let buffers = Buffers::default();
        let j = jpeg(&img, [0.1, 0.1, 0.1], 80, &buffers).unwrap();
        assert_eq!(&j[..3], &[0xFF, 0xD8, 0xFF]);
        let p = png(&img, [0.0; 3], &buffers).unwrap();
        assert_eq!(&p[..8], b"\x89PNG\r\n\x1a\n");
        // The same bytes from reused buffers.
        buffers.give(j.clone());
        assert_eq!(jpeg(&img, [0.1, 0.1, 0.1], 80, &buffers).unwrap(), j);
    }

    #[test]
    fn large_buffers_are_freed_not_kept() {
        let buffers = Buffers::default();
        buffers.give(Vec::with_capacity(1000));
        assert_eq!(buffers.kept_bytes(), 1000);
        buffers.give(Vec::with_capacity(Buffers::MAX_KEPT_CAPACITY + 1));
        assert_eq!(buffers.kept_bytes(), 1000);
        for _ in 0..2 * Buffers::MAX_KEPT {
            buffers.give(Vec::with_capacity(10));
        }
        assert_eq!(buffers.take().capacity(), 10);
        assert!(buffers.kept_bytes() <= 1000 + 10 * Buffers::MAX_KEPT);
    }
}
