//! A trace sink for the march: what one ray did, sample by sample
//! (`brickcast render --debug-pixel`).
//!
//! [`super::march`] is generic over a [`Trace`]. Every call site of the
//! renderer passes [`NoTrace`], whose `ON` is `false`: each `if T::ON { … }`
//! in the march is removed at compile time, so the frame's code is the code
//! without tracing (no event is built, no branch remains).
//! [`crate::Renderer::trace_pixel`] passes a [`RayTrace`] and walks one ray
//! through the real renderer's blocks, layout and skipping structures, so a
//! trace shows what the frame did — which samples a node, the cell cache or
//! the opacity SAT skipped, where the ray changed block, where it
//! terminated — not what the reference would do.
//!
//! The trace runs the scalar kernel, with gradients computed uncached (the
//! caches give the same gradients bit for bit). The packet kernels give the
//! same pixel bit for bit (`tests/it/render.rs`, every level) but leave the
//! cell cache out, so they may resample cells the trace lists as skipped.

use serde::Serialize;

/// Receives the events of a march.
pub trait Trace {
    /// `false`: the march builds no event (compile-time constant).
    const ON: bool;
    /// One event, in march order.
    fn event(&mut self, e: TraceEvent);
}

/// No tracing: the renderer's frames.
pub struct NoTrace;

impl Trace for NoTrace {
    const ON: bool = false;
    #[inline(always)]
    fn event(&mut self, _: TraceEvent) {}
}

/// What the march did at one point of the ray.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum TraceEvent {
    /// Sample `m` was resampled and classified (and, if visible, shaded and
    /// composited).
    Sample {
        /// Sample index along the ray.
        m: u32,
        /// Voxel-space position.
        position: [f32; 3],
        /// Base voxel of the sample's cell.
        cell: [usize; 3],
        /// Interpolated value, in stored units (before the volume's value mapping).
        stored: f32,
        /// Colour and opacity after classification, gradient opacity and shading.
        rgba: [f32; 4],
        /// Accumulated opacity after this sample.
        accumulated_alpha: f32,
    },
    /// Samples `from..to` lie in an invisible min-max node (§5.2) at
    /// `level` (0 = the whole block), holding voxels `lo..hi`: not resampled.
    NodeSkip {
        from: u32,
        to: u32,
        level: u32,
        lo: [f32; 3],
        hi: [f32; 3],
    },
    /// Sample `m`'s cell is in the cell invisibility cache (§5.3).
    CachedInvisible { m: u32, cell: [usize; 3] },
    /// Sample `m`'s cell has no visible value by the opacity SAT; the cell
    /// goes into the invisibility cache.
    SatInvisible { m: u32, cell: [usize; 3] },
    /// `--quality high`: the segment ending at sample `m` crosses only cells
    /// the invisibility cache (§5.3) or the opacity SAT finds invisible, so
    /// it is transparent and sample `m` is not resampled
    /// ([`crate::kernel::preintegrated`]).
    TransparentSegment { m: u32, cell: [usize; 3] },
    /// Sample `m`'s cell is in block `to`: the march stops, the ray moves to `to`'s list (§3.3).
    Leave { m: u32, to: usize },
    /// Early ray termination after sample `m`.
    Terminated { m: u32, accumulated_alpha: f32 },
}

/// The events of one ray, with the blocks it was marched in.
#[derive(Clone, Debug, Default, Serialize)]
pub struct RayTrace {
    pub events: Vec<TraceEvent>,
}

impl Trace for RayTrace {
    const ON: bool = true;
    fn event(&mut self, e: TraceEvent) {
        self.events.push(e);
    }
}
