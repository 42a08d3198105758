//! The fast renderer: the reference's arithmetic over a chosen layout and
//! traversal, on a persistent SMP × SMT pool.
//!
//! `Renderer` owns the volume's samples in the layout it was built with (the
//! caller may drop its `Volume` afterwards), the precomputed octant block
//! lists and the thread pool, and renders frames from [`RenderSettings`].
//! * [`Traversal::RayByRay`]: each ray from entry to exit (rows shared among
//!   the workers); on the linear layout it is the paper's "common raycaster".
//! * [`Traversal::BlockWise`] (bricked layout only, the default): §3.3's
//!   thrashless traversal with §4's per-(block, worker) ray lists.
//!
//! Every combination gives the reference image bit for bit: each ray takes
//! the same samples in the same order with the same arithmetic, whichever
//! thread takes them and in whichever block order.

use crate::camera::Projection;
use crate::composite;
use crate::kernel::packet::{self, Packet};
use crate::kernel::{march, BlockGradientCache, CellGradientCache, Exit, Gradients, InBlock, NoGradientCache, RayState, Skip, Unbounded};
use crate::math::Point3;
use crate::ray::locate;
use crate::render::{Frame, Image, RenderError, RenderSettings, VolumeInfo};
use crate::scheduler::{ParallelError, Parallelism, PassSync, Pool};
use crate::simd::Isa;
use crate::skip::entry::{self, EntryPoints};
use crate::skip::{GradientCache, InvisibilityCache, NodeVisibility};
use crate::transfer::visibility::OpacitySat;
use crate::transfer::TransferFunction;
use crate::traversal::queues::RayQueues;
use crate::traversal::{BlockLists, BlockOrder};
use crate::volume::minmax::MinMaxOctree;
use crate::volume::{BrickShape, BrickedLayout, LinearLayout, Volume, VoxelLayout};

/// Which memory layout a renderer uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LayoutChoice {
    Linear,
    Bricked(BrickShape),
}

/// How rays are scheduled.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Traversal {
    /// Block-wise where the layout is bricked, ray by ray otherwise.
    #[default]
    Auto,
    RayByRay,
    BlockWise,
}

/// Where the samples come from.
enum Source<'a> {
    Borrowed(&'a Volume),
    Owned(Volume),
}

/// Rays handed to one SMT lane at a time within a block.
const SMT_CHUNK: usize = 16;

// One per renderer, never moved in a hot path: the variants' sizes don't matter.
#[allow(clippy::large_enum_variant)]
enum Storage {
    Linear(LinearLayout),
    Bricked(BrickedLayout, BlockLists, Accel),
}

/// The §5 structures of a bricked renderer.
struct Accel {
    /// Built once per volume.
    octree: MinMaxOctree,
    /// Shared across frames; reset when the classification changes.
    cells: InvisibilityCache,
    /// Valid for `key`.
    classified: std::sync::Mutex<Option<Classified>>,
}

/// What depends on the classification: valid while the transfer function's
/// revision and the sample distance are unchanged.
struct Classified {
    key: (u64, u64),
    sat: OpacitySat,
    nodes: NodeVisibility,
}

/// Bytes of every acceleration structure (for BENCHMARKS.md).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct MemoryReport {
    pub volume_samples: usize,
    pub min_max_octree: usize,
    pub node_visibility: usize,
    pub opacity_sat: usize,
    pub invisibility_cache: usize,
    /// One per worker while a frame renders.
    pub gradient_cache_per_worker: usize,
    pub block_lists: usize,
}

/// A renderer holding one volume in one layout, with its thread pool.
pub struct Renderer {
    info: VolumeInfo,
    storage: Storage,
    pool: Pool,
    traversal: Traversal,
    /// Kernel level for block-wise marching (ray-by-ray is always scalar).
    isa: Isa,
    /// Frames are rendered one at a time: every frame uses all workers with
    /// barriers sized to the pool, so two concurrent frames would deadlock.
    /// Callers on several threads (the server) simply queue here.
    frame_lock: std::sync::Mutex<()>,
}

impl Renderer {
    /// Copies `volume` into `layout`; threads as detected.
    pub fn new(volume: &Volume, layout: LayoutChoice) -> Self {
        Self::with_parallelism(volume, layout, Parallelism::detect(), Traversal::Auto).expect("detected parallelism is valid")
    }

