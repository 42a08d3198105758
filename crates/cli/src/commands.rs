//! The subcommands.

use std::time::Instant;

use anyhow::{bail, Context, Result};
use brickcast_core::phantom::phantom;
use brickcast_core::render::VolumeInfo;
use brickcast_core::shading::GradientEstimator;
use brickcast_core::skip::{AccelSettings, GradientCache};
use brickcast_core::transfer::presets;
use brickcast_core::{
    reference, BlendMode, BrickShape, LayoutChoice, Parallelism, Projection, RenderSettings, Renderer, RendererOptions, TransferFunction,
    Traversal, ViewSettings, Volume,
};
use brickcast_io::{LoadOptions, RawOptions, SourceInfo};

use crate::args::*;

pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Render(a) => render(a),
        Command::Info(a) => info(a),
        Command::Phantom(a) => write_phantom(a),
        Command::Bench(a) => crate::bench::bench(a),
        Command::View(a) => view(a),
    }
}

/// Loads the input, or makes the phantom when there is none.
pub fn load_input(a: &InputArgs) -> Result<(Volume, SourceInfo)> {
    let Some(path) = &a.input else {
        if a.raw_dims.is_some() || a.raw_type.is_some() {
            bail!("--raw-dims/--raw-type need an input file");
        }
        let v = phantom(a.phantom_size).context("building the phantom")?;
        let info = SourceInfo {
            format: "phantom".into(),
            dtype: "int16".into(),
            modality: Some("CT".into()),
            description: Some(format!("built-in procedural CT phantom {:?}", a.phantom_size)),
            has_patient_orientation: true,
            notes: vec![],
        };
        return Ok((v, info));
    };
    let raw = match (&a.raw_dims, &a.raw_type) {
        (Some(dims), Some(t)) => Some(RawOptions {
            dims: *dims,
            dtype: t.parse().map_err(|e| anyhow::anyhow!("--raw-type: {e}"))?,
            endian: match a.raw_endian {
                EndianArg::Little => brickcast_io::Endian::Little,
                EndianArg::Big => brickcast_io::Endian::Big,
            },
            spacing: a.raw_spacing,
            header_offset: a.raw_offset,
        }),
        (None, None) => None,
        _ => bail!("raw input needs both --raw-dims and --raw-type"),
    };
    let opts = LoadOptions {
        raw,
        series: a.series.clone(),
        frame: a.frame,
    };
    // A spinner on a terminal (indicatif draws nothing when stderr is not one).
    let spinner = indicatif::ProgressBar::new_spinner().with_message(format!("loading {}", path.display()));
    spinner.enable_steady_tick(std::time::Duration::from_millis(120));
    let loaded = brickcast_io::load(path, &opts);
    spinner.finish_and_clear();
    let loaded = loaded?;
    Ok((loaded.volume, loaded.info))
}

/// The transfer function the flags ask for (default `ct-bone` for CT-like data, `mr-default` otherwise).
pub fn transfer_function(v: &ViewArgs, volume: &Volume, info: &SourceInfo) -> Result<TransferFunction> {
    if let Some(path) = &v.tf {
        let text = std::fs::read_to_string(path).with_context(|| format!("{}", path.display()))?;
        return TransferFunction::from_json(&text).with_context(|| format!("{}", path.display()));
    }
    let name = match &v.preset {
        Some(n) => n.clone(),
        None => {
            let ct = info.modality.as_deref() == Some("CT") || volume.value_range().0 < -500.0;
            let projection = v.mode != ModeArg::Composite;
            (match (ct, projection) {
                (true, false) => "ct-bone",
                (true, true) => "ct-gray",
                (false, false) => "mr-default",
                (false, true) => "gray",
            })
            .to_string()
        }
    };
    Ok(presets::preset(&name, volume.value_range())?)
}

pub fn settings(v: &ViewArgs) -> RenderSettings {
    RenderSettings {
        width: v.size.0,
        height: v.size.1,
        blend: match v.mode {
            ModeArg::Composite => BlendMode::Composite,
            ModeArg::Mip => BlendMode::Mip,
            ModeArg::Minip => BlendMode::MinIp,
            ModeArg::Average => BlendMode::Average,
        },
        sample_distance: v.sample_distance,
        shading: v.shading == OnOff::On,
        gradient: match v.gradient {
            GradientArg::Central => GradientEstimator::CentralDifference,
            GradientArg::Sobel => GradientEstimator::Sobel26,
        },
        ert_threshold: v.ert,
        jitter: v.jitter == OnOff::On,
        clipping: brickcast_core::ray::Clipping {
            crop: v.crop,
            plane: v.clip,
        },
        accel: accel_settings(v),
        view: ViewSettings {
            projection: match v.projection {
                ProjectionArg::Ortho => Projection::Orthographic,
                ProjectionArg::Perspective => Projection::Perspective,
            },
            azimuth: v.azimuth,
            elevation: v.elevation,
            roll: v.roll,
            zoom: v.zoom,
            dolly: v.dolly,
            ..Default::default()
        },
        ..Default::default()
    }
}

