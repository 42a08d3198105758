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
//! One iteration is a chain of `#[inline(always)]` steps, each its own
//! function: locate, node test / jump (§5.2), gather (§3.2), classify,
//! shade, composite or project, hand-over. The frame's fixed choices —
//! composite or projection, shading, early termination, node skipping,
//! gradient opacity —
//! are const parameters of `march_block`, chosen once per block list by
//! `march_block_at`, so the loop branches on none of them. The entry
//! points come from `simd::lane_dispatch`: they take a lane token
//! (proof that the CPU has the level), so they are safe to call.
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

mod preintegrated;

use super::{Exit, Gradients, RayState, Skip};
use crate::composite::BlendMode;
use crate::render::Frame;
use crate::shading::lighting::specular_term;
use crate::simd::{lane_dispatch, F32s, I32s, Lanes, Level, Mask, MAX_LANES};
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
        let grid = layout.grid();
        let l = grid.log2();
        // (inside, across) step per axis, from the grid the §3.2 tables are built from.
        let grid_steps = grid.steps();
        let steps = [0, 1, 2].map(|axis| [grid_steps.inner[axis], grid_steps.cross[axis]]);
        // Each table row must be the sum of one step per axis (corner 1 = +x,
        // 2 = +y, 4 = +z; table columns n - 1): what the lanes rely on.
        for (case, row) in layout.lut8().iter().enumerate() {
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
            bricks: [grid.bricks()[0] as i32, grid.bricks()[1] as i32],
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
    /// Pre-integrated frames only ([`preintegrated`]): each lane's segment
    /// front value (NaN before the ray's first sample), and the lanes whose
    /// front is to be read at sample `m − 1` when needed.
    front: [f32; MAX_LANES],
    stale: u32,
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
            front: [f32::NAN; MAX_LANES],
            stale: 0,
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
        // A ray that resumes (hand-over, entry point, part) reads its front later.
        self.front[lane] = f32::NAN;
        self.stale = (self.stale & !(1 << lane)) | ((s.m > 0) as u32) << lane;
    }
    fn get(&self, lane: usize) -> RayState {
        let mut s = self.rays[lane];
        s.m = self.m[lane] as u32;
        s.acc = std::array::from_fn(|c| self.acc[c][lane]);
        s
    }
}

impl LaneState {
    /// Fills lanes `0..n` from `rays`; returns the mask of filled lanes.
    fn fill(&mut self, n: usize, rays: &mut dyn Iterator<Item = RayState>) -> u32 {
        let mut active = 0u32;
        for lane in 0..n {
            match rays.next() {
                Some(s) => {
                    self.set(lane, s);
                    active |= 1 << lane;
                }
                None => break,
            }
        }
        active
    }
}

/// Cell location of each lane's current sample.
struct Cells<V: Lanes> {
    ijk: [I32s<V>; 3],
    f: [F32s<V>; 3],
    block: I32s<V>,
}

/// Step 1, locate: each lane's sample position, cell and block.
#[inline(always)]
fn locate<V: Lanes>(v: V, p: &Packet, st: &LaneState) -> Cells<V> {
    locate_at(v, p, st, v.load_i(&st.m).to_f32())
}

/// [`locate`] at each lane's ray parameter `mf` (in samples).
#[inline(always)]
fn locate_at<V: Lanes>(v: V, p: &Packet, st: &LaneState, mf: F32s<V>) -> Cells<V> {
    let mut ijk = [v.splat_i(0); 3];
    let mut f = [v.splat(0.0); 3];
    for a in 0..3 {
        // Ray::position: o + m·d, then ray::locate.
        let x = v.load(&st.o[a]) + mf * v.load(&st.d[a]);
        let i = x.max(v.splat(0.0)).min(v.splat(p.dims_m2[a])).trunc();
        ijk[a] = i;
        f[a] = (x - i.to_f32()).clamp01();
    }
    let mut bc = ijk;
    for a in 0..3 {
        bc[a] = ijk[a] >> p.log2[a];
    }
    let block = bc[0] + (bc[1] + bc[2] * p.bricks[1]) * p.bricks[0];
    Cells { ijk, f, block }
}

