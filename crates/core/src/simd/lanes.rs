//! Lane vectors with operators, over a level token (memchr's discipline;
//! GUIDE habits 4–5).
//!
//! A level ([`Lanes`]) is a zero-sized **token**: a value of it exists only
//! after the CPU was checked to support the level ([`Lanes::new`]; the
//! types have private fields, so there is no other way to make one). The
//! raw operations are `unsafe fn`s whose one contract is that check. The
//! kernel never calls them: it works on [`F32s`], [`I32s`] and [`Mask`],
//! which only a token or another vector of the same level can make, so
//! holding a vector proves the level is supported and its operators can be
//! safe.
//!
//! Each operator is one raw operation, applied in the order written:
//! `a + b * c` is a multiply, then an add — no FMA contraction, no
//! reassociation. That is what keeps the packet kernel's images bit for bit
//! the scalar kernel's. An operator with a scalar on the right splats it
//! first (`x >> 5`, `v + 1.0`).
//!
//! Lane operations mirror Rust's scalar semantics where they differ from the
//! raw instruction: [`F32s::clamp01`] is `f32::clamp` (signed zeros and NaN
//! included), [`F32s::min`]/[`F32s::max`] return `b` when `a` is NaN, as
//! Rust's do, and shifts are logical.

use std::ops::{Add, BitAnd, BitOr, Div, Mul, Shl, Shr, Sub};

/// The most lanes any level has (state arrays are sized for it).
pub(crate) const MAX_LANES: usize = 16;

