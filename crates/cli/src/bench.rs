//! `brickcast bench`: an orbit of frames, timed.
//!
//! One warm-up frame, then N frames at azimuth steps of 360°/N from the
//! requested view. Reports median/min/max ms per frame, frames/s, samples/s
//! (resample positions classified), peak RSS, and the settings used; with
//! `--error`, the first frame's error against a converged image
//! (`brickcast_core::quality`).

use std::time::Instant;

use anyhow::Result;
use brickcast_core::camera_path::turntable;
use brickcast_core::pixels::Background;
use brickcast_core::quality::{compare_rgb8, ImageError};
use brickcast_core::render::VolumeInfo;
use brickcast_core::simd::Isa;
use brickcast_core::{RenderSettings, Renderer, TransferFunction};

use crate::args::BenchArgs;
use crate::input::{load_input, settings, transfer_function, Target};
use crate::stats::{median as median_of, Summary};

/// Peak resident set size of this process in MiB (Linux `VmHWM`), if known.
pub fn peak_rss_mib() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// The volume, prepared for the orbit: loaded, classified, bricked.
struct Prepared {
    tf: TransferFunction,
    base: RenderSettings,
    info: VolumeInfo,
    /// The fast renderer, or (`--renderer reference`) the volume for the reference.
    target: Target,
    volume_mib: f64,
    load_s: f64,
    prep_s: f64,
}

/// The orbit's timings: ms per frame, and those of the frames with a new
/// transfer function (`--tf-change`).
struct Orbit {
    ms: Vec<f64>,
    changed_ms: Vec<f64>,
    unchanged_ms: Vec<f64>,
    samples: u64,
}

pub fn bench(a: BenchArgs) -> Result<()> {
    #[cfg(feature = "mpi")]
    if let Some(world) = crate::distributed::World::start()? {
        return crate::distributed::bench(a, world);
    }
    let p = prepare(&a)?;
    if a.compare_isa {
        let Target::Fast(mut r) = p.target else {
            anyhow::bail!("--compare-isa needs the fast renderer (not --renderer reference)");
        };
        return compare_isa(&mut r, &p.tf, &p.base, &a, p.volume_mib);
    }
    let orbit = run_orbit(&p, &a)?;
    let error = if a.error { Some(converged_error(&p, &a)?) } else { None };
    report(&p, &orbit, error, &a)
}

/// `--error`: frame 0 against the same view rendered at Δs/8 (exact,
/// without early ray termination; never below the 1/64 of the smallest
/// spacing that settings allow), both as
/// 8-bit RGB over the background (black when it is transparent). Returns
/// the error and the converged image's sample distance.
fn converged_error(p: &Prepared, a: &BenchArgs) -> Result<(ImageError, f64)> {
    let s = orbit_view(&p.base, 0, a.frames);
    let finest = p.info.min_spacing() / 64.0;
    let fine = (s.sample_distance_mm(&p.info) / 8.0).max(finest);
    // Converged: no early termination either, so that its error shows.
    let converged = RenderSettings {
        sample_distance: Some(fine),
        ert_threshold: 1.0,
        quality: brickcast_core::Quality::Exact,
        ..s.clone()
    };
    let background = match a.view.background.to_core() {
        Background::Transparent => Background::Opaque([0.0; 3]),
        b => b,
    };
    let (w, h) = (s.width, s.height);
    let image = p.target.render(&p.tf, &s)?.0.try_to_u8(background)?;
    let reference = p.target.render(&p.tf, &converged)?.0.try_to_u8(background)?;
    Ok((compare_rgb8(&image, &reference, w, h), fine))
}

fn prepare(a: &BenchArgs) -> Result<Prepared> {
    let t_load = Instant::now();
    let (volume, src) = load_input(&a.input)?;
    let tf = transfer_function(&a.view, &volume, &src)?;
    let base = settings(&a.view, &volume, &tf)?;
    let info = VolumeInfo::of(&volume);
    let volume_mib = volume.size_bytes() as f64 / (1 << 20) as f64;
    let load_s = t_load.elapsed().as_secs_f64();
    let t_prep = Instant::now();
    let target = Target::new(&a.view, volume)?;
    Ok(Prepared {
        tf,
        base,
        info,
        target,
        volume_mib,
        load_s,
        prep_s: t_prep.elapsed().as_secs_f64(),
    })
}

/// Frame `n` of the orbit: the requested view turned by 360°·n/frames.
pub(crate) fn orbit_view(base: &RenderSettings, n: u32, frames: u32) -> RenderSettings {
    RenderSettings {
        view: turntable(&base.view, n, frames),
        ..base.clone()
    }
}

