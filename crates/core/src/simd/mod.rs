//! SIMD lanes: the one place with intrinsics (GUIDE habits 4–6).
//!
//! The packet kernel ([`crate::kernel::packet`]) is written once over lane
//! vectors with operators (`lanes.rs`: `F32s`, `I32s`, `Mask`); each
//! instruction-set level implements their raw operations:
//!
//! * `portable.rs`: plain arrays of 8 lanes, every operation spelled out in
//!   Rust. It is the lane semantics' specification and runs anywhere
//!   (`BRICKCAST_ISA=portable`), but is never chosen automatically.
//! * `avx2.rs`: 8 lanes of `__m256` / `__m256i`, hardware gathers.
//! * `avx512.rs`: 16 lanes of `__m512` / `__m512i` with `__mmask16` masks.
//!
//! **Soundness** (memchr's discipline): the levels, their vectors and the
//! kernels over them are crate-private, and a level is a token that exists
//! only after the CPU was checked (`Isa::level`), so no public item lets
//! safe code run an instruction the CPU lacks. Users pick a level with the
//! public [`Isa`]; renderers check it ([`Isa::supported`]) when it is set.
//!
//! The level is picked once ([`Isa::selected`]): the best the CPU supports,
//! lowered (never raised) by `BRICKCAST_ISA=scalar|portable|avx2|avx512`.
//! `Isa::Scalar` is the per-ray kernel ([`crate::kernel::march`]), the
//! specification every level must reproduce bit for bit: the packet kernel
//! performs the same IEEE operations in the same order (no FMA contraction,
//! no reciprocal approximations), so its images are identical.

use std::sync::OnceLock;

#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(target_arch = "x86_64")]
mod avx512;
mod lanes;
mod portable;

#[cfg(target_arch = "x86_64")]
pub(crate) use avx2::Avx2;
#[cfg(target_arch = "x86_64")]
pub(crate) use avx512::Avx512;
pub(crate) use lanes::MAX_LANES;
pub(crate) use lanes::{F32s, I32s, Lanes, Mask};
pub(crate) use portable::Portable;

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

