//! Pre-integrated classification (Engel, Kraus and Ertl 2001) for issue
//! 13's `--quality high`: the colour and opacity of a ray *segment* whose
//! data value runs linearly from `s_f` (front sample) to `s_b` (back
//! sample) over `d` mm, instead of a point sample's. A thin feature of the
//! transfer function that falls between two samples is still integrated,
//! so longer steps keep what point sampling at short steps shows.
//!
//! The kernels' use of it, and why node skipping stays exact with it, are
//! in [`crate::kernel::preintegrated`]; `--quality high` is
//! [`crate::quality::Quality::High`].
//!
//! ## The table
//!
//! The classification table ([`super::ClassificationTable`]) gives each
//! stored value `n` a colour `c_n` and an opacity `α_n` per unit distance
//! `u`, and classifies an interpolated value by its nearest stored value.
//! So the transfer function seen by the renderer is piecewise constant:
//! `c_n` and the extinction `τ_n = −ln(1 − α_n) / u` (per mm) on
//! `[n − ½, n + ½)`, the edge entries extended beyond the range (as the
//! table clamps). The table holds the running integrals over the
//! stored-value axis, in `f64`,
//!
//! `T(x) = ∫ τ`, `K(x) = ∫ τ·c` (per channel),
//!
//! exact for that piecewise-constant function (linear inside each entry).
//! Entries with `α_n = 1` (`τ = ∞`) are kept apart: they add nothing to
//! `T` and `K`, and a segment that crosses one with positive length is
//! opaque (below).
//!
//! ## A segment
//!
//! Along the segment the value is `s(t) = s_f + (s_b − s_f)·t/d`, so the
//! optical depth is `D = d · (T(s_b) − T(s_f)) / (s_b − s_f)` (the mean
//! extinction over the values crossed, times the length), and
//!
//! - `α = 1 − e^{−D}`: **exact** for the linear segment (no approximation
//!   beyond the linear model and `f64` rounding);
//! - colour `C = (K(s_b) − K(s_f)) / (T(s_b) − T(s_f))` (the extinction-
//!   weighted mean colour; the premultiplied contribution is `C·α`). This
//!   is Engel et al.'s approximation that ignores attenuation *within*
//!   the segment.
//!
//! The differences are taken where they are well conditioned: when both
//! ends lie in one entry, `D = d·τ_n` (no division: with `s_f = s_b` this
//! is the point classification's opacity correction `1 − (1 − α)^{d/u} =
//! 1 − e^{−d·τ}`, up to rounding); in two neighbouring entries, from the
//! two pieces on either side of their edge; else from `T` and `K`, the
//! ends then being more than one stored value apart.
//!
//! An opaque entry crossed with positive length makes `α = 1`; the colour
//! is the part of the segment in front of the first such entry (in ray
//! order), as above, composited over that entry's colour.
//!
//! ## Two pieces per step
//!
//! Along a ray the trilinear value is not linear: it bends at every cell
//! face (and is cubic inside a cell). A line from one sample to the next
//! cuts the top off a thin peak — a rib's cortex, a contrast-filled
//! vessel — and fills in a thin valley, so one segment per step biases
//! opacity down on bright thin structures (measured on LIDC bone, unshaded:
//! 0.90 RMSE against point sampling's 0.53 in one view, the image darker
//! on every rib). [`PreIntegrated::segment_through`] reads the value at
//! the step's midpoint as well and composites the two half-length
//! segments front to back. Linear interpolation's error on a length `h` is
//! at most `h²/8 · max|s''|`, so halving the pieces quarters that bias,
//! for one more trilinear fetch per step (the midpoint is where the step
//! is shaded anyway). Compositing two segments is exact (it is how a ray
//! composites its steps), so the bounds below hold per half.
//!
//! Without opaque entries (the common table) the two halves' depths and
//! colours are rounded to `f32` ([`PreIntegrated::pieces`]) and composited
//! in `f32` ([`compose_pieces`]), the opacity `1 − e^{−D}` from
//! [`opacity_of_depth`]: a series and a range reduction written so that
//! the packet kernel computes it on lanes to the same bits, within 10⁻⁶ of
//! `1 − e^{−D}` (its doc gives the remainders; tested against `f64`). That
//! adds at most about 10⁻⁶ to each piece's opacity and a few `f32` ulps to
//! its colour, far below the bounds below and 8-bit output.
//!
//! ## Error bound of the colour
//!
//! The exact emission–absorption colour of the segment is
//! `∫₀^d τ(t) c(t) e^{−Φ(t)} dt` with `Φ(t) = ∫₀^t τ`; the approximation is
//! `∫₀^d τ(t) c(t) w dt` with the constant `w = (1 − e^{−D}) / D`. Both
//! weightings have the same total, `1 − e^{−D}`, so `c` may be replaced by
//! `c − m` with `m` the midrange of the colours crossed, and the difference
//! is at most `(c_max − c_min)/2 · ∫ τ |e^{−Φ} − w|`. Since `e^{−D} ≤ e^{−Φ}
//! ≤ 1` and `e^{−D} ≤ w ≤ 1`, with `1 − w ≤ D/2` (from `1 − e^{−D} ≥ D −
//! D²/2`) and `w − e^{−D} ≤ D/2` (`1 − e^{−D} − D·e^{−D} − D²/2` is 0 at
//! 0 and falls), `|e^{−Φ} − w| ≤ D/2` and the integral is at most `D²/2`.
//! So per channel
//!
//! `|C·α − exact| ≤ (c_max − c_min) · D² / 4 ≤ D² / 4`,
//!
//! with colours in [0, 1] and `D` the depth in front of any opaque entry
//! (about 2× loose: the sharp form is `(c_max − c_min)(1 − w + w ln w)`).
//! For translucent tissue (`D` of a few hundredths per step) that is below
//! 10⁻³; for a nearly opaque step it says little, but such a segment ends
//! the ray. The tests check the exact opacity, the extinction-weighted
//! colour and this bound against the segment composited exactly, piece by
//! piece between entry edges, on random transfer functions.

