//! 16 lanes on AVX-512F: `__m512` / `__m512i`, masks in `__mmask16`
//! registers (a mask is its bits, so the kernel's mask arithmetic is plain
//! integer arithmetic).
//!
//! Every `unsafe` block below calls AVX-512F intrinsics inside an
//! `unsafe fn` whose contract is that the CPU has AVX-512F (a token
//! [`Avx512`] exists, which only [`Avx512::new`] makes, after checking).
//! Gathers additionally need valid addresses (their callers' contract).

use std::arch::x86_64::*;

use super::lanes::{Lanes, MAX_LANES};

/// The AVX-512F token: proof that this CPU has AVX-512F (the field keeps it
/// from being made anywhere but [`Lanes::new`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Avx512(());

// SAFETY: `new` checks the CPU; the private field leaves no other constructor.
unsafe impl Lanes for Avx512 {
    const N: usize = 16;
    type F = __m512;
    type I = __m512i;
    type M = __mmask16;

    #[inline]
    fn new() -> Option<Self> {
        std::arch::is_x86_feature_detected!("avx512f").then_some(Avx512(()))
    }

    #[inline(always)]
    unsafe fn f_splat(x: f32) -> __m512 {
        unsafe { _mm512_set1_ps(x) }
    }
    #[inline(always)]
    unsafe fn f_load(a: &[f32; MAX_LANES]) -> __m512 {
        unsafe { _mm512_loadu_ps(a.as_ptr()) }
    }
    #[inline(always)]
    unsafe fn f_store(v: __m512, a: &mut [f32; MAX_LANES]) {
        unsafe { _mm512_storeu_ps(a.as_mut_ptr(), v) }
    }
    #[inline(always)]
    unsafe fn f_add(a: __m512, b: __m512) -> __m512 {
        unsafe { _mm512_add_ps(a, b) }
    }
    #[inline(always)]
    unsafe fn f_sub(a: __m512, b: __m512) -> __m512 {
        unsafe { _mm512_sub_ps(a, b) }
    }
    #[inline(always)]
    unsafe fn f_mul(a: __m512, b: __m512) -> __m512 {
        unsafe { _mm512_mul_ps(a, b) }
    }
    #[inline(always)]
    unsafe fn f_div(a: __m512, b: __m512) -> __m512 {
        unsafe { _mm512_div_ps(a, b) }
    }
    #[inline(always)]
    unsafe fn f_sqrt(a: __m512) -> __m512 {
        unsafe { _mm512_sqrt_ps(a) }
    }
    #[inline(always)]
    unsafe fn f_abs(a: __m512) -> __m512 {
        unsafe { _mm512_abs_ps(a) }
    }
    #[inline(always)]
    unsafe fn f_min(a: __m512, b: __m512) -> __m512 {
        // vminps returns the second operand when either is NaN: `b`, as Rust's min does for a NaN `a`.
        unsafe { _mm512_min_ps(a, b) }
    }
    #[inline(always)]
    unsafe fn f_max(a: __m512, b: __m512) -> __m512 {
        unsafe { _mm512_max_ps(a, b) }
    }
    #[inline(always)]
    unsafe fn f_gt(a: __m512, b: __m512) -> __mmask16 {
        unsafe { _mm512_cmp_ps_mask::<_CMP_GT_OQ>(a, b) }
    }
    #[inline(always)]
    unsafe fn f_ge(a: __m512, b: __m512) -> __mmask16 {
        unsafe { _mm512_cmp_ps_mask::<_CMP_GE_OQ>(a, b) }
    }
    #[inline(always)]
    unsafe fn f_lt(a: __m512, b: __m512) -> __mmask16 {
        unsafe { _mm512_cmp_ps_mask::<_CMP_LT_OQ>(a, b) }
    }
    #[inline(always)]
    unsafe fn f_select(m: __mmask16, a: __m512, b: __m512) -> __m512 {
        unsafe { _mm512_mask_blend_ps(m, b, a) }
    }
    #[inline(always)]
    unsafe fn f_from_i(a: __m512i) -> __m512 {
        unsafe { _mm512_cvtepi32_ps(a) }
    }
    #[inline(always)]
    unsafe fn f_trunc(a: __m512) -> __m512i {
        unsafe { _mm512_cvttps_epi32(a) }
    }

