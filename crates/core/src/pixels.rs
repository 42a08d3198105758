//! Output pixels: the premultiplied float [`Image`] as 8- or 16-bit
//! integers, either composited over an opaque background (RGB) or with the
//! accumulated opacity as alpha (RGBA, straight colour).
//!
//! Straight alpha, because PNG (and every viewer of it) defines its alpha
//! as straight: the colour of a pixel is `premultiplied / alpha`, and a
//! pixel that sees nothing is `(0, 0, 0, 0)`. Shading can make a sample
//! brighter than white (the specular term), so a premultiplied colour can
//! exceed its alpha; straight alpha cannot hold that, and such a colour is
//! clipped to white (over black it shows `min(colour, alpha)` where the
//! opaque output shows `min(colour, 1)`).
//!
//! Both depths quantize the same `f32` value of each channel. The 8-bit
//! value is `round(x · 255)` computed in `f32` (the images the CLI has
//! always written); the 16-bit one is `round(x · 65535)` computed in `f64`.
//! In exact arithmetic the second always rounds back to the first
//! (`round(v16 / 257) == v8`), but the `f32` product can land on the other
//! side of an 8-bit rounding boundary (e.g. x = 1.96e-3 gives 1 at 8 bits,
//! 128 at 16, which rounds to 0), so the 16-bit value is kept within the
//! values that round to the 8-bit one: a change of at most 1 in 65535, at
//! those boundaries only.

use crate::memory::OutOfMemory;
use crate::render::{Image, RenderError};

/// What lies behind the volume.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Background {
    /// An opaque colour, components in [0, 1]: the output is RGB.
    Opaque([f32; 3]),
    /// Nothing: the output is RGBA with the accumulated opacity as alpha.
    Transparent,
}

impl Background {
    /// Channels of the output: 3 (RGB) or 4 (RGBA).
    pub fn channels(self) -> usize {
        match self {
            Background::Opaque(_) => 3,
            Background::Transparent => 4,
        }
    }
}

/// 8-bit quantization: `round(x · 255)` of `x` clamped to [0, 1].
#[inline]
pub fn q8(x: f32) -> u8 {
    (x.clamp(0.0, 1.0) * 255.0 + 0.5) as u8
}

/// 16-bit quantization of the same value, kept within the values that
/// round to [`q8`]`(x)` (see the module doc).
#[inline]
pub fn q16(x: f32) -> u16 {
    let exact = (x.clamp(0.0, 1.0) as f64 * 65535.0 + 0.5).floor() as i32;
    let centre = q8(x) as i32 * 257;
    exact.clamp(centre - 128, centre + 128).clamp(0, 65535) as u16
}

/// The 8-bit value a 16-bit one rounds to (`round(v / 257)`).
#[inline]
pub fn to_8bit(v: u16) -> u8 {
    ((v as u32 + 128) / 257) as u8
}

/// The output value of one premultiplied pixel, per channel, before
/// quantization.
#[inline]
fn straight(p: &[f32; 4], background: Background) -> ([f32; 4], usize) {
    match background {
        Background::Opaque(bg) => {
            let t = 1.0 - p[3].clamp(0.0, 1.0);
            ([p[0] + t * bg[0], p[1] + t * bg[1], p[2] + t * bg[2], 1.0], 3)
        }
        Background::Transparent => {
            let a = p[3].clamp(0.0, 1.0);
            let u = |c: f32| if a > 0.0 { c / a } else { 0.0 };
            ([u(p[0]), u(p[1]), u(p[2]), a], 4)
        }
    }
}

impl Image {
    /// The image as 8-bit pixels over `background` (row-major from the top
    /// row, [`Background::channels`] values per pixel);
    /// [`RenderError::OutOfMemory`] when the buffer cannot be had.
    pub fn try_to_u8(&self, background: Background) -> Result<Vec<u8>, RenderError> {
        self.convert(background, q8)
    }

    /// The image as 16-bit pixels over `background` (for measurement):
    /// each value rounds to the [`Image::try_to_u8`] one (`v / 257`).
    pub fn try_to_u16(&self, background: Background) -> Result<Vec<u16>, RenderError> {
        self.convert(background, q16)
    }

