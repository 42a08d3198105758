//! The fast renderer: the reference's arithmetic over a chosen layout and
//! traversal, on a persistent SMP × SMT pool.
//!
//! `Renderer` owns the volume's samples in the layout it was built with (the
//! caller may drop its `Volume` afterwards), the precomputed octant block
//! lists and the thread pool, and renders frames from [`RenderSettings`].
//! * [`Traversal::RayByRay`]: each ray from entry to exit (rows shared among
//!   the workers); on the linear layout it is the paper's "common raycaster".
//! * [`Traversal::BlockWise`] (bricked layout only, the default): §3.3's
//!   thrashless traversal with §4's per-(block, worker) ray lists. The
//!   scheduler ([`crate::scheduler`]) runs that frame; this file only says
//!   how a ray starts and how one block's rays march (`BlockWise`).
//!
//! Every combination gives the reference image bit for bit: each ray takes
//! the same samples in the same order with the same arithmetic, whichever
//! thread takes them and in whichever block order.
//! [`Renderer::trace_pixel`] (`trace`) walks one ray through the same
//! preparation and kernel and lists what it did (`--debug-pixel`).

mod trace;

pub use trace::PixelTrace;

use crate::camera::Projection;
use crate::composite;
use crate::kernel::packet::{self, Packet};
use crate::kernel::{
    march, BlockGradientCache, CellGradientCache, Exit, Gradients, InBlock, MarchCtx, NoGradientCache, NoTrace, RayState, Skip, Unbounded,
};
use crate::math::Point3;
use crate::memory::OutOfMemory;
use crate::ray::{locate, OrthoBasis};
use crate::render::{Frame, Image, RenderError, RenderSettings, VolumeInfo};
use crate::scheduler::{BlockMarcher, ParallelError, Parallelism, Pool};
use crate::simd::{Isa, Level};
use crate::skip::entry::{self, EntryPoints, Templates};
use crate::skip::{GradientCache, InvisibilityCache, NodeVisibility};
use crate::transfer::visibility::OpacitySat;
use crate::transfer::TransferFunction;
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
    /// Entry-point templates of the latest views, most recent first
    /// ([`TEMPLATE_SETS`] at most): the strips of one frame and the frames
    /// of a view that does not move reuse them.
    templates: std::sync::Mutex<Vec<std::sync::Arc<Templates>>>,
}

/// Template sets kept (a still rendered in strips, and the frames of other
/// tabs' views between its strips).
const TEMPLATE_SETS: usize = 4;
/// Bytes of the sets kept, at most (the templates grow with the pixels a
/// brick covers: a view zoomed far in may need more, and is not kept).
const MAX_KEPT_TEMPLATE_BYTES: usize = 32 << 20;

/// How a renderer is built: one struct, so front ends fill it in one place.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RendererOptions {
    pub layout: LayoutChoice,
    pub parallelism: Parallelism,
    pub traversal: Traversal,
    /// Kernel level for block-wise marching (ray-by-ray is always scalar);
    /// must be [`Isa::supported`].
    pub isa: Isa,
}

impl Default for RendererOptions {
    /// Bricked (32³), block-wise, threads as detected, the best kernel level.
    fn default() -> Self {
        RendererOptions {
            layout: LayoutChoice::Bricked(BrickShape::DEFAULT),
            parallelism: Parallelism::detect(),
            traversal: Traversal::Auto,
            isa: Isa::selected(),
        }
    }
}

