//! The lane semantics in plain Rust: 8 lanes as arrays, masks as bits.
//! Slow (the compiler vectorizes some of it), but runs anywhere and states
//! what every hardware level must compute.

use super::lanes::{Lanes, MAX_LANES};

const N: usize = 8;

/// The portable token (every CPU has it; made by [`Lanes::new`] like the others).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Portable(());

// Plain loops, not `array::map`/`from_fn`/`fold`: those are ordinary
// functions that LLVM inlines by cost, and the kernel has one entry point
// per frame mode (many call sites, no single-caller bonus), so some could
// stay calls. `lanes` states the lane-wise rule once; `f` is a small
// closure of an `#[inline(always)]` function.
#[inline(always)]
fn lanes<U: Copy + Default>(f: impl Fn(usize) -> U) -> [U; N] {
    let mut r = [U::default(); N];
    for (n, v) in r.iter_mut().enumerate() {
        *v = f(n);
    }
    r
}
#[inline(always)]
fn map<T: Copy, U: Copy + Default>(a: [T; N], f: impl Fn(T) -> U) -> [U; N] {
    lanes(|n| f(a[n]))
}
#[inline(always)]
fn zip<T: Copy, U: Copy + Default>(a: [T; N], b: [T; N], f: impl Fn(T, T) -> U) -> [U; N] {
    lanes(|n| f(a[n], b[n]))
}
#[inline(always)]
fn mask<T: Copy>(a: [T; N], b: [T; N], f: impl Fn(T, T) -> bool) -> u32 {
    let mut m = 0;
    for n in 0..N {
        m |= (f(a[n], b[n]) as u32) << n;
    }
    m
}

// SAFETY: plain Rust; gathers read only the lanes in the mask.
unsafe impl Lanes for Portable {
    const N: usize = N;
    type F = [f32; N];
    type I = [i32; N];
    type M = u32;

    #[inline]
    fn new() -> Option<Self> {
        Some(Portable(()))
    }

    #[inline(always)]
    unsafe fn f_splat(x: f32) -> Self::F {
        [x; N]
    }
    #[inline(always)]
    unsafe fn f_load(a: &[f32; MAX_LANES]) -> Self::F {
        lanes(|n| a[n])
    }
    #[inline(always)]
    unsafe fn f_store(v: Self::F, a: &mut [f32; MAX_LANES]) {
        a[..N].copy_from_slice(&v);
    }
    #[inline(always)]
    unsafe fn f_add(a: Self::F, b: Self::F) -> Self::F {
        zip(a, b, |x, y| x + y)
    }
    #[inline(always)]
    unsafe fn f_sub(a: Self::F, b: Self::F) -> Self::F {
        zip(a, b, |x, y| x - y)
    }
    #[inline(always)]
    unsafe fn f_mul(a: Self::F, b: Self::F) -> Self::F {
        zip(a, b, |x, y| x * y)
    }
    #[inline(always)]
    unsafe fn f_div(a: Self::F, b: Self::F) -> Self::F {
        zip(a, b, |x, y| x / y)
    }
    #[inline(always)]
    unsafe fn f_sqrt(a: Self::F) -> Self::F {
        map(a, f32::sqrt)
    }
    #[inline(always)]
    unsafe fn f_abs(a: Self::F) -> Self::F {
        map(a, f32::abs)
    }
    #[inline(always)]
    unsafe fn f_min(a: Self::F, b: Self::F) -> Self::F {
        zip(a, b, f32::min)
    }
    #[inline(always)]
    unsafe fn f_max(a: Self::F, b: Self::F) -> Self::F {
        zip(a, b, f32::max)
    }
    #[inline(always)]
    unsafe fn f_gt(a: Self::F, b: Self::F) -> u32 {
        mask(a, b, |x, y| x > y)
    }
    #[inline(always)]
    unsafe fn f_ge(a: Self::F, b: Self::F) -> u32 {
        mask(a, b, |x, y| x >= y)
    }
    #[inline(always)]
    unsafe fn f_lt(a: Self::F, b: Self::F) -> u32 {
        mask(a, b, |x, y| x < y)
    }
    #[inline(always)]
    unsafe fn f_select(m: u32, a: Self::F, b: Self::F) -> Self::F {
        lanes(|n| if m >> n & 1 == 1 { a[n] } else { b[n] })
    }
    #[inline(always)]
    unsafe fn f_from_i(a: Self::I) -> Self::F {
        map(a, |v| v as f32)
    }
    #[inline(always)]
    unsafe fn f_trunc(a: Self::F) -> Self::I {
        map(a, |v| v as i32)
    }

