//! Image error against a converged image: the measure of issue 13's
//! quality contract.
//!
//! A renderer's image at sample distance Δs is compared with the *converged*
//! image, the same frame rendered exactly at Δs/8 without early ray
//! termination, both as 8-bit RGB over
//! the same background (what a user sees and saves). Two numbers:
//!
//! * **RMSE** over every 8-bit channel value, in 8-bit units (0 = equal,
//!   1 ≈ one level of 255 everywhere).
//! * **SSIM** (Wang, Bovik, Sheikh, Simoncelli 2004, eq. 13) per channel
//!   with their reference parameters — an 11×11 Gaussian window of
//!   σ = 1.5, K₁ = 0.01, K₂ = 0.03, L = 255, windows wholly inside the
//!   image — averaged over the window positions and the three channels
//!   (1 = equal). Images smaller than a window get SSIM's formula over
//!   one uniform whole-image window.
//!
//! Written out here (about forty lines) rather than taken from a crate:
//! the image crates that offer SSIM bring a decoder stack core must not
//! depend on, and dssim, the best known, is AGPL.

/// How a frame trades samples for error (issue 13's contract).
///
/// * [`Quality::Exact`]: point samples every `Δs` mm, the reference
///   renderer's image bit for bit (`crate::reference`).
/// * [`Quality::High`]: composite frames with trilinear sampling take
///   pre-integrated segments ([`crate::transfer::preintegrated`]) of
///   [`HIGH_STEP_FACTOR`] × `Δs`, each through its midpoint's value and
///   shaded there, the ray's ends as point sampling's; other frames
///   (projections, nearest-neighbour sampling) are exact. Its renderers
///   equal the reference's pre-integrated branch bit for bit.
///
/// **Not yet issue 13's contract.** Measured on LIDC-IDRI-0001
/// (BENCHMARKS.md, "`--quality high`"), at the same step its error against
/// the converged image is at or below point sampling's in every case
/// tried: 7 % and 27 % lower on the bone ramp (0.35 and 0.7 mm), 1–2 % on
/// soft tissue, 4–6× lower on a thin transfer-function band and on
/// Slicer's CT-Soft-Tissue. On the tests' random volumes with a smooth
/// ramp it is at or below in 10 of 18 cases and up to 14 % above in the
/// rest (shaded ones: one gradient per step). A longer step keeps the
/// gain only for thin bands (on smooth ramps it doubles the error), so the
/// step factor is 1 until the step can follow the transfer function, and
/// High is opt-in. It runs on the packet kernel too (the segment's table
/// work per lane), 2.5–3× slower than exact frames at the same step
/// (BENCHMARKS.md, "`--quality high` on lanes").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Quality {
    #[default]
    Exact,
    High,
}

/// The step of [`Quality::High`] segments, in units of the requested
/// sample distance (1: see [`Quality`] for why).
pub const HIGH_STEP_FACTOR: f64 = 1.0;

impl std::str::FromStr for Quality {
    type Err = crate::settings::UnknownName;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "exact" => Ok(Quality::Exact),
            "high" => Ok(Quality::High),
            _ => Err(crate::settings::UnknownName {
                what: "quality",
                name: s.to_string(),
                expected: "exact, high",
            }),
        }
    }
}

/// The error of one image against another.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ImageError {
    /// Root-mean-square difference of the 8-bit channel values.
    pub rmse: f64,
    /// Mean structural similarity over channels and windows, in [−1, 1].
    pub ssim: f64,
    /// Largest difference of one channel value.
    pub max_abs: u8,
}

/// Errors of `a` against `b`, both `width × height` interleaved 8-bit RGB.
///
/// # Panics
/// When either buffer's length is not `3 · width · height` or the image is
/// empty.
pub fn compare_rgb8(a: &[u8], b: &[u8], width: usize, height: usize) -> ImageError {
    let n = width * height;
    assert!(n > 0 && a.len() == 3 * n && b.len() == 3 * n, "two {width}x{height} RGB images");
    let (mut sq, mut max_abs) = (0f64, 0u8);
    for (&x, &y) in a.iter().zip(b) {
        let d = x.abs_diff(y);
        max_abs = max_abs.max(d);
        sq += f64::from(d) * f64::from(d);
    }
    let ssim = (0..3)
        .map(|c| {
            let plane = |img: &[u8]| img.iter().skip(c).step_by(3).map(|&v| f64::from(v)).collect::<Vec<_>>();
            ssim_plane(&plane(a), &plane(b), width, height)
        })
        .sum::<f64>()
        / 3.0;
    ImageError {
        rmse: (sq / (3 * n) as f64).sqrt(),
        ssim,
        max_abs,
    }
}