/// Whether each lane's node at `level` (0 = the block) is visible.
#[inline(always)]
fn node_bit<V: Lanes>(v: V, p: &Packet, nodes: &crate::skip::NodeVisibility, c: &Cells<V>, level: u32, live: Mask<V>) -> Mask<V> {
    let mut index = v.splat_i(0);
    for bit in (0..level).rev() {
        let mut octant = v.splat_i(0);
        for a in 0..3 {
            // Node coordinate at `level` = local >> (log2 - level); its bit `bit`.
            let local = c.ijk[a] & ((1 << p.log2[a]) - 1);
            let shift = p.log2[a] - level as i32 + bit as i32;
            octant = octant | (((local >> shift) & 1) << a as i32);
        }
        index = (index << 3) | octant;
    }
    let npb = nodes.nodes_per_block() as i32;
    let bitpos = c.block * npb + level_offset(level) as i32 + index;
    // SAFETY: block < brick count and the node index < nodes per block, so
    // the word lies in the node bits (u64 words read as little-endian u32 pairs).
    let w = unsafe { v.gather_i32(nodes.words().as_ptr().cast(), bitpos >> 5, live) };
    let bit = (w >> (bitpos & 31)) & 1;
    live & bit.cmp_eq(v.splat_i(1))
}

/// Step 2, node test: whether each lane's finest tested node is visible.
#[inline(always)]
fn node_visible<V: Lanes>(v: V, p: &Packet, c: &Cells<V>, live: Mask<V>) -> Mask<V> {
    match p.skip.nodes {
        Some((nodes, _, fine)) => node_bit(v, p, nodes, c, fine, live),
        None => live,
    }
}

/// Step 2, node jump: the next sample of each lane in `jump` (whose finest
/// node is invisible): past every sample inside the coarsest invisible node
/// holding the cell, shrunk by the kernel's face margin — `skip_past` on
/// lanes, in `f32`. Its decisions may differ from the scalar kernel's `f64`
/// ones by a sample at a node face, which cannot change the image: every
/// skipped sample's cell lies in an invisible node (the 0.01-voxel margin is
/// ~20× the `f32` error of the slab parameters for a 4096-voxel axis), and
/// not skipping is always exact.
#[inline(always)]
fn jump_lanes<V: Lanes>(v: V, p: &Packet, c: &Cells<V>, st: &LaneState, m: I32s<V>, jump: Mask<V>) -> I32s<V> {
    let m1 = m + 1;
    let Some((nodes, coarse, fine)) = p.skip.nodes else {
        return m1;
    };
    // The coarsest invisible level: the longest jump.
    let mut level = v.splat_i(fine as i32);
    let mut found = v.mask(0);
    for l in coarse..fine {
        let visible = node_bit(v, p, nodes, c, l, jump);
        let first = jump.and_not(visible).and_not(found);
        level = first.select(v.splat_i(l as i32), level);
        found = found | first;
    }
    let margin = crate::volume::FACE_MARGIN as f32;
    let (zero, inf, neg_inf) = (v.splat(0.0), v.splat(f32::INFINITY), v.splat(f32::NEG_INFINITY));
    let mf = m.to_f32();
    let (mut t_in, mut t_out, mut outside) = (neg_inf, inf, v.mask(0));
    for a in 0..3 {
        let shift = v.splat_i(p.log2[a]) - level;
        let local = c.ijk[a] & ((1 << p.log2[a]) - 1);
        let lo_i = (c.ijk[a] - local) + ((local >> shift) << shift);
        let hi_i = lo_i + (v.splat_i(1) << shift);
        let lo = lo_i.to_f32() + margin;
        let hi = hi_i.to_f32() - margin;
        let (o, d) = (v.load(&st.o[a]), v.load(&st.d[a]));
        let flat = v.mask(u32::MAX).and_not(d.cmp_gt(zero) | d.cmp_lt(zero));
        outside = outside | (flat & (o.cmp_lt(lo) | o.cmp_gt(hi)));
        let ta = (lo - o) / d;
        let tb = (hi - o) / d;
        // Axes the ray does not move along constrain nothing (their 0/0 never reaches min/max).
        t_in = t_in.max(flat.select(neg_inf, ta.min(tb)));
        t_out = t_out.min(flat.select(inf, ta.max(tb)));
    }
    let count = v.load_i(&st.count);
    let fail = outside | (mf.cmp_lt(t_in) | t_out.cmp_lt(mf));
    // t_out >= m >= 0 where not failed: truncation is floor.
    let next = t_out.min(count.to_f32()).trunc() + 1;
    fail.select(m1, next.min(count).max(m1))
}