/// A level of `N` lanes: `F` holds `f32`, `I` holds `i32`, `M` a lane mask.
///
/// Raw operations are `#[inline(always)]` so that the generic kernel,
/// instantiated inside a `#[target_feature]` entry point
/// ([`crate::simd::lane_dispatch`]), compiles to straight-line vector code.
///
/// # Safety
/// Implementors have no public constructor but [`Lanes::new`], which
/// returns a value only when the CPU supports the level; every raw
/// operation must be sound to call whenever such a value has existed.
pub(crate) unsafe trait Lanes: Copy + 'static {
    const N: usize;
    type F: Copy;
    type I: Copy;
    type M: Copy;

    /// The token, if this CPU supports the level.
    fn new() -> Option<Self>;

    // Raw operations. Safety, for all of them: the CPU supports the level
    // (a token of it exists). The vectors below are the only callers.
    unsafe fn f_splat(x: f32) -> Self::F;
    /// Loads lanes `0..N` of `a`.
    unsafe fn f_load(a: &[f32; MAX_LANES]) -> Self::F;
    unsafe fn f_store(v: Self::F, a: &mut [f32; MAX_LANES]);
    unsafe fn f_add(a: Self::F, b: Self::F) -> Self::F;
    unsafe fn f_sub(a: Self::F, b: Self::F) -> Self::F;
    unsafe fn f_mul(a: Self::F, b: Self::F) -> Self::F;
    unsafe fn f_div(a: Self::F, b: Self::F) -> Self::F;
    unsafe fn f_sqrt(a: Self::F) -> Self::F;
    unsafe fn f_abs(a: Self::F) -> Self::F;
    /// `a.min(b)` for `b` not NaN (returns `b` when `a` is NaN, like Rust).
    unsafe fn f_min(a: Self::F, b: Self::F) -> Self::F;
    /// `a.max(b)` for `b` not NaN (returns `b` when `a` is NaN, like Rust).
    unsafe fn f_max(a: Self::F, b: Self::F) -> Self::F;
    unsafe fn f_gt(a: Self::F, b: Self::F) -> Self::M;
    unsafe fn f_ge(a: Self::F, b: Self::F) -> Self::M;
    unsafe fn f_lt(a: Self::F, b: Self::F) -> Self::M;
    /// Lanes of `a` where `m`, of `b` elsewhere.
    unsafe fn f_select(m: Self::M, a: Self::F, b: Self::F) -> Self::F;
    /// `i32 as f32` (round to nearest).
    unsafe fn f_from_i(a: Self::I) -> Self::F;
    /// `f32 as i32` toward zero, for values in `[0, 2^31)`.
    unsafe fn f_trunc(a: Self::F) -> Self::I;

    unsafe fn i_splat(x: i32) -> Self::I;
    unsafe fn i_load(a: &[i32; MAX_LANES]) -> Self::I;
    unsafe fn i_store(v: Self::I, a: &mut [i32; MAX_LANES]);
    unsafe fn i_add(a: Self::I, b: Self::I) -> Self::I;
    unsafe fn i_sub(a: Self::I, b: Self::I) -> Self::I;
    /// Low 32 bits of the product.
    unsafe fn i_mul(a: Self::I, b: Self::I) -> Self::I;
    unsafe fn i_and(a: Self::I, b: Self::I) -> Self::I;
    unsafe fn i_or(a: Self::I, b: Self::I) -> Self::I;
    /// Logical shifts by per-lane counts in `0..32`.
    unsafe fn i_shl(a: Self::I, n: Self::I) -> Self::I;
    unsafe fn i_shr(a: Self::I, n: Self::I) -> Self::I;
    unsafe fn i_min(a: Self::I, b: Self::I) -> Self::I;
    unsafe fn i_max(a: Self::I, b: Self::I) -> Self::I;
    unsafe fn i_eq(a: Self::I, b: Self::I) -> Self::M;
    unsafe fn i_gt(a: Self::I, b: Self::I) -> Self::M;
    unsafe fn i_select(m: Self::M, a: Self::I, b: Self::I) -> Self::I;

    unsafe fn m_and(a: Self::M, b: Self::M) -> Self::M;
    unsafe fn m_or(a: Self::M, b: Self::M) -> Self::M;
    /// `a & !b`.
    unsafe fn m_andnot(a: Self::M, b: Self::M) -> Self::M;
    /// Bit `n` set when lane `n` is.
    unsafe fn m_bits(m: Self::M) -> u32;
    unsafe fn m_from_bits(b: u32) -> Self::M;

    // Raw gathers: lanes outside `m` are 0 and read nothing. Safety, besides
    // the level: `base + idx` is valid for every lane in `m` (for the u16
    // gathers, `base + idx + 1` too: hardware levels load 32 bits).
    /// `base[idx]` as `f32`.
    unsafe fn f_gather(base: *const f32, idx: Self::I, m: Self::M) -> Self::F;
    /// `base[idx]`.
    unsafe fn i_gather(base: *const i32, idx: Self::I, m: Self::M) -> Self::I;
    /// `base[idx]` zero-extended.
    unsafe fn u16_gather(base: *const u16, idx: Self::I, m: Self::M) -> Self::I;
    /// `base[idx] | base[idx + 1] << 16`: two neighbouring samples in one load.
    unsafe fn u16x2_gather(base: *const u16, idx: Self::I, m: Self::M) -> Self::I;

    // What the kernel calls on a token (the trait's contract makes them safe).
    #[inline(always)]
    fn splat(self, x: f32) -> F32s<Self> {
        // SAFETY: `self` is a token of the level.
        F32s(unsafe { Self::f_splat(x) })
    }
    #[inline(always)]
    fn splat_i(self, x: i32) -> I32s<Self> {
        // SAFETY: `self` is a token of the level.
        I32s(unsafe { Self::i_splat(x) })
    }
    /// Lanes `0..N` of `a`.
    #[inline(always)]
    fn load(self, a: &[f32; MAX_LANES]) -> F32s<Self> {
        // SAFETY: `self` is a token of the level.
        F32s(unsafe { Self::f_load(a) })
    }
    #[inline(always)]
    fn load_i(self, a: &[i32; MAX_LANES]) -> I32s<Self> {
        // SAFETY: `self` is a token of the level.
        I32s(unsafe { Self::i_load(a) })
    }
    /// Lane `n` set when bit `n` of `bits` is.
    #[inline(always)]
    fn mask(self, bits: u32) -> Mask<Self> {
        // SAFETY: `self` is a token of the level.
        Mask(unsafe { Self::m_from_bits(bits) })
    }
    /// `base[idx]` for lanes in `m`, 0 elsewhere (nothing read there).
    ///
    /// # Safety
    /// `base + idx` is a valid `f32` for every lane in `m`.
    #[inline(always)]
    unsafe fn gather_f32(self, base: *const f32, idx: I32s<Self>, m: Mask<Self>) -> F32s<Self> {
        // SAFETY: a token exists; addresses are the caller's contract.
        F32s(unsafe { Self::f_gather(base, idx.0, m.0) })
    }
    /// `base[idx]` for lanes in `m`, 0 elsewhere.
    ///
    /// # Safety
    /// `base + idx` is a valid `i32` for every lane in `m`.
    #[inline(always)]
    unsafe fn gather_i32(self, base: *const i32, idx: I32s<Self>, m: Mask<Self>) -> I32s<Self> {
        // SAFETY: as `gather_f32`.
        I32s(unsafe { Self::i_gather(base, idx.0, m.0) })
    }
    /// `base[idx]` zero-extended for lanes in `m`, 0 elsewhere.
    ///
    /// # Safety
    /// `base + idx` and `base + idx + 1` are valid `u16`s for every lane in `m`.
    #[inline(always)]
    unsafe fn gather_u16(self, base: *const u16, idx: I32s<Self>, m: Mask<Self>) -> I32s<Self> {
        // SAFETY: as `gather_f32`.
        I32s(unsafe { Self::u16_gather(base, idx.0, m.0) })
    }
    /// `base[idx] | base[idx + 1] << 16` for lanes in `m`, 0 elsewhere.
    ///
    /// # Safety
    /// As [`Lanes::gather_u16`].
    #[inline(always)]
    unsafe fn gather_u16x2(self, base: *const u16, idx: I32s<Self>, m: Mask<Self>) -> I32s<Self> {
        // SAFETY: as `gather_f32`.
        I32s(unsafe { Self::u16x2_gather(base, idx.0, m.0) })
    }
}

