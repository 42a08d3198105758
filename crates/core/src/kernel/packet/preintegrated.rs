//! The pre-integrated march on lanes: issue 13's `--quality high` in the
//! packet kernel, with the scalar pre-integrated march
//! ([`crate::kernel::preintegrated`], itself bit for bit the reference's
//! pre-integrated branch) as its specification.
//!
//! Lanes are rays, as in the point-sampling packet march, and every lane
//! takes the scalar march's next step with the same operations:
//!
//! - **On lanes:** the sample's position, cell, node test and jump (§5.2),
//!   block bound, and three trilinear reads: the sample, the step's
//!   midpoint ([`crate::ray::Ray::midpoint`]) and, for the lanes whose
//!   front is stale (the ray resumed in this block, or jumped), the sample
//!   before. Also the midpoint's gradient (the lanes' memo and the worker's
//!   block cache), gradient opacity, shading, compositing and early
//!   termination.
//! - **Per lane, in scalar code:** the table work of a step
//!   ([`PreIntegrated::pieces`]: the two half pieces' optical depths and
//!   mean colours from the `f64` integrals, whose three conditioning cases
//!   have no `f32` lane form with the same bits). The pieces are then
//!   composited on lanes ([`compose_lanes`]: the `f32` opacity of
//!   `crate::transfer::preintegrated::opacity_of_depth` and the colour
//!   weights, the same operations as the scalar
//!   `crate::transfer::preintegrated::compose_pieces`). The ray's first and
//!   last half steps, and every step of a table with opaque entries, take
//!   the whole scalar segment ([`PreIntegrated::segment`],
//!   [`PreIntegrated::segment_through`]).
//!
//! A lane whose cell lies in an invisible node composites the segment
//! ending there (its front may be visible) and then jumps, as the scalar
//! march does; its front for the next segment is read at `m − 1` when that
//! segment needs it. The jump's `f32` decisions may land a sample before
//! or after the scalar march's (see `jump_lanes`): the sample in between
//! lies inside the invisible node (the face margin), so the segment ending
//! there is exactly transparent either way, and the next segment reads
//! the same front, so the image is the same.
//! The cell invisibility cache (§5.3) is left to the scalar kernel, as in
//! the point-sampling packet march: it changes no pixel either way.
//!
//! The midpoint's gradient comes from the worker's block cache when the
//! midpoint's cell is in the current block, else from the layout directly
//! (the cache holds one block): the same numbers from either source.

use super::{
    gather_cell, hand_over, jump_lanes, lanes_of, locate, locate_at, node_visible, shade_lanes, trilinear_lanes, Cells, GoTable,
    GradientMemo, LaneState, Packet,
};
use crate::kernel::preintegrated::is_last;
use crate::kernel::{Exit, Gradients, RayState};
use crate::simd::{lane_dispatch, F32s, I32s, Lanes, Level, Mask, MAX_LANES};
use crate::transfer::preintegrated::{PreIntegrated, EXP_NEG_SERIES, LN2_HI, LN2_LO, OPACITY_SERIES, OPAQUE_FROM, POW2_NEG, SERIES_BELOW};

/// The trilinear value at each lane's ray parameter `t` (in samples), for
/// the lanes in `m`; the cell and its base address.
#[inline(always)]
fn read_at<V: Lanes>(v: V, p: &Packet, st: &LaneState, t: F32s<V>, m: Mask<V>) -> (Cells<V>, F32s<V>, I32s<V>) {
    let c = locate_at(v, p, st, t);
    let (corners, base) = gather_cell(v, p, &c, m);
    let value = trilinear_lanes(&corners, &c.f);
    (c, value, base)
}

/// Each lane's segment and, at the ray's real end, its tail (the half
/// step after the last sample), before lighting; `tails` marks the lanes
/// that have one.
struct Segments<V: Lanes> {
    rgba: [F32s<V>; 4],
    tail: [F32s<V>; 4],
    tails: Mask<V>,
}

