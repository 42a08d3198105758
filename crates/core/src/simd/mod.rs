//! SIMD lanes: the one place with intrinsics (GUIDE habits 4–6).
//!
//! The packet kernel ([`crate::kernel::packet`]) is written once over the
//! [`Lanes`] trait; each instruction-set level implements the trait:
//!
//! * [`portable`]: plain arrays of 8 lanes, every operation spelled out in
//!   Rust. It is the lane semantics' specification and runs anywhere
//!   (`BRICKCAST_ISA=portable`), but is never chosen automatically.
//! * [`avx2`]: 8 lanes of `__m256` / `__m256i`, hardware gathers.
//! * [`avx512`]: 16 lanes of `__m512` / `__m512i` with `__mmask16` masks.
//!
//! The level is picked once ([`Isa::selected`]): the best the CPU supports,
//! lowered (never raised) by `BRICKCAST_ISA=scalar|portable|avx2|avx512`.
//! `Isa::Scalar` is the per-ray kernel ([`crate::kernel::march`]), the
//! specification every level must reproduce bit for bit: the packet kernel
//! performs the same IEEE operations in the same order (no FMA contraction,
//! no reciprocal approximations), so its images are identical.
//!
//! Lane operations mirror Rust's scalar semantics where they differ from the
//! raw instruction: `f_clamp01` is `f32::clamp` (signed zeros and NaN
//! included), `f_max0_min` is `x.max(0.0)` then a float `min` before the
//! truncation (equal to `(x as usize).min(d)` for the kernel's range).

use std::sync::OnceLock;

#[cfg(target_arch = "x86_64")]
pub mod avx2;
#[cfg(target_arch = "x86_64")]
pub mod avx512;
pub mod portable;

/// The most lanes any level has (state arrays are sized for it).
pub const MAX_LANES: usize = 16;

/// An instruction-set level for the ray kernel, lowest first.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Isa {
    /// The per-ray scalar kernel (the specification).
    Scalar,
    /// The packet kernel over plain arrays (8 lanes): for testing and for CPUs
    /// without a dedicated level; only used when asked for.
    Portable,
    /// 8 lanes, AVX2 gathers.
    Avx2,
    /// 16 lanes, AVX-512F gathers and mask registers.
    Avx512,
}

impl Isa {
    pub const ALL: [Isa; 4] = [Isa::Scalar, Isa::Portable, Isa::Avx2, Isa::Avx512];

    pub fn name(self) -> &'static str {
        match self {
            Isa::Scalar => "scalar",
            Isa::Portable => "portable",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }

    /// Lanes of the packet kernel (1 for the scalar kernel).
    pub fn lanes(self) -> usize {
        match self {
            Isa::Scalar => 1,
            Isa::Portable | Isa::Avx2 => 8,
            Isa::Avx512 => 16,
        }
    }