/// Window radius and σ of the reference SSIM.
const RADIUS: usize = 5;
const SIGMA: f64 = 1.5;

/// Mean SSIM of one channel.
fn ssim_plane(x: &[f64], y: &[f64], w: usize, h: usize) -> f64 {
    let (c1, c2) = ((0.01f64 * 255.0).powi(2), (0.03f64 * 255.0).powi(2));
    let ssim = |mx: f64, my: f64, vx: f64, vy: f64, cxy: f64| {
        ((2.0 * mx * my + c1) * (2.0 * cxy + c2)) / ((mx * mx + my * my + c1) * (vx + vy + c2))
    };
    let side = 2 * RADIUS + 1;
    if w < side || h < side {
        let m = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let (mx, my) = (m(x), m(y));
        let cov = |p: &[f64], q: &[f64], mp: f64, mq: f64| p.iter().zip(q).map(|(a, b)| (a - mp) * (b - mq)).sum::<f64>() / p.len() as f64;
        return ssim(mx, my, cov(x, x, mx, mx), cov(y, y, my, my), cov(x, y, mx, my));
    }
    let g: Vec<f64> = (0..side)
        .map(|i| (-((i as f64 - RADIUS as f64).powi(2)) / (2.0 * SIGMA * SIGMA)).exp())
        .collect();
    let total: f64 = g.iter().sum();
    let g: Vec<f64> = g.iter().map(|v| v / total).collect();
    // Separable Gaussian over the valid region: rows, then columns.
    let (ow, oh) = (w - 2 * RADIUS, h - 2 * RADIUS);
    let blur = |f: &dyn Fn(usize) -> f64| -> Vec<f64> {
        let mut rows = vec![0f64; ow * h];
        for r in 0..h {
            for c in 0..ow {
                rows[r * ow + c] = (0..side).map(|t| g[t] * f(r * w + c + t)).sum();
            }
        }
        let mut out = vec![0f64; ow * oh];
        for r in 0..oh {
            for c in 0..ow {
                out[r * ow + c] = (0..side).map(|t| g[t] * rows[(r + t) * ow + c]).sum();
            }
        }
        out
    };
    let (mx, my) = (blur(&|i| x[i]), blur(&|i| y[i]));
    let (xx, yy, xy) = (blur(&|i| x[i] * x[i]), blur(&|i| y[i] * y[i]), blur(&|i| x[i] * y[i]));
    let sum: f64 = (0..ow * oh)
        .map(|i| ssim(mx[i], my[i], xx[i] - mx[i] * mx[i], yy[i] - my[i] * my[i], xy[i] - mx[i] * my[i]))
        .sum();
    sum / (ow * oh) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gradient_image(w: usize, h: usize) -> Vec<u8> {
        (0..w * h)
            .flat_map(|i| [(i % w * 7) as u8, (i / w * 5) as u8, ((i * 13) % 251) as u8])
            .collect()
    }

    #[test]
    fn equal_images_have_no_error() {
        let a = gradient_image(40, 30);
        let e = compare_rgb8(&a, &a, 40, 30);
        assert_eq!(e.rmse, 0.0);
        assert_eq!(e.max_abs, 0);
        assert!((e.ssim - 1.0).abs() < 1e-12, "{e:?}");
    }

    #[test]
    fn rmse_and_max_are_the_channel_differences() {
        let a = vec![10u8; 3 * 4];
        let mut b = a.clone();
        b[0] = 14; // one channel of one pixel of a 2x2 image off by 4
        let e = compare_rgb8(&a, &b, 2, 2);
        assert!((e.rmse - (16.0f64 / 12.0).sqrt()).abs() < 1e-12);
        assert_eq!(e.max_abs, 4);
    }

    #[test]
    fn ssim_falls_with_noise_and_knows_a_constant_offset_is_no_structure_change() {
        let (w, h) = (48, 40);
        let a = gradient_image(w, h);
        // Pseudo-random noise of −32..=+31 levels (a fixed LCG).
        let mut x = 12345u32;
        let noisy: Vec<u8> = a
            .iter()
            .map(|&v| {
                x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                v.saturating_add((x >> 26) as u8).saturating_sub(32)
            })
            .collect();
        let e = compare_rgb8(&a, &noisy, w, h);
        assert!(e.ssim < 0.9, "{e:?}");
        // Brightness offset: luminance term < 1, structure intact: high.
        let brighter: Vec<u8> = a.iter().map(|&v| v.saturating_add(3)).collect();
        let f = compare_rgb8(&a, &brighter, w, h);
        assert!(f.ssim > e.ssim && f.ssim > 0.95, "{f:?} vs {e:?}");
    }
}