/// The segments of the lanes in `sample` from their fronts through `mid`
/// to `value`. The table work runs one lane at a time (`PreIntegrated`'s
/// scalar code); the two pieces of a step are then composited on lanes
/// ([`compose_lanes`]). A lane's ray's first segment (a NaN front, as in
/// the scalar march), and every step when the table has opaque entries,
/// take the whole scalar segment instead.
#[inline(always)]
fn segments<V: Lanes>(v: V, p: &Packet, pi: &PreIntegrated, st: &LaneState, sample: Mask<V>, mid: F32s<V>, value: F32s<V>) -> Segments<V> {
    let (mut mids, mut values) = ([0f32; MAX_LANES], [0f32; MAX_LANES]);
    mid.store(&mut mids);
    value.store(&mut values);
    let (mut whole, mut tail, mut tails, mut scalar) = ([[0f32; MAX_LANES]; 4], [[0f32; MAX_LANES]; 4], 0u32, 0u32);
    // Depths and colours of the two pieces: [d1, d2], [c1 r, g, b, c2 r, g, b].
    let (mut depth, mut color) = ([[0f32; MAX_LANES]; 2], [[0f32; MAX_LANES]; 6]);
    let d = p.frame.sample_distance_mm;
    for lane in lanes_of(sample.bits()) {
        let (front, value) = (st.front[lane], values[lane]);
        let pieces = match front.is_nan() {
            true => None,
            false => pi.pieces(front, mids[lane], value, d),
        };
        match pieces {
            Some(pc) => {
                for n in 0..2 {
                    depth[n][lane] = pc.depth[n];
                    for ch in 0..3 {
                        color[3 * n + ch][lane] = pc.color[n][ch];
                    }
                }
            }
            None => {
                let s = match front.is_nan() {
                    true => pi.segment(value, value, 0.5 * d),
                    false => pi.segment_through(front, mids[lane], value, d),
                };
                for ch in 0..4 {
                    whole[ch][lane] = s[ch];
                }
                scalar |= 1 << lane;
            }
        }
        let ray = &st.rays[lane];
        if is_last(p.frame, ray.pixel, &ray.ray, st.m[lane] as u32) {
            let t = pi.segment(value, value, 0.5 * d);
            for ch in 0..4 {
                tail[ch][lane] = t[ch];
            }
            tails |= 1 << lane;
        }
    }
    let mut c = [v.splat(0.0); 6];
    for (k, ck) in c.iter_mut().enumerate() {
        *ck = v.load(&color[k]);
    }
    let composed = compose_lanes(v, [v.load(&depth[0]), v.load(&depth[1])], c, sample);
    // Plain loops: `array::map` closures may not inline into the entry points.
    let mut s = Segments {
        rgba: composed,
        tail: [v.splat(0.0); 4],
        tails: v.mask(tails),
    };
    let scalar = v.mask(scalar);
    for ch in 0..4 {
        s.rgba[ch] = scalar.select(v.load(&whole[ch]), composed[ch]);
        s.tail[ch] = v.load(&tail[ch]);
    }
    s
}

/// [`crate::transfer::preintegrated::opacity_of_depth`] on lanes: the
/// same operations on every lane (both branches computed, one selected;
/// the reduced branch on `min(x, 88)`, which changes no selected lane),
/// so the same bits. `on`: the lanes that read the `2^{−n}` table.
#[inline(always)]
fn opacity_lanes<V: Lanes>(v: V, x: F32s<V>, on: Mask<V>) -> F32s<V> {
    let mut p = v.splat(OPACITY_SERIES[0]);
    for &c in &OPACITY_SERIES[1..] {
        p = p * x + c;
    }
    let series = p * x;
    let xc = x.min(v.splat(OPAQUE_FROM));
    let n = (xc * std::f32::consts::LOG2_E + 0.5).trunc();
    let nf = n.to_f32();
    let r = (xc - nf * LN2_HI) - nf * LN2_LO;
    let mut q = v.splat(EXP_NEG_SERIES[0]);
    for &c in &EXP_NEG_SERIES[1..] {
        q = q * r + c;
    }
    // SAFETY: the index is clamped to the table's 128 entries.
    let scale = unsafe { v.gather_f32(POW2_NEG.as_ptr(), n.max(v.splat_i(0)).min(v.splat_i(127)), on) };
    let reduced = v.splat(1.0) - q * scale;
    let out = x.cmp_lt(v.splat(SERIES_BELOW)).select(series, reduced);
    x.cmp_lt(v.splat(OPAQUE_FROM)).select(out, v.splat(1.0))
}

