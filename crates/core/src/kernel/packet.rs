//! The packet march: one block's ray list, `V::N` rays at a time (§3.3 and
//! §4 on SIMD lanes; lane types from [`crate::simd`]).
//!
//! Lanes are rays. Every iteration advances each live lane by exactly the
//! step the scalar kernel ([`super::march`], the specification) would take
//! next, with the same IEEE operations in the same order, so every ray
//! composites the same samples to the same bits. A lane whose ray finishes
//! or leaves the block is handed back and refilled from the list at once,
//! so lanes do not idle while rays remain.
//!
//! On lanes: sample position, cell location, node-visibility bit tests
//! (gathers), the jump over an invisible octree node (`jump_lanes`: the
//! scalar kernel's `skip_past` in `f32`; see there why it stays exact),
//! block bound, bricked address, the eight voxel gathers, trilinear
//! resampling, classification (gathers), shading, compositing and early
//! termination.
//! Per lane, in scalar code shared with the scalar kernel: the eight corner
//! gradients of a shaded sample when the lane's memo of its last cell misses
//! (the per-block gradient cache is shared by the lanes). `dyn` appears only per
//! ray (refill and hand-over), never per sample.
//!
//! The cell invisibility cache (§5.3) is left to the scalar kernel: here the
//! eight voxels are gathered for all lanes at once before a cache bit could
//! be consulted, and its bits are atomics, tested one lane at a time, which
//! costs more than the classification gather it saves — measured 6–10 %
//! slower with it (BENCHMARKS.md, "SIMD kernels"). Skipping stays exact
//! either way: the image does not depend on it.
//!
//! Neighbour addressing: the 8-case table of §3.2 is separable (each row is
//! the sum of one x, one y and one z step, each either inside the brick or
//! across its face; checked when the packet is built), so on lanes the
//! three steps are selected from the case bits instead of gathering seven
//! table entries: same offsets, no branch, one gather less per corner.
//!
//! Requires the layout to have fewer than 2^31 samples (32-bit lane
//! addresses) and one readable padding sample after the last
//! ([`BrickedLayout`] keeps one); [`Packet::new`] returns `None` otherwise
//! and the renderer uses the scalar kernel.

use super::{Exit, Gradients, RayState, Skip};
use crate::composite::BlendMode;
use crate::render::Frame;
use crate::shading::lighting::specular_term;
use crate::simd::portable::Portable;
use crate::simd::{f_clamp01, powi, Isa, Lanes, MAX_LANES};
use crate::volume::minmax::level_offset;
use crate::volume::{BrickedLayout, VoxelLayout};

/// Per-frame constants of the packet kernel.
pub struct Packet<'a> {
    layout: &'a BrickedLayout,
    frame: &'a Frame,
    skip: &'a Skip<'a>,
    dims_m2: [f32; 3],
    log2: [i32; 3],
    bricks: [i32; 2],
    /// (inside, across) address step per axis.
    steps: [[i32; 2]; 3],
    /// Whole-number specular power (`powi`), else `None` (`powf` per lane).
    spec_power: Option<u32>,
}

impl<'a> Packet<'a> {
    /// `None` when the layout is too large for 32-bit lane addresses.
    pub fn new(layout: &'a BrickedLayout, frame: &'a Frame, skip: &'a Skip<'a>) -> Option<Self> {
        // +1: the padding sample read by the 32-bit gathers of the last sample.
        if layout.samples().len() + 1 >= i32::MAX as usize || layout.padded_len() <= layout.samples().len() {
            return None;
        }
        let dims = layout.dims();
        let l = layout.shape().log2();
        let lut = layout.lut8();
        // Corner 1 = +x, 2 = +y, 4 = +z (table columns n - 1).
        let steps = [[lut[0][0], lut[1][0]], [lut[0][1], lut[2][1]], [lut[0][3], lut[4][3]]];
        for (case, row) in lut.iter().enumerate() {
            for n in 1..8 {
                let sum: isize = (0..3).filter(|a| n >> a & 1 == 1).map(|a| steps[a][case >> a & 1]).sum();
                if row[n - 1] != sum {
                    return None; // not separable: cannot happen for the bricked layout (tested)
                }
            }
        }
        let p = frame.lighting.specular_power;
        Some(Packet {
            layout,
            frame,
            skip,
            dims_m2: dims.map(|d| (d - 2) as f32),
            log2: l.map(|v| v as i32),
            bricks: [layout.bricks()[0] as i32, layout.bricks()[1] as i32],
            steps: steps.map(|s| s.map(|v| v as i32)),
            spec_power: (p.fract() == 0.0 && (0.0..=128.0).contains(&p)).then_some(p as u32),
        })
    }
}