/// Step 3, gather: the values at each lane's cell corners 0..8 (lanes in
/// `m`) as `f32`, and the cell's base address.
/// Corners 2n and 2n+1 are x neighbours: adjacent samples unless the cell
/// is on the brick's x face, so one 32-bit gather reads both; lanes on the
/// face (one cell in 2^log2x) get their odd corners from a second gather.
#[inline(always)]
fn gather_cell<V: Lanes>(v: V, p: &Packet, c: &Cells<V>, m: Mask<V>) -> ([F32s<V>; 8], I32s<V>) {
    let (addr, across_x) = corner_addresses(v, p, c);
    let samples = p.layout.samples().as_ptr();
    let mut s = [v.splat_i(0); 8];
    for pair in 0..4 {
        // SAFETY: cells of live lanes lie inside the volume (locate clamps to
        // dims - 2), so every corner address is a sample of the layout, and
        // the sample after it exists (at worst the layout's padding sample).
        let both = unsafe { v.gather_u16x2(samples, addr[2 * pair], m) };
        s[2 * pair] = both & 0xFFFF;
        s[2 * pair + 1] = both >> 16;
    }
    let face = m & across_x;
    if face.any() {
        for pair in 0..4 {
            // SAFETY: as above.
            let odd = unsafe { v.gather_u16(samples, addr[2 * pair + 1], face) };
            s[2 * pair + 1] = face.select(odd, s[2 * pair + 1]);
        }
    }
    let mut values = [v.splat(0.0); 8];
    for n in 0..8 {
        values[n] = s[n].to_f32();
    }
    (values, addr[0])
}

/// Bricked addresses of each lane's cell corners 0..8, and the lanes whose
/// cell lies on the brick's +x face.
#[inline(always)]
fn corner_addresses<V: Lanes>(v: V, p: &Packet, c: &Cells<V>) -> ([I32s<V>; 8], Mask<V>) {
    let l = p.log2;
    let mut local = v.splat_i(0);
    let mut step = [v.splat_i(0); 3];
    let mut across_x = v.mask(0);
    for a in 0..3 {
        let mask = (1 << l[a]) - 1;
        let la = c.ijk[a] & mask;
        let shift = [0, l[0], l[0] + l[1]][a];
        local = local | (la << shift);
        // The case bit of eq. (1) on this axis: the +1 neighbour crosses the face.
        let across = la.cmp_eq(v.splat_i(mask));
        step[a] = across.select(v.splat_i(p.steps[a][1]), v.splat_i(p.steps[a][0]));
        if a == 0 {
            across_x = across;
        }
    }
    let base = (c.block << (l[0] + l[1] + l[2])) | local;
    let xy = step[0] + step[1];
    let addr = [
        base,
        base + step[0],
        base + step[1],
        base + xy,
        base + step[2],
        base + (step[0] + step[2]),
        base + (step[1] + step[2]),
        base + (xy + step[2]),
    ];
    (addr, across_x)
}

