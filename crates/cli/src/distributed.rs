//! `mpirun -np N brickcast render|bench …`: sort-last rendering over MPI
//! (cargo feature `mpi`; the default build has no MPI).
//!
//! Every rank parses the same flags and loads the volume; the brick grid
//! is split into one part per rank ([`Partition::kd`], balanced by the
//! bricks visible under the transfer function, the same on every rank),
//! and each rank renders its part on its own threads (the node's cores
//! shared among the ranks on it, unless `--threads` says otherwise) into
//! an image of the rays' accumulators ([`Renderer::render_part`]).
//!
//! **Compositing** is direct send, radix-k with a single round of k = N
//! (IceT's choice for few ranks): the image is cut into N row strips;
//! each rank sends strip j of its image to rank j, only the rectangle
//! where its image holds anything (the active-pixel bounding box: a
//! part's footprint is a fraction of the screen); rank j composites the N
//! pieces of its strip in the k-d visibility order ([`Partition::order`])
//! and the strips are gathered on rank 0, which classifies projections
//! and writes the PNG. The image equals the single-process image within
//! the bounds of [`brickcast_core::sortlast`] (exact for MIP / MinIP).
//!
//! **Faults**: after every step that can fail on one rank (loading, flags,
//! the frame), all ranks agree on success with one reduction; a failure
//! on any rank makes every rank exit with the failing ranks' messages,
//! printed by each failing rank under its rank number, instead of waiting
//! forever in the next collective. A rank that dies is Open MPI's to
//! report: mpirun then stops every rank.
//!
//! Left for later (issue 18): each rank still loads the whole volume (its
//! part and the one-voxel ring it reads are [`Part::voxels_read`]; reading
//! only those needs the brick store of issue 15), binary swap for many
//! ranks, and `view` under mpirun.

use std::time::Instant;

use anyhow::{anyhow, bail, Result};
use brickcast_core::render::Frame;
use brickcast_core::sortlast::{self, Part, Partition};
use brickcast_core::{BlendMode, BrickShape, Image, RenderSettings, Renderer, TransferFunction};

use crate::args::{InputArgs, ViewArgs};
use mpi::collective::SystemOperation;
use mpi::datatype::{Partition as Counts, PartitionMut as CountsMut};
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;

/// The MPI world of this process, when there is more than one rank.
pub struct World {
    _universe: mpi::environment::Universe,
    comm: SimpleCommunicator,
    rank: usize,
    size: usize,
    /// Ranks on this node (they share its cores).
    local: usize,
}

impl World {
    /// Starts MPI; `None` for a single process (run as without MPI).
    pub fn start() -> Result<Option<World>> {
        // Funneled: only the main thread calls MPI, while render threads run.
        let (universe, _) = mpi::initialize_with_threading(mpi::Threading::Funneled).ok_or_else(|| anyhow!("MPI was initialized twice"))?;
        let comm = universe.world();
        let (rank, size) = (comm.rank() as usize, comm.size() as usize);
        if size < 2 {
            return Ok(None);
        }
        let local = comm.split_shared(comm.rank()).size() as usize;
        Ok(Some(World {
            _universe: universe,
            comm,
            rank,
            size,
            local,
        }))
    }

    /// Render threads for this rank when the user gave none: the node's
    /// physical cores shared among its ranks, at least one.
    pub fn default_threads(&self, detected_cores: usize) -> usize {
        (detected_cores / self.local.max(1)).max(1)
    }

    /// All ranks agree on `step`'s outcome: `Ok` everywhere, or an error on
    /// every rank naming the ranks that failed (each failing rank prints
    /// its own cause first, under its rank number).
    pub fn agree<T>(&self, step: &str, r: Result<T>) -> Result<T> {
        let failed = r.is_err() as i32;
        if let Err(e) = &r {
            crate::output::eprint_line(&format!("rank {}: {step}: {e:#}", self.rank));
        }
        let mut flags = vec![0i32; self.size];
        self.comm.all_gather_into(&failed, &mut flags[..]);
        let bad: Vec<String> = flags
            .iter()
            .enumerate()
            .filter(|(_, f)| **f != 0)
            .map(|(i, _)| i.to_string())
            .collect();
        if bad.is_empty() {
            return r;
        }
        // Everyone leaves here, together: nobody waits in a later collective.
        bail!(
            "{step} failed on rank {} of {} (see that rank's message above)",
            bad.join(", "),
            self.size
        )
    }
}

