//! The persistent worker pool (paper §4): one thread per (core, SMT lane),
//! started once per renderer, so no thread starts per frame.

use super::parallelism::{ParallelError, Parallelism};

/// One worker's identity inside a frame.
#[derive(Clone, Copy, Debug)]
pub(super) struct Worker {
    /// 0..workers
    pub(super) index: usize,
    /// Physical core group 0..cores
    pub(super) core: usize,
    /// Lane within the core 0..smt
    pub(super) lane: usize,
}

/// A persistent pool of `cores × smt` threads.
pub(crate) struct Pool {
    par: Parallelism,
    pool: rayon::ThreadPool,
}

impl Pool {
    pub(crate) fn new(par: Parallelism) -> Result<Self, ParallelError> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(par.workers())
            .thread_name(|i| format!("brickcast-worker-{i}"))
            .build()
            .map_err(|e| ParallelError::Pool(e.to_string()))?;
        Ok(Pool { par, pool })
    }

    pub(crate) fn parallelism(&self) -> Parallelism {
        self.par
    }

    /// Runs `f` once on every worker, all at the same time (so `f` may use
    /// barriers sized to the worker count).
    pub(super) fn run<F: Fn(Worker) + Sync>(&self, f: F) {
        let smt = self.par.smt();
        self.pool.broadcast(|ctx| {
            let index = ctx.index();
            f(Worker {
                index,
                core: index / smt,
                lane: index % smt,
            })
        });
    }

    /// Runs `f` inside the pool (for rayon parallel iterators).
    pub(crate) fn install<R: Send, F: FnOnce() -> R + Send>(&self, f: F) -> R {
        self.pool.install(f)
    }
}