use super::TransferFunction;
use crate::volume::ValueMapping;

/// Running integrals of extinction and extinction-weighted colour over the
/// stored values `lo..=hi` (see the module doc). Positions inside are in
/// entry units, `u = stored − lo + ½`: entry `e` covers `[e, e + 1)`.
#[derive(Clone, Debug)]
pub struct PreIntegrated {
    lo: i32,
    /// One per stored value (positions past the last extend it: [`Self::entry`]).
    entries: Vec<Entry>,
    /// Per entry: the first opaque entry at or above it (`len` when none).
    next_opaque: Vec<u32>,
    /// Per entry: one more than the last opaque entry at or below it (0 when none).
    prev_opaque: Vec<u32>,
    revision: u64,
}

/// One stored value's entry: what a segment end reads, in one cache line
/// (four arrays cost a segment up to eight lines).
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Entry {
    /// `T` and `K` at the entry's lower edge.
    t: f64,
    k: [f64; 3],
    /// Extinction per mm (0 for an opaque entry, kept apart) and colour.
    tau: f64,
    color: [f64; 3],
}

impl PreIntegrated {
    /// The integrals of `tf` over stored values `lo..=hi` read through `mapping`.
    pub fn for_range(tf: &TransferFunction, mapping: ValueMapping, lo: u16, hi: u16) -> Self {
        let n = (hi as usize).saturating_sub(lo as usize) + 1;
        let (mut entries, mut opaque) = (Vec::with_capacity(n), Vec::with_capacity(n));
        let (mut ts, mut ks) = (0.0f64, [0.0f64; 3]);
        for s in lo as usize..lo as usize + n {
            let v = mapping.to_value(s as f64);
            let a = tf.opacity(v) as f64;
            let c = tf.color(v).map(f64::from);
            let e = if a >= 1.0 { 0.0 } else { -(1.0 - a).ln() / tf.unit_distance() };
            entries.push(Entry {
                t: ts,
                k: ks,
                tau: e,
                color: c,
            });
            ts += e;
            for ch in 0..3 {
                ks[ch] += e * c[ch];
            }
            opaque.push(a >= 1.0);
        }
        let mut next_opaque = vec![n as u32; n];
        for e in (0..n).rev() {
            next_opaque[e] = if opaque[e] {
                e as u32
            } else {
                next_opaque.get(e + 1).copied().unwrap_or(n as u32)
            };
        }
        let mut prev_opaque = vec![0u32; n];
        for e in 0..n {
            let before = if e == 0 { 0 } else { prev_opaque[e - 1] };
            prev_opaque[e] = if opaque[e] { e as u32 + 1 } else { before };
        }
        PreIntegrated {
            lo: lo as i32,
            entries,
            next_opaque,
            prev_opaque,
            revision: tf.revision(),
        }
    }