/// `N` lanes of `f32` of level `V` (exists only where a token of `V` did).
pub(crate) struct F32s<V: Lanes>(V::F);
/// `N` lanes of `i32` of level `V`.
pub(crate) struct I32s<V: Lanes>(V::I);
/// A lane mask of level `V`.
pub(crate) struct Mask<V: Lanes>(V::M);

// Manual impls: a derive would require `V::F: Clone` bounds on `V` itself.
macro_rules! copy {
    ($($ty:ident),*) => {$(
        impl<V: Lanes> Clone for $ty<V> {
            #[inline(always)]
            fn clone(&self) -> Self {
                *self
            }
        }
        impl<V: Lanes> Copy for $ty<V> {}
    )*};
}
copy!(F32s, I32s, Mask);

/// `impl Op for Vec` and `impl Op<scalar> for Vec` (the scalar splatted), each one raw operation.
macro_rules! ops {
    ($ty:ident, $scalar:ty, $splat:ident: $($tr:ident $method:ident $raw:ident),*) => {$(
        impl<V: Lanes> $tr for $ty<V> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, b: Self) -> Self {
                // SAFETY: a vector of level `V` exists, so the CPU supports it (module doc).
                $ty(unsafe { V::$raw(self.0, b.0) })
            }
        }
        impl<V: Lanes> $tr<$scalar> for $ty<V> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, b: $scalar) -> Self {
                // SAFETY: as above.
                $ty(unsafe { V::$raw(self.0, V::$splat(b)) })
            }
        }
    )*};
}
ops!(F32s, f32, f_splat: Add add f_add, Sub sub f_sub, Mul mul f_mul, Div div f_div);
ops!(I32s, i32, i_splat: Add add i_add, Sub sub i_sub, Mul mul i_mul, BitAnd bitand i_and, BitOr bitor i_or, Shl shl i_shl, Shr shr i_shr);