    fn convert<T: Copy>(&self, background: Background, q: impl Fn(f32) -> T) -> Result<Vec<T>, RenderError> {
        let n = self.pixels.len() * background.channels();
        let mut out = Vec::new();
        out.try_reserve_exact(n)
            .map_err(|_| OutOfMemory::new::<T>(n, || format!("the {}x{} output image", self.width, self.height)))?;
        for p in &self.pixels {
            let (v, channels) = straight(p, background);
            out.extend(v[..channels].iter().map(|&x| q(x)));
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(pixels: Vec<[f32; 4]>) -> Image {
        Image {
            width: pixels.len(),
            height: 1,
            pixels,
        }
    }

    #[test]
    fn transparent_output_is_straight_alpha() {
        // Nothing seen; half-covered red 0.2·0.5 premultiplied; opaque.
        let img = image(vec![[0.0; 4], [0.1, 0.0, 0.05, 0.5], [0.25, 0.5, 1.0, 1.0]]);
        let px = img.try_to_u8(Background::Transparent).unwrap();
        assert_eq!(&px[0..4], &[0, 0, 0, 0]);
        assert_eq!(&px[4..8], &[q8(0.2), 0, q8(0.1), q8(0.5)]);
        assert_eq!(&px[8..12], &[q8(0.25), q8(0.5), 255, 255]);
    }

    #[test]
    fn opaque_output_composites_over_the_background() {
        let img = image(vec![[0.0; 4], [0.1, 0.0, 0.05, 0.5]]);
        let px = img.try_to_u8(Background::Opaque([1.0, 0.5, 0.0])).unwrap();
        assert_eq!(px, vec![255, q8(0.5), 0, q8(0.6), q8(0.25), q8(0.05)]);
        // The same bytes as the conversion the CLI has always used.
        assert_eq!(px, img.try_to_rgb8([1.0, 0.5, 0.0]).unwrap());
    }

    #[test]
    fn sixteen_bit_values_round_to_the_eight_bit_ones() {
        // Every 8-bit boundary (k + 0.5)/255, a hair either side of it, and
        // a sweep of values in between; out-of-range values clamp.
        let mut xs = vec![-1.0f32, 0.0, 1.0, 2.0, f32::MIN_POSITIVE];
        for k in 0..255 {
            let b = (k as f32 + 0.5) / 255.0;
            // 64 representable values (ulps) either side of the boundary.
            xs.extend((-64i32..=64).map(|d| f32::from_bits((b.to_bits() as i32 + d) as u32)));
            xs.extend([b - 1e-3, b + 1e-3]);
        }
        xs.extend((0..=10_000).map(|i| i as f32 / 10_000.0));
        for x in xs {
            let (v8, v16) = (q8(x), q16(x));
            assert_eq!(to_8bit(v16), v8, "x = {x:e}: 16-bit {v16}, 8-bit {v8}");
            let exact = (x.clamp(0.0, 1.0) as f64 * 65535.0).round();
            assert!((v16 as f64 - exact).abs() <= 1.0, "x = {x:e}: {v16} vs {exact}");
        }
        assert_eq!((q16(0.0), q16(1.0)), (0, 65535));
    }

    #[test]
    fn sixteen_bit_image_matches_the_eight_bit_one() {
        let img = image(
            (0..500)
                .map(|i| {
                    let a = (i % 17) as f32 / 16.0;
                    let c = (i as f32 / 500.0) * a;
                    [c, c * 0.5, a * 0.25, a]
                })
                .collect(),
        );
        for bg in [Background::Transparent, Background::Opaque([0.1, 0.2, 0.3])] {
            let v8 = img.try_to_u8(bg).unwrap();
            let v16 = img.try_to_u16(bg).unwrap();
            assert_eq!(v8.len(), img.pixels.len() * bg.channels());
            assert_eq!(v16.iter().map(|&v| to_8bit(v)).collect::<Vec<_>>(), v8);
        }
    }
}
