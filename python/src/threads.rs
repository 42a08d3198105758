//! Where the module's work runs: with the GIL released, on a thread pool of
//! this process.
//!
//! Rayon's global pool is process-global state that does not survive
//! `fork`: a child forked (Python's `multiprocessing` default on Linux
//! before 3.14, `concurrent.futures.ProcessPoolExecutor`, some dask and
//! joblib setups) after the parent rendered inherits a pool whose threads
//! do not exist, and its first parallel loop waits forever. So no entry
//! point of this module touches the global pool: [`run`] installs every
//! piece of work into a pool owned by the *current* process (made again
//! after a fork, when the process id changes), and the renderers' own pools
//! are keyed on the process id too ([`process_id`]).
//!
//! Only lock-free work goes into this pool. A worker that waits (for the
//! halves of its own parallel loop) runs other queued jobs meanwhile,
//! possibly another Python thread's: had the waiting job held a lock that
//! the other one takes, the worker would wait on itself. Frames take locks
//! (renderer caches, the core's frame queue), so they run on the calling
//! thread with the GIL released, and the core renderers keep their
//! parallel work on their own pools.

use std::sync::{Arc, Mutex};

use brickcast_core::Parallelism;
use pyo3::Python;

/// The pool of the process that made it.
struct ProcessPool {
    pid: u32,
    pool: Arc<rayon::ThreadPool>,
}

static POOL: Mutex<Option<ProcessPool>> = Mutex::new(None);

/// This process's id: a cached pool or renderer made under another id was
/// made before a fork, and its threads are gone.
pub fn process_id() -> u32 {
    std::process::id()
}

/// This process's pool for loading and conversions (the renderers bring
/// their own): one thread per detected worker (`BRICKCAST_THREADS`,
/// `BRICKCAST_SMT` respected).
fn pool() -> Arc<rayon::ThreadPool> {
    let pid = process_id();
    if let Some(p) = POOL.lock().unwrap_or_else(|e| e.into_inner()).as_ref().filter(|p| p.pid == pid) {
        return p.pool.clone();
    }
    // Threads start outside the lock: a fork while it is held would leave
    // the child's first call waiting on it forever.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(Parallelism::detect().workers())
        .thread_name(|i| format!("brickcast-py-{i}"))
        .build()
        .expect("a thread pool of the detected size can be started");
    let pool = Arc::new(pool);
    let mut slot = POOL.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(p) = slot.as_ref().filter(|p| p.pid == pid) {
        return p.pool.clone(); // another thread was first; ours stops when dropped
    }
    // A pool inherited through fork is dropped here: dropping only flags
    // its (absent) threads to stop, it joins nothing.
    *slot = Some(ProcessPool { pid, pool: pool.clone() });
    pool
}

/// Runs `f` with the GIL released, inside this process's pool, so any
/// rayon loop in it runs on threads that exist. `f` must not take locks.
pub fn run<T: Send>(py: Python<'_>, f: impl FnOnce() -> T + Send) -> T {
    py.detach(|| install(f))
}

/// [`run`] for a caller that has released the GIL already.
pub fn install<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    pool().install(f)
}