/// One warm-up frame, then the orbit. With `--tf-change`, odd frames get a
/// new transfer function (same points, new revision: everything that
/// depends on the classification is redone).
fn run_orbit(p: &Prepared, a: &BenchArgs) -> Result<Orbit> {
    let frame_at = |n: u32, tf: &TransferFunction| -> Result<(f64, u64)> {
        let s = orbit_view(&p.base, n, a.frames);
        let t = Instant::now();
        let samples = p.target.render(tf, &s)?.1;
        Ok((t.elapsed().as_secs_f64() * 1e3, samples))
    };
    frame_at(0, &p.tf)?; // warm-up
    let mut orbit = Orbit {
        ms: Vec::with_capacity(a.frames as usize),
        changed_ms: Vec::new(),
        unchanged_ms: Vec::new(),
        samples: 0,
    };
    for n in 0..a.frames {
        let changed = a.tf_change && n % 2 == 1;
        let (t, s) = if changed {
            let tf = &p.tf;
            frame_at(
                n,
                &TransferFunction::new(tf.colors().to_vec(), tf.opacities().to_vec(), tf.unit_distance())?,
            )?
        } else {
            frame_at(n, &p.tf)?
        };
        if changed { &mut orbit.changed_ms } else { &mut orbit.unchanged_ms }.push(t);
        orbit.ms.push(t);
        orbit.samples += s;
    }
    Ok(orbit)
}

/// What was rendered, for the report.
fn settings_json(p: &Prepared, a: &BenchArgs) -> serde_json::Value {
    let fast = p.target.fast();
    let par = fast.map(|r| r.parallelism());
    let (v, base) = (&a.view, &p.base);
    serde_json::json!({
        "input": a.input.input.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| format!("phantom {:?}", a.input.phantom_size)),
        "dims": p.info.dims,
        "spacing": p.info.geometry.spacing,
        "size": [base.width, base.height],
        "preset": v.preset,
        "tf": v.tf.as_ref().map(|p| p.display().to_string()),
        "mode": format!("{:?}", v.mode).to_lowercase(),
        "projection": match v.projection {
            brickcast_core::Projection::Orthographic => "ortho",
            brickcast_core::Projection::Perspective => "perspective",
        },
        "sample_distance_mm": base.sample_distance_mm(&p.info),
        "quality": base.quality,
        "shading": base.shading,
        "ert": base.ert_threshold,
        "renderer": format!("{:?}", v.renderer).to_lowercase(),
        "layout": format!("{:?}", v.layout).to_lowercase(),
        "brick": v.brick,
        "traversal": format!("{:?}", v.traversal).to_lowercase(),
        "threads": par.map(|p| p.cores()),
        "smt": par.map(|p| p.smt()),
        "isa": fast.map(|r| r.isa().name()),
        "frames": a.frames,
        "zoom": base.view.zoom,
        "accel": base.accel,
    })
}

fn report(p: &Prepared, orbit: &Orbit, error: Option<(ImageError, f64)>, a: &BenchArgs) -> Result<()> {
    let t = Summary::of(&orbit.ms).expect("at least one frame (clap checks --frames)");
    let (median, min, max) = (t.median, t.min, t.max);
    let total_s = t.sum / 1e3;
    let fps = 1e3 / median;
    let samples_per_s = if total_s > 0.0 { orbit.samples as f64 / total_s } else { 0.0 };
    let settings_json = settings_json(p, a);
    let peak = peak_rss_mib();
    let memory = p.target.fast().map(|r| r.memory_report());
    let tf_change_json = a.tf_change.then(
        || serde_json::json!({"changed_median_ms": median_of(&orbit.changed_ms), "unchanged_median_ms": median_of(&orbit.unchanged_ms)}),
    );
    let (volume_mib, load_s, prep_s) = (p.volume_mib, p.load_s, p.prep_s);
    if a.json {
        let j = serde_json::json!({
            "median_ms": median,
            "min_ms": min,
            "max_ms": max,
            "fps": fps,
            "samples_per_s": samples_per_s,
            "samples_per_frame": orbit.samples as f64 / a.frames as f64,
            "peak_rss_mib": peak,
            "volume_mib": volume_mib,
            "load_s": load_s,
            "prepare_s": prep_s,
            "settings": settings_json,
            "memory_bytes": memory,
            "tf_change": tf_change_json,
            "error_vs_converged": error.map(|(e, fine)| serde_json::json!({
                "rmse": e.rmse, "ssim": e.ssim, "max_abs": e.max_abs, "converged_sample_distance_mm": fine,
            })),
        });
        println!("{}", serde_json::to_string(&j)?);
        return Ok(());
    }
    println!("frames      {} (after 1 warm-up)", a.frames);
    println!("ms/frame    median {median:.2}  min {min:.2}  max {max:.2}");
    println!("fps         {fps:.2}");
    println!("samples/s   {:.1} M", samples_per_s / 1e6);
    if let Some(p) = peak {
        println!("peak RSS    {p:.1} MiB (volume {volume_mib:.1} MiB)");
    }
    println!("load {load_s:.2} s, prepare {prep_s:.2} s");
    if let Some(m) = memory {
        println!("memory      {m:?}");
    }
    if let Some(t) = &tf_change_json {
        println!("tf change   {t}");
    }
    if let Some((e, fine)) = error {
        println!(
            "error       vs converged ({fine:.4} mm): RMSE {:.3}, SSIM {:.5}, max {} (8-bit RGB, frame 0)",
            e.rmse, e.ssim, e.max_abs
        );
    }
    println!("settings    {settings_json}");
    Ok(())
}