/// Writes one warning line to stderr in a single write(2), so lines from
/// several processes sharing the pipe (MPI ranks) do not interleave.
fn warn_line(line: &str) {
    use std::io::Write;
    let _ = std::io::stderr().write_all(format!("{line}\n").as_bytes());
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
        self == Isa::Scalar || self.level().is_some()
    }

    /// The packet level's token: `None` for `Scalar` (not a packet level)
    /// and for a level this CPU lacks. The only way to a [`Level`].
    pub(crate) fn level(self) -> Option<Level> {
        match self {
            Isa::Scalar => None,
            Isa::Portable => Portable::new().map(Level::Portable),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => Avx2::new().map(Level::Avx2),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => Avx512::new().map(Level::Avx512),
            #[cfg(not(target_arch = "x86_64"))]
            _ => None,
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
                        warn_line(&format!(
                            "brickcast: BRICKCAST_ISA={} is not supported by this CPU; using {}",
                            want.name(),
                            best.name()
                        ));
                        best
                    }
                    Err(e) => {
                        warn_line(&format!("brickcast: {e}; using {}", best.name()));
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

/// A packet level this CPU was checked to support, holding its token:
/// obtained once ([`Isa::level`]), then passed to the kernel's entry points.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Level {
    Portable(Portable),
    #[cfg(target_arch = "x86_64")]
    Avx2(Avx2),
    #[cfg(target_arch = "x86_64")]
    Avx512(Avx512),
}

/// Defines `fn $name<G…; const C…>(level: Level, args…) -> R` running
/// `$kernel::<token, G…, C…>(token, args…)` compiled for the token's level:
/// one `#[target_feature]` entry point per level (and per instance of the
/// generics, so each holds one kernel loop), and everything the generic
/// kernel inlines is compiled with that level's instructions. The level is
/// matched once per call, outside the kernel's loop (GUIDE habit 5).
macro_rules! lane_dispatch {
    ($(#[$meta:meta])* $vis:vis fn $name:ident<$($g:ident: $bound:path),* $(; $(const $c:ident: $cty:ty),*)?>($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? => $kernel:ident) => {
        $(#[$meta])*
        $vis fn $name<$($g: $bound,)* $($(const $c: $cty),*)?>(level: $crate::simd::Level, $($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2")]
            unsafe fn avx2<$($g: $bound,)* $($(const $c: $cty),*)?>(v: $crate::simd::Avx2, $($arg: $ty),*) $(-> $ret)? {
                $kernel::<_, $($g,)* $($($c),*)?>(v, $($arg),*)
            }
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx512f")]
            unsafe fn avx512<$($g: $bound,)* $($(const $c: $cty),*)?>(v: $crate::simd::Avx512, $($arg: $ty),*) $(-> $ret)? {
                $kernel::<_, $($g,)* $($($c),*)?>(v, $($arg),*)
            }
            match level {
                $crate::simd::Level::Portable(v) => $kernel::<_, $($g,)* $($($c),*)?>(v, $($arg),*),
                #[cfg(target_arch = "x86_64")]
                // SAFETY: the token proves the CPU has AVX2.
                $crate::simd::Level::Avx2(v) => unsafe { avx2::<$($g,)* $($($c),*)?>(v, $($arg),*) },
                #[cfg(target_arch = "x86_64")]
                // SAFETY: the token proves the CPU has AVX-512F.
                $crate::simd::Level::Avx512(v) => unsafe { avx512::<$($g,)* $($($c),*)?>(v, $($arg),*) },
            }
        }
    };
}
pub(crate) use lane_dispatch;

#[cfg(test)]
mod tests {
    use super::*;

    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            self.0
        }
    }

    /// Checks the `N` lanes of `got` against `want` on the inputs' lanes.
    fn check_f<V: Lanes>(got: F32s<V>, a: &[f32; MAX_LANES], b: &[f32; MAX_LANES], want: impl Fn(f32, f32) -> f32, what: &str) {
        let mut out = [0f32; MAX_LANES];
        got.store(&mut out);
        for n in 0..V::N {
            let w = want(a[n], b[n]);
            // min/max of zeros of either sign may return either zero (IEEE minNum).
            let zeros = w == 0.0 && out[n] == 0.0 && what.starts_with('m');
            assert!(
                w.to_bits() == out[n].to_bits() || zeros || (w.is_nan() && out[n].is_nan()),
                "{what}({}, {}) = {} want {w}",
                a[n],
                b[n],
                out[n]
            );
        }
    }

    fn check_i<V: Lanes>(got: I32s<V>, a: &[i32; MAX_LANES], b: &[i32; MAX_LANES], want: impl Fn(i32, i32) -> i32, what: &str) {
        let mut out = [0i32; MAX_LANES];
        got.store(&mut out);
        for n in 0..V::N {
            assert_eq!(out[n], want(a[n], b[n]), "{what}({}, {})", a[n], b[n]);
        }
    }

    fn check_m<V: Lanes>(got: Mask<V>, want: impl Fn(usize) -> bool, what: &str) {
        let bits = got.bits();
        assert_eq!(bits >> V::N, 0, "{what}: bits past lane N");
        for n in 0..V::N {
            assert_eq!(bits >> n & 1 == 1, want(n), "{what}: lane {n}");
        }
    }

    /// Every float operator of a level against the scalar operation (exact:
    /// each is one IEEE operation).
    fn check_floats<V: Lanes>(v: V, rng: &mut Rng, round: usize) {
        let specials = [0.0f32, -0.0, 1.0, -1.0, 0.5, 1e-30, 3.0e38, f32::NAN, f32::INFINITY, 7.25];
        let mut a = [0f32; MAX_LANES];
        let mut b = [0f32; MAX_LANES];
        for n in 0..MAX_LANES {
            a[n] = if round.is_multiple_of(7) {
                specials[(rng.next() % 10) as usize]
            } else {
                (rng.next() % 20000) as f32 / 997.0 - 5.0
            };
            b[n] = (rng.next() % 20000) as f32 / 991.0 - 5.0;
        }
        let (va, vb) = (v.load(&a), v.load(&b));
        check_f(va + vb, &a, &b, |x, y| x + y, "add");
        check_f(va - vb, &a, &b, |x, y| x - y, "sub");
        check_f(va * vb, &a, &b, |x, y| x * y, "mul");
        check_f(va / vb, &a, &b, |x, y| x / y, "div");
        check_f(va + 0.5, &a, &b, |x, _| x + 0.5, "add scalar");
        check_f(va - 0.01, &a, &b, |x, _| x - 0.01, "sub scalar");
        check_f(va * 3.0, &a, &b, |x, _| x * 3.0, "mul scalar");
        check_f(va / 7.0, &a, &b, |x, _| x / 7.0, "div scalar");
        check_f(va + vb * va, &a, &b, |x, y| x + y * x, "add mul (no fma)");
        check_f(va.abs().sqrt(), &a, &b, |x, _| x.abs().sqrt(), "sqrt");
        check_f(va.min(vb), &a, &b, f32::min, "min");
        check_f(va.max(vb), &a, &b, f32::max, "max");
        check_f(va.clamp01(), &a, &b, |x, _| x.clamp(0.0, 1.0), "clamp01");
        for p in [0u32, 1, 2, 3, 7, 10, 24, 64, 127, 128] {
            check_f(va.abs().powi(p), &a, &b, |x, _| x.abs().powi(p as i32), "powi");
        }
        check_m(va.cmp_gt(vb), |n| a[n] > b[n], "gt");
        check_m(va.cmp_ge(vb), |n| a[n] >= b[n], "ge");
        check_m(va.cmp_lt(vb), |n| a[n] < b[n], "lt");
        let m = va.cmp_lt(vb);
        check_f(m.select(va, vb), &a, &b, |x, y| if x < y { x } else { y }, "select");
    }

    /// Every integer and mask operator of a level against the scalar operation.
    fn check_ints<V: Lanes>(v: V, rng: &mut Rng) {
        let mut a = [0i32; MAX_LANES];
        let mut b = [0i32; MAX_LANES];
        let mut s = [0i32; MAX_LANES];
        for n in 0..MAX_LANES {
            a[n] = (rng.next() % 100_000) as i32 - 20_000;
            b[n] = if n.is_multiple_of(5) {
                a[n]
            } else {
                (rng.next() % 100_000) as i32 - 20_000
            };
            s[n] = (rng.next() % 32) as i32;
        }
        let (va, vb, vs) = (v.load_i(&a), v.load_i(&b), v.load_i(&s));
        check_i(va + vb, &a, &b, i32::wrapping_add, "add");
        check_i(va - vb, &a, &b, i32::wrapping_sub, "sub");
        check_i(va * vb, &a, &b, i32::wrapping_mul, "mul");
        check_i(va & vb, &a, &b, |x, y| x & y, "and");
        check_i(va | vb, &a, &b, |x, y| x | y, "or");
        check_i(va + 1, &a, &b, |x, _| x + 1, "add scalar");
        check_i((va * 3) & 0xFFF, &a, &b, |x, _| (x * 3) & 0xFFF, "mul and scalar");
        check_i(va << vs, &a, &s, |x, n| ((x as u32) << n) as i32, "shl");
        check_i(va >> vs, &a, &s, |x, n| ((x as u32) >> n) as i32, "shr (logical)");
        check_i(va >> 2, &a, &b, |x, _| ((x as u32) >> 2) as i32, "shr scalar");
        check_i(va << 3, &a, &b, |x, _| ((x as u32) << 3) as i32, "shl scalar");
        check_i(va.min(vb), &a, &b, i32::min, "min");
        check_i(va.max(vb), &a, &b, i32::max, "max");
        check_m(va.cmp_eq(vb), |n| a[n] == b[n], "eq");
        check_m(va.cmp_gt(vb), |n| a[n] > b[n], "gt");
        let m = va.cmp_gt(vb);
        check_i(m.select(va, vb), &a, &b, i32::max, "select");
        let pos = (va & 0xFFFF).to_f32();
        let mut back = [0i32; MAX_LANES];
        pos.trunc().store(&mut back);
        for n in 0..V::N {
            assert_eq!(back[n], a[n] & 0xFFFF, "to_f32 / trunc");
        }
        let all = (1u32 << V::N) - 1;
        let (x, y) = ((rng.next() as u32) & all, (rng.next() as u32) & all);
        assert_eq!(v.mask(x).bits(), x);
        assert_eq!(v.mask(u32::MAX).bits(), all);
        assert_eq!((v.mask(x) & v.mask(y)).bits(), x & y);
        assert_eq!((v.mask(x) | v.mask(y)).bits(), x | y);
        assert_eq!(v.mask(x).and_not(v.mask(y)).bits(), x & !y);
        assert_eq!(v.mask(x).any(), x != 0);
    }

    /// Gathers, with masked-off lanes pointing nowhere valid.
    fn check_gathers<V: Lanes>(v: V) {
        let table: Vec<u16> = (0..1000u32).map(|v| (v * 37 % 65536) as u16).collect();
        let ftable: Vec<f32> = (0..1000).map(|v| v as f32 * 0.5).collect();
        let itable: Vec<i32> = (0..1000).map(|v| v * 7 - 3000).collect();
        let mut idx = [0i32; MAX_LANES];
        for n in 0..MAX_LANES {
            idx[n] = (n * 61 % 998) as i32;
        }
        let m = v.mask(0b1011_0110_1101_0111);
        let mut far = idx;
        for n in 0..MAX_LANES {
            if m.bits() >> n & 1 == 0 {
                far[n] = i32::MAX / 4;
            }
        }
        let vi = v.load_i(&far);
        let (mut single, mut pair, mut ints, mut fo) = ([0i32; MAX_LANES], [0i32; MAX_LANES], [0i32; MAX_LANES], [0f32; MAX_LANES]);
        // SAFETY: every index in the mask + 1 < the tables' length; the others are not read.
        unsafe {
            v.gather_u16(table.as_ptr(), vi, m).store(&mut single);
            v.gather_u16x2(table.as_ptr(), vi, m).store(&mut pair);
            v.gather_i32(itable.as_ptr(), vi, m).store(&mut ints);
            v.gather_f32(ftable.as_ptr(), vi, m).store(&mut fo);
        }
        for n in 0..V::N {
            let on = m.bits() >> n & 1 == 1;
            let i = idx[n] as usize;
            let two = table[i] as u32 | (table[i + 1] as u32) << 16;
            assert_eq!(single[n], if on { table[i] as i32 } else { 0 });
            assert_eq!(pair[n] as u32, if on { two } else { 0 });
            assert_eq!(ints[n], if on { itable[i] } else { 0 });
            assert_eq!(fo[n], if on { ftable[i] } else { 0.0 });
        }
    }

    /// Every operator of a level the CPU has agrees with Rust's scalar one.
    fn check_level<V: Lanes>() {
        let Some(v) = V::new() else {
            eprintln!("skipped: this CPU lacks the level");
            return;
        };
        let mut rng = Rng(0x2545_F491_4F6C_DD1D);
        for round in 0..2000 {
            check_floats(v, &mut rng, round);
            check_ints(v, &mut rng);
        }
        check_gathers(v);
    }

    #[test]
    fn portable_lanes_match_scalar() {
        check_level::<Portable>();
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_lanes_match_scalar() {
        check_level::<Avx2>();
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx512_lanes_match_scalar() {
        check_level::<Avx512>();
    }

    #[test]
    fn tokens_exactly_where_supported() {
        for i in Isa::ALL {
            assert_eq!(i.level().is_some(), i != Isa::Scalar && i.supported(), "{i}");
        }
        #[cfg(target_arch = "x86_64")]
        {
            assert_eq!(Isa::Avx2.supported(), std::arch::is_x86_feature_detected!("avx2"));
            assert_eq!(Isa::Avx512.supported(), std::arch::is_x86_feature_detected!("avx512f"));
        }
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