    /// Whether this CPU can run the level.
    pub fn supported(self) -> bool {
        match self {
            Isa::Scalar | Isa::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The best level this CPU supports (never `Portable`, which is slower
    /// than the scalar kernel on most CPUs).
    pub fn detected() -> Isa {
        [Isa::Avx512, Isa::Avx2].into_iter().find(|i| i.supported()).unwrap_or(Isa::Scalar)
    }

    /// Every level this CPU supports, lowest first.
    pub fn available() -> Vec<Isa> {
        Isa::ALL.into_iter().filter(|i| i.supported()).collect()
    }

    /// The level renderers use by default: [`Isa::detected`], lowered by
    /// `BRICKCAST_ISA` (read once). An unknown value or a level above the
    /// detected one is reported on stderr once and ignored / capped.
    pub fn selected() -> Isa {
        static SELECTED: OnceLock<Isa> = OnceLock::new();
        *SELECTED.get_or_init(|| {
            let best = Isa::detected();
            match std::env::var("BRICKCAST_ISA") {
                Err(_) => best,
                Ok(v) => match v.parse::<Isa>() {
                    Ok(want) if want.supported() => want,
                    Ok(want) => {
                        eprintln!(
                            "brickcast: BRICKCAST_ISA={} is not supported by this CPU; using {}",
                            want.name(),
                            best.name()
                        );
                        best
                    }
                    Err(e) => {
                        eprintln!("brickcast: {e}; using {}", best.name());
                        best
                    }
                },
            }
        })
    }
}

impl std::fmt::Display for Isa {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Isa {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Isa::ALL
            .into_iter()
            .find(|i| i.name() == s.trim().to_ascii_lowercase())
            .ok_or_else(|| format!("unknown ISA level '{s}' (scalar, portable, avx2, avx512)"))
    }
}

/// A vector of `N` lanes: `F` holds `f32`, `I` holds `i32`, `M` a lane mask.
///
/// Implementations are zero-sized markers; every method is
/// `#[inline(always)]` so that the generic kernel, instantiated inside a
/// `#[target_feature]` entry point, compiles to straight-line vector code.
///
/// # Safety
/// Implementors promise that the methods are sound to call whenever the
/// CPU supports their level (the kernel only instantiates a level after
/// checking [`Isa::supported`]).
pub unsafe trait Lanes: Copy {
    const N: usize;
    type F: Copy;
    type I: Copy;
    type M: Copy;

    // f32 lanes.
    fn f_splat(x: f32) -> Self::F;
    /// Loads lanes `0..N` of `a`.
    fn f_load(a: &[f32; MAX_LANES]) -> Self::F;
    fn f_store(v: Self::F, a: &mut [f32; MAX_LANES]);
    fn f_add(a: Self::F, b: Self::F) -> Self::F;
    fn f_sub(a: Self::F, b: Self::F) -> Self::F;
    fn f_mul(a: Self::F, b: Self::F) -> Self::F;
    fn f_div(a: Self::F, b: Self::F) -> Self::F;
    fn f_sqrt(a: Self::F) -> Self::F;
    fn f_abs(a: Self::F) -> Self::F;
    /// `a.min(b)` for `b` not NaN (returns `b` when `a` is NaN, like Rust).
    fn f_min(a: Self::F, b: Self::F) -> Self::F;
    /// `a.max(b)` for `b` not NaN (returns `b` when `a` is NaN, like Rust).
    fn f_max(a: Self::F, b: Self::F) -> Self::F;
    fn f_gt(a: Self::F, b: Self::F) -> Self::M;
    fn f_ge(a: Self::F, b: Self::F) -> Self::M;
    fn f_lt(a: Self::F, b: Self::F) -> Self::M;
    /// Lanes of `a` where `m`, of `b` elsewhere.
    fn f_select(m: Self::M, a: Self::F, b: Self::F) -> Self::F;
    /// `i32 as f32` (round to nearest).
    fn f_from_i(a: Self::I) -> Self::F;
    /// `f32 as i32` toward zero, for values in `[0, 2^31)`.
    fn f_trunc(a: Self::F) -> Self::I;

    // i32 lanes.
    fn i_splat(x: i32) -> Self::I;
    fn i_load(a: &[i32; MAX_LANES]) -> Self::I;
    fn i_store(v: Self::I, a: &mut [i32; MAX_LANES]);
    fn i_add(a: Self::I, b: Self::I) -> Self::I;
    fn i_sub(a: Self::I, b: Self::I) -> Self::I;
    /// Low 32 bits of the product.
    fn i_mul(a: Self::I, b: Self::I) -> Self::I;
    fn i_and(a: Self::I, b: Self::I) -> Self::I;
    fn i_or(a: Self::I, b: Self::I) -> Self::I;
    /// Logical shifts by per-lane counts in `0..32`.
    fn i_shl(a: Self::I, n: Self::I) -> Self::I;
    fn i_shr(a: Self::I, n: Self::I) -> Self::I;
    fn i_min(a: Self::I, b: Self::I) -> Self::I;
    fn i_max(a: Self::I, b: Self::I) -> Self::I;
    fn i_eq(a: Self::I, b: Self::I) -> Self::M;
    fn i_gt(a: Self::I, b: Self::I) -> Self::M;
    fn i_select(m: Self::M, a: Self::I, b: Self::I) -> Self::I;

    // Masks.
    fn m_and(a: Self::M, b: Self::M) -> Self::M;
    fn m_or(a: Self::M, b: Self::M) -> Self::M;
    /// `a & !b`.
    fn m_andnot(a: Self::M, b: Self::M) -> Self::M;
    /// Bit `n` set when lane `n` is.
    fn m_bits(m: Self::M) -> u32;
    fn m_from_bits(b: u32) -> Self::M;

    // Gathers: lanes outside `m` are 0 and read nothing.
    /// `base[idx]` as `f32`.
    ///
    /// # Safety
    /// `base + idx` is a valid `f32` for every lane in `m`.
    unsafe fn gather_f32(base: *const f32, idx: Self::I, m: Self::M) -> Self::F;
    /// `base[idx]`.
    ///
    /// # Safety
    /// `base + idx` is a valid `i32` for every lane in `m`.
    unsafe fn gather_i32(base: *const i32, idx: Self::I, m: Self::M) -> Self::I;
    /// `base[idx]` zero-extended. Hardware levels load 32 bits, so
    ///
    /// # Safety
    /// `base + idx` and `base + idx + 1` are valid `u16`s for every lane in `m`.
    unsafe fn gather_u16(base: *const u16, idx: Self::I, m: Self::M) -> Self::I;
    /// `base[idx] | base[idx + 1] << 16`: two neighbouring samples in one load.
    ///
    /// # Safety
    /// As [`Lanes::gather_u16`].
    unsafe fn gather_u16x2(base: *const u16, idx: Self::I, m: Self::M) -> Self::I;
}

/// `x.powi(n)` for `n >= 0` lane-wise, with the multiplications
/// `f32::powi` performs (compiler-builtins' `__powisf2`: square-and-multiply
/// from the low bit), so the result is the same bit for bit.
#[inline(always)]
pub fn powi<V: Lanes>(x: V::F, n: u32) -> V::F {
    let mut a = x;
    let mut r = V::f_splat(1.0);
    let mut b = n;
    loop {
        if b & 1 != 0 {
            r = V::f_mul(r, a);
        }
        b >>= 1;
        if b == 0 {
            break;
        }
        a = V::f_mul(a, a);
    }
    r
}

/// `x.clamp(0.0, 1.0)` lane-wise with `f32::clamp`'s semantics.
#[inline(always)]
pub fn f_clamp01<V: Lanes>(x: V::F) -> V::F {
    let (zero, one) = (V::f_splat(0.0), V::f_splat(1.0));
    let x = V::f_select(V::f_lt(x, zero), zero, x);
    V::f_select(V::f_gt(x, one), one, x)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every supported level agrees with the scalar operations on random and
    /// special inputs (exact: these are single IEEE operations).
    fn check_level<V: Lanes>() {
        let mut rng = 0x2545_F491_4F6C_DD1Du64;
        let mut next = || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            rng
        };
        let specials = [0.0f32, -0.0, 1.0, -1.0, 0.5, 1e-30, 3.0e38, f32::NAN, f32::INFINITY, 7.25];
        for round in 0..2000 {
            let mut a = [0f32; MAX_LANES];
            let mut b = [0f32; MAX_LANES];
            for n in 0..MAX_LANES {
                a[n] = if round % 7 == 0 {
                    specials[(next() % 10) as usize]
                } else {
                    (next() % 20000) as f32 / 997.0 - 5.0
                };
                b[n] = (next() % 20000) as f32 / 991.0 - 5.0;
            }
            let (va, vb) = (V::f_load(&a), V::f_load(&b));
            let mut out = [0f32; MAX_LANES];
            let mut check = |v: V::F, f: &dyn Fn(f32, f32) -> f32, what: &str| {
                V::f_store(v, &mut out);
                for n in 0..V::N {
                    let want = f(a[n], b[n]);
                    // min/max of zeros of either sign may return either zero (IEEE minNum).
                    let same = want.to_bits() == out[n].to_bits() || (want == 0.0 && out[n] == 0.0 && what.starts_with("m"));
                    assert!(
                        same || (want.is_nan() && out[n].is_nan()),
                        "{what}({}, {}) = {} want {want}",
                        a[n],
                        b[n],
                        out[n]
                    );
                }
            };
            check(V::f_add(va, vb), &|x, y| x + y, "add");
            check(V::f_sub(va, vb), &|x, y| x - y, "sub");
            check(V::f_mul(va, vb), &|x, y| x * y, "mul");
            check(V::f_div(va, vb), &|x, y| x / y, "div");
            check(V::f_sqrt(V::f_abs(va)), &|x, _| x.abs().sqrt(), "sqrt");
            check(V::f_min(va, vb), &|x, y| x.min(y), "min");
            check(V::f_max(va, vb), &|x, y| x.max(y), "max");
            check(f_clamp01::<V>(va), &|x, _| x.clamp(0.0, 1.0), "clamp01");
            for p in [0u32, 1, 2, 3, 7, 10, 24, 64, 127, 128] {
                check(powi::<V>(V::f_abs(va), p), &|x, _| x.abs().powi(p as i32), "powi");
            }
            let gt = V::m_bits(V::f_gt(va, vb));
            for n in 0..V::N {
                assert_eq!(gt >> n & 1 == 1, a[n] > b[n]);
            }
            let mut ia = [0i32; MAX_LANES];
            for n in 0..MAX_LANES {
                ia[n] = (next() % 100_000) as i32;
            }
            let vi = V::i_load(&ia);
            let mut io = [0i32; MAX_LANES];
            V::i_store(V::f_trunc(V::f_from_i(vi)), &mut io);
            assert_eq!(io[..V::N], ia[..V::N]);
            V::i_store(V::i_shr(V::i_mul(vi, V::i_splat(3)), V::i_splat(2)), &mut io);
            for n in 0..V::N {
                assert_eq!(io[n], ((ia[n] * 3) as u32 >> 2) as i32);
            }
            let bits = (next() as u32) & ((1u32 << V::N) - 1);
            assert_eq!(V::m_bits(V::m_from_bits(bits)), bits);
        }
        // Gathers, with masked-off lanes pointing nowhere valid.
        let table: Vec<u16> = (0..1000u32).map(|v| (v * 37 % 65536) as u16).collect();
        let ftable: Vec<f32> = (0..1000).map(|v| v as f32 * 0.5).collect();
        let mut idx = [0i32; MAX_LANES];
        for n in 0..MAX_LANES {
            idx[n] = (n * 61 % 998) as i32;
        }
        let m = V::m_from_bits(0b1011_0110_1101_0111 & ((1u32 << V::N) - 1));
        let mut io = [0i32; MAX_LANES];
        let mut fo = [0f32; MAX_LANES];
        // SAFETY: every index + 1 < table.len().
        unsafe {
            V::i_store(V::gather_u16(table.as_ptr(), V::i_load(&idx), m), &mut io);
            let mut pair = [0i32; MAX_LANES];
            V::i_store(V::gather_u16x2(table.as_ptr(), V::i_load(&idx), m), &mut pair);
            for n in 0..V::N {
                let on = V::m_bits(m) >> n & 1 == 1;
                let want = table[idx[n] as usize] as u32 | (table[idx[n] as usize + 1] as u32) << 16;
                assert_eq!(pair[n] as u32, if on { want } else { 0 });
            }
            V::f_store(V::gather_f32(ftable.as_ptr(), V::i_load(&idx), m), &mut fo);
        }
        let bits = V::m_bits(m);
        for n in 0..V::N {
            let on = bits >> n & 1 == 1;
            assert_eq!(io[n], if on { table[idx[n] as usize] as i32 } else { 0 });
            assert_eq!(fo[n], if on { ftable[idx[n] as usize] } else { 0.0 });
        }
    }

    #[test]
    fn portable_lanes_match_scalar() {
        check_level::<portable::Portable>();
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_lanes_match_scalar() {
        if !Isa::Avx2.supported() {
            eprintln!("skipped: no AVX2 on this CPU");
            return;
        }
        check_level::<avx2::Avx2>();
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx512_lanes_match_scalar() {
        if !Isa::Avx512.supported() {
            eprintln!("skipped: no AVX-512F on this CPU");
            return;
        }
        check_level::<avx512::Avx512>();
    }

    #[test]
    fn names_round_trip_and_env_can_only_lower() {
        for i in Isa::ALL {
            assert_eq!(i.name().parse::<Isa>().unwrap(), i);
        }
        assert!("sse9".parse::<Isa>().is_err());
        assert!(Isa::selected() <= Isa::detected().max(Isa::Portable));
        assert!(Isa::selected().supported());
    }
}