    /// Revision of the transfer function the integrals were taken from.
    pub fn revision(&self) -> u64 {
        self.revision
    }

    /// The number of entries (stored values).
    #[inline(always)]
    fn len(&self) -> usize {
        self.entries.len()
    }

    /// Entry units of a stored value; NaN becomes the table's entry for it (0).
    #[inline(always)]
    fn u_of(&self, stored: f32) -> f64 {
        match stored.is_nan() {
            true => 0.5,
            false => stored as f64 - self.lo as f64 + 0.5,
        }
    }

    /// The entry holding position `u`, the edge entries extended. (`as`
    /// truncates towards zero and saturates, NaN to 0: for `u ≥ 0` that
    /// is the floor, below 0 it is entry 0 as the floor clamped would be.
    /// It saves the baseline x86-64 build a libm call per end.)
    #[inline(always)]
    fn entry(&self, u: f64) -> usize {
        (u as usize).min(self.len() - 1)
    }

    /// `T` and `K` at position `u` (linear beyond the range, as the edge
    /// entries extend).
    #[inline(always)]
    fn integrals(&self, u: f64) -> (f64, [f64; 3]) {
        let n = self.entry(u);
        let (e, f) = (&self.entries[n], u - n as f64);
        let t = e.t + f * e.tau;
        let k = std::array::from_fn(|ch| e.k[ch] + f * e.tau * e.color[ch]);
        (t, k)
    }

    /// The first opaque entry, in ray order, that the values from `uf` to
    /// `ub` cross with positive length.
    fn first_opaque(&self, uf: f64, ub: f64) -> Option<usize> {
        let n = self.len();
        // The entries overlapped with positive length: [floor(low), ceil(high) − 1].
        let (low, high) = (uf.min(ub), uf.max(ub));
        let first = self.entry(low);
        let last = if high > low {
            ((high.ceil() - 1.0).max(0.0) as usize).clamp(first, n - 1)
        } else {
            first
        };
        if ub >= uf {
            let m = self.next_opaque[first] as usize;
            (m <= last).then_some(m)
        } else {
            // One more than the last opaque entry at or below `last`.
            let m = self.prev_opaque[last] as usize;
            (m > first).then(|| m - 1)
        }
    }

    /// `[r, g, b, α]` of the segment from stored value `front` to `back`
    /// over `length_mm`: non-premultiplied colour (the extinction-weighted
    /// mean) and the segment's opacity. `α` is 0 exactly when the transfer
    /// function is transparent over every value crossed, 1 when an opaque
    /// value is crossed.
    #[inline]
    pub fn segment(&self, front: f32, back: f32, length_mm: f64) -> [f32; 4] {
        let (uf, ub) = (self.u_of(front), self.u_of(back));
        // Most tables have no opaque entry: then no search.
        let opaque = match self.has_opaque() {
            true => self.first_opaque(uf, ub),
            false => None,
        };
        let Some(m) = opaque else {
            return self.ramp(uf, ub, length_mm);
        };
        // The part in front of the opaque entry, then the entry itself.
        let edge = if ub >= uf { (m as f64).max(uf) } else { ((m + 1) as f64).min(uf) };
        let frac = if ub == uf { 0.0 } else { (edge - uf) / (ub - uf) };
        let [r, g, b, a] = if frac > 0.0 {
            self.ramp(uf, edge, length_mm * frac)
        } else {
            [0.0; 4]
        };
        let cm = self.entries[m].color;
        let over = |c: f32, ch: usize| (a * c + (1.0 - a) * cm[ch] as f32).clamp(0.0, 1.0);
        [over(r, 0), over(g, 1), over(b, 2), 1.0]
    }

    /// The segment from `front` through `mid` (halfway) to `back`: two
    /// half-length [`Self::segment`]s composited front to back (when no
    /// entry is opaque, as [`Self::pieces`] and [`compose_pieces`] in
    /// `f32`), so the value
    /// along it is piecewise linear through the midpoint (see the module
    /// doc's "Two pieces per step"). Same `[r, g, b, α]` convention.
    pub fn segment_through(&self, front: f32, mid: f32, back: f32, length_mm: f64) -> [f32; 4] {
        let half = 0.5 * length_mm;
        if let Some(p) = self.pieces(front, mid, back, length_mm) {
            return compose_pieces(&p);
        }
        let [r1, g1, b1, a1] = self.segment(front, mid, half);
        if a1 >= 1.0 {
            return [r1, g1, b1, a1];
        }
        let [r2, g2, b2, a2] = self.segment(mid, back, half);
        let w2 = (1.0 - a1) * a2;
        let a = a1 + w2;
        if a <= 0.0 {
            return [0.0; 4];
        }
        let mix = |c1: f32, c2: f32| ((a1 * c1 + w2 * c2) / a).clamp(0.0, 1.0);
        [mix(r1, r2), mix(g1, g2), mix(b1, b2), a]
    }