    /// Copies `volume` into `layout` with an explicit thread layout and traversal.
    pub fn with_parallelism(volume: &Volume, layout: LayoutChoice, par: Parallelism, traversal: Traversal) -> Result<Self, ParallelError> {
        Self::build(VolumeInfo::of(volume), Source::Borrowed(volume), layout, par, traversal)
    }

    /// Like [`Self::with_parallelism`], but moves the volume's samples into
    /// the layout (peak memory one volume plus one slab of bricks).
    pub fn from_volume(volume: Volume, layout: LayoutChoice, par: Parallelism, traversal: Traversal) -> Result<Self, ParallelError> {
        Self::build(VolumeInfo::of(&volume), Source::Owned(volume), layout, par, traversal)
    }

    fn build(
        info: VolumeInfo,
        volume: Source,
        layout: LayoutChoice,
        par: Parallelism,
        traversal: Traversal,
    ) -> Result<Self, ParallelError> {
        let storage = match layout {
            LayoutChoice::Linear => Storage::Linear(match volume {
                Source::Borrowed(v) => LinearLayout::new(v),
                Source::Owned(v) => LinearLayout::from_volume(v),
            }),
            LayoutChoice::Bricked(shape) => {
                let b = match volume {
                    Source::Borrowed(v) => BrickedLayout::new(v, shape),
                    Source::Owned(v) => BrickedLayout::from_volume(v, shape),
                };
                let lists = BlockLists::new(b.bricks());
                let accel = Accel {
                    octree: MinMaxOctree::build(&b),
                    cells: InvisibilityCache::new(b.samples().len()),
                    classified: std::sync::Mutex::new(None),
                };
                Storage::Bricked(b, lists, accel)
            }
        };
        Ok(Renderer {
            info,
            storage,
            pool: Pool::new(par)?,
            traversal,
            isa: Isa::selected(),
            frame_lock: std::sync::Mutex::new(()),
        })
    }

    pub fn info(&self) -> &VolumeInfo {
        &self.info
    }

    pub fn parallelism(&self) -> Parallelism {
        self.pool.parallelism()
    }

    /// The kernel level block-wise frames use (default [`Isa::selected`]).
    pub fn isa(&self) -> Isa {
        self.isa
    }

    /// Chooses the kernel level; every level gives the same image.
    pub fn set_isa(&mut self, isa: Isa) -> Result<(), UnsupportedIsa> {
        if !isa.supported() {
            return Err(UnsupportedIsa(isa));
        }
        self.isa = isa;
        Ok(())
    }

    /// Bytes of sample storage (padding included).
    pub fn layout_bytes(&self) -> usize {
        match &self.storage {
            Storage::Linear(l) => l.size_bytes(),
            Storage::Bricked(b, ..) => b.size_bytes(),
        }
    }

    /// Bytes of the volume and of every acceleration structure.
    pub fn memory_report(&self) -> MemoryReport {
        match &self.storage {
            Storage::Linear(l) => MemoryReport {
                volume_samples: l.size_bytes(),
                ..Default::default()
            },
            Storage::Bricked(b, lists, accel) => {
                let c = accel.classified.lock().unwrap_or_else(|e| e.into_inner());
                MemoryReport {
                    volume_samples: b.size_bytes(),
                    min_max_octree: accel.octree.size_bytes(),
                    node_visibility: c.as_ref().map_or(0, |c| c.nodes.size_bytes()),
                    opacity_sat: c.as_ref().map_or(0, |c| c.sat.size_bytes()),
                    invisibility_cache: accel.cells.size_bytes(),
                    gradient_cache_per_worker: BlockGradientCache::new(b.shape().dims()).size_bytes(),
                    block_lists: lists.size_bytes(),
                }
            }
        }
    }

    /// Cells currently in the invisibility cache.
    pub fn invisible_cells(&self) -> u64 {
        match &self.storage {
            Storage::Bricked(_, _, accel) => accel.cells.count(),
            Storage::Linear(_) => 0,
        }
    }

