//! `brickcast orbit`: a movie of the volume — a turntable (azimuth
//! 0 → 360° from the requested view, elevation kept) or a keyframed camera
//! path (`--camera-path`, core's [`CameraPath`]) — encoded by ffmpeg
//! (`encoder.rs`) or written as numbered PNGs (`--frames-dir`).
//!
//! Everything a user gives is checked before the first frame: output name
//! and format, the camera path file, every frame's view, ffmpeg's presence.
//! One renderer renders every frame, so its caches (classification, node
//! visibility, entry points, invisibility bits) carry over. The movie is
//! written to a temporary name beside the output and renamed when ffmpeg
//! has finished; on any failure nothing is left behind.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use brickcast_core::camera_path::{turntable, CameraPath};
use brickcast_core::labels::{LabelMap, LabelScene, LabelTable};
use brickcast_core::render::VolumeInfo;
use brickcast_core::{Background, Image, RenderSettings, Volume};
use brickcast_io::atomic::TempOutput;

use crate::args::{BitDepthArg, OrbitArgs};
use crate::commands::write_png;
use crate::encoder::{check_ffmpeg, Encoder, MovieFormat, MAX_GIF_BYTES};
use crate::input::{load_input, settings, transfer_function, Target};
use crate::stats::Summary;

/// Frames of a turntable without `--frames`: 3 s at 24 fps.
const DEFAULT_FRAMES: u32 = 72;

/// Largest camera path file read.
const MAX_PATH_BYTES: u64 = 16 << 20;

/// Where the frames go.
enum Sink {
    Movie { format: MovieFormat, output: PathBuf },
    Frames(PathBuf),
}

/// What renders the frames.
enum Frames<'a> {
    Labels(LabelScene<&'a Volume, &'a LabelMap>, &'a LabelTable),
    Volume(Target),
}

/// The sink, once open.
enum Open {
    Movie { encoder: Encoder, tmp: TempOutput },
    Frames { dir: PathBuf, digits: usize },
}

pub fn orbit(a: OrbitArgs) -> Result<()> {
    let sink = check_sink(&a)?;
    let path = a.camera_path.as_deref().map(read_camera_path).transpose()?;
    let frames = frame_count(a.frames, path.as_ref())?;
    if let Sink::Movie {
        format: MovieFormat::Gif, ..
    } = sink
    {
        check_gif_size(a.view.size, frames)?;
    }
    let t0 = Instant::now();
    let (volume, src) = load_input(&a.input)?;
    let tf = transfer_function(&a.view, &volume, &src)?;
    let base = settings(&a.view, &volume, &tf)?;
    let views = frame_settings(&base, path.as_ref(), frames, &VolumeInfo::of(&volume), a.camera_path.as_deref())?;
    let labels = match &a.labels.labels {
        Some(p) => Some((crate::labels::load(p, &a.labels.label_colors)?, p)),
        None => None,
    };
    // With labels the label march renders every frame from one scene (its
    // macro cells built once); without, the fast renderer takes the volume.
    let renderer = match &labels {
        Some((l, p)) => {
            let scene = LabelScene::new(&volume, &l.map).with_context(|| format!("--labels {}", p.display()))?;
            Frames::Labels(scene.with_parallelism(crate::input::parallelism(&a.view)?)?, &l.table)
        }
        None => Frames::Volume(Target::new(&a.view, volume)?),
    };
    let render = |s: &RenderSettings| -> Result<Image> {
        match &renderer {
            Frames::Labels(scene, table) => Ok(scene.render(&tf, s, table, a.labels.label_mode)?),
            Frames::Volume(t) => Ok(t.render(&tf, s)?.0),
        }
    };
    let load_s = t0.elapsed().as_secs_f64();

    let background = a.view.background.to_core();
    let mut open = open_sink(&sink, &base, a.fps, background, frames)?;
    let bar = progress_bar(frames);
    let (mut render_ms, mut write_ms) = (Vec::with_capacity(views.len()), 0.0);
    for (n, s) in views.iter().enumerate() {
        let t = Instant::now();
        let image = render(s).with_context(|| format!("frame {n}"))?;
        render_ms.push(t.elapsed().as_secs_f64() * 1e3);
        let t = Instant::now();
        match &mut open {
            Open::Movie { encoder, .. } => encoder.write_frame(&image.try_to_u8(background)?)?,
            Open::Frames { dir, digits } => {
                write_png(&dir.join(format!("frame-{n:0digits$}.png")), &image, background, a.bit_depth)?;
            }
        }
        write_ms += t.elapsed().as_secs_f64() * 1e3;
        bar.inc(1);
    }
    bar.finish_and_clear();
    let t = Instant::now();
    let written = match open {
        Open::Movie { encoder, tmp } => {
            encoder.finish()?;
            tmp.commit()?;
            match &sink {
                Sink::Movie { output, .. } => output.display().to_string(),
                Sink::Frames(_) => unreachable!("a movie sink is open"),
            }
        }
        Open::Frames { dir, digits } => format!("{}/frame-{}.png", dir.display(), "N".repeat(digits)),
    };
    write_ms += t.elapsed().as_secs_f64() * 1e3;
    report(&written, &base, frames, a.fps, load_s, &render_ms, write_ms);
    Ok(())
}