/// `a + (b − a)·t` on lanes.
#[inline(always)]
fn lerp<V: Lanes>(a: F32s<V>, b: F32s<V>, t: F32s<V>) -> F32s<V> {
    a + (b - a) * t
}

/// `interpolate::trilinear` on lanes (same operations, same order).
#[inline(always)]
fn trilinear_lanes<V: Lanes>(c: &[F32s<V>; 8], f: &[F32s<V>; 3]) -> F32s<V> {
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

/// The transfer-function table on lanes (read once per block, not per sample).
struct Table<V: Lanes> {
    entries: *const f32,
    last: I32s<V>,
    lo: I32s<V>,
}

impl<V: Lanes> Table<V> {
    fn new(v: V, p: &Packet) -> Self {
        let t = &p.frame.table;
        Table {
            entries: t.entries().as_ptr().cast::<f32>(),
            last: v.splat_i(t.entries().len() as i32 - 1),
            lo: v.splat_i(t.lo()),
        }
    }

    /// Step 4, classify: each lane's RGBA (lanes in `m`; 0 elsewhere).
    #[inline(always)]
    fn classify(&self, v: V, value: F32s<V>, m: Mask<V>) -> [F32s<V>; 4] {
        let idx = ((value + 0.5).trunc() - self.lo).max(v.splat_i(0)).min(self.last);
        let i4 = idx << 2;
        let mut rgba = [v.splat(0.0); 4];
        for (k, c) in rgba.iter_mut().enumerate() {
            // SAFETY: idx is clamped to the table; 4 floats per entry.
            *c = unsafe { v.gather_f32(self.entries, i4 + k as i32, m) };
        }
        rgba
    }
}

/// The gradient-opacity table on lanes (`transfer::gradient_opacity`):
/// the same float operations as `GradientOpacityTable::index`, then a gather.
struct GoTable<V: Lanes> {
    entries: *const f32,
    scale: F32s<V>,
    last: F32s<V>,
}

impl<V: Lanes> GoTable<V> {
    /// `None` when the frame has no gradient opacity.
    fn new(v: V, p: &Packet) -> Option<Self> {
        p.frame.gradient_opacity.as_ref().map(|t| GoTable {
            entries: t.entries().as_ptr(),
            scale: v.splat(t.scale()),
            last: v.splat(t.last()),
        })
    }

    /// Step 5a', gradient opacity: the factor at each lane's interpolated
    /// gradient `g` (lanes in `m`; 0 elsewhere).
    #[inline(always)]
    fn factor(&self, v: V, p: &Packet, g: [F32s<V>; 3], m: Mask<V>) -> F32s<V> {
        let (_, len2) = world_gradient_lanes(v, p, g);
        let idx = (len2.sqrt() * self.scale + 0.5).min(self.last).trunc();
        // SAFETY: idx is clamped to [0, last] in floating point (len2 ≥ 0).
        unsafe { v.gather_f32(self.entries, idx, m) }
    }
}

/// `shading::gradient::world_gradient` on lanes (same operations, same order).
#[inline(always)]
fn world_gradient_lanes<V: Lanes>(v: V, p: &Packet, g: [F32s<V>; 3]) -> ([F32s<V>; 3], F32s<V>) {
    let m = &p.frame.rays.normal_from_gradient;
    let mut n = g;
    for (r, nr) in n.iter_mut().enumerate() {
        *nr = v.splat(m[r][0]) * g[0] + v.splat(m[r][1]) * g[1] + v.splat(m[r][2]) * g[2];
    }
    let len2 = n[0] * n[0] + n[1] * n[1] + n[2] * n[2];
    (n, len2)
}

/// Per lane, the last shaded cell (its base address) and its corner
/// gradients: consecutive samples of a ray often share a cell (two per
/// cell at half-voxel sampling). A gradient depends only on its grid
/// point, so the memo needs no invalidation.
struct GradientMemo {
    key: [i32; MAX_LANES],
    /// `g[axis][corner][lane]`, so that the trilinear interpolation of the
    /// gradients runs on lanes with plain loads.
    g: [[[f32; MAX_LANES]; 8]; 3],
}

impl GradientMemo {
    fn new() -> Self {
        GradientMemo {
            key: [-1; MAX_LANES],
            g: [[[0.0; MAX_LANES]; 8]; 3],
        }
    }

    /// Step 5a: `interpolate::trilinear3` of the corner gradients at each
    /// lane's sample (lanes in `vis`). Lanes whose memo misses get their
    /// corners one lane at a time from the worker's gradient cache
    /// (gathering the cache's presence bits and gradients on lanes measured
    /// no faster: BENCHMARKS.md), or from the layout for the lanes in
    /// `direct` (cells outside the cached block: the same numbers).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn gradient<V: Lanes, G: Gradients>(
        &mut self,
        v: V,
        p: &Packet,
        c: &Cells<V>,
        vis: Mask<V>,
        base: I32s<V>,
        grads: &mut G,
        direct: u32,
    ) -> [F32s<V>; 3] {
        let miss = vis.and_not(v.load_i(&self.key).cmp_eq(base));
        if miss.any() {
            let mut ijk = [[0i32; MAX_LANES]; 3];
            for a in 0..3 {
                c.ijk[a].store(&mut ijk[a]);
            }
            for lane in lanes_of(miss.bits()) {
                let (i, j, k) = (ijk[0][lane] as usize, ijk[1][lane] as usize, ijk[2][lane] as usize);
                let corners = match direct >> lane & 1 {
                    0 => grads.corners_unmemoized(p.layout, i, j, k, p.frame.gradient),
                    _ => super::NoGradientCache.corners(p.layout, i, j, k, p.frame.gradient),
                };
                for (n, gn) in corners.iter().enumerate() {
                    for a in 0..3 {
                        self.g[a][n][lane] = gn[a];
                    }
                }
            }
            miss.select(base, v.load_i(&self.key)).store(&mut self.key);
        }
        // Plain loops: closures of `array::map` may not inline into the
        // `#[target_feature]` entry points, and lane ops outside them are calls.
        let mut gl = [v.splat(0.0); 3];
        for a in 0..3 {
            let mut cg = [v.splat(0.0); 8];
            for n in 0..8 {
                cg[n] = v.load(&self.g[a][n]);
            }
            gl[a] = trilinear_lanes(&cg, &c.f);
        }
        gl
    }
}