impl<V: Lanes> BitAnd for Mask<V> {
    type Output = Self;
    #[inline(always)]
    fn bitand(self, b: Self) -> Self {
        // SAFETY: a vector of level `V` exists (module doc).
        Mask(unsafe { V::m_and(self.0, b.0) })
    }
}
impl<V: Lanes> BitOr for Mask<V> {
    type Output = Self;
    #[inline(always)]
    fn bitor(self, b: Self) -> Self {
        // SAFETY: a vector of level `V` exists (module doc).
        Mask(unsafe { V::m_or(self.0, b.0) })
    }
}

impl<V: Lanes> F32s<V> {
    #[inline(always)]
    fn like(self, x: f32) -> Self {
        // SAFETY: a vector of level `V` exists, so the CPU has it (module doc).
        F32s(unsafe { V::f_splat(x) })
    }
    #[inline(always)]
    pub(crate) fn store(self, a: &mut [f32; MAX_LANES]) {
        // SAFETY: a vector of level `V` exists, so the CPU has it (module doc).
        unsafe { V::f_store(self.0, a) }
    }
    #[inline(always)]
    pub(crate) fn sqrt(self) -> Self {
        // SAFETY: a vector of level `V` exists, so the CPU has it (module doc).
        F32s(unsafe { V::f_sqrt(self.0) })
    }
    #[inline(always)]
    pub(crate) fn abs(self) -> Self {
        // SAFETY: a vector of level `V` exists, so the CPU has it (module doc).
        F32s(unsafe { V::f_abs(self.0) })
    }
    /// `self.min(b)` lane-wise, for `b` not NaN.
    #[inline(always)]
    pub(crate) fn min(self, b: Self) -> Self {
        // SAFETY: a vector of level `V` exists, so the CPU has it (module doc).
        F32s(unsafe { V::f_min(self.0, b.0) })
    }
    /// `self.max(b)` lane-wise, for `b` not NaN.
    #[inline(always)]
    pub(crate) fn max(self, b: Self) -> Self {
        // SAFETY: a vector of level `V` exists, so the CPU has it (module doc).
        F32s(unsafe { V::f_max(self.0, b.0) })
    }
    #[inline(always)]
    pub(crate) fn cmp_gt(self, b: Self) -> Mask<V> {
        // SAFETY: a vector of level `V` exists, so the CPU has it (module doc).
        Mask(unsafe { V::f_gt(self.0, b.0) })
    }
    #[inline(always)]
    pub(crate) fn cmp_ge(self, b: Self) -> Mask<V> {
        // SAFETY: a vector of level `V` exists, so the CPU has it (module doc).
        Mask(unsafe { V::f_ge(self.0, b.0) })
    }
    #[inline(always)]
    pub(crate) fn cmp_lt(self, b: Self) -> Mask<V> {
        // SAFETY: a vector of level `V` exists, so the CPU has it (module doc).
        Mask(unsafe { V::f_lt(self.0, b.0) })
    }
    /// `x as i32` toward zero, for values in `[0, 2^31)`.
    #[inline(always)]
    pub(crate) fn trunc(self) -> I32s<V> {
        // SAFETY: a vector of level `V` exists, so the CPU has it (module doc).
        I32s(unsafe { V::f_trunc(self.0) })
    }
    /// `x.clamp(0.0, 1.0)` with `f32::clamp`'s semantics.
    #[inline(always)]
    pub(crate) fn clamp01(self) -> Self {
        let (zero, one) = (self.like(0.0), self.like(1.0));
        let x = self.cmp_lt(zero).select(zero, self);
        x.cmp_gt(one).select(one, x)
    }
    /// `x.powi(n)` for `n >= 0`, with the multiplications `f32::powi`
    /// performs (compiler-builtins' `__powisf2`: square-and-multiply from the
    /// low bit), so the result is the same bit for bit.
    #[inline(always)]
    pub(crate) fn powi(self, n: u32) -> Self {
        let mut a = self;
        let mut r = self.like(1.0);
        let mut b = n;
        loop {
            if b & 1 != 0 {
                r = r * a;
            }
            b >>= 1;
            if b == 0 {
                break;
            }
            a = a * a;
        }
        r
    }
}

