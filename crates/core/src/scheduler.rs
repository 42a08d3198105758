//! SMP × SMT parallel rendering (paper §4).
//!
//! Workers = physical cores × logical threads per core. For each block list
//! (a *pass*), the blocks are shared out among the physical cores through
//! one atomic counter per pass (lock-free); within a block, the SMT threads
//! of one core process its rays together (interleaved chunks of rays), so
//! they share the block's data in the core's caches. A global barrier ends
//! each pass. The pool lives as long as the renderer: no thread start-up per
//! frame.
//!
//! The paper's master threads (T0 dispatching lists, T1/T2 dispatching
//! blocks) are replaced by the atomic counters: the first lane of each core
//! takes the next block and publishes it to its siblings; no thread sleeps
//! while there is work.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Barrier;

/// How many threads render, and how they map to cores.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Parallelism {
    /// Physical cores used (blocks of a list are shared among them).
    pub cores: usize,
    /// Threads per core that process one block together (SMT).
    pub smt: usize,
}

/// Errors in thread settings.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ParallelError {
    #[error("threads must be 1..=256, got {0}")]
    BadThreads(usize),
    #[error("smt must be 1..=8, got {0}")]
    BadSmt(usize),
    #[error("could not start the thread pool: {0}")]
    Pool(String),
}

impl Parallelism {
    /// Detected physical cores, with the detected threads per core;
    /// `BRICKCAST_THREADS` and `BRICKCAST_SMT` override them (the test
    /// suite runs at 1, 2 and 4 threads this way). Invalid values are ignored.
    pub fn detect() -> Self {
        let t = Topology::detect();
        let env = |name: &str| std::env::var(name).ok().and_then(|v| v.trim().parse::<usize>().ok());
        let cores = env("BRICKCAST_THREADS").filter(|n| (1..=256).contains(n)).unwrap_or(t.physical);
        let smt = env("BRICKCAST_SMT")
            .filter(|n| (1..=8).contains(n))
            .unwrap_or((t.logical / t.physical).max(1));
        Parallelism { cores, smt }
    }
    pub fn new(cores: usize, smt: usize) -> Result<Self, ParallelError> {
        if !(1..=256).contains(&cores) {
            return Err(ParallelError::BadThreads(cores));
        }
        if !(1..=8).contains(&smt) {
            return Err(ParallelError::BadSmt(smt));
        }
        Ok(Parallelism { cores, smt })
    }
    pub fn workers(&self) -> usize {
        self.cores * self.smt
    }
}

/// CPU topology as the OS reports it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Topology {
    pub physical: usize,
    pub logical: usize,
}

impl Topology {
    /// Logical CPUs from the OS; physical cores from Linux sysfs
    /// (distinct `(package, core_id)` pairs), else assumed equal.
    pub fn detect() -> Self {
        let logical = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
        let physical = sysfs_physical_cores().unwrap_or(logical).clamp(1, logical);
        Topology { physical, logical }
    }
}

fn sysfs_physical_cores() -> Option<usize> {
    let mut seen = std::collections::BTreeSet::new();
    for e in std::fs::read_dir("/sys/devices/system/cpu").ok()?.flatten() {
        let name = e.file_name().to_string_lossy().to_string();
        if !name.starts_with("cpu") || !name[3..].chars().all(|c| c.is_ascii_digit()) || name.len() == 3 {
            continue;
        }
        let t = e.path().join("topology");
        let core = std::fs::read_to_string(t.join("core_id")).ok()?;
        let pkg = std::fs::read_to_string(t.join("physical_package_id")).unwrap_or_default();
        seen.insert((pkg.trim().to_string(), core.trim().to_string()));
    }
    (!seen.is_empty()).then_some(seen.len())
}

/// One worker's identity inside a frame.
#[derive(Clone, Copy, Debug)]
pub struct Worker {
    /// 0..workers
    pub index: usize,
    /// Physical core group 0..cores
    pub core: usize,
    /// Lane within the core 0..smt
    pub lane: usize,
}

/// A persistent pool of `cores × smt` threads.
pub struct Pool {
    par: Parallelism,
    pool: rayon::ThreadPool,
}

impl Pool {
    pub fn new(par: Parallelism) -> Result<Self, ParallelError> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(par.workers())
            .thread_name(|i| format!("brickcast-worker-{i}"))
            .build()
            .map_err(|e| ParallelError::Pool(e.to_string()))?;
        Ok(Pool { par, pool })
    }

    pub fn parallelism(&self) -> Parallelism {
        self.par
    }

    /// Runs `f` once on every worker, all at the same time (so `f` may use
    /// barriers sized to the worker count).
    pub fn run<F: Fn(Worker) + Sync>(&self, f: F) {
        let smt = self.par.smt;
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
    pub fn install<R: Send, F: FnOnce() -> R + Send>(&self, f: F) -> R {
        self.pool.install(f)
    }
}

/// A barrier for the few threads of one core: spins briefly, then yields
/// (siblings wait for each other once per block, far too often for a
/// sleeping barrier).
pub struct SpinBarrier {
    n: usize,
    count: AtomicUsize,
    generation: AtomicUsize,
}

impl SpinBarrier {
    pub fn new(n: usize) -> Self {
        SpinBarrier {
            n,
            count: AtomicUsize::new(0),
            generation: AtomicUsize::new(0),
        }
    }
    pub fn wait(&self) {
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
pub struct PassSync {
    pub counters: Vec<AtomicUsize>,
    pub published: Vec<AtomicUsize>,
    pub core_barriers: Vec<SpinBarrier>,
    pub all: Barrier,
}

impl PassSync {
    pub fn new(passes: usize, par: Parallelism) -> Self {
        PassSync {
            counters: (0..passes).map(|_| AtomicUsize::new(0)).collect(),
            published: (0..par.cores).map(|_| AtomicUsize::new(0)).collect(),
            core_barriers: (0..par.cores).map(|_| SpinBarrier::new(par.smt)).collect(),
            all: Barrier::new(par.workers()),
        }
    }

    /// The next block index (into the pass's list) for `w`'s core; lane 0
    /// draws it and its siblings read it.
    pub fn next_block(&self, pass: usize, w: Worker, smt: usize) -> usize {
        if smt == 1 {
            return self.counters[pass].fetch_add(1, Ordering::Relaxed);
        }
        if w.lane == 0 {
            let i = self.counters[pass].fetch_add(1, Ordering::Relaxed);
            self.published[w.core].store(i, Ordering::Release);
        }
        self.core_barriers[w.core].wait();
        self.published[w.core].load(Ordering::Acquire)
    }
}