    /// Whether some entry is opaque (most tables have none).
    #[inline(always)]
    fn has_opaque(&self) -> bool {
        matches!(self.next_opaque.first(), Some(&first) if (first as usize) < self.len())
    }

    /// The optical depth and extinction-weighted mean colour of the values
    /// from `ua` to `ub` (no opaque entry between) over `length_mm`; where
    /// the depth is 0 the colour is finite (black, or the one entry's
    /// colour) and weighs nothing. The differences are taken
    /// where they are well conditioned (the module doc).
    #[inline]
    fn depth_color(&self, ua: f64, ub: f64, length_mm: f64) -> (f64, [f64; 3]) {
        let (ea, eb) = (self.entry(ua), self.entry(ub));
        let (a, b) = (&self.entries[ea], &self.entries[eb]);
        if ea == eb {
            (length_mm * a.tau, a.color)
        } else if ea.abs_diff(eb) == 1 {
            // Two pieces on either side of the shared edge.
            let edge = ea.max(eb) as f64;
            let (la, lb) = ((edge - ua).abs(), (ub - edge).abs());
            let (wa, wb) = (a.tau * la, b.tau * lb);
            if wa + wb == 0.0 {
                return (0.0, [0.0; 3]);
            }
            let c = std::array::from_fn(|ch| (wa * a.color[ch] + wb * b.color[ch]) / (wa + wb));
            (length_mm * (wa + wb) / (la + lb), c)
        } else {
            let (t0, k0) = self.integrals(ua);
            let (t1, k1) = self.integrals(ub);
            let dt = t1 - t0;
            if dt == 0.0 {
                return (0.0, [0.0; 3]);
            }
            let inv = 1.0 / dt;
            (length_mm * dt / (ub - ua), std::array::from_fn(|ch| (k1[ch] - k0[ch]) * inv))
        }
    }

    /// [`Self::segment`] between positions `ua` and `ub` that cross no
    /// opaque entry.
    #[inline]
    fn ramp(&self, ua: f64, ub: f64, length_mm: f64) -> [f32; 4] {
        let (depth, c) = self.depth_color(ua, ub, length_mm);
        // (A transparent segment skips the libm call; the colour stays.)
        let a = if depth == 0.0 { 0.0 } else { -(-depth).exp_m1() };
        let c = c.map(|v| v.clamp(0.0, 1.0) as f32);
        [c[0], c[1], c[2], a as f32]
    }

    /// The two pieces of [`Self::segment_through`] for a table without
    /// opaque entries (`None` for a table with some): each half's optical
    /// depth and mean colour, rounded to `f32`, for [`compose_pieces`].
    /// The packet kernel composes them on lanes.
    #[inline]
    pub fn pieces(&self, front: f32, mid: f32, back: f32, length_mm: f64) -> Option<Pieces> {
        if self.has_opaque() {
            return None;
        }
        let half = 0.5 * length_mm;
        let (uf, um, ub) = (self.u_of(front), self.u_of(mid), self.u_of(back));
        let (d1, c1) = self.depth_color(uf, um, half);
        let (d2, c2) = self.depth_color(um, ub, half);
        Some(Pieces {
            depth: [d1 as f32, d2 as f32],
            color: [c1.map(|c| c as f32), c2.map(|c| c as f32)],
        })
    }
}

/// A step's two half pieces before compositing ([`PreIntegrated::pieces`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pieces {
    /// Optical depth of each piece (≥ 0).
    pub depth: [f32; 2],
    /// Extinction-weighted mean colour of each (finite, and of no weight, where its depth is 0).
    pub color: [[f32; 3]; 2],
}

