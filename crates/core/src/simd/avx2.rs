//! 8 lanes on AVX2: `__m256` / `__m256i`, masks as all-ones lanes.
//!
//! Every `unsafe` block below calls AVX2 intrinsics; that is sound because
//! [`Avx2`] is only instantiated after `Isa::Avx2.supported()` (the trait's
//! contract). Gathers additionally need valid addresses (their callers'
//! contract).

use std::arch::x86_64::*;

use super::{Lanes, MAX_LANES};

#[derive(Clone, Copy, Debug)]
pub struct Avx2;

// SAFETY: see the module doc.
unsafe impl Lanes for Avx2 {
    const N: usize = 8;
    type F = __m256;
    type I = __m256i;
    type M = __m256i;

    #[inline(always)]
    fn f_splat(x: f32) -> __m256 {
        unsafe { _mm256_set1_ps(x) }
    }
    #[inline(always)]
    fn f_load(a: &[f32; MAX_LANES]) -> __m256 {
        unsafe { _mm256_loadu_ps(a.as_ptr()) }
    }
    #[inline(always)]
    fn f_store(v: __m256, a: &mut [f32; MAX_LANES]) {
        unsafe { _mm256_storeu_ps(a.as_mut_ptr(), v) }
    }
    #[inline(always)]
    fn f_add(a: __m256, b: __m256) -> __m256 {
        unsafe { _mm256_add_ps(a, b) }
    }
    #[inline(always)]
    fn f_sub(a: __m256, b: __m256) -> __m256 {
        unsafe { _mm256_sub_ps(a, b) }
    }
    #[inline(always)]
    fn f_mul(a: __m256, b: __m256) -> __m256 {
        unsafe { _mm256_mul_ps(a, b) }
    }
    #[inline(always)]
    fn f_div(a: __m256, b: __m256) -> __m256 {
        unsafe { _mm256_div_ps(a, b) }
    }
    #[inline(always)]
    fn f_sqrt(a: __m256) -> __m256 {
        unsafe { _mm256_sqrt_ps(a) }
    }
    #[inline(always)]
    fn f_abs(a: __m256) -> __m256 {
        unsafe { _mm256_and_ps(a, _mm256_castsi256_ps(_mm256_set1_epi32(0x7FFF_FFFF))) }
    }
    #[inline(always)]
    fn f_min(a: __m256, b: __m256) -> __m256 {
        // minps returns the second operand when either is NaN: `b`, as Rust's min does for a NaN `a`.
        unsafe { _mm256_min_ps(a, b) }
    }
    #[inline(always)]
    fn f_max(a: __m256, b: __m256) -> __m256 {
        unsafe { _mm256_max_ps(a, b) }
    }
    #[inline(always)]
    fn f_gt(a: __m256, b: __m256) -> __m256i {
        unsafe { _mm256_castps_si256(_mm256_cmp_ps::<_CMP_GT_OQ>(a, b)) }
    }
    #[inline(always)]
    fn f_ge(a: __m256, b: __m256) -> __m256i {
        unsafe { _mm256_castps_si256(_mm256_cmp_ps::<_CMP_GE_OQ>(a, b)) }
    }
    #[inline(always)]
    fn f_lt(a: __m256, b: __m256) -> __m256i {
        unsafe { _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LT_OQ>(a, b)) }
    }
    #[inline(always)]
    fn f_select(m: __m256i, a: __m256, b: __m256) -> __m256 {
        unsafe { _mm256_blendv_ps(b, a, _mm256_castsi256_ps(m)) }
    }
    #[inline(always)]
    fn f_from_i(a: __m256i) -> __m256 {
        unsafe { _mm256_cvtepi32_ps(a) }
    }
    #[inline(always)]
    fn f_trunc(a: __m256) -> __m256i {
        unsafe { _mm256_cvttps_epi32(a) }
    }

    #[inline(always)]
    fn i_splat(x: i32) -> __m256i {
        unsafe { _mm256_set1_epi32(x) }
    }
    #[inline(always)]
    fn i_load(a: &[i32; MAX_LANES]) -> __m256i {
        unsafe { _mm256_loadu_si256(a.as_ptr().cast()) }
    }
    #[inline(always)]
    fn i_store(v: __m256i, a: &mut [i32; MAX_LANES]) {
        unsafe { _mm256_storeu_si256(a.as_mut_ptr().cast(), v) }
    }
    #[inline(always)]
    fn i_add(a: __m256i, b: __m256i) -> __m256i {
        unsafe { _mm256_add_epi32(a, b) }
    }
    #[inline(always)]
    fn i_sub(a: __m256i, b: __m256i) -> __m256i {
        unsafe { _mm256_sub_epi32(a, b) }
    }
    #[inline(always)]
    fn i_mul(a: __m256i, b: __m256i) -> __m256i {
        unsafe { _mm256_mullo_epi32(a, b) }
    }
    #[inline(always)]
    fn i_and(a: __m256i, b: __m256i) -> __m256i {
        unsafe { _mm256_and_si256(a, b) }
    }
    #[inline(always)]
    fn i_or(a: __m256i, b: __m256i) -> __m256i {
        unsafe { _mm256_or_si256(a, b) }
    }
    #[inline(always)]
    fn i_shl(a: __m256i, n: __m256i) -> __m256i {
        unsafe { _mm256_sllv_epi32(a, n) }
    }
    #[inline(always)]
    fn i_shr(a: __m256i, n: __m256i) -> __m256i {
        unsafe { _mm256_srlv_epi32(a, n) }
    }
    #[inline(always)]
    fn i_min(a: __m256i, b: __m256i) -> __m256i {
        unsafe { _mm256_min_epi32(a, b) }
    }
    #[inline(always)]
    fn i_max(a: __m256i, b: __m256i) -> __m256i {
        unsafe { _mm256_max_epi32(a, b) }
    }
    #[inline(always)]
    fn i_eq(a: __m256i, b: __m256i) -> __m256i {
        unsafe { _mm256_cmpeq_epi32(a, b) }
    }
    #[inline(always)]
    fn i_gt(a: __m256i, b: __m256i) -> __m256i {
        unsafe { _mm256_cmpgt_epi32(a, b) }
    }
    #[inline(always)]
    fn i_select(m: __m256i, a: __m256i, b: __m256i) -> __m256i {
        unsafe { _mm256_blendv_epi8(b, a, m) }
    }

    #[inline(always)]
    fn m_and(a: __m256i, b: __m256i) -> __m256i {
        unsafe { _mm256_and_si256(a, b) }
    }
    #[inline(always)]
    fn m_or(a: __m256i, b: __m256i) -> __m256i {
        unsafe { _mm256_or_si256(a, b) }
    }
    #[inline(always)]
    fn m_andnot(a: __m256i, b: __m256i) -> __m256i {
        unsafe { _mm256_andnot_si256(b, a) }
    }
    #[inline(always)]
    fn m_bits(m: __m256i) -> u32 {
        unsafe { _mm256_movemask_ps(_mm256_castsi256_ps(m)) as u32 }
    }
    #[inline(always)]
    fn m_from_bits(b: u32) -> __m256i {
        unsafe {
            let lane_bit = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
            _mm256_cmpeq_epi32(_mm256_and_si256(_mm256_set1_epi32(b as i32), lane_bit), lane_bit)
        }
    }

    #[inline(always)]
    unsafe fn gather_f32(base: *const f32, idx: __m256i, m: __m256i) -> __m256 {
        // SAFETY: lanes in `m` are valid (caller); others are not read.
        unsafe { _mm256_mask_i32gather_ps::<4>(_mm256_setzero_ps(), base, idx, _mm256_castsi256_ps(m)) }
    }
    #[inline(always)]
    unsafe fn gather_i32(base: *const i32, idx: __m256i, m: __m256i) -> __m256i {
        // SAFETY: as above.
        unsafe { _mm256_mask_i32gather_epi32::<4>(_mm256_setzero_si256(), base, idx, m) }
    }
    #[inline(always)]
    unsafe fn gather_u16(base: *const u16, idx: __m256i, m: __m256i) -> __m256i {
        // SAFETY: 32-bit loads at 2-byte steps; the caller guarantees idx + 1 is valid too.
        unsafe {
            let v = _mm256_mask_i32gather_epi32::<2>(_mm256_setzero_si256(), base.cast(), idx, m);
            _mm256_and_si256(v, _mm256_set1_epi32(0xFFFF))
        }
    }
    #[inline(always)]
    unsafe fn gather_u16x2(base: *const u16, idx: __m256i, m: __m256i) -> __m256i {
        // SAFETY: as gather_u16.
        unsafe { _mm256_mask_i32gather_epi32::<2>(_mm256_setzero_si256(), base.cast(), idx, m) }
    }
}