/// Work and traffic of one distributed frame on one rank.
#[derive(Clone, Copy, Debug, Default)]
pub struct FrameStats {
    pub render_s: f64,
    pub composite_s: f64,
    /// Bytes this rank sent (pieces of strips and its strip to rank 0).
    pub bytes_sent: u64,
}

/// The partition of `renderer`'s volume into one part per rank.
pub fn partition(world: &World, renderer: &Renderer, tf: &TransferFunction, settings: &RenderSettings) -> Result<Partition> {
    let shape = renderer.bricked().map_or(BrickShape::DEFAULT, |b| b.shape());
    let weights = renderer.brick_weights(tf, settings)?;
    Ok(Partition::kd(renderer.info().dims, shape, &weights, world.size))
}

/// One frame: this rank's part rendered and composited with the others';
/// the finished image on rank 0 (`None` elsewhere).
pub fn frame(
    world: &World,
    renderer: &Renderer,
    partition: &Partition,
    tf: &TransferFunction,
    settings: &RenderSettings,
) -> Result<(Option<Image>, FrameStats)> {
    let t = Instant::now();
    let part: &Part = &partition.parts()[world.rank];
    // Every fallible step before the first collective, then one agreement.
    let rendered = (|| {
        let frame = Frame::new(renderer.info(), tf, settings)?;
        let (image, _) = renderer.render_part(tf, settings, part)?;
        let buffers = Buffers::new(world.size, &image)?;
        anyhow::Ok((frame, image, buffers))
    })();
    // This rank's own time, before waiting for the others.
    let render_s = t.elapsed().as_secs_f64();
    let (frame, mine, buffers) = world.agree("render", rendered)?;
    // Compositing, counted from when this rank is ready: waiting for a slower rank shows here.
    let t = Instant::now();
    let order = partition.order(frame.rays.viewpoint());
    let (strip, sent) = direct_send(world, &mine, settings.blend, &order, buffers)?;
    let (image, sent_root) = gather_strips(world, strip, mine.width, mine.height)?;
    let image = image.map(|mut i| {
        sortlast::finish(&mut i, settings.blend, &frame.table);
        i
    });
    let stats = FrameStats {
        render_s,
        composite_s: t.elapsed().as_secs_f64(),
        bytes_sent: sent + sent_root,
    };
    Ok((image, stats))
}

/// A zeroed buffer of `n` values, or an error naming it (never an abort:
/// the image size is the user's).
fn buffer<T: Clone + Default>(n: usize, what: &str) -> Result<Vec<T>> {
    let mut v = Vec::new();
    v.try_reserve_exact(n)
        .map_err(|_| anyhow!("cannot allocate {what} ({} MiB)", n.saturating_mul(std::mem::size_of::<T>()) >> 20))?;
    v.resize(n, T::default());
    Ok(v)
}

/// The frame's compositing buffers this rank can size before any exchange:
/// what it sends (at most its whole image, plus a header per strip) and
/// its strip.
struct Buffers {
    send: Vec<f32>,
    strip: Vec<[f32; 4]>,
}

impl Buffers {
    fn new(ranks: usize, image: &Image) -> Result<Buffers> {
        let mut send = buffer::<f32>(image.pixels.len() * 4 + 4 * ranks, "the pieces to send")?;
        send.clear();
        let rows = image.height.div_ceil(ranks) + 1;
        let strip = buffer(rows * image.width, "this rank's strip")?;
        Ok(Buffers { send, strip })
    }
}

/// An MPI count (`i32`) of `n` values, or an error (an image too large for one message).
fn count(n: usize) -> Result<i32> {
    i32::try_from(n).map_err(|_| anyhow!("{n} values do not fit one MPI message: render a smaller image"))
}

/// Rows `[start, end)` of strip `j` of `n` over `height` rows.
fn strip_rows(j: usize, n: usize, height: usize) -> (usize, usize) {
    (j * height / n, (j + 1) * height / n)
}