/// Step 5b, shade: `shading::lighting::shade` on lanes (same operations,
/// same order).
#[inline(always)]
fn shade_lanes<V: Lanes>(v: V, p: &Packet, color: [F32s<V>; 3], g: [F32s<V>; 3], to_eye: [F32s<V>; 3], lanes: u32) -> [F32s<V>; 3] {
    let l = &p.frame.lighting;
    let (n, len2) = world_gradient_lanes(v, p, g);
    let dot = n[0] * to_eye[0] + n[1] * to_eye[1] + n[2] * to_eye[2];
    let cos = (dot / len2.sqrt()).abs().min(v.splat(1.0));
    let spec = match p.spec_power {
        Some(k) => cos.powi(k),
        None => {
            // Fractional powers: `powf` per lane (no lane pow here).
            let mut c = [0f32; MAX_LANES];
            cos.store(&mut c);
            for lane in lanes_of(lanes) {
                c[lane] = specular_term(c[lane], l.specular_power);
            }
            v.load(&c)
        }
    };
    let lit = len2.cmp_gt(v.splat(1e-12));
    let diffuse = lit.select(cos, v.splat(1.0));
    let spec = lit.select(spec, v.splat(0.0));
    let k = v.splat(l.ambient) + v.splat(l.diffuse) * diffuse;
    let sp = v.splat(l.specular) * spec;
    let mut out = color;
    for o in out.iter_mut() {
        *o = *o * k + sp;
    }
    out
}