/// Why a renderer could not be built.
#[derive(Debug, PartialEq, thiserror::Error)]
pub enum RendererError {
    #[error(transparent)]
    Parallelism(#[from] ParallelError),
    #[error(transparent)]
    Isa(#[from] UnsupportedIsa),
    /// The bricks or their §5 structures could not be allocated.
    #[error(transparent)]
    OutOfMemory(#[from] OutOfMemory),
}

impl Renderer {
    /// Copies `volume` into `layout`; every other option the default.
    /// Panics when the bricks cannot be allocated (the detected parallelism
    /// and the selected kernel level are always valid): for volumes a user
    /// chooses, [`Self::with_options`] returns that as an error.
    pub fn new(volume: &Volume, layout: LayoutChoice) -> Self {
        let options = RendererOptions {
            layout,
            ..Default::default()
        };
        Self::with_options(volume, options).unwrap_or_else(|e| panic!("{e}"))
    }

    /// Copies `volume` into the layout `options` ask for.
    pub fn with_options(volume: &Volume, options: RendererOptions) -> Result<Self, RendererError> {
        Self::build(VolumeInfo::of(volume), Source::Borrowed(volume), options)
    }

    /// Like [`Self::with_options`], but moves the volume's samples into the
    /// layout (peak memory one volume plus one slab of bricks).
    pub fn from_volume(volume: Volume, options: RendererOptions) -> Result<Self, RendererError> {
        Self::build(VolumeInfo::of(&volume), Source::Owned(volume), options)
    }

    fn build(info: VolumeInfo, volume: Source, options: RendererOptions) -> Result<Self, RendererError> {
        check_isa(options.isa)?;
        // The threads first: a failure should not cost a bricking pass.
        let pool = Pool::new(options.parallelism)?;
        // Bricking and the octree run on this renderer's threads, never on
        // rayon's global pool (process-global state, dead in a forked child).
        let storage = pool.install(|| Self::storage(&info, volume, options.layout))?;
        Ok(Renderer {
            info,
            storage,
            pool,
            traversal: options.traversal,
            isa: options.isa,
            frame_lock: std::sync::Mutex::new(()),
            templates: std::sync::Mutex::new(Vec::new()),
        })
    }

    /// The layout and, for bricks, the block lists and acceleration structures.
    fn storage(info: &VolumeInfo, volume: Source, layout: LayoutChoice) -> Result<Storage, RendererError> {
        Ok(match layout {
            LayoutChoice::Linear => Storage::Linear(match volume {
                Source::Borrowed(v) => LinearLayout::new(v),
                Source::Owned(v) => LinearLayout::from_volume(v),
            }),
            LayoutChoice::Bricked(shape) => {
                // No brick larger than the padded volume (issue 14: --brick 4096 aborted).
                let shape = shape.clamped_to(info.dims);
                let b = match volume {
                    Source::Borrowed(v) => BrickedLayout::new(v, shape)?,
                    Source::Owned(v) => BrickedLayout::from_volume(v, shape)?,
                };
                let lists = BlockLists::new(b.bricks());
                let accel = Accel {
                    octree: MinMaxOctree::build(&b)?,
                    cells: InvisibilityCache::new(b.samples().len())?,
                    classified: std::sync::Mutex::new(None),
                };
                Storage::Bricked(b, lists, accel)
            }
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

    /// Changes the kernel level (the one option that may change after
    /// construction: benchmarks compare levels on one bricked volume);
    /// every level gives the same image.
    pub fn set_isa(&mut self, isa: Isa) -> Result<(), UnsupportedIsa> {
        check_isa(isa)?;
        self.isa = isa;
        Ok(())
    }

    /// The options this renderer was built with (with the current kernel level).
    pub fn options(&self) -> RendererOptions {
        RendererOptions {
            layout: match &self.storage {
                Storage::Linear(_) => LayoutChoice::Linear,
                Storage::Bricked(b, ..) => LayoutChoice::Bricked(b.shape()),
            },
            parallelism: self.pool.parallelism(),
            traversal: self.traversal,
            isa: self.isa,
        }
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
                    // Built only when it is used (see `block_cache_fits`).
                    gradient_cache_per_worker: if block_cache_fits(b.shape().dims()) {
                        BlockGradientCache::new(b.shape().dims()).size_bytes()
                    } else {
                        0
                    },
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
        if let Err(e) = check_isa(isa) {
            return Err(RenderError::Unsupported(e.to_string()));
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
        self.render_rows_with_stats(tf, settings, 0..settings.height)
    }

    /// Renders rows `rows` of the frame: a `settings.width` × `rows.len()`
    /// image, bit for bit those rows of [`Self::render`]'s (every ray is the
    /// same ray). A large frame rendered in strips lets other frames take
    /// the renderer between them (the viewer's stills).
    pub fn render_rows(
        &self,
        tf: &TransferFunction,
        settings: &RenderSettings,
        rows: std::ops::Range<usize>,
    ) -> Result<Image, RenderError> {
        Ok(self.render_rows_with_stats(tf, settings, rows)?.0)
    }

    /// Part `part` of the frame ([`crate::sortlast`]): every pixel is its
    /// ray's accumulator over the part's samples, unfinished, for
    /// [`sortlast::composite`](crate::sortlast::composite) with the other
    /// parts in [`Partition::order`](crate::sortlast::Partition::order)
    /// and then [`sortlast::finish`](crate::sortlast::finish).
    pub fn render_part(
        &self,
        tf: &TransferFunction,
        settings: &RenderSettings,
        part: &crate::sortlast::Part,
    ) -> Result<(Image, FrameStats), RenderError> {
        if part.dims != self.info.dims {
            return Err(RenderError::BadPart(part.dims, self.info.dims));
        }
        let mut frame = Frame::new(&self.info, tf, settings)?;
        frame.part = Some(*part);
        frame.accumulators = true;
        self.render_frame(frame, tf)
    }

    /// One weight per brick for [`Partition::kd`](crate::sortlast::Partition::kd):
    /// 1 where the brick holds a value visible under `tf` at `settings`'
    /// sample distance, else 0 (all 0 for the linear layout).
    pub fn brick_weights(&self, tf: &TransferFunction, settings: &RenderSettings) -> Result<Vec<u64>, RenderError> {
        let Storage::Bricked(b, _, accel) = &self.storage else {
            let grid = crate::volume::BrickGrid::new(self.info.dims, BrickShape::DEFAULT);
            return Ok(vec![0; grid.count()]);
        };
        let frame = Frame::new(&self.info, tf, settings)?;
        let sat = OpacitySat::new(&frame.table);
        Ok((0..b.brick_count())
            .map(|block| {
                let [lo, hi] = accel.octree.range(block, 0);
                sat.any_visible(lo, hi) as u64
            })
            .collect())
    }

    fn render_rows_with_stats(
        &self,
        tf: &TransferFunction,
        settings: &RenderSettings,
        rows: std::ops::Range<usize>,
    ) -> Result<(Image, FrameStats), RenderError> {
        let mut frame = Frame::new(&self.info, tf, settings)?;
        let h = settings.height;
        frame.rays = frame.rays.with_rows(rows.clone()).ok_or(RenderError::BadRows(rows, h))?;
        self.render_frame(frame, tf)
    }

    fn render_frame(&self, frame: Frame, tf: &TransferFunction) -> Result<(Image, FrameStats), RenderError> {
        // Fallible, before any work (issue 14: --size 16384x16384 aborted).
        let mut image = Image::try_new(frame.rays.width(), frame.rays.height())?;
        // A poisoned lock only means another frame panicked; this one starts afresh.
        let _one_frame_at_a_time = self.frame_lock.lock().unwrap_or_else(|e| e.into_inner());
        let stats = FrameStats::default();
        self.prepare(&frame, tf, |p| {
            match p {
                Prepared::Linear(l) => self.render_rays(l, &frame, &stats, &Skip::OFF, &Setup { entry: None }, &mut image),
                Prepared::Bricked {
                    layout,
                    lists,
                    skip,
                    setup,
                } => match self.traversal {
                    Traversal::RayByRay => self.render_rays(layout, &frame, &stats, &skip, &setup, &mut image),
                    Traversal::Auto | Traversal::BlockWise => {
                        let order = self.block_order(layout, lists, &frame);
                        self.render_blocks(layout, &order, &frame, &stats, &skip, &setup, &mut image)?;
                    }
                },
            }
            Ok(())
        })?;
        Ok((image, stats))
    }

    /// Calls `f` with this renderer's storage made ready for `frame`: for
    /// bricks, the classification of the nodes (redone when the transfer
    /// function or sample distance changed, §5.2–5.3), the skipping
    /// structures and the entry points (§5.1). Callers hold `frame_lock`.
    fn prepare<R>(
        &self,
        frame: &Frame,
        tf: &TransferFunction,
        f: impl FnOnce(Prepared<'_>) -> Result<R, RenderError>,
    ) -> Result<R, RenderError> {
        let (b, lists, accel) = match &self.storage {
            Storage::Linear(l) => return f(Prepared::Linear(l)),
            Storage::Bricked(b, lists, accel) => (b, lists, accel),
        };
        let mut classified = accel.classified.lock().unwrap_or_else(|e| e.into_inner());
        let key = (tf.revision(), frame.sample_distance_mm.to_bits());
        if classified.as_ref().map(|c| c.key) != Some(key) {
            // The classification changed: reclassify nodes, forget invisible cells (§5.3).
            let sat = OpacitySat::new(&frame.table);
            let nodes = self.pool.install(|| {
                accel.cells.clear();
                NodeVisibility::classify(&accel.octree, &sat, b.brick_count())
            })?;
            *classified = Some(Classified { key, sat, nodes });
        }
        let c = classified.as_ref().expect("just set");
        let skip = skip_for(frame, b, &accel.octree, c, &accel.cells);
        let entry = match (frame.accel.entry_points, skip.nodes, frame.rays.ortho_basis()) {
            (true, Some((nodes, lo, hi)), Some(basis)) => self.templates(&basis, b, hi).and_then(|t| {
                let (w, rows) = (frame.rays.width(), (frame.rays.first_row(), frame.rays.height()));
                self.pool.install(|| entry::build(&t, &basis, w, rows, b.grid(), nodes, (lo, hi)))
            }),
            _ => None,
        };
        let setup = Setup { entry: entry.as_ref() };
        f(Prepared::Bricked {
            layout: b,
            lists,
            skip,
            setup,
        })
    }

    /// The entry-point templates of `basis` down to level `fine`: kept ones,
    /// or made (and kept, within [`MAX_KEPT_TEMPLATE_BYTES`]). `None`: the
    /// view has none (a node would cover too many pixels).
    fn templates(&self, basis: &OrthoBasis, b: &BrickedLayout, fine: u32) -> Option<std::sync::Arc<Templates>> {
        let mut kept = self.templates.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(i) = kept.iter().position(|t| t.fit(basis, fine)) {
            let t = kept.remove(i);
            kept.insert(0, t.clone());
            return Some(t);
        }
        let t = std::sync::Arc::new(Templates::new(basis, b.grid(), fine)?);
        kept.insert(0, t.clone());
        kept.truncate(TEMPLATE_SETS);
        // The oldest go first, the newest too when it is larger by itself.
        while kept.iter().map(|t| t.bytes()).sum::<usize>() > MAX_KEPT_TEMPLATE_BYTES {
            kept.pop();
        }
        Some(t)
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

    fn render_rays<L: VoxelLayout>(&self, layout: &L, frame: &Frame, stats: &FrameStats, skip: &Skip, setup: &Setup, image: &mut Image) {
        match frame.accel.gradient_cache {
            GradientCache::None => self.render_rays_with(layout, frame, stats, skip, setup, || NoGradientCache, image),
            // Without blocks there is no block cache: per cell is the best.
            _ => self.render_rays_with(layout, frame, stats, skip, setup, CellGradientCache::default, image),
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
        image: &mut Image,
    ) {
        use rayon::prelude::*;
        let w = image.width;
        self.pool.install(|| {
            image.pixels.par_chunks_mut(w).enumerate().for_each(|(py, row)| {
                let mut samples = 0u64;
                let mut grads = make();
                for (px, out) in row.iter_mut().enumerate() {
                    let mut s = setup.state(frame, px, py, w);
                    grads.start_ray();
                    let cx = MarchCtx {
                        skip,
                        grads: &mut grads,
                        processed: &mut samples,
                        trace: &mut NoTrace,
                    };
                    march(layout, frame, &mut s, &Unbounded, cx);
                    *out = frame.pixel(s.acc);
                }
                stats.add_samples(samples);
            })
        });
    }

    fn render_blocks(
        &self,
        layout: &BrickedLayout,
        order: &BlockOrder,
        frame: &Frame,
        stats: &FrameStats,
        skip: &Skip,
        setup: &Setup,
        image: &mut Image,
    ) -> Result<(), OutOfMemory> {
        let brick = layout.shape().dims();
        match frame.accel.gradient_cache {
            GradientCache::None => self.render_blocks_with(layout, order, frame, stats, skip, setup, || NoGradientCache, image),
            GradientCache::Block if block_cache_fits(brick) => {
                self.render_blocks_with(layout, order, frame, stats, skip, setup, || BlockGradientCache::new(brick), image)
            }
            // A brick too large for a per-worker block cache (issue 14: --brick
            // 1024 took 2.3 GB) caches per cell: the same image, bounded memory.
            GradientCache::Cell | GradientCache::Block => {
                self.render_blocks_with(layout, order, frame, stats, skip, setup, CellGradientCache::default, image)
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn render_blocks_with<G: Gradients>(
        &self,
        layout: &BrickedLayout,
        order: &BlockOrder,
        frame: &Frame,
        stats: &FrameStats,
        skip: &Skip,
        setup: &Setup,
        make: impl Fn() -> G + Sync,
        image: &mut Image,
    ) -> Result<(), OutOfMemory> {
        // The lane token, obtained once per frame (`None` for the scalar
        // kernel). Nearest-neighbour frames run the scalar kernel at every
        // level: a lane instance per interpolation would double the packet
        // kernel's instances, and a per-sample test cost the linear lanes
        // 0.3–1.2 % of their instructions (BENCHMARKS.md).
        let packet = match frame.nearest {
            true => None,
            false => self.isa.level().and_then(|level| Some((level, Packet::new(layout, frame, skip)?))),
        };
        let marcher = BlockWise {
            layout,
            frame,
            skip,
            setup,
            packet,
            make,
            stats,
        };
        self.pool.march_blocks(order, image.width, &mut image.pixels, &marcher)
    }
}

/// A kernel level this CPU cannot run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("this CPU does not support the {0} kernel (supported: {list})", list = supported_list())]
pub struct UnsupportedIsa(pub Isa);

fn check_isa(isa: Isa) -> Result<(), UnsupportedIsa> {
    if isa.supported() {
        Ok(())
    } else {
        Err(UnsupportedIsa(isa))
    }
}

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
        grid: *b.grid(),
    }
}

/// The renderer's storage made ready for one frame ([`Renderer::prepare`]).
enum Prepared<'a> {
    Linear(&'a LinearLayout),
    Bricked {
        layout: &'a BrickedLayout,
        lists: &'a BlockLists,
        skip: Skip<'a>,
        setup: Setup<'a>,
    },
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
        let (mut ray, t0) = frame.rays.ray_with_t0(px, py);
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
        // A part's samples: the same ray, cut to the part's index range.
        let m = match &frame.part {
            None => m,
            Some(part) => {
                let (start, end) = part.sample_range(&ray);
                ray.count = end;
                m.max(start).min(end)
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

/// Block-wise marching of one frame: the renderer's half of
/// [`Pool::march_blocks`] (the scheduler does the rest).
struct BlockWise<'a, F> {
    layout: &'a BrickedLayout,
    frame: &'a Frame,
    skip: &'a Skip<'a>,
    setup: &'a Setup<'a>,
    /// The lane level and the packet kernel's frame constants (`None`: the scalar kernel).
    packet: Option<(Level, Packet<'a>)>,
    /// A worker's gradient cache.
    make: F,
    stats: &'a FrameStats,
}

/// One worker's state in a block-wise frame.
struct Local<G> {
    grads: G,
    samples: u64,
}

// SAFETY: `start` gives pixel (px, py) the index `py * width + px` (below
// `width × height`, one ray per pixel), and both kernels hand every ray to
// `out` once without touching its pixel.
unsafe impl<G: Gradients, F: Fn() -> G + Sync> BlockMarcher for BlockWise<'_, F> {
    type Local = Local<G>;

    fn local(&self) -> Local<G> {
        Local {
            grads: (self.make)(),
            samples: 0,
        }
    }

    #[inline]
    fn start(&self, px: usize, py: usize) -> Option<(usize, RayState)> {
        let w = self.frame.rays.width();
        if self.setup.misses(py * w + px) {
            return None; // nothing visible on this pixel: no ray to set up
        }
        let s = self.setup.state(self.frame, px, py, w);
        if s.m >= s.ray.count {
            return None;
        }
        let (p, dims) = (s.ray.position(s.m), self.layout.dims());
        let block = self
            .layout
            .grid()
            .block_of(locate(p[0], dims[0]).0, locate(p[1], dims[1]).0, locate(p[2], dims[2]).0);
        Some((block, s))
    }

    #[inline]
    fn march<I: Iterator<Item = RayState>>(&self, l: &mut Local<G>, block: usize, rays: &mut I, out: &mut impl FnMut(RayState, Exit)) {
        let grid = *self.layout.grid();
        l.grads.enter_block(grid.origin(block));
        match &self.packet {
            Some((level, pk)) => packet::march_block_at(*level, pk, block, rays, &mut l.grads, &mut l.samples, out),
            None => {
                let bound = InBlock { grid, current: block };
                for mut s in rays {
                    l.grads.start_ray();
                    let cx = MarchCtx {
                        skip: self.skip,
                        grads: &mut l.grads,
                        processed: &mut l.samples,
                        trace: &mut NoTrace,
                    };
                    let exit = march(self.layout, self.frame, &mut s, &bound, cx);
                    out(s, exit);
                }
            }
        }
    }

    #[inline]
    fn finish(&self, s: &RayState) -> [f32; 4] {
        self.frame.pixel(s.acc)
    }

    fn retire(&self, l: Local<G>) {
        self.stats.add_samples(l.samples);
    }
}

/// Largest brick, in voxels, that gets a block gradient cache per worker
/// (128³: 25 MiB of gradients each); larger bricks cache per cell.
const MAX_BLOCK_CACHE_VOXELS: usize = 1 << 21;

fn block_cache_fits(brick: [usize; 3]) -> bool {
    brick.iter().product::<usize>() <= MAX_BLOCK_CACHE_VOXELS
}
