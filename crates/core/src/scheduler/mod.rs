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
//!
//! The scheduler owns the whole block-wise frame loop (`Pool::march_blocks`):
//! the setup pass, the passes, SMT chunking, the per-(block, worker) ray
//! lists and their disposal, strays, and the image writes. The renderer
//! only says how one ray starts and how one block's rays march
//! (`BlockMarcher`). Every `unsafe` access to the ray lists is in
//! `blocks.rs`, next to the discipline that makes it sound.
//!
//! Files: `parallelism.rs` (thread counts), `pool.rs` (the threads),
//! `sync.rs` (counters and barriers), `queues.rs` (ray lists, §4.1–4.2),
//! `blocks.rs` (the frame loop).

mod blocks;
mod parallelism;
mod pool;
mod queues;
mod sync;

pub(crate) use blocks::BlockMarcher;
pub use parallelism::{ParallelError, Parallelism, Topology};
pub(crate) use pool::Pool;