/// One sample of each lane in `sample`, as the compositing march does it.
struct Composite<'s, V: Lanes> {
    c: &'s Cells<V>,
    st: &'s LaneState,
    sample: Mask<V>,
    value: F32s<V>,
    base: I32s<V>,
}

/// The tables a composite sample reads: classification and, when `GO`,
/// gradient opacity.
struct Tables<V: Lanes> {
    classify: Table<V>,
    go: Option<GoTable<V>>,
}

/// Steps 4–6 for composite frames: classify, gradient opacity (when `GO`),
/// shade (when `SHADE`), composite front to back and terminate early (when
/// `ERT`) — `Frame::light` and `composite::over` on lanes; `acc` and
/// `m_next` are the lanes' accumulators and next sample indices.
#[inline(always)]
fn composite_sample<V: Lanes, G: Gradients, const SHADE: bool, const ERT: bool, const GO: bool>(
    v: V,
    p: &Packet,
    tables: &Tables<V>,
    s: Composite<V>,
    memo: &mut GradientMemo,
    grads: &mut G,
    acc: &mut [F32s<V>; 4],
    m_next: &mut I32s<V>,
) {
    let mut rgba = tables.classify.classify(v, s.value, s.sample);
    let vis = s.sample & rgba[3].cmp_gt(v.splat(0.0));
    if !vis.any() {
        return;
    }
    let mut rgb = [rgba[0], rgba[1], rgba[2]];
    if SHADE || GO {
        let g = memo.gradient(v, p, s.c, vis, s.base, grads, 0);
        if GO {
            if let Some(go) = &tables.go {
                rgba[3] = rgba[3] * go.factor(v, p, g, vis);
            }
        }
        if SHADE {
            let mut eye = [v.splat(0.0); 3];
            for a in 0..3 {
                eye[a] = v.load(&s.st.e[a]);
            }
            rgb = shade_lanes(v, p, rgb, g, eye, vis.bits());
        }
    }
    // Step 6: composite::over.
    let w = (v.splat(1.0) - acc[3]) * rgba[3];
    for k in 0..3 {
        acc[k] = vis.select(acc[k] + w * rgb[k], acc[k]);
    }
    acc[3] = vis.select(acc[3] + w, acc[3]);
    if ERT {
        let term = vis & acc[3].cmp_ge(v.splat(p.frame.ert_threshold));
        *m_next = term.select(v.load_i(&s.st.count), *m_next);
    }
}

/// Steps 4–6 for projection frames: `composite::project` of each lane in
/// `sample` (`acc[1]` counts the samples, for the average).
#[inline(always)]
fn project_sample<V: Lanes>(p: &Packet, sample: Mask<V>, value: F32s<V>, acc: &mut [F32s<V>; 4]) {
    let a0 = match p.frame.blend {
        BlendMode::Mip => acc[0].max(value),
        BlendMode::MinIp => acc[0].min(value),
        _ => acc[0] + value,
    };
    acc[0] = sample.select(a0, acc[0]);
    acc[1] = sample.select(acc[1] + 1.0, acc[1]);
}