    /// The bricked layout, when this renderer uses one.
    pub fn bricked(&self) -> Option<&BrickedLayout> {
        match &self.storage {
            Storage::Bricked(b, ..) => Some(b),
            Storage::Linear(_) => None,
        }
    }

    /// The bare trilinear-fetch loop at level `isa` over every sample of
    /// this view's rays (no classification, skipping or compositing), on all
    /// workers: `(samples, seconds, checksum)`. For benchmarks: the floor the
    /// full pipeline's cost per sample is compared with.
    pub fn fetch_loop(&self, tf: &TransferFunction, settings: &RenderSettings, isa: Isa) -> Result<(u64, f64, f64), RenderError> {
        use rayon::prelude::*;
        if !isa.supported() {
            return Err(RenderError::Unsupported(UnsupportedIsa(isa).to_string()));
        }
        let frame = Frame::new(&self.info, tf, settings)?;
        let Storage::Bricked(b, ..) = &self.storage else {
            return Err(RenderError::Unsupported("the fetch loop needs the bricked layout".into()));
        };
        let skip = Skip::OFF;
        let Some(pk) = Packet::new(b, &frame, &skip) else {
            return Err(RenderError::Unsupported("volume too large for 32-bit lane addresses".into()));
        };
        // The lane token (`None`: the scalar loop); `isa` is supported (checked above).
        let level = isa.level();
        let (w, h) = (frame.rays.width(), frame.rays.height());
        let _one_frame_at_a_time = self.frame_lock.lock().unwrap_or_else(|e| e.into_inner());
        // Rays first (not timed), then the loop.
        let rays: Vec<Vec<crate::ray::Ray>> = self.pool.install(|| {
            (0..h)
                .into_par_iter()
                .map(|py| (0..w).map(|px| frame.rays.ray(px, py)).collect())
                .collect()
        });
        let t = std::time::Instant::now();
        let (n, sum) = self.pool.install(|| {
            rays.par_iter()
                .map(|row| packet::fetch_loop_at(level, &pk, &mut row.iter().copied()))
                .reduce(|| (0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1))
        });
        Ok((n, t.elapsed().as_secs_f64(), sum))
    }

    /// Renders one frame.
    pub fn render(&self, tf: &TransferFunction, settings: &RenderSettings) -> Result<Image, RenderError> {
        Ok(self.render_with_stats(tf, settings)?.0)
    }

    /// Renders one frame and counts its work.
    pub fn render_with_stats(&self, tf: &TransferFunction, settings: &RenderSettings) -> Result<(Image, FrameStats), RenderError> {
        let frame = Frame::new(&self.info, tf, settings)?;
        // A poisoned lock only means another frame panicked; this one starts afresh.
        let _one_frame_at_a_time = self.frame_lock.lock().unwrap_or_else(|e| e.into_inner());
        let stats = FrameStats::default();
        let image = match &self.storage {
            Storage::Linear(l) => self.render_rays(l, &frame, &stats, &Skip::OFF, &Setup { entry: None }),
            Storage::Bricked(b, lists, accel) => {
                let mut classified = accel.classified.lock().unwrap_or_else(|e| e.into_inner());
                let key = (tf.revision(), frame.sample_distance_mm.to_bits());
                if classified.as_ref().map(|c| c.key) != Some(key) {
                    // The classification changed: reclassify nodes, forget invisible cells (§5.3).
                    let sat = OpacitySat::new(&frame.table);
                    let nodes = NodeVisibility::classify(&accel.octree, &sat, b.brick_count());
                    accel.cells.clear();
                    *classified = Some(Classified { key, sat, nodes });
                }
                let c = classified.as_ref().expect("just set");
                let skip = skip_for(&frame, b, &accel.octree, c, &accel.cells);
                let entry = match (frame.accel.entry_points, skip.nodes, frame.rays.ortho_basis()) {
                    (true, Some((nodes, lo, hi)), Some(basis)) => {
                        let (w, h) = (frame.rays.width(), frame.rays.height());
                        self.pool
                            .install(|| entry::build(&basis, w, h, b.shape().dims(), b.bricks(), nodes, (lo, hi)))
                    }
                    _ => None,
                };
                let setup = Setup { entry: entry.as_ref() };
                match self.traversal {
                    Traversal::RayByRay => self.render_rays(b, &frame, &stats, &skip, &setup),
                    Traversal::Auto | Traversal::BlockWise => {
                        let order = self.block_order(b, lists, &frame);
                        self.render_blocks(b, &order, &frame, &stats, &skip, &setup)
                    }
                }
            }
        };
        Ok((image, stats))
    }