/// Lane state: the rays in structure-of-arrays form (the vectors are
/// loaded from here each iteration; rare per-lane events edit it in place).
struct LaneState {
    rays: [RayState; MAX_LANES],
    o: [[f32; MAX_LANES]; 3],
    d: [[f32; MAX_LANES]; 3],
    e: [[f32; MAX_LANES]; 3],
    m: [i32; MAX_LANES],
    count: [i32; MAX_LANES],
    acc: [[f32; MAX_LANES]; 4],
}

/// A ray with no samples (fills unused lanes).
const BLANK: RayState = RayState {
    ray: crate::ray::Ray {
        o: [0.0; 3],
        d: [0.0; 3],
        count: 0,
        to_eye: [0.0; 3],
    },
    m: 0,
    pixel: 0,
    acc: [0.0; 4],
};

impl LaneState {
    fn new() -> Self {
        LaneState {
            rays: [BLANK; MAX_LANES],
            o: [[0.0; MAX_LANES]; 3],
            d: [[0.0; MAX_LANES]; 3],
            e: [[0.0; MAX_LANES]; 3],
            m: [0; MAX_LANES],
            count: [0; MAX_LANES],
            acc: [[0.0; MAX_LANES]; 4],
        }
    }
    fn set(&mut self, lane: usize, s: RayState) {
        self.rays[lane] = s;
        for a in 0..3 {
            self.o[a][lane] = s.ray.o[a];
            self.d[a][lane] = s.ray.d[a];
            self.e[a][lane] = s.ray.to_eye[a];
        }
        // Counts above i32::MAX cannot occur: a ray has fewer samples than
        // the box has voxels along its diagonal over the sample distance.
        self.m[lane] = s.m.min(i32::MAX as u32) as i32;
        self.count[lane] = s.ray.count.min(i32::MAX as u32) as i32;
        for c in 0..4 {
            self.acc[c][lane] = s.acc[c];
        }
    }
    fn get(&self, lane: usize) -> RayState {
        let mut s = self.rays[lane];
        s.m = self.m[lane] as u32;
        s.acc = std::array::from_fn(|c| self.acc[c][lane]);
        s
    }
}

/// Cell location of each lane's current sample.
struct Cells<V: Lanes> {
    ijk: [V::I; 3],
    f: [V::F; 3],
    block: V::I,
}

#[inline(always)]
fn locate_lanes<V: Lanes>(p: &Packet, st: &LaneState) -> Cells<V> {
    let mf = V::f_from_i(V::i_load(&st.m));
    let mut ijk = [V::i_splat(0); 3];
    let mut f = [V::f_splat(0.0); 3];
    for a in 0..3 {
        // Ray::position: o + m·d, then ray::locate.
        let x = V::f_add(V::f_load(&st.o[a]), V::f_mul(mf, V::f_load(&st.d[a])));
        let i = V::f_trunc(V::f_min(V::f_max(x, V::f_splat(0.0)), V::f_splat(p.dims_m2[a])));
        ijk[a] = i;
        f[a] = f_clamp01::<V>(V::f_sub(x, V::f_from_i(i)));
    }
    let mut bc = ijk;
    for a in 0..3 {
        bc[a] = V::i_shr(ijk[a], V::i_splat(p.log2[a]));
    }
    let block = V::i_add(
        bc[0],
        V::i_mul(V::i_splat(p.bricks[0]), V::i_add(bc[1], V::i_mul(V::i_splat(p.bricks[1]), bc[2]))),
    );
    Cells { ijk, f, block }
}

/// Whether each lane's finest tested node is visible (all lanes when node
/// skipping is off).
#[inline(always)]
fn node_visible<V: Lanes>(p: &Packet, c: &Cells<V>, live: V::M) -> V::M {
    match p.skip.nodes {
        Some((nodes, _, fine)) => node_bit::<V>(p, nodes, c, fine, live),
        None => live,
    }
}

