//! Per-(block, worker) ray lists (paper §4.1–4.2).
//!
//! Every block has one list per worker (`count_physical × count_logical`
//! lists). A worker appends only to *its own* list of a block, and only to
//! blocks of a later block list than the one being processed; the lists of
//! a block are read only while that block is processed, by the workers of
//! the one core that took it. So no two threads ever touch one list at the
//! same time and no lock is needed; the discipline is what makes the
//! `unsafe` below sound, and the scheduler's frame loop (`super::blocks`),
//! which keeps it, is the only user.
//!
//! Memory is bounded by the image, not by the volume: every ray is in
//! exactly one list, and a block's lists are freed once the block is done.
//! A list that cannot grow drops the ray and raises a flag, which turns the
//! frame into an [`OutOfMemory`](crate::memory::OutOfMemory) error rather
//! than aborting the process (issue 14).

use std::cell::UnsafeCell;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::kernel::RayState;
use crate::memory;

/// The ray lists of all blocks.
pub(super) struct RayQueues {
    lists: Vec<UnsafeCell<Vec<RayState>>>,
    workers: usize,
    /// A push found no memory: the frame is lost.
    out_of_memory: AtomicBool,
}

// SAFETY: access follows the discipline in the module doc; every accessor is
// `unsafe` and states the part of it the caller must keep.
unsafe impl Sync for RayQueues {}

impl RayQueues {
    pub(super) fn new(blocks: usize, workers: usize) -> Self {
        RayQueues {
            lists: (0..blocks * workers).map(|_| UnsafeCell::new(Vec::new())).collect(),
            workers,
            out_of_memory: AtomicBool::new(false),
        }
    }

    /// Whether some push found no memory (its ray was dropped).
    pub(super) fn ran_out_of_memory(&self) -> bool {
        self.out_of_memory.load(Ordering::Relaxed)
    }

    /// A ray was dropped for lack of memory elsewhere in the frame (a
    /// worker's strays): the frame is lost, as for a failed push.
    pub(super) fn lost_a_ray(&self) {
        self.out_of_memory.store(true, Ordering::Relaxed);
    }

    /// Appends `ray` to worker `w`'s list of `block`.
    ///
    /// # Safety
    /// Only worker `w` calls this with `w`, and no thread reads `block`'s
    /// lists concurrently (the block belongs to a later pass).
    #[inline]
    pub(super) unsafe fn push(&self, block: usize, w: usize, ray: RayState) {
        // SAFETY: by the contract above this thread is the list's only user.
        let list = unsafe { &mut *self.lists[block * self.workers + w].get() };
        if memory::try_grow(list) {
            list.push(ray);
        } else {
            self.lost_a_ray();
        }
    }

    /// The list of worker `w` for `block`, to read.
    ///
    /// # Safety
    /// Nobody pushes to `block` while the returned slice lives (the block is
    /// in the current pass) and nobody calls [`Self::clear`] on it.
    #[inline]
    pub(super) unsafe fn list(&self, block: usize, w: usize) -> &[RayState] {
        // SAFETY: by the contract above the list is not mutated meanwhile.
        unsafe { &*self.lists[block * self.workers + w].get() }
    }

    /// Frees the lists of `block`.
    ///
    /// # Safety
    /// No other thread reads or writes `block`'s lists meanwhile.
    pub(super) unsafe fn clear(&self, block: usize) {
        for w in 0..self.workers {
            // SAFETY: exclusive by the contract above.
            unsafe { *self.lists[block * self.workers + w].get() = Vec::new() }
        }
    }
}