/// [`crate::transfer::preintegrated::compose_pieces`] on lanes (same operations, same order): the two
/// pieces' depths `d` and colours `c` (first piece's r, g, b, then the
/// second's) composited; `[0; 4]` where the step's depth is 0.
#[inline(always)]
fn compose_lanes<V: Lanes>(v: V, d: [F32s<V>; 2], c: [F32s<V>; 6], on: Mask<V>) -> [F32s<V>; 4] {
    let depth = d[0] + d[1];
    let a = opacity_lanes(v, depth, on);
    let a1 = opacity_lanes(v, d[0], on);
    let (w1, w2) = (a1 / a, (a - a1) / a);
    let visible = depth.cmp_gt(v.splat(0.0));
    let mut rgba = [v.splat(0.0); 4];
    for ch in 0..3 {
        rgba[ch] = visible.select((w1 * c[ch] + w2 * c[3 + ch]).clamp01(), v.splat(0.0));
    }
    rgba[3] = visible.select(a, v.splat(0.0));
    rgba
}

/// `composite::over` of `rgb`, `alpha` on the lanes in `on`.
#[inline(always)]
fn over<V: Lanes>(v: V, acc: &mut [F32s<V>; 4], rgb: [F32s<V>; 3], alpha: F32s<V>, on: Mask<V>) {
    let w = (v.splat(1.0) - acc[3]) * alpha;
    for k in 0..3 {
        acc[k] = on.select(acc[k] + w * rgb[k], acc[k]);
    }
    acc[3] = on.select(acc[3] + w, acc[3]);
}

/// Lights (gradient opacity, shading when `SHADE`) and composites the
/// segments of the lanes in `sample`, whose midpoints lie in cells `cm`
/// (base addresses `mbase`); returns the lanes that terminate early.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn light_and_composite<V: Lanes, G: Gradients, const SHADE: bool>(
    v: V,
    p: &Packet,
    (go, memo, grads): (&Option<GoTable<V>>, &mut GradientMemo, &mut G),
    st: &LaneState,
    current: usize,
    (cm, mbase): (&Cells<V>, I32s<V>),
    mut s: Segments<V>,
    sample: Mask<V>,
    acc: &mut [F32s<V>; 4],
) -> Mask<V> {
    let zero = v.splat(0.0);
    let tails = s.tails & s.tail[3].cmp_gt(zero);
    let vis = (sample & s.rgba[3].cmp_gt(zero)) | tails;
    if !vis.any() {
        return v.mask(0);
    }
    let mut rgb = [s.rgba[0], s.rgba[1], s.rgba[2]];
    let mut tail_rgb = [s.tail[0], s.tail[1], s.tail[2]];
    if SHADE || go.is_some() {
        // Midpoints outside the block: gradients from the layout.
        let direct = vis.and_not(cm.block.cmp_eq(v.splat_i(current as i32)));
        let g = memo.gradient(v, p, cm, vis, mbase, grads, direct.bits());
        if let Some(go) = go {
            let f = go.factor(v, p, g, vis);
            s.rgba[3] = s.rgba[3] * f;
            s.tail[3] = s.tail[3] * f;
        }
        if SHADE {
            let mut eye = [v.splat(0.0); 3];
            for a in 0..3 {
                eye[a] = v.load(&st.e[a]);
            }
            rgb = shade_lanes(v, p, rgb, g, eye, vis.bits());
            if tails.any() {
                tail_rgb = shade_lanes(v, p, tail_rgb, g, eye, tails.bits());
            }
        }
    }
    // The segment, then the tail (each only where visible).
    let seg = vis & s.rgba[3].cmp_gt(zero);
    over(v, acc, rgb, s.rgba[3], seg);
    over(v, acc, tail_rgb, s.tail[3], tails & s.tail[3].cmp_gt(zero));
    match p.frame.ert_threshold < 1.0 {
        true => seg & acc[3].cmp_ge(v.splat(p.frame.ert_threshold)),
        false => v.mask(0),
    }
}

/// One step of the lanes in `sample` (cells `c`): reads, segments,
/// lighting and compositing; returns the lanes that terminate early.
/// Their fronts become the samples' values.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn step<V: Lanes, G: Gradients, const SHADE: bool>(
    v: V,
    p: &Packet,
    pi: &PreIntegrated,
    cache: (&Option<GoTable<V>>, &mut GradientMemo, &mut G),
    st: &mut LaneState,
    current: usize,
    c: &Cells<V>,
    sample: Mask<V>,
    acc: &mut [F32s<V>; 4],
) -> Mask<V> {
    let (corners, _) = gather_cell(v, p, c, sample);
    let value = trilinear_lanes(&corners, &c.f);
    let m = v.load_i(&st.m);
    let mf = m.to_f32();
    // Ray::midpoint: sample 0 itself at m = 0, else m − ½.
    let t_mid = m.cmp_eq(v.splat_i(0)).select(v.splat(0.0), mf - 0.5);
    let (cm, mid, mbase) = read_at(v, p, st, t_mid, sample);
    // Stale fronts (m > 0 by construction): the value at m − 1.
    let stale = sample & v.mask(st.stale);
    if stale.any() {
        let (_, front, _) = read_at(v, p, st, (m - 1).to_f32(), stale);
        stale.select(front, v.load(&st.front)).store(&mut st.front);
    }
    let segs = segments(v, p, pi, st, sample, mid, value);
    let term = light_and_composite::<V, G, SHADE>(v, p, cache, st, current, (&cm, mbase), segs, sample, acc);
    sample.select(value, v.load(&st.front)).store(&mut st.front);
    st.stale &= !sample.bits();
    term
}