/// `--compare-isa`: every supported kernel level on the same orbit, frame
/// n of each level back to back, so that a change of machine load hits all
/// levels alike. Frame 0 of every level must equal the scalar kernel's.
fn compare_isa(r: &mut Renderer, tf: &TransferFunction, base: &RenderSettings, a: &BenchArgs, volume_mib: f64) -> Result<()> {
    let levels = Isa::available();
    let view = |n: u32| orbit_view(base, n, a.frames);
    // Warm-up, and the identity check.
    let mut first = Vec::new();
    for &isa in &levels {
        r.set_isa(isa)?;
        first.push(r.render(tf, &view(0))?);
    }
    let identical = first.iter().all(|img| *img == first[0]);
    let mut ms = vec![Vec::with_capacity(a.frames as usize); levels.len()];
    let mut samples = vec![0u64; levels.len()];
    for n in 0..a.frames {
        let s = view(n);
        for (l, &isa) in levels.iter().enumerate() {
            r.set_isa(isa)?;
            let t = Instant::now();
            samples[l] += r.render_with_stats(tf, &s)?.1.samples();
            ms[l].push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    // The bare fetch loop at each level (3 runs, best), over frame 0's rays.
    let mut fetch = Vec::new();
    for &isa in &levels {
        let mut best = f64::INFINITY;
        let mut n = 0;
        for _ in 0..3 {
            let (samples, secs, _) = r.fetch_loop(tf, &view(0), isa)?;
            n = samples;
            best = best.min(secs);
        }
        fetch.push(n as f64 / best / r.parallelism().cores() as f64);
    }
    // Every level rendered a.frames >= 1 frames.
    let median = |v: &[f64]| median_of(v).unwrap_or(f64::NAN);
    let scalar = median(&ms[0]);
    let rows: Vec<serde_json::Value> = levels
        .iter()
        .enumerate()
        .map(|(l, isa)| {
            let med = median(&ms[l]);
            let total_s = ms[l].iter().sum::<f64>() / 1e3;
            serde_json::json!({
                "isa": isa.name(),
                "lanes": isa.lanes(),
                "median_ms": med,
                "fps": 1e3 / med,
                "samples_per_s": samples[l] as f64 / total_s,
                "samples_per_s_per_core": samples[l] as f64 / total_s / r.parallelism().cores() as f64,
                "speedup_vs_scalar": scalar / med,
                "fetch_loop_samples_per_s_per_core": fetch[l],
                // Cost of one processed sample of the full pipeline in bare fetch-loop samples.
                "pipeline_cost_in_fetches": fetch[l] / (samples[l] as f64 / total_s / r.parallelism().cores() as f64),
            })
        })
        .collect();
    if !identical {
        anyhow::bail!("kernel levels rendered different images: this is a bug, please report it");
    }
    if a.json {
        let j = serde_json::json!({
            "isa_compare": rows,
            "images_identical": identical,
            "frames": a.frames,
            "threads": r.parallelism().cores(),
            "volume_mib": volume_mib,
            "peak_rss_mib": peak_rss_mib(),
            "preset": a.view.preset,
            "size": [base.width, base.height],
        });
        println!("{}", serde_json::to_string(&j)?);
    } else {
        println!(
            "frames {} per level (interleaved, after 1 warm-up); images identical: {identical}",
            a.frames
        );
        println!(
            "{:<9} {:>5} {:>10} {:>8} {:>12} {:>8} {:>16} {:>10}",
            "level", "lanes", "ms/frame", "fps", "Msamples/s", "speedup", "fetch Ms/s/core", "cost/fetch"
        );
        for row in &rows {
            let f = |k: &str| row[k].as_f64().unwrap_or(0.0);
            println!(
                "{:<9} {:>5} {:>10.2} {:>8.2} {:>12.1} {:>7.2}x {:>16.1} {:>10.1}",
                row["isa"].as_str().unwrap_or(""),
                row["lanes"],
                f("median_ms"),
                f("fps"),
                f("samples_per_s") / 1e6,
                f("speedup_vs_scalar"),
                f("fetch_loop_samples_per_s_per_core") / 1e6,
                f("pipeline_cost_in_fetches")
            );
        }
    }
    Ok(())
}