    /// The block lists of this frame's view.
    fn block_order<'a>(&self, b: &BrickedLayout, lists: &'a BlockLists, frame: &Frame) -> std::borrow::Cow<'a, BlockOrder> {
        let cam = frame.rays.camera();
        let voxel_from_world = self.info.geometry.voxel_from_world();
        match cam.projection {
            Projection::Orthographic => {
                let d = voxel_from_world.apply_vec(cam.direction()).to_f32();
                std::borrow::Cow::Borrowed(lists.octant(d))
            }
            Projection::Perspective => {
                let eye: Point3 = voxel_from_world.apply_point(cam.position);
                std::borrow::Cow::Owned(lists.perspective(eye.to_vec(), b.shape().log2()))
            }
        }
    }

    fn render_rays<L: VoxelLayout>(&self, layout: &L, frame: &Frame, stats: &FrameStats, skip: &Skip, setup: &Setup) -> Image {
        match frame.accel.gradient_cache {
            GradientCache::None => self.render_rays_with(layout, frame, stats, skip, setup, || NoGradientCache),
            // Without blocks there is no block cache: per cell is the best.
            _ => self.render_rays_with(layout, frame, stats, skip, setup, CellGradientCache::default),
        }
    }

    fn render_rays_with<L: VoxelLayout, G: Gradients>(
        &self,
        layout: &L,
        frame: &Frame,
        stats: &FrameStats,
        skip: &Skip,
        setup: &Setup,
        make: impl Fn() -> G + Sync,
    ) -> Image {
        use rayon::prelude::*;
        let (w, h) = (frame.rays.width(), frame.rays.height());
        let mut image = Image::new(w, h);
        self.pool.install(|| {
            image.pixels.par_chunks_mut(w).enumerate().for_each(|(py, row)| {
                let mut samples = 0u64;
                let mut grads = make();
                for (px, out) in row.iter_mut().enumerate() {
                    let mut s = setup.state(frame, px, py, w);
                    grads.start_ray();
                    march(layout, frame, &mut s, &Unbounded, skip, &mut grads, &mut samples);
                    *out = composite::finish(s.acc, frame.blend, &frame.table);
                }
                stats.add_samples(samples);
            })
        });
        image
    }

    fn render_blocks(
        &self,
        layout: &BrickedLayout,
        order: &BlockOrder,
        frame: &Frame,
        stats: &FrameStats,
        skip: &Skip,
        setup: &Setup,
    ) -> Image {
        let brick = layout.shape().dims();
        match frame.accel.gradient_cache {
            GradientCache::None => self.render_blocks_with(layout, order, frame, stats, skip, setup, || NoGradientCache),
            GradientCache::Cell => self.render_blocks_with(layout, order, frame, stats, skip, setup, CellGradientCache::default),
            GradientCache::Block => self.render_blocks_with(layout, order, frame, stats, skip, setup, || BlockGradientCache::new(brick)),
        }
    }

    fn render_blocks_with<G: Gradients>(
        &self,
        layout: &BrickedLayout,
        order: &BlockOrder,
        frame: &Frame,
        stats: &FrameStats,
        skip: &Skip,
        setup: &Setup,
        make: impl Fn() -> G + Sync,
    ) -> Image {
        let par = self.pool.parallelism();
        let workers = par.workers();
        let (w, h) = (frame.rays.width(), frame.rays.height());
        let mut image = Image::new(w, h);
        let sink = PixelSink::new(&mut image.pixels);
        let queues = RayQueues::new(layout.brick_count(), workers);
        let sync = PassSync::new(order.lists.len(), par);
        let dims = layout.dims();
        let log2 = layout.shape().log2();
        let blocks = layout.bricks();
        let origin_of = |b: usize| {
            let bc = [b % blocks[0], (b / blocks[0]) % blocks[1], b / (blocks[0] * blocks[1])];
            [0, 1, 2].map(|a| bc[a] << log2[a])
        };
        // The lane token, obtained once per frame (`None` for the scalar kernel).
        let packet = self.isa.level().and_then(|level| Some((level, Packet::new(layout, frame, skip)?)));
        // The scalar kernel on one ray from block `current` until it is done
        // or queued for a later pass.
        // The gradient cache is left on `start` (the block being processed).
        let march_scalar = |mut s: RayState, start: usize, pass: usize, wk_index: usize, grads: &mut G, samples: &mut u64| {
            grads.start_ray();
            let mut current = start;
            loop {
                let bound = InBlock { log2, blocks, current };
                match march(layout, frame, &mut s, &bound, skip, grads, samples) {
                    Exit::Done => {
                        // SAFETY: each pixel has one ray, finished once.
                        unsafe { sink.write(s.pixel as usize, composite::finish(s.acc, frame.blend, &frame.table)) };
                        break;
                    }
                    Exit::Left(next) if order.order[next] as usize > pass => {
                        // SAFETY: `next` is in a later pass; own list.
                        unsafe { queues.push(next, wk_index, s) };
                        break;
                    }
                    // Rounding stepped against the order: keep marching here.
                    Exit::Left(next) => {
                        current = next;
                        grads.enter_block(origin_of(next));
                    }
                }
            }
            if current != start {
                // Later rays of `start` must not read another block's gradients.
                grads.enter_block(origin_of(start));
            }
        };
        self.pool.run(|wk| {
            let mut samples = 0u64;
            let mut grads = make();
            // Rays that stepped into an earlier pass's block (rounding): the
            // scalar kernel finishes them after the block.
            let mut strays: Vec<(RayState, usize)> = Vec::new();
            // Ray setup: interleaved rows; each ray joins the list of the
            // block holding its first sample.
            for py in (wk.index..h).step_by(workers) {
                for px in 0..w {
                    if setup.misses(py * w + px) {
                        continue; // nothing visible on this pixel: no ray to set up
                    }
                    let s = setup.state(frame, px, py, w);
                    if s.m >= s.ray.count {
                        continue;
                    }
                    let p = s.ray.position(s.m);
                    let b = layout.brick_of(locate(p[0], dims[0]).0, locate(p[1], dims[1]).0, locate(p[2], dims[2]).0);
                    // SAFETY: setup pass; each worker pushes to its own lists only,
                    // nobody reads until the barrier below.
                    unsafe { queues.push(b, wk.index, s) };
                }
            }
            sync.all.wait();
            for (pass, list) in order.lists.iter().enumerate() {
                loop {
                    let idx = sync.next_block(pass, wk, par.smt);
                    if idx >= list.len() {
                        break;
                    }
                    let block = list[idx] as usize;
                    grads.enter_block(origin_of(block));
                    // This lane's share of the block's rays: chunks of SMT_CHUNK round robin.
                    let mut r = 0usize;
                    let mut mine = (0..workers)
                        // SAFETY: `block` is in the current pass and was drawn
                        // by this core only; pushes go to later passes.
                        .flat_map(|src| unsafe { queues.list(block, src) }.iter())
                        .filter(|_| {
                            let take = (r / SMT_CHUNK) % par.smt == wk.lane;
                            r += 1;
                            take
                        })
                        .copied();
                    match &packet {
                        Some((level, pk)) => {
                            let mut out = |s: RayState, exit: Exit| match exit {
                                // SAFETY: each pixel has one ray, finished once.
                                Exit::Done => unsafe { sink.write(s.pixel as usize, composite::finish(s.acc, frame.blend, &frame.table)) },
                                // SAFETY: `next` is in a later pass; own list.
                                Exit::Left(next) if order.order[next] as usize > pass => unsafe { queues.push(next, wk.index, s) },
                                Exit::Left(next) => strays.push((s, next)),
                            };
                            packet::march_block_at(*level, pk, block, &mut mine, &mut grads, &mut samples, &mut out);
                            for (s, next) in strays.drain(..) {
                                grads.enter_block(origin_of(next));
                                march_scalar(s, next, pass, wk.index, &mut grads, &mut samples);
                            }
                        }
                        None => {
                            for s in mine {
                                march_scalar(s, block, pass, wk.index, &mut grads, &mut samples);
                            }
                        }
                    }
                    sync.core_barriers[wk.core].wait();
                    if wk.lane == 0 {
                        // SAFETY: every lane of this core is past the block.
                        unsafe { queues.clear(block) };
                    }
                }
                sync.all.wait();
            }
            stats.add_samples(samples);
        });
        image
    }
}