/// `--accel` refined by the individual switches.
pub fn accel_settings(v: &ViewArgs) -> AccelSettings {
    let base = match v.accel {
        AccelArg::All => AccelSettings::ALL,
        AccelArg::None => AccelSettings::NONE,
    };
    let on = |o: Option<OnOff>, d: bool| o.map_or(d, |o| o == OnOff::On);
    AccelSettings {
        skip_blocks: on(v.skip_blocks, base.skip_blocks),
        skip_octree: on(v.skip_octree, base.skip_octree),
        invisibility_cache: on(v.invisibility_cache, base.invisibility_cache),
        entry_points: on(v.entry_points, base.entry_points),
        gradient_cache: match v.gradient_cache {
            None => base.gradient_cache,
            Some(GradientCacheArg::None) => GradientCache::None,
            Some(GradientCacheArg::Cell) => GradientCache::Cell,
            Some(GradientCacheArg::Block) => GradientCache::Block,
        },
    }
}

/// The fast renderer the flags ask for.
/// Takes the volume: its samples move into the renderer's layout.
pub fn fast_renderer(v: &ViewArgs, volume: Volume) -> Result<Renderer> {
    let detected = Parallelism::detect();
    let defaults = RendererOptions::default();
    let options = RendererOptions {
        layout: layout_choice(v)?,
        parallelism: Parallelism::new(v.threads.unwrap_or(detected.cores()), v.smt.unwrap_or(detected.smt()))?,
        traversal: match v.traversal {
            TraversalArg::Block => Traversal::Auto,
            TraversalArg::Ray => Traversal::RayByRay,
        },
        isa: v.isa.unwrap_or(defaults.isa),
    };
    Ok(Renderer::from_volume(volume, options)?)
}

pub fn layout_choice(v: &ViewArgs) -> Result<LayoutChoice> {
    Ok(match v.layout {
        LayoutArg::Linear => LayoutChoice::Linear,
        LayoutArg::Bricked => LayoutChoice::Bricked(BrickShape::new(v.brick)?),
    })
}

fn render(a: RenderArgs) -> Result<()> {
    let t0 = Instant::now();
    let (volume, src) = load_input(&a.input)?;
    let tf = transfer_function(&a.view, &volume, &src)?;
    let settings = settings(&a.view);
    let info = VolumeInfo::of(&volume);
    settings.validate(&info)?;
    let load_s = t0.elapsed().as_secs_f64();
    if let Some((x, y)) = a.debug_pixel {
        debug_pixel(&volume, &tf, &settings, &a.view, x, y)?;
    }
    let t1 = Instant::now();
    let image = match a.view.renderer {
        RendererArg::Reference => reference::render(&volume, &tf, &settings)?,
        RendererArg::Fast => {
            let renderer = fast_renderer(&a.view, volume)?;
            renderer.render(&tf, &settings)?
        }
    };
    let render_s = t1.elapsed().as_secs_f64();
    let bg = a.view.background.map(|c| c as f32);
    let rgba = image.to_rgba8(bg);
    let rgb: Vec<u8> = rgba.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect();
    brickcast_io::png_out::write_png_rgb8(&a.output, image.width as u32, image.height as u32, &rgb)?;
    eprintln!(
        "wrote {} ({}x{}) — load {:.2} s, render {:.3} s",
        a.output.display(),
        image.width,
        image.height,
        load_s,
        render_s
    );
    Ok(())
}

fn debug_pixel(volume: &Volume, tf: &TransferFunction, settings: &RenderSettings, v: &ViewArgs, x: usize, y: usize) -> Result<()> {
    if x >= settings.width || y >= settings.height {
        bail!("--debug-pixel {x},{y} is outside the {}x{} image", settings.width, settings.height);
    }
    let frame = brickcast_core::render::Frame::new(&VolumeInfo::of(volume), tf, settings)?;
    let mut samples = Vec::new();
    let rgba = reference::render_pixel(volume, &frame, x, y, Some(&mut samples));
    let shape = BrickShape::new(v.brick)?;
    let layout = brickcast_core::volume::BrickedLayout::new(volume, shape);
    println!("pixel {x},{y}: {} samples, final premultiplied RGBA {:?}", samples.len(), rgba);
    println!(
        "{:>6} {:>28} {:>18} {:>6} {:>4} {:>9} {:>32} {:>8}",
        "m", "position (voxel)", "cell", "brick", "case", "value", "rgba", "acc_a"
    );
    for s in &samples {
        let [i, j, k] = s.cell;
        println!(
            "{:>6} {:>28} {:>18} {:>6} {:>4} {:>9.2} {:>32} {:>8.5}",
            s.m,
            format!("{:.3},{:.3},{:.3}", s.position[0], s.position[1], s.position[2]),
            format!("{i},{j},{k}"),
            layout.brick_of(i, j, k),
            layout.case_of(i, j, k),
            s.value,
            format!("{:.3},{:.3},{:.3},{:.4}", s.rgba[0], s.rgba[1], s.rgba[2], s.rgba[3]),
            s.accumulated_alpha
        );
    }
    Ok(())
}