impl<V: Lanes> I32s<V> {
    #[inline(always)]
    pub(crate) fn store(self, a: &mut [i32; MAX_LANES]) {
        // SAFETY: a vector of level `V` exists, so the CPU has it (module doc).
        unsafe { V::i_store(self.0, a) }
    }
    /// `i as f32` (round to nearest).
    #[inline(always)]
    pub(crate) fn to_f32(self) -> F32s<V> {
        // SAFETY: a vector of level `V` exists, so the CPU has it (module doc).
        F32s(unsafe { V::f_from_i(self.0) })
    }
    #[inline(always)]
    pub(crate) fn min(self, b: Self) -> Self {
        // SAFETY: a vector of level `V` exists, so the CPU has it (module doc).
        I32s(unsafe { V::i_min(self.0, b.0) })
    }
    #[inline(always)]
    pub(crate) fn max(self, b: Self) -> Self {
        // SAFETY: a vector of level `V` exists, so the CPU has it (module doc).
        I32s(unsafe { V::i_max(self.0, b.0) })
    }
    #[inline(always)]
    pub(crate) fn cmp_eq(self, b: Self) -> Mask<V> {
        // SAFETY: a vector of level `V` exists, so the CPU has it (module doc).
        Mask(unsafe { V::i_eq(self.0, b.0) })
    }
    #[inline(always)]
    pub(crate) fn cmp_gt(self, b: Self) -> Mask<V> {
        // SAFETY: a vector of level `V` exists, so the CPU has it (module doc).
        Mask(unsafe { V::i_gt(self.0, b.0) })
    }
}

impl<V: Lanes> Mask<V> {
    /// `self & !b`.
    #[inline(always)]
    pub(crate) fn and_not(self, b: Self) -> Self {
        // SAFETY: a vector of level `V` exists, so the CPU has it (module doc).
        Mask(unsafe { V::m_andnot(self.0, b.0) })
    }
    /// Bit `n` set when lane `n` is.
    #[inline(always)]
    pub(crate) fn bits(self) -> u32 {
        // SAFETY: a vector of level `V` exists, so the CPU has it (module doc).
        unsafe { V::m_bits(self.0) }
    }
    #[inline(always)]
    pub(crate) fn any(self) -> bool {
        self.bits() != 0
    }
    /// Lanes of `a` where the mask is set, of `b` elsewhere.
    #[inline(always)]
    pub(crate) fn select<T: Select<V>>(self, a: T, b: T) -> T {
        T::select(self, a, b)
    }
}

/// Vectors a [`Mask`] can choose between.
pub(crate) trait Select<V: Lanes>: Copy {
    fn select(m: Mask<V>, a: Self, b: Self) -> Self;
}
impl<V: Lanes> Select<V> for F32s<V> {
    #[inline(always)]
    fn select(m: Mask<V>, a: Self, b: Self) -> Self {
        // SAFETY: vectors of level `V` exist (module doc).
        F32s(unsafe { V::f_select(m.0, a.0, b.0) })
    }
}
impl<V: Lanes> Select<V> for I32s<V> {
    #[inline(always)]
    fn select(m: Mask<V>, a: Self, b: Self) -> Self {
        // SAFETY: vectors of level `V` exist (module doc).
        I32s(unsafe { V::i_select(m.0, a.0, b.0) })
    }
}