/// A kernel level this CPU cannot run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("this CPU does not support the {0} kernel (supported: {list})", list = supported_list())]
pub struct UnsupportedIsa(pub Isa);

fn supported_list() -> String {
    Isa::available().iter().map(|i| i.name()).collect::<Vec<_>>().join(", ")
}

/// Work counted during one frame (outside the per-sample loop: each worker
/// sums locally and adds once).
#[derive(Debug, Default)]
pub struct FrameStats {
    samples: std::sync::atomic::AtomicU64,
}

impl FrameStats {
    fn add_samples(&self, n: u64) {
        self.samples.fetch_add(n, std::sync::atomic::Ordering::Relaxed);
    }
    /// Samples resampled and classified, over all rays (skipped samples are not counted).
    pub fn samples(&self) -> u64 {
        self.samples.load(std::sync::atomic::Ordering::Relaxed)
    }
}

/// The skipping context of a frame.
fn skip_for<'a>(frame: &Frame, b: &BrickedLayout, octree: &MinMaxOctree, c: &'a Classified, cells: &'a InvisibilityCache) -> Skip<'a> {
    let a = frame.accel;
    // Skipping is exact only for compositing (projections read every sample).
    if frame.blend != crate::composite::BlendMode::Composite {
        return Skip::OFF;
    }
    let depth = octree.depth();
    let levels = match (a.skip_blocks, a.skip_octree) {
        (true, true) => Some((0, depth)),
        (true, false) => Some((0, 0)),
        (false, true) if depth > 0 => Some((1, depth)),
        _ => None,
    };
    Skip {
        nodes: levels.map(|(lo, hi)| (&c.nodes, lo, hi)),
        cells: a.invisibility_cache.then_some(cells),
        sat: Some(&c.sat),
        log2: b.shape().log2(),
        blocks: b.bricks(),
    }
}

