//! 8 lanes on AVX2: `__m256` / `__m256i`, masks as all-ones lanes.
//!
//! Every `unsafe` block below calls AVX2 intrinsics inside an `unsafe fn`
//! whose contract is that the CPU has AVX2 (a token [`Avx2`] exists, which
//! only [`Avx2::new`] makes, after checking). Gathers additionally need
//! valid addresses (their callers' contract).

use std::arch::x86_64::*;

use super::lanes::{Lanes, MAX_LANES};

/// The AVX2 token: proof that this CPU has AVX2 (the field keeps it from
/// being made anywhere but [`Lanes::new`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Avx2(());

// SAFETY: `new` checks the CPU; the private field leaves no other constructor.
unsafe impl Lanes for Avx2 {
    const N: usize = 8;
    type F = __m256;
    type I = __m256i;
    type M = __m256i;

    #[inline]
    fn new() -> Option<Self> {
        std::arch::is_x86_feature_detected!("avx2").then_some(Avx2(()))
    }

    #[inline(always)]
    unsafe fn f_splat(x: f32) -> __m256 {
        unsafe { _mm256_set1_ps(x) }
    }
    #[inline(always)]
    unsafe fn f_load(a: &[f32; MAX_LANES]) -> __m256 {
        unsafe { _mm256_loadu_ps(a.as_ptr()) }
    }
    #[inline(always)]
    unsafe fn f_store(v: __m256, a: &mut [f32; MAX_LANES]) {
        unsafe { _mm256_storeu_ps(a.as_mut_ptr(), v) }
    }
    #[inline(always)]
    unsafe fn f_add(a: __m256, b: __m256) -> __m256 {
        unsafe { _mm256_add_ps(a, b) }
    }
    #[inline(always)]
    unsafe fn f_sub(a: __m256, b: __m256) -> __m256 {
        unsafe { _mm256_sub_ps(a, b) }
    }
    #[inline(always)]
    unsafe fn f_mul(a: __m256, b: __m256) -> __m256 {
        unsafe { _mm256_mul_ps(a, b) }
    }
    #[inline(always)]
    unsafe fn f_div(a: __m256, b: __m256) -> __m256 {
        unsafe { _mm256_div_ps(a, b) }
    }
    #[inline(always)]
    unsafe fn f_sqrt(a: __m256) -> __m256 {
        unsafe { _mm256_sqrt_ps(a) }
    }
    #[inline(always)]
    unsafe fn f_abs(a: __m256) -> __m256 {
        unsafe { _mm256_and_ps(a, _mm256_castsi256_ps(_mm256_set1_epi32(0x7FFF_FFFF))) }
    }
    #[inline(always)]
    unsafe fn f_min(a: __m256, b: __m256) -> __m256 {
        // minps returns the second operand when either is NaN: `b`, as Rust's min does for a NaN `a`.
        unsafe { _mm256_min_ps(a, b) }
    }
    #[inline(always)]
    unsafe fn f_max(a: __m256, b: __m256) -> __m256 {
        unsafe { _mm256_max_ps(a, b) }
    }
    #[inline(always)]
    unsafe fn f_gt(a: __m256, b: __m256) -> __m256i {
        unsafe { _mm256_castps_si256(_mm256_cmp_ps::<_CMP_GT_OQ>(a, b)) }
    }
    #[inline(always)]
    unsafe fn f_ge(a: __m256, b: __m256) -> __m256i {
        unsafe { _mm256_castps_si256(_mm256_cmp_ps::<_CMP_GE_OQ>(a, b)) }
    }
    #[inline(always)]
    unsafe fn f_lt(a: __m256, b: __m256) -> __m256i {
        unsafe { _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LT_OQ>(a, b)) }
    }
    #[inline(always)]
    unsafe fn f_select(m: __m256i, a: __m256, b: __m256) -> __m256 {
        unsafe { _mm256_blendv_ps(b, a, _mm256_castsi256_ps(m)) }
    }
    #[inline(always)]
    unsafe fn f_from_i(a: __m256i) -> __m256 {
        unsafe { _mm256_cvtepi32_ps(a) }
    }
    #[inline(always)]
    unsafe fn f_trunc(a: __m256) -> __m256i {
        unsafe { _mm256_cvttps_epi32(a) }
    }

    #[inline(always)]
    unsafe fn i_splat(x: i32) -> __m256i {
        unsafe { _mm256_set1_epi32(x) }
    }
    #[inline(always)]
    unsafe fn i_load(a: &[i32; MAX_LANES]) -> __m256i {
        unsafe { _mm256_loadu_si256(a.as_ptr().cast()) }
    }
    #[inline(always)]
    unsafe fn i_store(v: __m256i, a: &mut [i32; MAX_LANES]) {
        unsafe { _mm256_storeu_si256(a.as_mut_ptr().cast(), v) }
    }
    #[inline(always)]
    unsafe fn i_add(a: __m256i, b: __m256i) -> __m256i {
        unsafe { _mm256_add_epi32(a, b) }
    }
    #[inline(always)]
    unsafe fn i_sub(a: __m256i, b: __m256i) -> __m256i {
        unsafe { _mm256_sub_epi32(a, b) }
    }
    #[inline(always)]
    unsafe fn i_mul(a: __m256i, b: __m256i) -> __m256i {
        unsafe { _mm256_mullo_epi32(a, b) }
    }
    #[inline(always)]
    unsafe fn i_and(a: __m256i, b: __m256i) -> __m256i {
        unsafe { _mm256_and_si256(a, b) }
    }
    #[inline(always)]
    unsafe fn i_or(a: __m256i, b: __m256i) -> __m256i {
        unsafe { _mm256_or_si256(a, b) }
    }
    #[inline(always)]
    unsafe fn i_shl(a: __m256i, n: __m256i) -> __m256i {
        unsafe { _mm256_sllv_epi32(a, n) }
    }
    #[inline(always)]
    unsafe fn i_shr(a: __m256i, n: __m256i) -> __m256i {
        unsafe { _mm256_srlv_epi32(a, n) }
    }
    #[inline(always)]
    unsafe fn i_min(a: __m256i, b: __m256i) -> __m256i {
        unsafe { _mm256_min_epi32(a, b) }
    }
    #[inline(always)]
    unsafe fn i_max(a: __m256i, b: __m256i) -> __m256i {
        unsafe { _mm256_max_epi32(a, b) }
    }
    #[inline(always)]
    unsafe fn i_eq(a: __m256i, b: __m256i) -> __m256i {
        unsafe { _mm256_cmpeq_epi32(a, b) }
    }
    #[inline(always)]
    unsafe fn i_gt(a: __m256i, b: __m256i) -> __m256i {
        unsafe { _mm256_cmpgt_epi32(a, b) }
    }
    #[inline(always)]
    unsafe fn i_select(m: __m256i, a: __m256i, b: __m256i) -> __m256i {
        unsafe { _mm256_blendv_epi8(b, a, m) }
    }

    #[inline(always)]
    unsafe fn m_and(a: __m256i, b: __m256i) -> __m256i {
        unsafe { _mm256_and_si256(a, b) }
    }
    #[inline(always)]
    unsafe fn m_or(a: __m256i, b: __m256i) -> __m256i {
        unsafe { _mm256_or_si256(a, b) }
    }
    #[inline(always)]
    unsafe fn m_andnot(a: __m256i, b: __m256i) -> __m256i {
        unsafe { _mm256_andnot_si256(b, a) }
    }
    #[inline(always)]
    unsafe fn m_bits(m: __m256i) -> u32 {
        unsafe { _mm256_movemask_ps(_mm256_castsi256_ps(m)) as u32 }
    }
    #[inline(always)]
    unsafe fn m_from_bits(b: u32) -> __m256i {
        unsafe {
            let lane_bit = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
            _mm256_cmpeq_epi32(_mm256_and_si256(_mm256_set1_epi32(b as i32), lane_bit), lane_bit)
        }
    }

    #[inline(always)]
    unsafe fn f_gather(base: *const f32, idx: __m256i, m: __m256i) -> __m256 {
        // SAFETY: lanes in `m` are valid (caller); others are not read.
        unsafe { _mm256_mask_i32gather_ps::<4>(_mm256_setzero_ps(), base, idx, _mm256_castsi256_ps(m)) }
    }
    #[inline(always)]
    unsafe fn i_gather(base: *const i32, idx: __m256i, m: __m256i) -> __m256i {
        // SAFETY: as above.
        unsafe { _mm256_mask_i32gather_epi32::<4>(_mm256_setzero_si256(), base, idx, m) }
    }
    #[inline(always)]
    unsafe fn u16_gather(base: *const u16, idx: __m256i, m: __m256i) -> __m256i {
        // SAFETY: 32-bit loads at 2-byte steps; the caller guarantees idx + 1 is valid too.
        unsafe {
            let v = _mm256_mask_i32gather_epi32::<2>(_mm256_setzero_si256(), base.cast(), idx, m);
            _mm256_and_si256(v, _mm256_set1_epi32(0xFFFF))
        }
    }
    #[inline(always)]
    unsafe fn u16x2_gather(base: *const u16, idx: __m256i, m: __m256i) -> __m256i {
        // SAFETY: as gather_u16.
        unsafe { _mm256_mask_i32gather_epi32::<2>(_mm256_setzero_si256(), base.cast(), idx, m) }
    }
}