/// Whether each lane's node at `level` (0 = the block) is visible.
#[inline(always)]
fn node_bit<V: Lanes>(p: &Packet, nodes: &crate::skip::NodeVisibility, c: &Cells<V>, level: u32, live: V::M) -> V::M {
    let mut index = V::i_splat(0);
    let one = V::i_splat(1);
    for bit in (0..level).rev() {
        let mut octant = V::i_splat(0);
        for a in 0..3 {
            // Node coordinate at `level` = local >> (log2 - level); its bit `bit`.
            let local = V::i_and(c.ijk[a], V::i_splat((1 << p.log2[a]) - 1));
            let shift = V::i_splat(p.log2[a] - level as i32 + bit as i32);
            octant = V::i_or(octant, V::i_shl(V::i_and(V::i_shr(local, shift), one), V::i_splat(a as i32)));
        }
        index = V::i_or(V::i_shl(index, V::i_splat(3)), octant);
    }
    let npb = nodes.nodes_per_block() as i32;
    let bitpos = V::i_add(V::i_mul(c.block, V::i_splat(npb)), V::i_splat(level_offset(level) as i32));
    let bitpos = V::i_add(bitpos, index);
    let word = V::i_shr(bitpos, V::i_splat(5));
    // SAFETY: block < brick count and the node index < nodes per block, so
    // the word lies in the node bits (u64 words read as little-endian u32 pairs).
    let w = unsafe { V::gather_i32(nodes.words().as_ptr().cast(), word, live) };
    let bit = V::i_and(V::i_shr(w, V::i_and(bitpos, V::i_splat(31))), one);
    V::m_and(live, V::i_eq(bit, one))
}

/// The next sample of each lane in `jump` (whose finest node is invisible):
/// past every sample inside the coarsest invisible node holding the cell,
/// shrunk by the kernel's face margin — `skip_past` on lanes, in `f32`.
/// Its decisions may differ from the scalar kernel's `f64` ones by a sample
/// at a node face, which cannot change the image: every skipped sample's
/// cell lies in an invisible node (the 0.01-voxel margin is ~20× the `f32`
/// error of the slab parameters for a 4096-voxel axis), and not skipping is
/// always exact.
#[inline(always)]
fn jump_lanes<V: Lanes>(p: &Packet, c: &Cells<V>, st: &LaneState, m: V::I, jump: V::M) -> V::I {
    let one = V::i_splat(1);
    let m1 = V::i_add(m, one);
    let Some((nodes, coarse, fine)) = p.skip.nodes else {
        return m1;
    };
    // The coarsest invisible level: the longest jump.
    let mut level = V::i_splat(fine as i32);
    let mut found = V::m_from_bits(0);
    for l in coarse..fine {
        let visible = node_bit::<V>(p, nodes, c, l, jump);
        let first = V::m_andnot(V::m_andnot(jump, visible), found);
        level = V::i_select(first, V::i_splat(l as i32), level);
        found = V::m_or(found, first);
    }
    let margin = V::f_splat(super::FACE_MARGIN as f32);
    let (zero, inf) = (V::f_splat(0.0), V::f_splat(f32::INFINITY));
    let mf = V::f_from_i(m);
    let mut t_in = V::f_splat(f32::NEG_INFINITY);
    let mut t_out = inf;
    let mut outside = V::m_from_bits(0);
    for a in 0..3 {
        let shift = V::i_sub(V::i_splat(p.log2[a]), level);
        let local = V::i_and(c.ijk[a], V::i_splat((1 << p.log2[a]) - 1));
        let lo_i = V::i_add(V::i_sub(c.ijk[a], local), V::i_shl(V::i_shr(local, shift), shift));
        let hi_i = V::i_add(lo_i, V::i_shl(one, shift));
        let lo = V::f_add(V::f_from_i(lo_i), margin);
        let hi = V::f_sub(V::f_from_i(hi_i), margin);
        let (o, d) = (V::f_load(&st.o[a]), V::f_load(&st.d[a]));
        let flat = V::m_andnot(V::m_from_bits(u32::MAX), V::m_or(V::f_gt(d, zero), V::f_lt(d, zero)));
        outside = V::m_or(outside, V::m_and(flat, V::m_or(V::f_lt(o, lo), V::f_gt(o, hi))));
        let ta = V::f_div(V::f_sub(lo, o), d);
        let tb = V::f_div(V::f_sub(hi, o), d);
        // Axes the ray does not move along constrain nothing (their 0/0 never reaches min/max).
        t_in = V::f_max(t_in, V::f_select(flat, V::f_splat(f32::NEG_INFINITY), V::f_min(ta, tb)));
        t_out = V::f_min(t_out, V::f_select(flat, inf, V::f_max(ta, tb)));
    }
    let count = V::i_load(&st.count);
    let fail = V::m_or(outside, V::m_or(V::f_lt(mf, t_in), V::f_lt(t_out, mf)));
    // t_out >= m >= 0 where not failed: truncation is floor.
    let next = V::i_add(V::f_trunc(V::f_min(t_out, V::f_from_i(count))), one);
    let next = V::i_max(V::i_min(next, count), m1);
    V::i_select(fail, m1, next)
}