/// Marches every ray of `rays` (all in block `current`) with
/// pre-integrated segments until it finishes or leaves the block, `V::N`
/// at a time (the module doc; the loop is the point-sampling packet
/// march's, `super::march_block`, with a segment per sample).
#[inline(always)]
fn march_block<V: Lanes, G: Gradients, const SHADE: bool>(
    v: V,
    p: &Packet,
    pi: &PreIntegrated,
    current: usize,
    rays: &mut dyn Iterator<Item = RayState>,
    grads: &mut G,
    processed: &mut u64,
    out: &mut dyn FnMut(RayState, Exit),
) {
    let mut st = LaneState::new();
    let mut active = st.fill(V::N, rays);
    let go = GoTable::new(v, p);
    let mut memo = GradientMemo::new();
    while active != 0 {
        let act = v.mask(active);
        let m = v.load_i(&st.m);
        let live = act & v.load_i(&st.count).cmp_gt(m);
        let done = act.and_not(live);
        let c = locate(v, p, &st);
        // A cell in an invisible node is sampled (its segment may be
        // visible), then jumped from; only a visible node's cell leaves.
        let visible_node = node_visible(v, p, &c, live);
        let jump = live.and_not(visible_node);
        let left = visible_node.and_not(c.block.cmp_eq(v.splat_i(current as i32)));
        let sample = live.and_not(left);
        let mut m_next = m;
        if sample.any() {
            *processed += sample.bits().count_ones() as u64;
            let mut acc = [v.splat(0.0); 4];
            for k in 0..4 {
                acc[k] = v.load(&st.acc[k]);
            }
            let term = step::<V, G, SHADE>(v, p, pi, (&go, &mut memo, grads), &mut st, current, &c, sample, &mut acc);
            for (k, a) in acc.iter().enumerate() {
                a.store(&mut st.acc[k]);
            }
            m_next = sample.select(m + 1, m);
            if jump.any() {
                m_next = jump.select(jump_lanes(v, p, &c, &st, m, jump), m_next);
                // The front of the segment after a jump is read when needed.
                st.stale |= (jump & m_next.cmp_gt(m + 1)).bits();
            }
            m_next = term.select(v.load_i(&st.count), m_next);
        }
        m_next.store(&mut st.m);
        let exit = done | left;
        if exit.any() {
            active = hand_over(&mut st, c.block, (exit.bits(), left.bits()), active, rays, out);
        }
    }
}

lane_dispatch! {
    /// One instance of [`march_block`] at the token's level.
    fn march_instance_at<G: Gradients; const SHADE: bool>(
        p: &Packet,
        pi: &PreIntegrated,
        current: usize,
        rays: &mut dyn Iterator<Item = RayState>,
        grads: &mut G,
        processed: &mut u64,
        out: &mut dyn FnMut(RayState, Exit),
    ) => march_block
}

/// Runs the pre-integrated packet march of block `current` at the token's
/// level (shading is the one const choice: gradient opacity, node skipping
/// and early termination are tested per step, next to a segment's scalar
/// table work).
#[allow(clippy::too_many_arguments)]
pub(super) fn march_block_at<G: Gradients>(
    level: Level,
    p: &Packet,
    pi: &PreIntegrated,
    current: usize,
    rays: &mut dyn Iterator<Item = RayState>,
    grads: &mut G,
    processed: &mut u64,
    out: &mut dyn FnMut(RayState, Exit),
) {
    match p.frame.shading {
        true => march_instance_at::<G, true>(level, p, pi, current, rays, grads, processed, out),
        false => march_instance_at::<G, false>(level, p, pi, current, rays, grads, processed, out),
    }
}
