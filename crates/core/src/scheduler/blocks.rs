//! The block-wise frame loop (paper §3.3 scheduled as in §4).
//!
//! 1. Setup pass: each worker sets up the rays of its rows (interleaved) and
//!    appends each to its own list of the block holding its first sample.
//! 2. For each block list, front to back: cores draw blocks from the pass's
//!    counter; the lanes of a core share the block's rays in chunks of
//!    [`SMT_CHUNK`]; every ray comes back finished (→ its pixel) or in a
//!    later block (→ this worker's list of that block). A ray that rounding
//!    put in a block of this or an earlier list (a *stray*, see
//!    [`crate::traversal`]) is marched in that block right after the
//!    current one, by the same worker; it is never queued.
//! 3. After a block its lists are freed; a barrier ends each pass.
//!
//! What makes the `unsafe` list accesses sound: pushes only go to blocks of
//! a later list (checked here, not trusted to the marcher) and only into
//! the pushing worker's own list; a block's lists are read only by the lanes
//! of the one core that drew it, while its pass runs, and freed by lane 0
//! after the core's barrier.

use super::pool::{Pool, Worker};
use super::queues::RayQueues;
use super::sync::PassSync;
use crate::kernel::{Exit, RayState};
use crate::memory::{self, OutOfMemory};
use crate::traversal::BlockOrder;

/// Rays handed to one SMT lane at a time within a block.
const SMT_CHUNK: usize = 16;

/// The renderer's half of a block-wise frame: how one ray starts and how
/// one block's rays march.
///
/// # Safety
/// Image writes are unsynchronised, so implementations promise: every ray
/// [`Self::start`] returns has its own pixel (`RayState::pixel` below the
/// image's pixel count, no two rays alike), and [`Self::march`] hands every
/// ray it takes to `out` exactly once, with its pixel unchanged.
pub(crate) unsafe trait BlockMarcher: Sync {
    /// One worker's state for one frame (gradient cache, counters).
    type Local;
    fn local(&self) -> Self::Local;
    /// The ray of pixel (px, py) and the block holding its first sample;
    /// `None` when the ray has nothing to march.
    fn start(&self, px: usize, py: usize) -> Option<(usize, RayState)>;
    /// Marches every ray of `rays` (each with its current sample in
    /// `block`) until it finishes or leaves `block`; hands it to `out` with
    /// its exit.
    fn march<I: Iterator<Item = RayState>>(
        &self,
        local: &mut Self::Local,
        block: usize,
        rays: &mut I,
        out: &mut impl FnMut(RayState, Exit),
    );
    /// The pixel value of a finished ray.
    fn finish(&self, s: &RayState) -> [f32; 4];
    /// The worker is done with the frame.
    fn retire(&self, local: Self::Local);
}

impl Pool {
    /// Renders one block-wise frame of `width` × `pixels.len() / width`
    /// pixels in the block lists `order`; pixels without a ray keep their
    /// value. [`OutOfMemory`] when a ray list could not grow (the pixels are
    /// then incomplete).
    pub(crate) fn march_blocks<M: BlockMarcher>(
        &self,
        order: &BlockOrder,
        width: usize,
        pixels: &mut [[f32; 4]],
        marcher: &M,
    ) -> Result<(), OutOfMemory> {
        let par = self.parallelism();
        let height = pixels.len().checked_div(width).unwrap_or(0);
        let frame = Frame {
            order,
            queues: RayQueues::new(order.order.len(), par.workers()),
            sync: PassSync::new(order.lists.len(), par),
            sink: PixelSink::new(pixels),
            smt: par.smt(),
            workers: par.workers(),
            width,
            height,
        };
        self.run(|wk| frame.work(wk, marcher));
        if frame.queues.ran_out_of_memory() {
            let rays = width.saturating_mul(height);
            return Err(OutOfMemory::new::<RayState>(rays, || {
                format!("the ray lists of a {width}x{height} frame")
            }));
        }
        Ok(())
    }
}