/// The bounding box `[x0, y0, x1, y1)` of the pixels of `image` in rows
/// `rows` that hold anything (empty: x0 == x1).
fn active_box(image: &Image, rows: (usize, usize), mode: BlendMode) -> [usize; 4] {
    let w = image.width;
    let holds = |p: &[f32; 4]| match mode {
        BlendMode::Composite => p.iter().any(|c| *c != 0.0),
        _ => p[1] != 0.0,
    };
    let (mut x0, mut y0, mut x1, mut y1) = (w, rows.1, 0, rows.0);
    for y in rows.0..rows.1 {
        for (x, p) in image.pixels[y * w..(y + 1) * w].iter().enumerate() {
            if holds(p) {
                (x0, x1, y0, y1) = (x0.min(x), x1.max(x + 1), y0.min(y), y1.max(y + 1));
            }
        }
    }
    if x0 >= x1 {
        return [0, rows.0, 0, rows.0];
    }
    [x0, y0, x1, y1]
}

/// Direct send: every rank gets, from every rank, the active rectangle of
/// its strip, and composites them in `order`. Returns this rank's strip
/// (accumulators, `width` × its rows) and the bytes it sent.
fn direct_send(world: &World, image: &Image, mode: BlendMode, order: &[usize], buffers: Buffers) -> Result<(Vec<[f32; 4]>, u64)> {
    let (n, w, h) = (world.size, image.width, image.height);
    // Pieces for every rank: [x0, y0, x1, y1] then the rectangle's pixels, as f32
    // (coordinates are exact in f32 below 2^24).
    let Buffers { mut send, strip } = buffers;
    let mut sizes = vec![0usize; n];
    for (j, size) in sizes.iter_mut().enumerate() {
        let start = send.len();
        let [x0, y0, x1, y1] = active_box(image, strip_rows(j, n, h), mode);
        send.extend([x0, y0, x1, y1].map(|v| v as f32));
        for y in y0..y1 {
            for p in &image.pixels[y * w + x0..y * w + x1] {
                send.extend_from_slice(p);
            }
        }
        *size = send.len() - start;
    }
    let sent_counts = || -> Result<_> {
        let counts: Vec<i32> = sizes.into_iter().map(count).collect::<Result<_>>()?;
        let displs = offsets(&counts)?;
        Ok((counts, displs))
    };
    let (counts, displs) = world.agree("message sizes", sent_counts())?;
    let mut recv_counts = vec![0i32; n];
    world.comm.all_to_all_into(&counts[..], &mut recv_counts[..]);
    let received = || -> Result<_> {
        let displs = offsets(&recv_counts)?;
        Ok((
            buffer::<f32>(recv_counts.iter().map(|&c| c as usize).sum(), "the pieces received")?,
            displs,
        ))
    };
    let (mut recv, recv_displs) = world.agree("receive buffer", received())?;
    {
        let s = Counts::new(&send[..], &counts[..], &displs[..]);
        let mut r = CountsMut::new(&mut recv[..], &recv_counts[..], &recv_displs[..]);
        world.comm.all_to_all_varcount_into(&s, &mut r);
    }
    let mine = world.rank;
    let sent = (send.len() - counts[mine] as usize) * 4;
    let (r0, r1) = strip_rows(mine, n, h);
    let mut strip = strip;
    strip.truncate(w * (r1 - r0));
    strip.fill(brickcast_core::composite::initial(mode));
    for &src in order {
        let piece = &recv[recv_displs[src] as usize..][..recv_counts[src] as usize];
        let [x0, y0, x1, y1] = [0, 1, 2, 3].map(|i| piece[i] as usize);
        // The rectangle's pixels, row by row, read in place (no copy per row).
        let (pixels, _) = piece[4..].as_chunks::<4>();
        for (y, row) in (y0..y1).zip(pixels.chunks_exact((x1 - x0).max(1))) {
            let at = (y - r0) * w;
            sortlast::combine_into(mode, &mut strip[at + x0..at + x1], row);
        }
    }
    Ok((strip, sent as u64))
}

/// Displacements of consecutive pieces of `counts` values (each an MPI `i32`).
fn offsets(counts: &[i32]) -> Result<Vec<i32>> {
    let mut at = 0usize;
    counts
        .iter()
        .map(|&c| {
            let o = count(at)?;
            at += c as usize;
            Ok(o)
        })
        .collect()
}

