//! One pixel's ray through the real renderer, event by event
//! (`brickcast render --debug-pixel`; see [`crate::kernel::trace`]).
//!
//! [`Renderer::trace_pixel`] prepares the frame as [`Renderer::render`]
//! does (classification, node visibility, cell cache, entry points), starts
//! the pixel's ray where the frame starts it, and marches it with the scalar
//! kernel in the frame's traversal: ray by ray on the linear layout or with
//! `Traversal::RayByRay`, block by block otherwise (the blocks it visits are
//! listed). Gradients are computed without a cache: the caches return the
//! same gradients bit for bit (`tests/it/accel.rs`), so the trace's colours
//! are the frame's.

use serde::Serialize;

use super::{Prepared, Renderer, Setup, Traversal};
use crate::composite;
use crate::kernel::{march, Exit, InBlock, MarchCtx, NoGradientCache, RayState, RayTrace, Skip, TraceEvent, Unbounded};
use crate::ray::locate;
use crate::render::{Frame, RenderError, RenderSettings};
use crate::transfer::TransferFunction;
use crate::volume::{BrickedLayout, VoxelLayout};

/// What one pixel's ray did in a frame ([`Renderer::trace_pixel`]).
#[derive(Clone, Debug, Serialize)]
pub struct PixelTrace {
    /// The pixel (x, y), y down from the top row.
    pub pixel: [usize; 2],
    /// Samples on the ray inside the volume (before any skipping).
    pub ray_samples: u32,
    /// The sample the march started at: 0, or the entry point (§5.1).
    pub start: u32,
    /// Whether the entry-point buffer said the ray meets no visible node,
    /// so the frame never started it.
    pub missed_by_entry_points: bool,
    /// The blocks the ray was marched in, in order (block-wise traversal;
    /// empty ray by ray).
    pub blocks: Vec<usize>,
    /// What the march did, in order.
    pub events: Vec<TraceEvent>,
    /// The pixel's premultiplied RGBA, as the frame writes it.
    pub rgba: [f32; 4],
}

impl PixelTrace {
    /// The samples resampled (the ones [`super::FrameStats::samples`] counts).
    pub fn samples(&self) -> usize {
        self.events.iter().filter(|e| matches!(e, TraceEvent::Sample { .. })).count()
    }
}

impl Renderer {
    /// Traces pixel (`px`, `py`) of the frame `settings` describes: the
    /// events of its ray in this renderer's layout, traversal and skipping
    /// structures. [`PixelTrace::rgba`] equals the pixel of
    /// [`Self::render`] bit for bit.
    pub fn trace_pixel(&self, tf: &TransferFunction, settings: &RenderSettings, px: usize, py: usize) -> Result<PixelTrace, RenderError> {
        if px >= settings.width || py >= settings.height {
            return Err(RenderError::Unsupported(format!(
                "pixel {px},{py} is outside the {}x{} image",
                settings.width, settings.height
            )));
        }
        let mut frame = Frame::new(&self.info, tf, settings)?;
        // The frame of the one row (entry points are built for it alone).
        frame.rays = frame
            .rays
            .with_rows(py..py + 1)
            .ok_or(RenderError::BadRows(py..py + 1, settings.height))?;
        let _one_frame_at_a_time = self.frame_lock.lock().unwrap_or_else(|e| e.into_inner());
        self.prepare(&frame, tf, |p| {
            let mut t = PixelTrace {
                pixel: [px, py],
                ray_samples: 0,
                start: 0,
                missed_by_entry_points: false,
                blocks: Vec::new(),
                events: Vec::new(),
                rgba: [0.0; 4],
            };
            let w = frame.rays.width();
            let mut trace = RayTrace::default();
            let s = match p {
                Prepared::Linear(l) => {
                    let s = Setup { entry: None }.state(&frame, px, 0, w);
                    t.ray_samples = s.ray.count;
                    ray_by_ray(l, &frame, s, &Skip::OFF, &mut trace)
                }
                Prepared::Bricked { layout, skip, setup, .. } => {
                    let s = setup.state(&frame, px, 0, w);
                    (t.ray_samples, t.start, t.missed_by_entry_points) = (s.ray.count, s.m, setup.misses(px));
                    match self.traversal {
                        _ if t.missed_by_entry_points => s,
                        Traversal::RayByRay => ray_by_ray(layout, &frame, s, &skip, &mut trace),
                        Traversal::Auto | Traversal::BlockWise => block_wise(layout, &frame, s, &skip, &mut trace, &mut t.blocks),
                    }
                }
            };
            t.events = trace.events;
            t.rgba = composite::finish(s.acc, frame.blend, &frame.table);
            Ok(t)
        })
    }
}

fn ray_by_ray<L: VoxelLayout>(layout: &L, frame: &Frame, mut s: RayState, skip: &Skip, trace: &mut RayTrace) -> RayState {
    let cx = MarchCtx {
        skip,
        grads: &mut NoGradientCache,
        processed: &mut 0,
        trace,
    };
    march(layout, frame, &mut s, &Unbounded, cx);
    s
}

/// The ray from its first block to the last, as the scheduler moves it
/// between block lists (§3.3).
fn block_wise(
    layout: &BrickedLayout,
    frame: &Frame,
    mut s: RayState,
    skip: &Skip,
    trace: &mut RayTrace,
    blocks: &mut Vec<usize>,
) -> RayState {
    if s.m >= s.ray.count {
        return s;
    }
    let (p, dims) = (s.ray.position(s.m), layout.dims());
    let grid = *layout.grid();
    let mut block = grid.block_of(locate(p[0], dims[0]).0, locate(p[1], dims[1]).0, locate(p[2], dims[2]).0);
    loop {
        blocks.push(block);
        let cx = MarchCtx {
            skip,
            grads: &mut NoGradientCache,
            processed: &mut 0,
            trace: &mut *trace,
        };
        match march(layout, frame, &mut s, &InBlock { grid, current: block }, cx) {
            Exit::Done => return s,
            Exit::Left(b) => block = b,
        }
    }
}