/// One frame's shared state.
struct Frame<'a> {
    order: &'a BlockOrder,
    queues: RayQueues,
    sync: PassSync,
    sink: PixelSink,
    smt: usize,
    workers: usize,
    width: usize,
    height: usize,
}

impl Frame<'_> {
    /// Everything worker `wk` does in the frame.
    fn work<M: BlockMarcher>(&self, wk: Worker, m: &M) {
        let mut local = m.local();
        self.setup(wk, m);
        self.sync.all_wait();
        let mut strays = Vec::new();
        for pass in 0..self.order.lists.len() {
            let list = &self.order.lists[pass];
            loop {
                let idx = self.sync.next_block(pass, wk);
                let Some(&block) = list.get(idx) else { break };
                let block = block as usize;
                self.march_block(wk, m, &mut local, pass, block, &mut strays);
                self.sync.core_wait(wk);
                if wk.lane == 0 {
                    // SAFETY: every lane of this core is past the block (the
                    // barrier above) and no other core drew it.
                    unsafe { self.queues.clear(block) };
                }
            }
            self.sync.all_wait();
        }
        m.retire(local);
    }

    /// The setup pass: interleaved rows; each ray joins this worker's list
    /// of the block holding its first sample.
    fn setup<M: BlockMarcher>(&self, wk: Worker, m: &M) {
        for py in (wk.index..self.height).step_by(self.workers) {
            for px in 0..self.width {
                if let Some((block, s)) = m.start(px, py) {
                    // SAFETY: setup pass; each worker pushes to its own
                    // lists only, nobody reads until the barrier after it.
                    unsafe { self.queues.push(block, wk.index, s) };
                }
            }
        }
    }

    /// This lane's share of `block`'s rays, then the strays they produced.
    fn march_block<M: BlockMarcher>(
        &self,
        wk: Worker,
        m: &M,
        local: &mut M::Local,
        pass: usize,
        block: usize,
        strays: &mut Vec<(usize, RayState)>,
    ) {
        let mut hand = Hand {
            frame: self,
            m,
            pass,
            worker: wk.index,
            strays,
        };
        let mut r = 0usize;
        let mut mine = (0..self.workers)
            // SAFETY: `block` is in the current pass and was drawn by this
            // core only; pushes go to later passes; it is cleared only after
            // the core's barrier, when this iterator is gone.
            .flat_map(|src| unsafe { self.queues.list(block, src) }.iter())
            .filter(|_| {
                let take = (r / SMT_CHUNK) % self.smt == wk.lane;
                r += 1;
                take
            })
            .copied();
        m.march(local, block, &mut mine, &mut |s, exit| hand.take(s, exit));
        while let Some((next, s)) = hand.strays.pop() {
            m.march(local, next, &mut std::iter::once(s), &mut |s, exit| hand.take(s, exit));
        }
    }
}

/// Where a marched ray goes (one worker, one pass).
struct Hand<'a, M> {
    frame: &'a Frame<'a>,
    m: &'a M,
    pass: usize,
    worker: usize,
    strays: &'a mut Vec<(usize, RayState)>,
}

impl<M: BlockMarcher> Hand<'_, M> {
    // Always: the kernels call it once per ray through `dyn FnMut`, and the
    // closure should be this body, not a call to it.
    #[inline(always)]
    fn take(&mut self, s: RayState, exit: Exit) {
        let f = self.frame;
        match exit {
            // SAFETY: each pixel has one ray, finished once (the
            // `BlockMarcher` contract).
            Exit::Done => unsafe { f.sink.write(s.pixel as usize, self.m.finish(&s)) },
            // SAFETY: `next` is in a later pass (checked); own list.
            Exit::Left(next) if f.order.order[next] as usize > self.pass => unsafe { f.queues.push(next, self.worker, s) },
            Exit::Left(next) if memory::try_grow(self.strays) => self.strays.push((next, s)),
            Exit::Left(_) => f.queues.lost_a_ray(),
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
// SAFETY: as above; the pointer is only written through `write`.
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