/// `-o` or `--frames-dir`, checked: a movie's extension names its format,
/// no output overwrites an input, the options fit the format, ffmpeg runs.
fn check_sink(a: &OrbitArgs) -> Result<Sink> {
    let input = a.input.input.as_deref();
    let transparent = a.view.background.to_core() == Background::Transparent;
    if let Some(dir) = &a.frames_dir {
        crate::output::check_output_dir(dir, input)?;
        return Ok(Sink::Frames(dir.clone()));
    }
    let output = a.output.clone().context("give -o OUT.mp4|.webm|.gif or --frames-dir DIR")?;
    let Some(format) = MovieFormat::of(&output) else {
        bail!(
            "-o {}: a movie is .mp4 (H.264), .webm (VP9) or .gif; for numbered PNGs use --frames-dir DIR",
            output.display()
        );
    };
    crate::output::check_output(&output, input, format.extension(), false)?;
    if a.bit_depth == BitDepthArg::Sixteen {
        bail!("--bit-depth 16: movies are 8-bit; 16-bit PNG frames come with --frames-dir DIR");
    }
    if transparent && !format.has_alpha() {
        bail!("--background transparent: .mp4 (H.264, yuv420p) has no alpha; use .webm, .gif or --frames-dir, or a background colour");
    }
    check_ffmpeg()?;
    Ok(Sink::Movie { format, output })
}

/// Reads and checks a `--camera-path` file; errors name it.
fn read_camera_path(path: &Path) -> Result<CameraPath> {
    let text = brickcast_io::text::read_text_capped(path, MAX_PATH_BYTES)?;
    CameraPath::from_json(&text).with_context(|| format!("--camera-path {}", path.display()))
}

/// `--frames`, or the turntable's default, or the path's last keyframe + 1.
fn frame_count(frames: Option<u32>, path: Option<&CameraPath>) -> Result<u32> {
    Ok(match (frames, path) {
        (Some(n), _) => n,
        // Keyframes are below CameraPath::MAX_FRAMES (100 000).
        (None, Some(p)) => u32::try_from(p.last_frame() + 1)?,
        (None, None) => DEFAULT_FRAMES,
    })
}

/// A GIF's frames wait in ffmpeg for the palette: refuse what would not fit.
fn check_gif_size((w, h): (usize, usize), frames: u32) -> Result<()> {
    let bytes = w as u64 * h as u64 * 4 * frames as u64;
    if bytes > MAX_GIF_BYTES {
        bail!(
            "a .gif of {frames} frames at {w}x{h} makes ffmpeg hold {} MiB of frames for its palette (at most {} MiB): use .mp4 or .webm, fewer --frames or a smaller --size",
            bytes >> 20,
            MAX_GIF_BYTES >> 20
        );
    }
    Ok(())
}