/// `ln 2 / 2`: below it [`opacity_of_depth`] sums its series directly.
pub const SERIES_BELOW: f32 = 0.346_573_6;
/// Depths from here on are opaque in `f32` (`e^{−88}` < 2⁻¹²⁶).
pub const OPAQUE_FROM: f32 = 88.0;
/// `ln 2` split for the range reduction (Cody and Waite; fdlibm's `expf`
/// constants): `LN2_HI` has 15 significant bits, so `n · LN2_HI` is exact
/// for `n < 2⁹`.
pub const LN2_HI: f32 = 0.693_145_75;
pub const LN2_LO: f32 = 1.428_606_8e-6;
/// `2^{−n}` for `n` in `0..128` (the last subnormal).
pub static POW2_NEG: [f32; 128] = {
    let mut t = [0f32; 128];
    let mut n = 0;
    while n < 127 {
        t[n] = f32::from_bits(((127 - n) as u32) << 23);
        n += 1;
    }
    t[127] = f32::from_bits(1 << 22);
    t
};

/// Horner coefficients, highest first, of `e^{−r}` to `r⁸/8!`.
pub const EXP_NEG_SERIES: [f32; 9] = [
    1.0 / 40320.0,
    -1.0 / 5040.0,
    1.0 / 720.0,
    -1.0 / 120.0,
    1.0 / 24.0,
    -1.0 / 6.0,
    0.5,
    -1.0,
    1.0,
];
/// Horner coefficients, highest first, of `(1 − e^{−x}) / x` to `x⁷/8!`.
pub const OPACITY_SERIES: [f32; 8] = [
    -1.0 / 40320.0,
    1.0 / 5040.0,
    -1.0 / 720.0,
    1.0 / 120.0,
    -1.0 / 24.0,
    1.0 / 6.0,
    -0.5,
    1.0,
];

/// `Σ c·xᵏ` by Horner's rule over `coefficients` (highest first).
#[inline(always)]
fn horner(coefficients: &[f32], x: f32) -> f32 {
    let mut p = coefficients[0];
    for &c in &coefficients[1..] {
        p = p * x + c;
    }
    p
}

/// `1 − e^{−x}` for `x ≥ 0` in `f32`, with operations the packet kernel
/// repeats on lanes (so every kernel gets the same bits). Below `ln 2 / 2`
/// the series `x − x²/2 + … − x⁸/8!` (relative remainder below
/// `x⁸/(9!·(1 − x/2))` ≤ 7·10⁻¹⁰, so small opacities keep their relative
/// precision); above, `1 − 2^{−n} e^{−r}` with `n = ⌊x / ln 2 + ½⌋` (in
/// `f32`), `r = x − n ln 2` within `ln 2 / 2` (up to rounding) and `e^{−r}`
/// to `r⁸/8!` (remainder below 2.1·10⁻¹⁰); from 88 on,
/// exactly 1. With `f32` rounding the result is within 10⁻⁶ of `1 −
/// e^{−x}` (tested against `f64` over the whole range).
#[inline(always)]
pub fn opacity_of_depth(x: f32) -> f32 {
    if x < SERIES_BELOW {
        horner(&OPACITY_SERIES, x) * x
    } else if x < OPAQUE_FROM {
        let n = (x * std::f32::consts::LOG2_E + 0.5) as i32;
        let nf = n as f32;
        let r = (x - nf * LN2_HI) - nf * LN2_LO;
        1.0 - horner(&EXP_NEG_SERIES, r) * POW2_NEG[n as usize]
    } else {
        1.0
    }
}