/// How rays start: at sample 0, or at their entry point.
struct Setup<'a> {
    entry: Option<&'a EntryPoints>,
}

impl Setup<'_> {
    /// Whether the entry-point buffer says pixel `i`'s ray meets no visible
    /// node (its state would start at `m = count`), so it needn't be set up.
    #[inline]
    fn misses(&self, i: usize) -> bool {
        self.entry.is_some_and(|e| !e.t[i].is_finite())
    }

    /// The initial state of pixel (px, py)'s ray.
    #[inline]
    fn state(&self, frame: &Frame, px: usize, py: usize, w: usize) -> RayState {
        let (ray, t0) = frame.rays.ray_with_t0(px, py);
        let m = match self.entry {
            None => 0,
            Some(e) => {
                // The entry parameter is conservative (never behind a visible
                // sample); one more sample of slack costs nothing.
                let te = e.t[py * w + px] as f64;
                if te.is_finite() {
                    ((te - t0).ceil() - 1.0).clamp(0.0, ray.count as f64) as u32
                } else {
                    ray.count
                }
            }
        };
        RayState {
            ray,
            m,
            pixel: (py * w + px) as u32,
            acc: composite::initial(frame.blend),
        }
    }
}

/// Shared write access to the image, one pixel per ray.
struct PixelSink {
    ptr: *mut [f32; 4],
    len: usize,
}

// SAFETY: writes go to distinct pixels (one ray per pixel, finished once),
// and the image outlives the frame's `Pool::run`.
unsafe impl Sync for PixelSink {}
unsafe impl Send for PixelSink {}

impl PixelSink {
    fn new(pixels: &mut [[f32; 4]]) -> Self {
        PixelSink {
            ptr: pixels.as_mut_ptr(),
            len: pixels.len(),
        }
    }
    /// # Safety
    /// No other thread writes pixel `i` during the frame.
    #[inline]
    unsafe fn write(&self, i: usize, v: [f32; 4]) {
        assert!(i < self.len);
        // SAFETY: in bounds (checked) and exclusive by the contract.
        unsafe { self.ptr.add(i).write(v) }
    }
}