/// The settings of every frame, each checked against the volume.
fn frame_settings(
    base: &RenderSettings,
    path: Option<&CameraPath>,
    frames: u32,
    info: &VolumeInfo,
    file: Option<&Path>,
) -> Result<Vec<RenderSettings>> {
    (0..frames)
        .map(|n| {
            let view = match path {
                Some(p) => p.view_at(n as u64, &base.view),
                None => turntable(&base.view, n, frames),
            };
            let s = RenderSettings { view, ..base.clone() };
            s.validate(info).with_context(|| match file {
                Some(f) => format!("--camera-path {}: frame {n}", f.display()),
                None => format!("frame {n}"),
            })?;
            Ok(s)
        })
        .collect()
}

/// Starts the encoder (or makes the frame names' width).
fn open_sink(sink: &Sink, base: &RenderSettings, fps: u32, background: Background, frames: u32) -> Result<Open> {
    Ok(match sink {
        Sink::Frames(dir) => Open::Frames {
            dir: dir.clone(),
            digits: (frames.saturating_sub(1).max(1).ilog10() as usize + 1).max(5),
        },
        Sink::Movie { format, output } => {
            let (w, h) = (base.width, base.height);
            let encoded = format.encoded_size(w, h);
            if encoded != (w, h) {
                eprintln!(
                    "note: .mp4 (yuv420p) needs even dimensions: {w}x{h} is padded to {}x{} with black",
                    encoded.0, encoded.1
                );
            }
            let tmp = TempOutput::new(output)?;
            let alpha = background == Background::Transparent;
            let encoder = Encoder::spawn(*format, tmp.path(), w, h, fps, alpha)?;
            Open::Movie { encoder, tmp }
        }
    })
}

/// A progress bar on a terminal; hidden otherwise (logs, pipes, tests).
fn progress_bar(frames: u32) -> indicatif::ProgressBar {
    if !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(frames as u64);
    if let Ok(style) = indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} frames  {elapsed} elapsed, {eta} left") {
        bar.set_style(style);
    }
    bar
}

/// The closing summary: what was written, frames, total time, ms/frame.
fn report(written: &str, base: &RenderSettings, frames: u32, fps: u32, load_s: f64, render_ms: &[f64], write_ms: f64) {
    let r = Summary::of(render_ms).unwrap_or(Summary {
        median: 0.0,
        min: 0.0,
        max: 0.0,
        sum: 0.0,
    });
    let total_s = (r.sum + write_ms) / 1e3;
    eprintln!(
        "wrote {written} ({}x{}, {frames} frames, {:.2} s at {fps} fps) — load {load_s:.2} s",
        base.width,
        base.height,
        frames as f64 / fps as f64
    );
    eprintln!(
        "frames {frames}, total {total_s:.2} s, {:.1} ms/frame (render median {:.1}, min {:.1}, max {:.1}; encode/write {:.1} ms/frame)",
        total_s * 1e3 / frames as f64,
        r.median,
        r.min,
        r.max,
        write_ms / frames as f64
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_count_comes_from_the_flag_the_path_or_the_default() {
        let p = CameraPath::from_json(r#"[{"frame": 0}, {"frame": 47, "azimuth": 90}]"#).unwrap();
        assert_eq!(frame_count(None, None).unwrap(), DEFAULT_FRAMES);
        assert_eq!(frame_count(None, Some(&p)).unwrap(), 48);
        assert_eq!(frame_count(Some(10), Some(&p)).unwrap(), 10);
    }

    #[test]
    fn large_gifs_are_refused() {
        assert!(check_gif_size((512, 512), 72).is_ok());
        let e = check_gif_size((4096, 4096), 100).unwrap_err().to_string();
        assert!(e.contains(".mp4"), "{e}");
    }
}