/// The stored values at each lane's cell corners 0..8 (lanes in `m`).
/// Corners 2n and 2n+1 are x neighbours: adjacent samples unless the cell
/// is on the brick's x face, so one 32-bit gather reads both; lanes on the
/// face (one cell in 2^log2x) get their odd corners from a second gather.
#[inline(always)]
fn gather_cell<V: Lanes>(p: &Packet, c: &Cells<V>, m: V::M) -> ([V::I; 8], V::I) {
    let (addr, across_x) = corner_addresses::<V>(p, c);
    let samples = p.layout.samples().as_ptr();
    let low = V::i_splat(0xFFFF);
    let sixteen = V::i_splat(16);
    let mut v = [V::i_splat(0); 8];
    for pair in 0..4 {
        // SAFETY: cells of live lanes lie inside the volume (locate clamps to
        // dims - 2), so every corner address is a sample of the layout, and
        // the sample after it exists (at worst the layout's padding sample).
        let both = unsafe { V::gather_u16x2(samples, addr[2 * pair], m) };
        v[2 * pair] = V::i_and(both, low);
        v[2 * pair + 1] = V::i_shr(both, sixteen);
    }
    let face = V::m_and(m, across_x);
    if V::m_bits(face) != 0 {
        for pair in 0..4 {
            // SAFETY: as above.
            let odd = unsafe { V::gather_u16(samples, addr[2 * pair + 1], face) };
            v[2 * pair + 1] = V::i_select(face, odd, v[2 * pair + 1]);
        }
    }
    (v, addr[0])
}

/// Bricked addresses of each lane's cell corners 0..8, and the lanes whose
/// cell lies on the brick's +x face.
#[inline(always)]
fn corner_addresses<V: Lanes>(p: &Packet, c: &Cells<V>) -> ([V::I; 8], V::M) {
    let l = p.log2;
    let mut local = V::i_splat(0);
    let mut step = [V::i_splat(0); 3];
    let mut across_x = V::m_from_bits(0);
    for a in 0..3 {
        let mask = V::i_splat((1 << l[a]) - 1);
        let la = V::i_and(c.ijk[a], mask);
        let shift = [0, l[0], l[0] + l[1]][a];
        local = V::i_or(local, V::i_shl(la, V::i_splat(shift)));
        // The case bit of eq. (1) on this axis: the +1 neighbour crosses the face.
        let across = V::i_eq(la, mask);
        step[a] = V::i_select(across, V::i_splat(p.steps[a][1]), V::i_splat(p.steps[a][0]));
        if a == 0 {
            across_x = across;
        }
    }
    let base = V::i_or(V::i_shl(c.block, V::i_splat(l[0] + l[1] + l[2])), local);
    let xy = V::i_add(step[0], step[1]);
    let addr = [
        base,
        V::i_add(base, step[0]),
        V::i_add(base, step[1]),
        V::i_add(base, xy),
        V::i_add(base, step[2]),
        V::i_add(base, V::i_add(step[0], step[2])),
        V::i_add(base, V::i_add(step[1], step[2])),
        V::i_add(base, V::i_add(xy, step[2])),
    ];
    (addr, across_x)
}

