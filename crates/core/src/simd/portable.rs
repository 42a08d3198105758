//! The lane semantics in plain Rust: 8 lanes as arrays, masks as bits.
//! Slow (the compiler vectorizes some of it), but runs anywhere and states
//! what every hardware level must compute.

use super::lanes::{Lanes, MAX_LANES};

const N: usize = 8;

/// The portable token (every CPU has it; made by [`Lanes::new`] like the others).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Portable(());

#[inline(always)]
fn map<T: Copy, U>(a: [T; N], f: impl Fn(T) -> U) -> [U; N] {
    a.map(f)
}
#[inline(always)]
fn zip<T: Copy, U>(a: [T; N], b: [T; N], f: impl Fn(T, T) -> U) -> [U; N] {
    std::array::from_fn(|n| f(a[n], b[n]))
}
#[inline(always)]
fn mask(a: [f32; N], b: [f32; N], f: impl Fn(f32, f32) -> bool) -> u32 {
    (0..N).fold(0, |m, n| m | (f(a[n], b[n]) as u32) << n)
}
#[inline(always)]
fn imask(a: [i32; N], b: [i32; N], f: impl Fn(i32, i32) -> bool) -> u32 {
    (0..N).fold(0, |m, n| m | (f(a[n], b[n]) as u32) << n)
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
        std::array::from_fn(|n| a[n])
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
        std::array::from_fn(|n| if m >> n & 1 == 1 { a[n] } else { b[n] })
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
        std::array::from_fn(|n| a[n])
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
        imask(a, b, |x, y| x == y)
    }
    #[inline(always)]
    unsafe fn i_gt(a: Self::I, b: Self::I) -> u32 {
        imask(a, b, |x, y| x > y)
    }
    #[inline(always)]
    unsafe fn i_select(m: u32, a: Self::I, b: Self::I) -> Self::I {
        std::array::from_fn(|n| if m >> n & 1 == 1 { a[n] } else { b[n] })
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
        std::array::from_fn(|n| {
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
        std::array::from_fn(|n| {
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
        std::array::from_fn(|n| {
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
        std::array::from_fn(|n| {
            if m >> n & 1 == 1 {
                unsafe { (*base.offset(idx[n] as isize) as u32 | (*base.offset(idx[n] as isize + 1) as u32) << 16) as i32 }
            } else {
                0
            }
        })
    }
}