/// Step 7, hand-over: the rays of `exit` (finished, or left into the block
/// in `block` when in `left`) go to `out`, and their lanes are refilled from
/// `rays`. Returns the lanes still active.
#[inline(always)]
fn hand_over<V: Lanes>(
    st: &mut LaneState,
    block: I32s<V>,
    (exit, left): (u32, u32),
    mut active: u32,
    rays: &mut dyn Iterator<Item = RayState>,
    out: &mut dyn FnMut(RayState, Exit),
) -> u32 {
    let mut blocks = [0i32; MAX_LANES];
    block.store(&mut blocks);
    for lane in lanes_of(exit) {
        let exit = if left >> lane & 1 == 1 {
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
    active
}

/// Marches every ray of `rays` (all in block `current`) until it finishes
/// or leaves the block, `V::N` at a time; each ray is handed to `out` with
/// its exit, in an order that depends on the lanes (the image does not).
/// `processed` counts resampled samples, as in the scalar kernel.
///
/// The frame's choices are const parameters, fixed before the loop by
/// [`march_block_at`]: `COMPOSITE` (else a projection), `SHADE`, `ERT`
/// (early ray termination), `NODES` (octree node skipping) and `GO`
/// (gradient opacity). Each combination is its own instance, so the loop
/// tests none of them.
#[inline(always)]
fn march_block<V: Lanes, G: Gradients, const COMPOSITE: bool, const SHADE: bool, const ERT: bool, const NODES: bool, const GO: bool>(
    v: V,
    p: &Packet,
    current: usize,
    rays: &mut dyn Iterator<Item = RayState>,
    grads: &mut G,
    processed: &mut u64,
    out: &mut dyn FnMut(RayState, Exit),
) {
    let mut st = LaneState::new();
    let mut active = st.fill(V::N, rays);
    let tables = Tables {
        classify: Table::new(v, p),
        go: if GO { GoTable::new(v, p) } else { None },
    };
    let mut memo = GradientMemo::new();
    while active != 0 {
        let act = v.mask(active);
        let m = v.load_i(&st.m);
        let live = act & v.load_i(&st.count).cmp_gt(m);
        let done = act.and_not(live);
        let c = locate(v, p, &st);
        // Node skipping (composite only, as in the scalar kernel via Skip::OFF).
        let visible_node = if NODES { node_visible(v, p, &c, live) } else { live };
        let jump = live.and_not(visible_node);
        // Block bound.
        let left = visible_node.and_not(c.block.cmp_eq(v.splat_i(current as i32)));
        let sample = visible_node.and_not(left);
        let (corners, base) = gather_cell(v, p, &c, sample);
        *processed += sample.bits().count_ones() as u64;
        let value = trilinear_lanes(&corners, &c.f);
        let mut acc = [v.splat(0.0); 4];
        for k in 0..4 {
            acc[k] = v.load(&st.acc[k]);
        }
        let mut m_next = sample.select(m + 1, m);
        if COMPOSITE {
            let s = Composite {
                c: &c,
                st: &st,
                sample,
                value,
                base,
            };
            composite_sample::<V, G, SHADE, ERT, GO>(v, p, &tables, s, &mut memo, grads, &mut acc, &mut m_next);
        } else {
            project_sample(p, sample, value, &mut acc);
        }
        if NODES && jump.any() {
            m_next = jump.select(jump_lanes(v, p, &c, &st, m, jump), m_next);
        }
        m_next.store(&mut st.m);
        for (k, a) in acc.iter().enumerate() {
            a.store(&mut st.acc[k]);
        }
        let exit = done | left;
        if exit.any() {
            active = hand_over(&mut st, c.block, (exit.bits(), left.bits()), active, rays, out);
        }
    }
}

lane_dispatch! {
    /// One instance of [`march_block`] at the token's level.
    fn march_instance_at<G: Gradients; const COMPOSITE: bool, const SHADE: bool, const ERT: bool, const NODES: bool, const GO: bool>(
        p: &Packet,
        current: usize,
        rays: &mut dyn Iterator<Item = RayState>,
        grads: &mut G,
        processed: &mut u64,
        out: &mut dyn FnMut(RayState, Exit),
    ) => march_block
}

/// Runs the packet march of block `current` at the token's level: picks
/// the [`march_block`] instance for the frame's choices, once per block
/// list. (Each instance is its own entry point: ten kernel loops (before gradient opacity) inlined
/// into one function made the portable level 15 % slower.)
pub(crate) fn march_block_at<G: Gradients>(
    level: Level,
    p: &Packet,
    current: usize,
    rays: &mut dyn Iterator<Item = RayState>,
    grads: &mut G,
    processed: &mut u64,
    out: &mut dyn FnMut(RayState, Exit),
) {
    macro_rules! run {
        ($key:expr; $(($c:literal, $s:literal, $e:literal, $n:literal, $g:literal)),* $(,)?) => {
            match $key {
                $(($c, $s, $e, $n, $g) => march_instance_at::<G, $c, $s, $e, $n, $g>(level, p, current, rays, grads, processed, out),)*
                _ => unreachable!("projection keys are normalized"),
            }
        };
    }
    let f = p.frame;
    if let Some(pi) = &f.preintegrated {
        return preintegrated::march_block_at(level, p, pi, current, rays, grads, processed, out);
    }
    let composite = f.blend == BlendMode::Composite;
    let nodes = p.skip.nodes.is_some();
    // Projections shade nothing, terminate never and read no opacity.
    let key = if composite {
        (true, f.shading, f.ert_threshold < 1.0, nodes, f.gradient_opacity.is_some())
    } else {
        (false, false, false, nodes, false)
    };
    run!(key;
        (false, false, false, false, false),
        (false, false, false, true, false),
        (true, false, false, false, false),
        (true, false, false, true, false),
        (true, false, true, false, false),
        (true, false, true, true, false),
        (true, true, false, false, false),
        (true, true, false, true, false),
        (true, true, true, false, false),
        (true, true, true, true, false),
        (true, false, false, false, true),
        (true, false, false, true, true),
        (true, false, true, false, true),
        (true, false, true, true, true),
        (true, true, false, false, true),
        (true, true, false, true, true),
        (true, true, true, false, true),
        (true, true, true, true, true),
    )
}

/// The bare trilinear-fetch loop on lanes: every sample of every ray
/// (position, cell, LUT-equivalent addressing, eight gathers, trilinear),
/// nothing else — the cost floor the full pipeline is compared with in
/// `brickcast bench --compare-isa`. Returns (samples, sum of the values).
#[inline(always)]
fn fetch_loop<V: Lanes>(v: V, p: &Packet, rays: &mut dyn Iterator<Item = crate::ray::Ray>) -> (u64, f64) {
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
    let mut sum = v.splat(0.0);
    let mut total = 0f64;
    let mut n = 0u64;
    while active != 0 {
        let m = v.load_i(&st.m);
        let live = v.mask(active) & v.load_i(&st.count).cmp_gt(m);
        let c = locate(v, p, &st);
        let (corners, _) = gather_cell(v, p, &c, live);
        sum = live.select(sum + trilinear_lanes(&corners, &c.f), sum);
        n += live.bits().count_ones() as u64;
        live.select(m + 1, m).store(&mut st.m);
        let done = v.mask(active).and_not(live).bits();
        if done != 0 {
            for lane in lanes_of(done) {
                match next() {
                    Some(s) => st.set(lane, s),
                    None => active &= !(1 << lane),
                }
            }
            // Keep the partial sums in range of f32 precision.
            let mut a = [0f32; MAX_LANES];
            sum.store(&mut a);
            total += a[..V::N].iter().map(|&v| v as f64).sum::<f64>();
            sum = v.splat(0.0);
        }
    }
    (n, total)
}

lane_dispatch! {
    fn fetch_lanes_at<>(p: &Packet, rays: &mut dyn Iterator<Item = crate::ray::Ray>) -> (u64, f64) => fetch_loop
}

/// The scalar fetch loop: `VoxelLayout::cell` + `trilinear`, one ray at a time.
fn fetch_scalar(p: &Packet, rays: &mut dyn Iterator<Item = crate::ray::Ray>) -> (u64, f64) {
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

/// [`fetch_loop`] at the token's level; `None` runs the scalar loop.
pub(crate) fn fetch_loop_at(level: Option<Level>, p: &Packet, rays: &mut dyn Iterator<Item = crate::ray::Ray>) -> (u64, f64) {
    match level {
        Some(level) => fetch_lanes_at(level, p, rays),
        None => fetch_scalar(p, rays),
    }
}