/// `a + (b − a)·t` on lanes.
#[inline(always)]
fn lerp<V: Lanes>(a: V::F, b: V::F, t: V::F) -> V::F {
    V::f_add(a, V::f_mul(V::f_sub(b, a), t))
}

/// `interpolate::trilinear` on lanes (same operations, same order).
#[inline(always)]
fn trilinear_lanes<V: Lanes>(c: &[V::F; 8], f: &[V::F; 3]) -> V::F {
    let lerp = lerp::<V>;
    let x00 = lerp(c[0], c[1], f[0]);
    let x10 = lerp(c[2], c[3], f[0]);
    let x01 = lerp(c[4], c[5], f[0]);
    let x11 = lerp(c[6], c[7], f[0]);
    let y0 = lerp(x00, x10, f[1]);
    let y1 = lerp(x01, x11, f[1]);
    lerp(y0, y1, f[2])
}

/// Iterates the set bits of `bits`.
#[inline(always)]
fn lanes_of(mut bits: u32) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        (bits != 0).then(|| {
            let l = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            l
        })
    })
}

/// Marches every ray of `rays` (all in block `current`) until it finishes
/// or leaves the block, `V::N` at a time; each ray is handed to `out` with
/// its exit, in an order that depends on the lanes (the image does not).
/// `processed` counts resampled samples, as in the scalar kernel.
#[inline(always)]
pub fn march_block<V: Lanes, G: Gradients>(
    p: &Packet,
    current: usize,
    rays: &mut dyn Iterator<Item = RayState>,
    grads: &mut G,
    processed: &mut u64,
    out: &mut dyn FnMut(RayState, Exit),
) {
    let n = V::N;
    let mut st = LaneState::new();
    let mut active = 0u32;
    for lane in 0..n {
        match rays.next() {
            Some(s) => {
                st.set(lane, s);
                active |= 1 << lane;
            }
            None => break,
        }
    }
    let composite = p.frame.blend == BlendMode::Composite;
    let entries = p.frame.table.entries().as_ptr().cast::<f32>();
    let table_last = V::i_splat(p.frame.table.entries().len() as i32 - 1);
    let table_lo = V::i_splat(p.frame.table.lo());
    let zero_i = V::i_splat(0);
    let one_i = V::i_splat(1);
    let mut ijk = [[0i32; MAX_LANES]; 3];
    let mut blocks = [0i32; MAX_LANES];
    // Per lane, the last shaded cell (its base address) and its corner
    // gradients: consecutive samples of a ray often share a cell (two per
    // cell at half-voxel sampling). A gradient depends only on its grid
    // point, so the memo needs no invalidation.
    let mut memo_key = [-1i32; MAX_LANES];
    // Structure of arrays, `memo[axis][corner][lane]`, so that the trilinear
    // interpolation of the gradients runs on lanes with plain loads.
    let mut memo = [[[0f32; MAX_LANES]; 8]; 3];
    while active != 0 {
        let act = V::m_from_bits(active);
        let m = V::i_load(&st.m);
        let live = V::m_and(act, V::i_gt(V::i_load(&st.count), m));
        let done = V::m_andnot(act, live);
        let c = locate_lanes::<V>(p, &st);
        // 1. Node skipping (composite only, as in the scalar kernel via Skip::OFF).
        let visible_node = node_visible::<V>(p, &c, live);
        let jump = V::m_andnot(live, visible_node);
        // 2. Block bound.
        let left = V::m_andnot(visible_node, V::i_eq(c.block, V::i_splat(current as i32)));
        let sample = V::m_andnot(visible_node, left);
        // 3. The eight voxels (two per 32-bit gather).
        let (corners, base_addr) = gather_cell::<V>(p, &c, sample);
        *processed += V::m_bits(sample).count_ones() as u64;
        let mut cf = [V::f_splat(0.0); 8];
        for n in 0..8 {
            cf[n] = V::f_from_i(corners[n]);
        }
        let value = trilinear_lanes::<V>(&cf, &c.f);
        let mut acc = [V::f_splat(0.0); 4];
        for k in 0..4 {
            acc[k] = V::f_load(&st.acc[k]);
        }
        let mut m_next = V::i_select(sample, V::i_add(m, one_i), m);
        if composite {
            let idx = V::i_min(
                V::i_max(V::i_sub(V::f_trunc(V::f_add(value, V::f_splat(0.5))), table_lo), zero_i),
                table_last,
            );
            let i4 = V::i_shl(idx, V::i_splat(2));
            let mut rgba = [V::f_splat(0.0); 4];
            for (k, v) in rgba.iter_mut().enumerate() {
                // SAFETY: idx is clamped to the table; 4 floats per entry.
                *v = unsafe { V::gather_f32(entries, V::i_add(i4, V::i_splat(k as i32)), sample) };
            }
            let vis = V::m_and(sample, V::f_gt(rgba[3], V::f_splat(0.0)));
            let vis_bits = V::m_bits(vis);
            if vis_bits != 0 {
                let mut rgb = [rgba[0], rgba[1], rgba[2]];
                if p.frame.shading {
                    for a in 0..3 {
                        V::i_store(c.ijk[a], &mut ijk[a]);
                    }
                    // Corner gradients of lanes whose memo misses, per lane from the
                    // worker's gradient cache (gathering the cache's presence bits and
                    // gradients on lanes measured no faster: BENCHMARKS.md).
                    let miss = V::m_andnot(vis, V::i_eq(V::i_load(&memo_key), base_addr));
                    if V::m_bits(miss) != 0 {
                        for lane in lanes_of(V::m_bits(miss)) {
                            let (i, j, k) = (ijk[0][lane] as usize, ijk[1][lane] as usize, ijk[2][lane] as usize);
                            let corners = grads.corners_unmemoized(p.layout, i, j, k, p.frame.gradient);
                            for (n, gn) in corners.iter().enumerate() {
                                for a in 0..3 {
                                    memo[a][n][lane] = gn[a];
                                }
                            }
                        }
                        V::i_store(V::i_select(miss, base_addr, V::i_load(&memo_key)), &mut memo_key);
                    }
                    // interpolate::trilinear3 on lanes.
                    // (Plain loops: closures of `array::map` may not inline into the
                    // `#[target_feature]` entry points, and lane ops outside them are calls.)
                    let mut gl = [V::f_splat(0.0); 3];
                    let mut eye = [V::f_splat(0.0); 3];
                    for a in 0..3 {
                        let mut cg = [V::f_splat(0.0); 8];
                        for n in 0..8 {
                            cg[n] = V::f_load(&memo[a][n]);
                        }
                        gl[a] = trilinear_lanes::<V>(&cg, &c.f);
                        eye[a] = V::f_load(&st.e[a]);
                    }
                    rgb = shade_lanes::<V>(p, rgb, gl, eye, vis_bits);
                }
                // composite::over
                let w = V::f_mul(V::f_sub(V::f_splat(1.0), acc[3]), rgba[3]);
                for k in 0..3 {
                    acc[k] = V::f_select(vis, V::f_add(acc[k], V::f_mul(w, rgb[k])), acc[k]);
                }
                acc[3] = V::f_select(vis, V::f_add(acc[3], w), acc[3]);
                let thr = p.frame.ert_threshold;
                if thr < 1.0 {
                    let term = V::m_and(vis, V::f_ge(acc[3], V::f_splat(thr)));
                    m_next = V::i_select(term, V::i_load(&st.count), m_next);
                }
            }
        } else {
            // composite::project
            let a0 = match p.frame.blend {
                BlendMode::Mip => V::f_max(acc[0], value),
                BlendMode::MinIp => V::f_min(acc[0], value),
                _ => V::f_add(acc[0], value),
            };
            acc[0] = V::f_select(sample, a0, acc[0]);
            acc[1] = V::f_select(sample, V::f_add(acc[1], V::f_splat(1.0)), acc[1]);
        }
        if V::m_bits(jump) != 0 {
            m_next = V::i_select(jump, jump_lanes::<V>(p, &c, &st, m, jump), m_next);
        }
        V::i_store(m_next, &mut st.m);
        for (k, a) in acc.iter().enumerate() {
            V::f_store(*a, &mut st.acc[k]);
        }
        // Rays that finished or left the block: hand over, refill the lane.
        let exit_bits = V::m_bits(V::m_or(done, left));
        if exit_bits != 0 {
            V::i_store(c.block, &mut blocks);
            let left_bits = V::m_bits(left);
            for lane in lanes_of(exit_bits) {
                let exit = if left_bits >> lane & 1 == 1 {
                    Exit::Left(blocks[lane] as usize)
                } else {
                    Exit::Done
                };
                out(st.get(lane), exit);
                match rays.next() {
                    Some(s) => st.set(lane, s),
                    None => active &= !(1 << lane),
                }
            }
        }
    }
}

