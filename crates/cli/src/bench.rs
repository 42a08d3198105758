//! `brickcast bench`: an orbit of frames, timed.
//!
//! One warm-up frame, then N frames at azimuth steps of 360°/N from the
//! requested view. Reports median/min/max ms per frame, frames/s, samples/s
//! (resample positions classified), peak RSS, and the settings used.

use std::time::Instant;

use anyhow::Result;
use brickcast_core::render::VolumeInfo;
use brickcast_core::simd::Isa;
use brickcast_core::{reference, RenderSettings, Renderer, TransferFunction};

use crate::args::{BenchArgs, RendererArg};
use crate::commands::{fast_renderer, load_input, settings, transfer_function};

/// Peak resident set size of this process in MiB (Linux `VmHWM`), if known.
pub fn peak_rss_mib() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

pub fn bench(a: BenchArgs) -> Result<()> {
    let t_load = Instant::now();
    let (volume, src) = load_input(&a.input)?;
    let tf = transfer_function(&a.view, &volume, &src)?;
    let base = settings(&a.view);
    let info = VolumeInfo::of(&volume);
    base.validate(&info)?;
    let volume_mib = volume.size_bytes() as f64 / (1 << 20) as f64;
    let load_s = t_load.elapsed().as_secs_f64();
    let t_prep = Instant::now();
    let (fast, volume) = match a.view.renderer {
        RendererArg::Fast => (Some(fast_renderer(&a.view, volume)?), None),
        RendererArg::Reference => (None, Some(volume)),
    };
    let prep_s = t_prep.elapsed().as_secs_f64();
    if a.compare_isa {
        let Some(mut r) = fast else {
            anyhow::bail!("--compare-isa needs the fast renderer (not --renderer reference)");
        };
        return compare_isa(&mut r, &tf, &base, &a, volume_mib);
    }
    let frame_at = |n: u32, tf: &TransferFunction| -> Result<(f64, u64)> {
        let mut s: RenderSettings = base.clone();
        s.view.azimuth = base.view.azimuth + 360.0 * n as f64 / a.frames as f64;
        let t = Instant::now();
        let samples = match (&fast, &volume) {
            (Some(r), _) => r.render_with_stats(tf, &s)?.1.samples(),
            (None, Some(v)) => {
                reference::render(v, tf, &s)?;
                0
            }
            (None, None) => unreachable!("one renderer exists"),
        };
        Ok((t.elapsed().as_secs_f64() * 1e3, samples))
    };
    frame_at(0, &tf)?; // warm-up
    let mut ms = Vec::with_capacity(a.frames as usize);
    // With --tf-change, odd frames get a new transfer function (same points,
    // new revision: everything that depends on the classification is redone).
    let mut changed_ms = Vec::new();
    let mut samples = 0u64;
    for n in 0..a.frames {
        let (t, s) = if a.tf_change && n % 2 == 1 {
            let fresh = TransferFunction::new(tf.colors().to_vec(), tf.opacities().to_vec(), tf.unit_distance())?;
            let r = frame_at(n, &fresh)?;
            changed_ms.push(r.0);
            r
        } else {
            frame_at(n, &tf)?
        };
        ms.push(t);
        samples += s;
    }
    let total_s: f64 = ms.iter().sum::<f64>() / 1e3;
    let mut sorted = ms.clone();
    sorted.sort_by(|x, y| x.total_cmp(y));
    let median = if sorted.len() % 2 == 1 {
        sorted[sorted.len() / 2]
    } else {
        (sorted[sorted.len() / 2 - 1] + sorted[sorted.len() / 2]) / 2.0
    };
    let (min, max) = (sorted[0], sorted[sorted.len() - 1]);
    let fps = 1e3 / median;
    let samples_per_s = if total_s > 0.0 { samples as f64 / total_s } else { 0.0 };
    let par = fast.as_ref().map(|r| r.parallelism());
    let settings_json = serde_json::json!({
        "input": a.input.input.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| format!("phantom {:?}", a.input.phantom_size)),
        "dims": info.dims,
        "spacing": info.geometry.spacing,
        "size": [base.width, base.height],
        "preset": a.view.preset,
        "tf": a.view.tf.as_ref().map(|p| p.display().to_string()),
        "mode": format!("{:?}", a.view.mode).to_lowercase(),
        "projection": format!("{:?}", a.view.projection).to_lowercase(),
        "sample_distance_mm": base.sample_distance_mm(&info),
        "shading": base.shading,
        "ert": base.ert_threshold,
        "renderer": format!("{:?}", a.view.renderer).to_lowercase(),
        "layout": format!("{:?}", a.view.layout).to_lowercase(),
        "brick": a.view.brick,
        "traversal": format!("{:?}", a.view.traversal).to_lowercase(),
        "threads": par.map(|p| p.cores()),
        "smt": par.map(|p| p.smt()),
        "isa": fast.as_ref().map(|r| r.isa().name()),
        "frames": a.frames,
        "zoom": base.view.zoom,
        "accel": base.accel,
    });
    let peak = peak_rss_mib();
    let memory = fast.as_ref().map(|r| r.memory_report());
    let med = |v: &[f64]| {
        let mut v = v.to_vec();
        v.sort_by(|x, y| x.total_cmp(y));
        if v.is_empty() {
            None
        } else {
            Some(v[v.len() / 2])
        }
    };
    let unchanged: Vec<f64> = ms
        .iter()
        .enumerate()
        .filter(|(n, _)| !(a.tf_change && n % 2 == 1))
        .map(|(_, t)| *t)
        .collect();
    let tf_change_json = a
        .tf_change
        .then(|| serde_json::json!({"changed_median_ms": med(&changed_ms), "unchanged_median_ms": med(&unchanged)}));
    if a.json {
        let j = serde_json::json!({
            "median_ms": median,
            "min_ms": min,
            "max_ms": max,
            "fps": fps,
            "samples_per_s": samples_per_s,
            "samples_per_frame": samples as f64 / a.frames as f64,
            "peak_rss_mib": peak,
            "volume_mib": volume_mib,
            "load_s": load_s,
            "prepare_s": prep_s,
            "settings": settings_json,
            "memory_bytes": memory,
            "tf_change": tf_change_json,
        });
        println!("{}", serde_json::to_string(&j)?);
    } else {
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
        println!("settings    {settings_json}");
    }
    Ok(())
}

fn median(v: &[f64]) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(|x, y| x.total_cmp(y));
    if v.len() % 2 == 1 {
        v[v.len() / 2]
    } else {
        (v[v.len() / 2 - 1] + v[v.len() / 2]) / 2.0
    }
}

/// `--compare-isa`: every supported kernel level on the same orbit, frame
/// n of each level back to back, so that a change of machine load hits all
/// levels alike. Frame 0 of every level must equal the scalar kernel's.
fn compare_isa(r: &mut Renderer, tf: &TransferFunction, base: &RenderSettings, a: &BenchArgs, volume_mib: f64) -> Result<()> {
    let levels = Isa::available();
    let view = |n: u32| {
        let mut s = base.clone();
        s.view.azimuth = base.view.azimuth + 360.0 * n as f64 / a.frames as f64;
        s
    };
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
