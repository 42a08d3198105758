//! Lock-free block dispatch for one frame (paper §4): one atomic counter per
//! pass replaces the paper's dispatching master threads; a spinning barrier
//! per core keeps its SMT lanes on one block.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Barrier;

use super::parallelism::Parallelism;
use super::pool::Worker;

/// A barrier for the few threads of one core: spins briefly, then yields
/// (siblings wait for each other once per block, far too often for a
/// sleeping barrier).
pub(super) struct SpinBarrier {
    n: usize,
    count: AtomicUsize,
    generation: AtomicUsize,
}

impl SpinBarrier {
    pub(super) fn new(n: usize) -> Self {
        SpinBarrier {
            n,
            count: AtomicUsize::new(0),
            generation: AtomicUsize::new(0),
        }
    }
    pub(super) fn wait(&self) {
        if self.n <= 1 {
            return;
        }
        let gen = self.generation.load(Ordering::Acquire);
        if self.count.fetch_add(1, Ordering::AcqRel) + 1 == self.n {
            self.count.store(0, Ordering::Relaxed);
            self.generation.fetch_add(1, Ordering::Release);
        } else {
            let mut spins = 0u32;
            while self.generation.load(Ordering::Acquire) == gen {
                if spins < 200 {
                    std::hint::spin_loop();
                    spins += 1;
                } else {
                    std::thread::yield_now();
                }
            }
        }
    }
}

/// Per-frame synchronisation state: one block counter per pass, one
/// published block per core, a barrier per core and one for everybody.
pub(super) struct PassSync {
    smt: usize,
    counters: Vec<AtomicUsize>,
    published: Vec<AtomicUsize>,
    core_barriers: Vec<SpinBarrier>,
    all: Barrier,
}

impl PassSync {
    pub(super) fn new(passes: usize, par: Parallelism) -> Self {
        PassSync {
            smt: par.smt(),
            counters: (0..passes).map(|_| AtomicUsize::new(0)).collect(),
            published: (0..par.cores()).map(|_| AtomicUsize::new(0)).collect(),
            core_barriers: (0..par.cores()).map(|_| SpinBarrier::new(par.smt())).collect(),
            all: Barrier::new(par.workers()),
        }
    }

    /// The next block index (into the pass's list) for `w`'s core; lane 0
    /// draws it and its siblings read it.
    pub(super) fn next_block(&self, pass: usize, w: Worker) -> usize {
        if self.smt == 1 {
            return self.counters[pass].fetch_add(1, Ordering::Relaxed);
        }
        if w.lane == 0 {
            let i = self.counters[pass].fetch_add(1, Ordering::Relaxed);
            self.published[w.core].store(i, Ordering::Release);
        }
        self.core_barriers[w.core].wait();
        self.published[w.core].load(Ordering::Acquire)
    }

    /// Waits for the other lanes of `w`'s core (all done with its block).
    #[inline]
    pub(super) fn core_wait(&self, w: Worker) {
        self.core_barriers[w.core].wait();
    }

    /// Waits for every worker (the end of the setup pass or of a pass).
    pub(super) fn all_wait(&self) {
        self.all.wait();
    }
}