/// `shading::lighting::shade` on lanes (same operations, same order).
#[inline(always)]
fn shade_lanes<V: Lanes>(p: &Packet, color: [V::F; 3], g: [V::F; 3], to_eye: [V::F; 3], lanes: u32) -> [V::F; 3] {
    let m = &p.frame.rays.normal_from_gradient;
    let l = &p.frame.lighting;
    let s = V::f_splat;
    let mut n = g;
    for (r, nr) in n.iter_mut().enumerate() {
        *nr = V::f_add(
            V::f_add(V::f_mul(s(m[r][0]), g[0]), V::f_mul(s(m[r][1]), g[1])),
            V::f_mul(s(m[r][2]), g[2]),
        );
    }
    let len2 = V::f_add(V::f_add(V::f_mul(n[0], n[0]), V::f_mul(n[1], n[1])), V::f_mul(n[2], n[2]));
    let dot = V::f_add(
        V::f_add(V::f_mul(n[0], to_eye[0]), V::f_mul(n[1], to_eye[1])),
        V::f_mul(n[2], to_eye[2]),
    );
    let cos = V::f_min(V::f_abs(V::f_div(dot, V::f_sqrt(len2))), s(1.0));
    let spec = match p.spec_power {
        Some(k) => powi::<V>(cos, k),
        None => {
            // Fractional powers: `powf` per lane (no lane pow here).
            let mut c = [0f32; MAX_LANES];
            V::f_store(cos, &mut c);
            for lane in lanes_of(lanes) {
                c[lane] = specular_term(c[lane], l.specular_power);
            }
            V::f_load(&c)
        }
    };
    let lit = V::f_gt(len2, s(1e-12));
    let diffuse = V::f_select(lit, cos, s(1.0));
    let spec = V::f_select(lit, spec, s(0.0));
    let k = V::f_add(s(l.ambient), V::f_mul(s(l.diffuse), diffuse));
    let sp = V::f_mul(s(l.specular), spec);
    let mut out = color;
    for o in out.iter_mut() {
        *o = V::f_add(V::f_mul(*o, k), sp);
    }
    out
}