    #[inline(always)]
    unsafe fn i_splat(x: i32) -> __m512i {
        unsafe { _mm512_set1_epi32(x) }
    }
    #[inline(always)]
    unsafe fn i_load(a: &[i32; MAX_LANES]) -> __m512i {
        unsafe { _mm512_loadu_epi32(a.as_ptr()) }
    }
    #[inline(always)]
    unsafe fn i_store(v: __m512i, a: &mut [i32; MAX_LANES]) {
        unsafe { _mm512_storeu_epi32(a.as_mut_ptr(), v) }
    }
    #[inline(always)]
    unsafe fn i_add(a: __m512i, b: __m512i) -> __m512i {
        unsafe { _mm512_add_epi32(a, b) }
    }
    #[inline(always)]
    unsafe fn i_sub(a: __m512i, b: __m512i) -> __m512i {
        unsafe { _mm512_sub_epi32(a, b) }
    }
    #[inline(always)]
    unsafe fn i_mul(a: __m512i, b: __m512i) -> __m512i {
        unsafe { _mm512_mullo_epi32(a, b) }
    }
    #[inline(always)]
    unsafe fn i_and(a: __m512i, b: __m512i) -> __m512i {
        unsafe { _mm512_and_si512(a, b) }
    }
    #[inline(always)]
    unsafe fn i_or(a: __m512i, b: __m512i) -> __m512i {
        unsafe { _mm512_or_si512(a, b) }
    }
    #[inline(always)]
    unsafe fn i_shl(a: __m512i, n: __m512i) -> __m512i {
        unsafe { _mm512_sllv_epi32(a, n) }
    }
    #[inline(always)]
    unsafe fn i_shr(a: __m512i, n: __m512i) -> __m512i {
        unsafe { _mm512_srlv_epi32(a, n) }
    }
    #[inline(always)]
    unsafe fn i_min(a: __m512i, b: __m512i) -> __m512i {
        unsafe { _mm512_min_epi32(a, b) }
    }
    #[inline(always)]
    unsafe fn i_max(a: __m512i, b: __m512i) -> __m512i {
        unsafe { _mm512_max_epi32(a, b) }
    }
    #[inline(always)]
    unsafe fn i_eq(a: __m512i, b: __m512i) -> __mmask16 {
        unsafe { _mm512_cmpeq_epi32_mask(a, b) }
    }
    #[inline(always)]
    unsafe fn i_gt(a: __m512i, b: __m512i) -> __mmask16 {
        unsafe { _mm512_cmpgt_epi32_mask(a, b) }
    }
    #[inline(always)]
    unsafe fn i_select(m: __mmask16, a: __m512i, b: __m512i) -> __m512i {
        unsafe { _mm512_mask_blend_epi32(m, b, a) }
    }

    #[inline(always)]
    unsafe fn m_and(a: __mmask16, b: __mmask16) -> __mmask16 {
        a & b
    }
    #[inline(always)]
    unsafe fn m_or(a: __mmask16, b: __mmask16) -> __mmask16 {
        a | b
    }
    #[inline(always)]
    unsafe fn m_andnot(a: __mmask16, b: __mmask16) -> __mmask16 {
        a & !b
    }
    #[inline(always)]
    unsafe fn m_bits(m: __mmask16) -> u32 {
        m as u32
    }
    #[inline(always)]
    unsafe fn m_from_bits(b: u32) -> __mmask16 {
        b as __mmask16
    }

    #[inline(always)]
    unsafe fn f_gather(base: *const f32, idx: __m512i, m: __mmask16) -> __m512 {
        // SAFETY: lanes in `m` are valid (caller); others are not read.
        unsafe { _mm512_mask_i32gather_ps::<4>(_mm512_setzero_ps(), m, idx, base) }
    }
    #[inline(always)]
    unsafe fn i_gather(base: *const i32, idx: __m512i, m: __mmask16) -> __m512i {
        // SAFETY: as above.
        unsafe { _mm512_mask_i32gather_epi32::<4>(_mm512_setzero_si512(), m, idx, base) }
    }
    #[inline(always)]
    unsafe fn u16_gather(base: *const u16, idx: __m512i, m: __mmask16) -> __m512i {
        // SAFETY: 32-bit loads at 2-byte steps; the caller guarantees idx + 1 is valid too.
        unsafe {
            let v = _mm512_mask_i32gather_epi32::<2>(_mm512_setzero_si512(), m, idx, base.cast());
            _mm512_and_si512(v, _mm512_set1_epi32(0xFFFF))
        }
    }
    #[inline(always)]
    unsafe fn u16x2_gather(base: *const u16, idx: __m512i, m: __mmask16) -> __m512i {
        // SAFETY: as gather_u16.
        unsafe { _mm512_mask_i32gather_epi32::<2>(_mm512_setzero_si512(), m, idx, base.cast()) }
    }
}