    #[inline(always)]
    unsafe fn i_splat(x: i32) -> Self::I {
        [x; N]
    }
    #[inline(always)]
    unsafe fn i_load(a: &[i32; MAX_LANES]) -> Self::I {
        lanes(|n| a[n])
    }
    #[inline(always)]
    unsafe fn i_store(v: Self::I, a: &mut [i32; MAX_LANES]) {
        a[..N].copy_from_slice(&v);
    }
    #[inline(always)]
    unsafe fn i_add(a: Self::I, b: Self::I) -> Self::I {
        zip(a, b, i32::wrapping_add)
    }
    #[inline(always)]
    unsafe fn i_sub(a: Self::I, b: Self::I) -> Self::I {
        zip(a, b, i32::wrapping_sub)
    }
    #[inline(always)]
    unsafe fn i_mul(a: Self::I, b: Self::I) -> Self::I {
        zip(a, b, i32::wrapping_mul)
    }
    #[inline(always)]
    unsafe fn i_and(a: Self::I, b: Self::I) -> Self::I {
        zip(a, b, |x, y| x & y)
    }
    #[inline(always)]
    unsafe fn i_or(a: Self::I, b: Self::I) -> Self::I {
        zip(a, b, |x, y| x | y)
    }
    #[inline(always)]
    unsafe fn i_shl(a: Self::I, n: Self::I) -> Self::I {
        zip(a, n, |x, s| ((x as u32) << s) as i32)
    }
    #[inline(always)]
    unsafe fn i_shr(a: Self::I, n: Self::I) -> Self::I {
        zip(a, n, |x, s| ((x as u32) >> s) as i32)
    }
    #[inline(always)]
    unsafe fn i_min(a: Self::I, b: Self::I) -> Self::I {
        zip(a, b, i32::min)
    }
    #[inline(always)]
    unsafe fn i_max(a: Self::I, b: Self::I) -> Self::I {
        zip(a, b, i32::max)
    }
    #[inline(always)]
    unsafe fn i_eq(a: Self::I, b: Self::I) -> u32 {
        mask(a, b, |x, y| x == y)
    }
    #[inline(always)]
    unsafe fn i_gt(a: Self::I, b: Self::I) -> u32 {
        mask(a, b, |x, y| x > y)
    }
    #[inline(always)]
    unsafe fn i_select(m: u32, a: Self::I, b: Self::I) -> Self::I {
        lanes(|n| if m >> n & 1 == 1 { a[n] } else { b[n] })
    }

    #[inline(always)]
    unsafe fn m_and(a: u32, b: u32) -> u32 {
        a & b
    }
    #[inline(always)]
    unsafe fn m_or(a: u32, b: u32) -> u32 {
        a | b
    }
    #[inline(always)]
    unsafe fn m_andnot(a: u32, b: u32) -> u32 {
        a & !b
    }
    #[inline(always)]
    unsafe fn m_bits(m: u32) -> u32 {
        m
    }
    #[inline(always)]
    unsafe fn m_from_bits(b: u32) -> u32 {
        b & ((1 << N) - 1)
    }

    #[inline(always)]
    unsafe fn f_gather(base: *const f32, idx: Self::I, m: u32) -> Self::F {
        // SAFETY: the caller guarantees every lane in `m` is valid.
        lanes(|n| {
            if m >> n & 1 == 1 {
                unsafe { *base.offset(idx[n] as isize) }
            } else {
                0.0
            }
        })
    }
    #[inline(always)]
    unsafe fn i_gather(base: *const i32, idx: Self::I, m: u32) -> Self::I {
        // SAFETY: as above.
        lanes(|n| {
            if m >> n & 1 == 1 {
                unsafe { *base.offset(idx[n] as isize) }
            } else {
                0
            }
        })
    }
    #[inline(always)]
    unsafe fn u16_gather(base: *const u16, idx: Self::I, m: u32) -> Self::I {
        // SAFETY: as above.
        lanes(|n| {
            if m >> n & 1 == 1 {
                unsafe { *base.offset(idx[n] as isize) as i32 }
            } else {
                0
            }
        })
    }
    #[inline(always)]
    unsafe fn u16x2_gather(base: *const u16, idx: Self::I, m: u32) -> Self::I {
        // SAFETY: as above, idx + 1 included.
        lanes(|n| {
            if m >> n & 1 == 1 {
                unsafe { (*base.offset(idx[n] as isize) as u32 | (*base.offset(idx[n] as isize + 1) as u32) << 16) as i32 }
            } else {
                0
            }
        })
    }
}