/// The two pieces composited front to back: opacity `1 − e^{−(D₁+D₂)}`,
/// colour the two mean colours weighted by `α₁/α` and `(α − α₁)/α` (that
/// is, `α₁` and `(1 − α₁)·α₂` normalised), clamped to [0, 1]. A piece of
/// depth 0 gets weight exactly 0 (`α₁ = 0`, or `α = α₁`; its colour is
/// finite), so no case needs a branch; a step of depth 0 is `[0; 4]`. The
/// packet kernel
/// repeats these operations on lanes.
#[inline(always)]
pub fn compose_pieces(p: &Pieces) -> [f32; 4] {
    let depth = p.depth[0] + p.depth[1];
    if depth <= 0.0 {
        return [0.0; 4];
    }
    let a = opacity_of_depth(depth);
    let a1 = opacity_of_depth(p.depth[0]);
    let (w1, w2) = (a1 / a, (a - a1) / a);
    let [c1, c2] = p.color;
    let c = |ch: usize| (w1 * c1[ch] + w2 * c2[ch]).clamp(0.0, 1.0);
    [c(0), c(1), c(2), a]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transfer::ClassificationTable;
    use proptest::prelude::*;

    /// A thin dense spike at 100–102 on a faint ramp: what point sampling
    /// misses between samples.
    fn spiky(peak: f32) -> TransferFunction {
        TransferFunction::new(
            vec![
                (0.0, [0.2, 0.2, 0.2]),
                (100.0, [1.0, 0.0, 0.0]),
                (102.0, [0.0, 0.0, 1.0]),
                (300.0, [0.5, 0.5, 0.5]),
            ],
            vec![
                (0.0, 0.0),
                (50.0, 0.0),
                (99.0, 0.01),
                (100.0, peak),
                (102.0, peak),
                (103.0, 0.01),
                (300.0, 0.05),
            ],
            1.0,
        )
        .unwrap()
    }

    /// What the exact composite of a segment gives.
    struct Exact {
        /// Premultiplied colour and opacity of the emission–absorption integral.
        color: [f64; 3],
        alpha: f64,
        /// The extinction-weighted mean colour of the values crossed in
        /// front of any opaque entry (the approximation's colour there),
        /// and their optical depth.
        mean: Option<[f64; 3]>,
        depth: f64,
        opaque: bool,
    }

    /// The segment composited another way: cut where the value crosses an
    /// entry edge (`n + ½`, identity mapping, table from 0), each piece of
    /// constant extinction and colour composited front to back in closed
    /// form (an opaque piece of positive length ends it).
    fn exact(tf: &TransferFunction, front: f64, back: f64, d: f64, n: usize) -> Exact {
        let (lo, hi) = (front.min(back), front.max(back));
        let mut cuts = vec![0.0, 1.0];
        let mut edge = (lo - 0.5).floor() + 0.5;
        while edge < hi {
            if edge > lo {
                cuts.push((edge - front) / (back - front));
            }
            edge += 1.0;
        }
        cuts.sort_by(f64::total_cmp);
        let mut x = Exact {
            color: [0.0; 3],
            alpha: 0.0,
            mean: None,
            depth: 0.0,
            opaque: false,
        };
        let (mut w, mut wc) = (0.0, [0.0; 3]);
        for p in cuts.windows(2) {
            let mid = if front == back {
                front
            } else {
                front + (back - front) * 0.5 * (p[0] + p[1])
            };
            let v = (mid + 0.5).floor().clamp(0.0, n as f64 - 1.0);
            let (alpha, col) = (tf.opacity(v) as f64, tf.color(v));
            let len = d * (p[1] - p[0]);
            if alpha >= 1.0 && (len > 0.0 || front == back) {
                for ch in 0..3 {
                    x.color[ch] += (1.0 - x.alpha) * col[ch] as f64;
                }
                x.alpha = 1.0;
                x.opaque = true;
                break;
            }
            let tau = -(1.0 - alpha).ln() / tf.unit_distance();
            let ai = -(-tau * len).exp_m1();
            for ch in 0..3 {
                x.color[ch] += (1.0 - x.alpha) * ai * col[ch] as f64;
                wc[ch] += tau * len * col[ch] as f64;
            }
            x.alpha += (1.0 - x.alpha) * ai;
            w += tau * len;
        }
        x.depth = w;
        x.mean = (w > 0.0).then(|| wc.map(|c| c / w));
        x
    }

    #[test]
    fn a_point_segment_is_the_point_classification() {
        // A table that does not start at 0, read through a mapping, with an opaque stretch.
        let tf = spiky(1.0);
        let mapping = ValueMapping {
            scale: 0.5,
            offset: -100.0,
        };
        let (lo, hi) = (150u16, 900u16);
        let pi = PreIntegrated::for_range(&tf, mapping, lo, hi);
        for d in [0.25, 0.5, 1.3] {
            let table = ClassificationTable::for_range(&tf, mapping, lo, hi, d);
            // 100.0 is 400 stored: in the opaque stretch; 10.0 below the range.
            for s in [10.0f32, 150.0, 320.4, 397.6, 401.0, 404.6, 650.2, 900.0, 950.0] {
                let p = pi.segment(s, s, d);
                let q = table.classify(s);
                for ch in 0..4 {
                    assert!((p[ch] - q[ch]).abs() < 1e-6, "stored {s}, d {d}: {p:?} vs {q:?}");
                }
            }
        }
    }

    #[test]
    fn a_segment_across_the_spike_keeps_it() {
        for peak in [0.9f32, 1.0] {
            let tf = spiky(peak);
            let pi = PreIntegrated::for_range(&tf, ValueMapping::IDENTITY, 0, 400);
            // Samples at 90 and 110: both nearly clear, the spike between them.
            let point = ClassificationTable::for_range(&tf, ValueMapping::IDENTITY, 0, 400, 1.0);
            assert!(point.classify(90.0)[3] < 0.01 && point.classify(110.0)[3] < 0.06);
            for (f, b) in [(90.0, 110.0), (110.0, 90.0)] {
                let seg = pi.segment(f, b, 1.0);
                let want = exact(&tf, f as f64, b as f64, 1.0, 401);
                assert!(
                    (seg[3] as f64 - want.alpha).abs() < 1e-6,
                    "peak {peak}: {} vs {}",
                    seg[3],
                    want.alpha
                );
                assert!(seg[3] > 0.1, "{seg:?}");
                if peak == 1.0 {
                    assert_eq!(seg[3], 1.0);
                    // Red (100) first from below, blue (102) first from above.
                    assert!(if f < b { seg[0] > seg[2] } else { seg[2] > seg[0] }, "{seg:?}");
                }
            }
        }
        let pi = PreIntegrated::for_range(&spiky(0.9), ValueMapping::IDENTITY, 0, 400);
        // Nothing where the function is transparent: exactly zero.
        assert_eq!(pi.segment(5.0, 49.0, 3.0), [0.0; 4]);
        assert_eq!(pi.segment(49.0, 5.0, 3.0), [0.0; 4]);
        assert_eq!(pi.segment(20.0, 20.5, 3.0)[3], 0.0);
    }

    #[test]
    fn straddles_beyond_the_range_and_nan() {
        let tf = spiky(0.9);
        let pi = PreIntegrated::for_range(&tf, ValueMapping::IDENTITY, 0, 400);
        // A tiny segment across the edge between entries 99 (α 0.01) and 100 (α 0.9).
        let (f, b) = (99.4996f32, 99.5003f32);
        let want = exact(&tf, f as f64, b as f64, 1.0, 401);
        let seg = pi.segment(f, b, 1.0);
        assert!((seg[3] as f64 - want.alpha).abs() < 1e-6, "{seg:?} vs {}", want.alpha);
        // Beyond the range, the edge entry extends, as the table clamps.
        let table = ClassificationTable::for_range(&tf, ValueMapping::IDENTITY, 0, 400, 0.7);
        for (f, b) in [(403.0f32, 403.0f32), (403.0, 403.01), (401.0, 409.0), (395.0, 420.0)] {
            let seg = pi.segment(f, b, 0.7);
            let want = exact(&tf, f as f64, b as f64, 0.7, 401);
            assert!((seg[3] as f64 - want.alpha).abs() < 1e-6, "{f}..{b}: {seg:?} vs {}", want.alpha);
        }
        assert!((pi.segment(403.0, 403.01, 0.7)[3] - table.classify(403.0)[3]).abs() < 1e-6);
        // NaN classifies as the table does (its first entry), never as NaN.
        let seg = pi.segment(f32::NAN, 5.0, 1.0);
        assert!(seg.iter().all(|v| v.is_finite()), "{seg:?}");
        assert_eq!(pi.segment(f32::NAN, f32::NAN, 1.0)[3], table.classify(f32::NAN)[3]);
    }

    /// A transfer function through random points `(value, r, g, b, α)`
    /// (opacities other than 1 scaled by `opacity_scale`) and its table
    /// over stored values 0..=400.
    fn random_table(mut points: Vec<(f64, f32, f32, f32, f32)>, opacity_scale: f32) -> (TransferFunction, PreIntegrated) {
        points.sort_by(|a, b| a.0.total_cmp(&b.0));
        let colors = points.iter().map(|p| (p.0, [p.1, p.2, p.3])).collect();
        let opacities = points
            .iter()
            .map(|p| (p.0, if p.4 >= 1.0 { 1.0 } else { p.4 * opacity_scale }))
            .collect();
        let tf = TransferFunction::new(colors, opacities, 1.0).unwrap();
        let pi = PreIntegrated::for_range(&tf, ValueMapping::IDENTITY, 0, 400);
        (tf, pi)
    }

    #[test]
    fn the_f32_opacity_is_within_a_millionth() {
        // Every 2^-12 up to 100, and dense near the branch points and 0.
        let mut xs: Vec<f32> = (0..409_600).map(|n| n as f32 / 4096.0).collect();
        for b in [0.0f32, SERIES_BELOW, OPAQUE_FROM] {
            let mut x = b;
            for _ in 0..64 {
                xs.extend([x, b - (x - b)]);
                x = f32::from_bits(x.to_bits() + 1);
            }
        }
        xs.extend([1e-30, 1e-10, 1e-5, 1e30, f32::MAX]);
        for x in xs.into_iter().filter(|x| *x >= 0.0) {
            let want = -(-(x as f64)).exp_m1();
            let got = opacity_of_depth(x) as f64;
            assert!((got - want).abs() <= 1e-6, "x {x}: {got} vs {want}");
            // Small opacities keep their relative precision.
            if x < SERIES_BELOW && x > 0.0 {
                assert!(((got - want) / want).abs() < 1e-6, "x {x}: {got} vs {want}");
            }
        }
        assert_eq!(opacity_of_depth(0.0), 0.0);
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 256, .. ProptestConfig::default() })]
        /// The two-piece segment is the two half segments composited front
        /// to back, with or without opaque entries (the `f32` path without
        /// them: within 1e-6 in opacity).
        #[test]
        fn two_pieces_are_two_segments_composited(
            points in proptest::collection::vec(
                (0.0f64..400.0, 0.0f32..1.0, 0.0f32..1.0, 0.0f32..1.0, prop_oneof![4 => 0.0f32..1.0, 1 => Just(1.0f32), 1 => Just(0.0f32)]),
                2..8,
            ),
            values in proptest::array::uniform3(prop_oneof![0.0f32..400.0, 180.0f32..182.0]),
            d in 0.05f64..3.0,
            opacity_scale in prop_oneof![Just(1.0f32), Just(0.02f32)],
        ) {
            let (_, pi) = random_table(points, opacity_scale);
            let [f, m, b] = values;
            let got = pi.segment_through(f, m, b, d);
            let (p1, p2) = (pi.segment(f, m, 0.5 * d), pi.segment(m, b, 0.5 * d));
            let w2 = (1.0 - p1[3]) * p2[3];
            let a = p1[3] + w2;
            prop_assert!((got[3] - a).abs() < 1e-6, "alpha {:?} vs {:?} then {:?}", got, p1, p2);
            if a > 1e-4 {
                for ch in 0..3 {
                    let want = (p1[3] * p1[ch] + w2 * p2[ch]) / a;
                    prop_assert!((got[ch] - want).abs() < 1e-4, "channel {ch}: {:?} vs {:?} then {:?}", got, p1, p2);
                }
            } else if a == 0.0 {
                prop_assert_eq!(got, [0.0; 4]);
            }
        }

        /// Random transfer functions (opaque points, translucent ones) and
        /// segments: the opacity is the linear segment's exact one, the
        /// colour the extinction-weighted mean and within the module doc's
        /// bound of the exact composite, either way along the segment.
        #[test]
        fn segments_match_the_exact_composite(
            points in proptest::collection::vec(
                (0.0f64..400.0, 0.0f32..1.0, 0.0f32..1.0, 0.0f32..1.0, prop_oneof![3 => 0.0f32..1.0, 1 => Just(1.0f32)]),
                2..8,
            ),
            front in 0.0f32..400.0,
            span in prop_oneof![0.0f32..2.0, 0.0f32..400.0],
            d in 0.05f64..3.0,
            // Translucent functions too, where the colour bound is tight.
            opacity_scale in prop_oneof![Just(1.0f32), Just(0.02f32)],
        ) {
            let (tf, pi) = random_table(points, opacity_scale);
            let back = (front + span).min(400.0);
            for (f, b) in [(front, back), (back, front)] {
                let seg = pi.segment(f, b, d);
                let x = exact(&tf, f as f64, b as f64, d, 401);
                prop_assert!((seg[3] as f64 - x.alpha).abs() < 1e-6, "{f}..{b}: alpha {} vs {}", seg[3], x.alpha);
                if let (false, Some(mean)) = (x.opaque, x.mean) {
                    for ch in 0..3 {
                        prop_assert!((seg[ch] as f64 - mean[ch]).abs() < 1e-5, "{f}..{b}: mean {seg:?} vs {mean:?}");
                    }
                }
                // The colour bound D²/4 on the depth in front of any opaque entry, plus rounding.
                for ch in 0..3 {
                    let got = seg[ch] as f64 * seg[3] as f64;
                    let bound = x.depth * x.depth / 4.0 + 1e-5;
                    prop_assert!((got - x.color[ch]).abs() <= bound, "{f}..{b} channel {ch}: {got} vs {} (D {})", x.color[ch], x.depth);
                }
            }
        }
    }
}