/// The strips gathered on rank 0 into one accumulator image.
fn gather_strips(world: &World, strip: Vec<[f32; 4]>, w: usize, h: usize) -> Result<(Option<Image>, u64)> {
    // The strip's pixels as plain f32s: [f32; 4] has no padding.
    let flat: &[f32] = strip.as_flattened();
    let root = world.comm.process_at_rank(0);
    // Rank 0's image buffer and message layout, agreed on before the gather.
    let layout = || -> Result<_> {
        if world.rank != 0 {
            return Ok((Vec::new(), Vec::new(), Vec::new()));
        }
        let counts: Vec<i32> = (0..world.size)
            .map(|j| {
                let (a, b) = strip_rows(j, world.size, h);
                count((b - a) * w * 4)
            })
            .collect::<Result<_>>()?;
        let displs = offsets(&counts)?;
        Ok((buffer::<[f32; 4]>(w * h, "the image")?, counts, displs))
    };
    let (mut pixels, counts, displs) = world.agree("image buffer", layout())?;
    if world.rank != 0 {
        root.gather_varcount_into(flat);
        return Ok((None, flat.len() as u64 * 4));
    }
    {
        let mut r = CountsMut::new(pixels.as_flattened_mut(), &counts[..], &displs[..]);
        root.gather_varcount_into_root(flat, &mut r);
    }
    let image = Image {
        width: w,
        height: h,
        pixels,
    };
    Ok((Some(image), 0))
}

/// The per-rank figures of a frame on rank 0, by rank: `[render_s,
/// composite_s, bytes_sent, peak_rss_mib]`, the last the rank's peak
/// resident set so far (Linux `VmHWM`; NaN where unknown).
pub fn gather_stats(world: &World, s: &FrameStats) -> Option<Vec<[f64; 4]>> {
    let rss = crate::bench::peak_rss_mib().unwrap_or(f64::NAN);
    let mine = [s.render_s, s.composite_s, s.bytes_sent as f64, rss];
    let root = world.comm.process_at_rank(0);
    if world.rank != 0 {
        root.gather_into(&mine[..]);
        return None;
    }
    let mut all = vec![0f64; 4 * world.size];
    root.gather_into_root(&mine[..], &mut all[..]);
    Some(all.chunks_exact(4).map(|c| [c[0], c[1], c[2], c[3]]).collect())
}

/// A peak RSS in MiB for people: "n/a" where unknown.
fn rss_text(mib: Option<f64>) -> String {
    match mib.filter(|v| v.is_finite()) {
        Some(v) => format!("{v:.0} MiB"),
        None => "n/a".into(),
    }
}

/// The largest of a value over all ranks (for frame times).
pub fn max_over_ranks(world: &World, v: f64) -> f64 {
    let mut out = 0f64;
    world.comm.all_reduce_into(&v, &mut out, SystemOperation::max());
    out
}

/// `mpirun -np N brickcast render …`: the same flags as one process; rank 0
/// writes the PNG and prints each rank's render and compositing time.
pub fn render(mut a: crate::args::RenderArgs, world: World) -> Result<()> {
    let ready = (|| {
        if a.labels.labels.is_some() {
            bail!("--labels is not rendered under mpirun yet: run it in one process");
        }
        if a.debug_pixel.is_some() {
            bail!("--debug-pixel traces one process: run it without mpirun");
        }
        if world.rank == 0 {
            crate::output::check_output(&a.output, a.input.input.as_deref(), "png", a.force)?;
        }
        setup(&mut a.view, &a.input, &world)
    })();
    let (tf, settings, renderer) = world.agree("load", ready)?;
    let partition = world.agree("partition", partition(&world, &renderer, &tf, &settings))?;
    let t = Instant::now();
    let (image, stats) = frame(&world, &renderer, &partition, &tf, &settings)?;
    let total = t.elapsed().as_secs_f64();
    let per_rank = gather_stats(&world, &stats);
    let (Some(image), Some(per_rank)) = (image, per_rank) else {
        return Ok(());
    };
    crate::commands::write_png(&a.output, &image, a.view.background.to_core(), a.bit_depth)?;
    eprintln!(
        "wrote {} ({}x{}) on {} ranks — frame {:.3} s",
        a.output.display(),
        image.width,
        image.height,
        world.size,
        total
    );
    for (r, [render_s, composite_s, bytes, rss]) in per_rank.iter().enumerate() {
        eprintln!(
            "  rank {r}: render {render_s:.3} s, composite {composite_s:.3} s, sent {:.1} KiB, peak RSS {}",
            bytes / 1024.0,
            rss_text(Some(*rss))
        );
    }
    Ok(())
}