/// Runs [`march_block`] at level `isa` (`Isa::Scalar` is not a packet level:
/// it runs the portable lanes; the renderer calls the scalar kernel instead).
///
/// # Safety
/// `isa` is supported by this CPU ([`Isa::supported`]).
pub unsafe fn march_block_at<G: Gradients>(
    isa: Isa,
    p: &Packet,
    current: usize,
    rays: &mut dyn Iterator<Item = RayState>,
    grads: &mut G,
    processed: &mut u64,
    out: &mut dyn FnMut(RayState, Exit),
) {
    match isa {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: supported (the caller's contract).
        Isa::Avx512 => unsafe { avx512_entry(p, current, rays, grads, processed, out) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: supported (the caller's contract).
        Isa::Avx2 => unsafe { avx2_entry(p, current, rays, grads, processed, out) },
        _ => march_block::<Portable, G>(p, current, rays, grads, processed, out),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn avx512_entry<G: Gradients>(
    p: &Packet,
    current: usize,
    rays: &mut dyn Iterator<Item = RayState>,
    grads: &mut G,
    processed: &mut u64,
    out: &mut dyn FnMut(RayState, Exit),
) {
    march_block::<crate::simd::avx512::Avx512, G>(p, current, rays, grads, processed, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn avx2_entry<G: Gradients>(
    p: &Packet,
    current: usize,
    rays: &mut dyn Iterator<Item = RayState>,
    grads: &mut G,
    processed: &mut u64,
    out: &mut dyn FnMut(RayState, Exit),
) {
    march_block::<crate::simd::avx2::Avx2, G>(p, current, rays, grads, processed, out)
}

/// The bare trilinear-fetch loop on lanes: every sample of every ray
/// (position, cell, LUT-equivalent addressing, eight gathers, trilinear),
/// nothing else — the cost floor the full pipeline is compared with in
/// `brickcast bench --compare-isa`. Returns (samples, sum of the values).
#[inline(always)]
pub fn fetch_loop<V: Lanes>(p: &Packet, rays: &mut dyn Iterator<Item = crate::ray::Ray>) -> (u64, f64) {
    let mut st = LaneState::new();
    let mut next = || loop {
        match rays.next() {
            Some(ray) if ray.count > 0 => return Some(RayState { ray, ..BLANK }),
            Some(_) => continue,
            None => return None,
        }
    };
    let mut active = 0u32;
    for lane in 0..V::N {
        if let Some(s) = next() {
            st.set(lane, s);
            active |= 1 << lane;
        }
    }
    let mut sum = V::f_splat(0.0);
    let mut total = 0f64;
    let mut n = 0u64;
    let one = V::i_splat(1);
    while active != 0 {
        let m = V::i_load(&st.m);
        let live = V::m_and(V::m_from_bits(active), V::i_gt(V::i_load(&st.count), m));
        let c = locate_lanes::<V>(p, &st);
        let (cell, _) = gather_cell::<V>(p, &c, live);
        let mut corners = [V::f_splat(0.0); 8];
        for n in 0..8 {
            corners[n] = V::f_from_i(cell[n]);
        }
        sum = V::f_select(live, V::f_add(sum, trilinear_lanes::<V>(&corners, &c.f)), sum);
        n += V::m_bits(live).count_ones() as u64;
        V::i_store(V::i_select(live, V::i_add(m, one), m), &mut st.m);
        let done = V::m_bits(V::m_andnot(V::m_from_bits(active), live));
        if done != 0 {
            for lane in lanes_of(done) {
                match next() {
                    Some(s) => st.set(lane, s),
                    None => active &= !(1 << lane),
                }
            }
            // Keep the partial sums in range of f32 precision.
            let mut a = [0f32; MAX_LANES];
            V::f_store(sum, &mut a);
            total += a[..V::N].iter().map(|&v| v as f64).sum::<f64>();
            sum = V::f_splat(0.0);
        }
    }
    (n, total)
}

/// [`fetch_loop`] at level `isa`; `Isa::Scalar` runs the scalar loop
/// (`VoxelLayout::cell` + `trilinear`, one ray at a time).
///
/// # Safety
/// `isa` is supported by this CPU.
pub unsafe fn fetch_loop_at(isa: Isa, p: &Packet, rays: &mut dyn Iterator<Item = crate::ray::Ray>) -> (u64, f64) {
    match isa {
        Isa::Scalar => {
            let dims = p.layout.dims();
            let (mut n, mut total) = (0u64, 0f64);
            for ray in rays {
                let mut sum = 0f32;
                for m in 0..ray.count {
                    let q = ray.position(m);
                    let (i, fx) = crate::ray::locate(q[0], dims[0]);
                    let (j, fy) = crate::ray::locate(q[1], dims[1]);
                    let (k, fz) = crate::ray::locate(q[2], dims[2]);
                    sum += crate::interpolate::trilinear(crate::interpolate::widen(p.layout.cell(i, j, k)), [fx, fy, fz]);
                }
                n += ray.count as u64;
                total += sum as f64;
            }
            (n, total)
        }
        #[cfg(target_arch = "x86_64")]
        // SAFETY: supported (the caller's contract).
        Isa::Avx512 => unsafe { fetch_avx512(p, rays) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: supported (the caller's contract).
        Isa::Avx2 => unsafe { fetch_avx2(p, rays) },
        _ => fetch_loop::<Portable>(p, rays),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn fetch_avx512(p: &Packet, rays: &mut dyn Iterator<Item = crate::ray::Ray>) -> (u64, f64) {
    fetch_loop::<crate::simd::avx512::Avx512>(p, rays)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn fetch_avx2(p: &Packet, rays: &mut dyn Iterator<Item = crate::ray::Ray>) -> (u64, f64) {
    fetch_loop::<crate::simd::avx2::Avx2>(p, rays)
}