fn info(a: InfoArgs) -> Result<()> {
    let (v, src) = load_input(&a.input)?;
    // A DICOM folder may hold several series: list them all.
    let series = match &a.input.input {
        Some(p) if p.is_dir() => brickcast_io::dicom::list_series(p).unwrap_or_default(),
        _ => Vec::new(),
    };
    let series_json: Vec<serde_json::Value> = series
        .iter()
        .map(|s| {
            serde_json::json!({
                "series_instance_uid": s.series_instance_uid,
                "series_number": s.series_number,
                "modality": s.modality,
                "description": s.description,
                "slices": s.slices,
                "files": s.files,
            })
        })
        .collect();
    let g = v.geometry();
    let (lo, hi) = v.value_range();
    let dir: Vec<f64> = (0..3).flat_map(|r| g.direction.m[r]).collect();
    if a.json {
        let j = serde_json::json!({
            "format": src.format,
            "dims": v.dims(),
            "spacing": g.spacing,
            "origin": g.origin,
            "direction": dir,
            "dtype": src.dtype,
            "value_range": [lo, hi],
            "value_mapping": {"scale": v.mapping().scale, "offset": v.mapping().offset},
            "memory_bytes": v.size_bytes(),
            "modality": src.modality,
            "description": src.description,
            "notes": src.notes,
            "series": series_json,
        });
        println!("{}", serde_json::to_string_pretty(&j)?);
    } else {
        let d = v.dims();
        println!("format      {}", src.format);
        println!("dims        {} x {} x {}", d[0], d[1], d[2]);
        println!("dtype       {}", src.dtype);
        println!("spacing     {:.4} x {:.4} x {:.4} mm", g.spacing[0], g.spacing[1], g.spacing[2]);
        println!("origin      {:.3}, {:.3}, {:.3} mm (LPS)", g.origin[0], g.origin[1], g.origin[2]);
        for r in 0..3 {
            let label = if r == 0 { "direction" } else { "" };
            println!(
                "{label:11} {:>8.5} {:>8.5} {:>8.5}",
                g.direction.m[r][0], g.direction.m[r][1], g.direction.m[r][2]
            );
        }
        println!("value range {lo} .. {hi}");
        println!("memory      {:.1} MiB (16-bit samples)", v.size_bytes() as f64 / (1 << 20) as f64);
        if let Some(m) = &src.modality {
            println!("modality    {m}");
        }
        if let Some(s) = &src.description {
            println!("description {s}");
        }
        for n in &src.notes {
            println!("note        {n}");
        }
        if series.len() > 1 {
            println!("series      {} in this folder (pick one with --series UID):", series.len());
            for s in &series {
                println!(
                    "            {}  #{}  {}  {}  {} slices",
                    s.series_instance_uid,
                    s.series_number.map(|n| n.to_string()).unwrap_or_default(),
                    s.modality.as_deref().unwrap_or("?"),
                    s.description.as_deref().unwrap_or(""),
                    s.slices
                );
            }
        }
    }
    Ok(())
}

fn write_phantom(a: PhantomArgs) -> Result<()> {
    let t = Instant::now();
    let v = phantom(a.size)?;
    brickcast_io::nrrd::write(&a.output, &v)?;
    eprintln!("wrote {} ({:?}, {:.1} s)", a.output.display(), a.size, t.elapsed().as_secs_f64());
    Ok(())
}

/// `brickcast view`: load, then hand over to brickcast-server.
fn view(a: ViewerArgs) -> Result<()> {
    let (volume, info) = load_input(&a.input)?;
    let name = match &a.input.input {
        Some(p) => p.file_name().unwrap_or(p.as_os_str()).to_string_lossy().into_owned(),
        None => "phantom".into(),
    };
    let source = brickcast_server::Source {
        name,
        modality: info.modality,
        description: info.description,
    };
    let opts = brickcast_server::ServeOptions {
        host: a.host,
        port: a.port,
        open_browser: !a.no_browser,
        config: brickcast_server::ViewerConfig {
            jpeg_quality: a.jpeg_quality,
            ..Default::default()
        },
    };
    Ok(brickcast_server::serve(volume, source, &opts)?)
}