/// Flags, the volume and the renderer, on every rank alike.
fn setup(view: &mut ViewArgs, input: &InputArgs, world: &World) -> Result<(TransferFunction, RenderSettings, Renderer)> {
    use crate::input::{fast_renderer, load_input, settings, transfer_function};
    if view.renderer != crate::args::RendererArg::Fast {
        bail!("--renderer reference runs in one process: run it without mpirun");
    }
    if view.threads.is_none() {
        view.threads = Some(world.default_threads(brickcast_core::Parallelism::detect().cores()));
    }
    let (volume, src) = load_input(input)?;
    let tf = transfer_function(view, &volume, &src)?;
    let settings = settings(view, &volume, &tf)?;
    let renderer = fast_renderer(view, volume)?;
    Ok((tf, settings, renderer))
}

/// `mpirun -np N brickcast bench …`: the orbit of `bench`, each frame
/// rendered in parts and composited; rank 0 reports the frame time (the
/// slowest rank's), and per rank the median render and compositing time
/// and bytes sent per frame.
pub fn bench(mut a: crate::args::BenchArgs, world: World) -> Result<()> {
    let ready = (|| {
        if a.compare_isa || a.tf_change || a.error {
            bail!("--compare-isa, --tf-change and --error run in one process: run them without mpirun");
        }
        setup(&mut a.view, &a.input, &world)
    })();
    let (tf, base, renderer) = world.agree("load", ready)?;
    let partition = world.agree("partition", partition(&world, &renderer, &tf, &base))?;
    frame(&world, &renderer, &partition, &tf, &base)?; // warm-up
    let (mut ms, mut per_rank) = (Vec::new(), Vec::new());
    for n in 0..a.frames {
        let s = crate::bench::orbit_view(&base, n, a.frames);
        world.comm.barrier();
        let t = Instant::now();
        let (_, stats) = frame(&world, &renderer, &partition, &tf, &s)?;
        ms.push(max_over_ranks(&world, t.elapsed().as_secs_f64()) * 1e3);
        per_rank.push(gather_stats(&world, &stats));
    }
    if world.rank != 0 {
        return Ok(());
    }
    let median = |v: Vec<f64>| crate::stats::median(&v).unwrap_or(0.0);
    let ranks: Vec<serde_json::Value> = (0..world.size)
        .map(|r| {
            let col = |i: usize| median(per_rank.iter().flatten().map(|f| f[r][i]).collect());
            let cells = partition.parts()[r].cells;
            // The peak after the last frame: the largest, as VmHWM only grows.
            let rss = per_rank.last().and_then(|f| f.as_ref()).map(|f| f[r][3]).filter(|v| v.is_finite());
            serde_json::json!({"rank": r, "cells": cells, "render_ms": col(0) * 1e3, "composite_ms": col(1) * 1e3,
                "bytes_sent": col(2), "peak_rss_mib": rss})
        })
        .collect();
    let report = serde_json::json!({
        "ranks": world.size, "frames": a.frames, "median_ms": median(ms.clone()),
        "fps": 1e3 / median(ms.clone()).max(1e-9), "threads_per_rank": renderer.parallelism().workers(),
        "size": [base.width, base.height], "dims": renderer.info().dims, "per_rank": ranks,
    });
    if a.json {
        println!("{report}");
        return Ok(());
    }
    println!(
        "{} ranks × {} threads, {} frames of {}x{}: median {:.1} ms/frame ({:.1} fps)",
        world.size,
        renderer.parallelism().workers(),
        a.frames,
        base.width,
        base.height,
        report["median_ms"].as_f64().unwrap_or(0.0),
        report["fps"].as_f64().unwrap_or(0.0)
    );
    for r in &ranks {
        println!(
            "  rank {}: cells {}, render {:.1} ms, composite {:.1} ms, sent {:.1} KiB/frame, peak RSS {}",
            r["rank"],
            r["cells"],
            r["render_ms"].as_f64().unwrap_or(0.0),
            r["composite_ms"].as_f64().unwrap_or(0.0),
            r["bytes_sent"].as_f64().unwrap_or(0.0) / 1024.0,
            rss_text(r["peak_rss_mib"].as_f64())
        );
    }
    Ok(())
}
