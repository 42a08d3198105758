//! The subcommands.

use std::time::Instant;

use anyhow::{bail, Context, Result};
use brickcast_core::phantom::phantom;
use brickcast_core::render::VolumeInfo;
use brickcast_core::{reference, Background, Image, RenderSettings, TransferFunction};

use crate::args::*;
use crate::input::{load_input, settings, transfer_function, Target};

pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Render(a) => render(a),
        Command::Info(a) => info(a),
        Command::Phantom(a) => write_phantom(a),
        Command::Presets(a) => list_presets(a),
        Command::Convert(a) => convert(a),
        Command::Bench(a) => crate::bench::bench(a),
        Command::Orbit(a) => crate::orbit::orbit(a),
        Command::View(a) => view(a),
    }
}

fn render(a: RenderArgs) -> Result<()> {
    #[cfg(feature = "mpi")]
    if let Some(world) = crate::distributed::World::start()? {
        return crate::distributed::render(a, world);
    }
    crate::output::check_output(&a.output, a.input.input.as_deref(), "png", a.force)?;
    let t0 = Instant::now();
    let (volume, src) = load_input(&a.input)?;
    let tf = transfer_function(&a.view, &volume, &src)?;
    let settings = settings(&a.view, &volume, &tf)?;
    let labels = match &a.labels.labels {
        Some(p) => Some(crate::labels::load(p, &a.labels.label_colors)?),
        None => None,
    };
    let load_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let image = match labels.zip(a.labels.labels.as_deref()) {
        Some((l, path)) => {
            if a.debug_pixel.is_some() {
                bail!("--debug-pixel traces the volume renderers, not --labels");
            }
            let at = || format!("--labels {}", path.display());
            brickcast_core::labels::LabelScene::new(&volume, &l.map)
                .with_context(at)?
                .with_parallelism(crate::input::parallelism(&a.view)?)?
                .render(&tf, &settings, &l.table, a.labels.label_mode)
                .with_context(at)?
        }
        None => {
            let target = Target::new(&a.view, volume)?;
            if let Some(pixel) = a.debug_pixel {
                debug_pixel(&target, &tf, &settings, pixel)?;
            }
            target.render(&tf, &settings)?.0
        }
    };
    let render_s = t1.elapsed().as_secs_f64();
    write_png(&a.output, &image, a.view.background.to_core(), a.bit_depth)?;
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

/// Writes `image` as PNG: RGB over an opaque background or RGBA with its
/// opacity as alpha, 8 or 16 bits per channel.
pub fn write_png(path: &std::path::Path, image: &Image, background: Background, depth: BitDepthArg) -> Result<()> {
    let (w, h) = (image.width as u32, image.height as u32);
    match depth {
        BitDepthArg::Eight => {
            let px = image.try_to_u8(background)?;
            match background {
                Background::Opaque(_) => brickcast_io::png_out::write_png_rgb8(path, w, h, &px)?,
                Background::Transparent => brickcast_io::png_out::write_png_rgba8(path, w, h, &px)?,
            }
        }
        BitDepthArg::Sixteen => {
            let px = image.try_to_u16(background)?;
            brickcast_io::png_out::write_png16(path, w, h, background.channels(), &px)?;
        }
    }
    Ok(())
}

/// `--debug-pixel`: what the chosen renderer did on one pixel's ray.
fn debug_pixel(target: &Target, tf: &TransferFunction, settings: &RenderSettings, (x, y): (usize, usize)) -> Result<()> {
    if x >= settings.width || y >= settings.height {
        bail!("--debug-pixel {x},{y} is outside the {}x{} image", settings.width, settings.height);
    }
    match target {
        Target::Fast(r) => print_trace(r, &r.trace_pixel(tf, settings, x, y)?),
        Target::Reference(volume) => {
            let frame = brickcast_core::render::Frame::new(&VolumeInfo::of(volume), tf, settings)?;
            let mut samples = Vec::new();
            let rgba = reference::render_pixel(volume, &frame, x, y, Some(&mut samples));
            println!(
                "pixel {x},{y}: {} samples, final premultiplied RGBA {:?} (reference renderer)",
                samples.len(),
                rgba
            );
            println!("{}", trace_header());
            for s in &samples {
                println!(
                    "{}",
                    sample_row(s.m, s.position, s.cell, None, s.value, s.rgba, s.accumulated_alpha)
                );
            }
        }
    }
    Ok(())
}

fn print_trace(r: &brickcast_core::Renderer, t: &brickcast_core::PixelTrace) {
    use brickcast_core::kernel::TraceEvent as E;
    let [x, y] = t.pixel;
    println!("pixel {x},{y}: {} samples, final premultiplied RGBA {:?}", t.samples(), t.rgba);
    let blocks: Vec<String> = t.blocks.iter().map(|b| b.to_string()).collect();
    let start = match (t.missed_by_entry_points, t.start) {
        (true, _) => "never started: the entry points see no visible node".to_string(),
        (false, 0) => "march from sample 0".to_string(),
        (false, m) => format!("march from sample {m} (entry point)"),
    };
    let blocks = if blocks.is_empty() {
        String::new()
    } else {
        format!("; blocks {}", blocks.join(" > "))
    };
    println!("ray: {} samples in the volume; {start}{blocks}", t.ray_samples);
    println!("{}", trace_header());
    let mapping = r.info().mapping;
    let lut = |c: [usize; 3]| r.bricked().map(|l| (l.brick_of(c[0], c[1], c[2]), l.case_of(c[0], c[1], c[2])));
    for e in &t.events {
        match *e {
            E::Sample {
                m,
                position,
                cell,
                stored,
                rgba,
                accumulated_alpha,
            } => {
                println!(
                    "{}",
                    sample_row(
                        m,
                        position,
                        cell,
                        lut(cell),
                        mapping.to_value(stored as f64),
                        rgba,
                        accumulated_alpha
                    )
                )
            }
            E::NodeSkip { from, to, level, lo, hi } => println!(
                "{:>10} {:>6} samples {from}..{to}: invisible min-max node at level {level}, voxels {lo:?}..{hi:?}",
                "node-skip", from
            ),
            E::CachedInvisible { m, cell } => println!("{:>10} {m:>6} cell {cell:?} is in the invisibility cache", "cached"),
            E::SatInvisible { m, cell } => println!("{:>10} {m:>6} cell {cell:?} has no visible value (opacity SAT): cached", "sat-skip"),
            E::TransparentSegment { m, cell } => println!(
                "{:>10} {m:>6} cell {cell:?}: the segment to here crosses only invisible cells",
                "seg-skip"
            ),
            E::Leave { m, to } => println!("{:>10} {m:>6} cell is in block {to}: the ray moves to its list", "leave"),
            E::Terminated { m, accumulated_alpha } => {
                println!(
                    "{:>10} {m:>6} early ray termination at opacity {accumulated_alpha:.5}",
                    "terminated"
                )
            }
        }
    }
}

fn trace_header() -> String {
    format!(
        "{:>10} {:>6} {:>28} {:>18} {:>6} {:>4} {:>9} {:>32} {:>8}",
        "event", "m", "position (voxel)", "cell", "brick", "case", "value", "rgba", "acc_a"
    )
}

/// One resampled sample; `lut` is its brick and LUT case on a bricked layout.
fn sample_row(m: u32, p: [f32; 3], [i, j, k]: [usize; 3], lut: Option<(usize, usize)>, value: f64, rgba: [f32; 4], acc_a: f32) -> String {
    let (brick, case) = lut.map_or(("-".into(), "-".into()), |(b, c)| (b.to_string(), c.to_string()));
    format!(
        "{:>10} {:>6} {:>28} {:>18} {:>6} {:>4} {:>9.2} {:>32} {:>8.5}",
        "sample",
        m,
        format!("{:.3},{:.3},{:.3}", p[0], p[1], p[2]),
        format!("{i},{j},{k}"),
        brick,
        case,
        value,
        format!("{:.3},{:.3},{:.3},{:.4}", rgba[0], rgba[1], rgba[2], rgba[3]),
        acc_a
    )
}

fn info(a: InfoArgs) -> Result<()> {
    let (v, src) = load_input(&a.input)?;
    let labels = match &a.labels {
        Some(p) => Some(crate::labels::load(p, &a.label_colors)?),
        None => None,
    };
    // A DICOM folder may hold several series: list them all.
    let series = match &a.input.input {
        Some(p) if p.is_dir() => brickcast_io::dicom::list_series(p).unwrap_or_default(),
        _ => Vec::new(),
    };
    let g = v.geometry();
    let (lo, hi) = v.value_range();
    // Origin, direction and bounds in the space asked for (brickcast's world is LPS).
    let space = a.space;
    let origin = space.from_lps(g.origin);
    let direction = space.matrix_from_lps(g.direction);
    let dir: Vec<f64> = (0..3).flat_map(|r| direction.m[r]).collect();
    let (b0, b1) = VolumeInfo::of(&v).world_bounds();
    let bounds = space.box_to_lps([b0.to_array(), b1.to_array()]);
    if a.json {
        let j = serde_json::json!({
            "format": src.format,
            "dims": v.dims(),
            "spacing": g.spacing,
            "space": space.name(),
            "origin": origin,
            "direction": dir,
            "bounds": bounds,
            "dtype": src.dtype,
            "value_range": [lo, hi],
            "value_mapping": {"scale": v.mapping().scale, "offset": v.mapping().offset},
            "memory_bytes": v.size_bytes(),
            "modality": src.modality,
            "description": src.description,
            "notes": src.notes,
            "series": series.iter().map(series_json).collect::<Vec<_>>(),
            "labels": labels.as_ref().map(crate::labels::rows),
        });
        println!("{}", serde_json::to_string_pretty(&j)?);
    } else {
        let d = v.dims();
        println!("format      {}", src.format);
        println!("dims        {} x {} x {}", d[0], d[1], d[2]);
        println!("dtype       {}", src.dtype);
        println!("spacing     {:.4} x {:.4} x {:.4} mm", g.spacing[0], g.spacing[1], g.spacing[2]);
        let name = space.name().to_uppercase();
        println!("origin      {:.3}, {:.3}, {:.3} mm ({name})", origin[0], origin[1], origin[2]);
        for r in 0..3 {
            let label = if r == 0 { "direction" } else { "" };
            let unit = if r == 0 {
                format!(" ({name}; columns: i, j, k)")
            } else {
                String::new()
            };
            let m = direction.m[r];
            println!("{label:11} {:>8.5} {:>8.5} {:>8.5}{unit}", m[0], m[1], m[2]);
        }
        let [l, h] = bounds;
        println!(
            "bounds      {:.3}..{:.3}, {:.3}..{:.3}, {:.3}..{:.3} mm ({name}, voxel centres)",
            l[0], h[0], l[1], h[1], l[2], h[2]
        );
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
        if let Some(l) = &labels {
            crate::labels::print(l);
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

fn series_json(s: &brickcast_io::dicom::SeriesSummary) -> serde_json::Value {
    serde_json::json!({
        "series_instance_uid": s.series_instance_uid,
        "series_number": s.series_number,
        "modality": s.modality,
        "description": s.description,
        "slices": s.slices,
        "files": s.files,
    })
}

fn write_phantom(a: PhantomArgs) -> Result<()> {
    crate::output::check_output(&a.output, None, "nrrd", a.force)?;
    let t = Instant::now();
    let v = phantom(a.size)?;
    brickcast_io::nrrd::write(&a.output, &v)?;
    eprintln!("wrote {} ({:?}, {:.1} s)", a.output.display(), a.size, t.elapsed().as_secs_f64());
    Ok(())
}

/// `brickcast convert`: load any input, write .vti, .nrrd or .ome.zarr.
fn convert(a: ConvertArgs) -> Result<()> {
    let by_name = a
        .output
        .extension()
        .and_then(|e| match e.to_string_lossy().to_lowercase().as_str() {
            "vti" => Some(FormatArg::Vti),
            "nrrd" => Some(FormatArg::Nrrd),
            "zarr" => Some(FormatArg::OmeZarr),
            _ => None,
        });
    let Some(format) = a.format.or(by_name) else {
        bail!(
            "-o {}: cannot tell the output format from its name: end it in .vti, .nrrd or .ome.zarr, or give --format",
            a.output.display()
        );
    };
    let ext = match format {
        FormatArg::Vti => "vti",
        FormatArg::Nrrd => "nrrd",
        FormatArg::OmeZarr => "zarr",
    };
    crate::output::check_output(&a.output, a.input.input.as_deref(), ext, a.force)?;
    if format == FormatArg::OmeZarr && a.output.exists() {
        bail!(
            "-o {}: exists already (a store is a folder): remove it or choose another name",
            a.output.display()
        );
    }
    let t = Instant::now();
    let (volume, src) = load_input(&a.input)?;
    match format {
        // The source's element type where it still holds every value.
        FormatArg::Vti => brickcast_io::vti::write_as(&a.output, &volume, src.dtype.parse().ok())?,
        FormatArg::Nrrd => brickcast_io::nrrd::write(&a.output, &volume)?,
        FormatArg::OmeZarr => write_zarr(&a, &volume, &src)?,
    }
    let d = volume.dims();
    eprintln!(
        "wrote {} ({}x{}x{}, {:.1} s)",
        a.output.display(),
        d[0],
        d[1],
        d[2],
        t.elapsed().as_secs_f64()
    );
    Ok(())
}

/// `convert -o x.ome.zarr`, with a progress bar over the chunks written.
fn write_zarr(a: &ConvertArgs, volume: &brickcast_core::Volume, src: &brickcast_io::SourceInfo) -> Result<()> {
    let opts = brickcast_io::zarr::write::WriteOptions {
        chunk: a.chunk,
        like: src.dtype.parse().ok(),
        source_format: src.format.clone(),
        modality: src.modality.clone(),
        description: src.description.clone(),
        ..Default::default()
    };
    // indicatif draws nothing when stderr is not a terminal.
    let bar = indicatif::ProgressBar::new(0);
    if let Ok(style) = indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} chunks  {elapsed} elapsed, {eta} left") {
        bar.set_style(style);
    }
    let r = brickcast_io::zarr::write::write(&a.output, volume, &opts, &|done, total| {
        bar.set_length(total);
        bar.set_position(done);
    });
    bar.finish_and_clear();
    Ok(r?)
}

/// `brickcast view`: load, then hand over to brickcast-server.
fn view(a: ViewerArgs) -> Result<()> {
    // A bad token is an error before a large volume loads.
    let access = view_access(&a)?;
    let (volume, info) = load_input(&a.input)?;
    let labels = match &a.labels.labels {
        Some(path) => {
            let l = crate::labels::load(path, &a.labels.label_colors)?;
            Some(brickcast_server::Labels {
                map: l.map,
                table: l.table,
                mode: a.labels.label_mode,
                name: path.file_name().unwrap_or(path.as_os_str()).to_string_lossy().into_owned(),
                format: l.format,
            })
        }
        None => None,
    };
    let name = match &a.input.input {
        Some(p) => p.file_name().unwrap_or(p.as_os_str()).to_string_lossy().into_owned(),
        None => "phantom".into(),
    };
    let warnings = info.warnings().map(str::to_string).collect();
    let source = brickcast_server::Source {
        name,
        modality: info.modality,
        description: info.description,
        warnings,
    };
    let opts = brickcast_server::ServeOptions {
        host: a.host,
        port: a.port,
        open_browser: !a.no_browser,
        config: brickcast_server::ViewerConfig {
            jpeg_quality: a.jpeg_quality,
            ..Default::default()
        },
        access,
    };
    Ok(brickcast_server::serve(volume, labels, source, &opts)?)
}

/// The viewer's token: `--token-file`, `--token`, `BRICKCAST_TOKEN`, else a
/// random one off loopback (Jupyter's model); none with `--no-token`.
fn view_access(a: &ViewerArgs) -> Result<brickcast_server::Access> {
    use brickcast_server::{Access, Token};
    use std::io::Read;
    if a.no_token {
        return Ok(Access::Open);
    }
    let given = if let Some(path) = &a.token_file {
        let mut text = String::new();
        // A token file is a line; don't read /dev/zero to the end.
        std::fs::File::open(path)
            .and_then(|f| f.take(Token::MAX_LEN as u64 + 64).read_to_string(&mut text))
            .with_context(|| format!("cannot read the token file {}", path.display()))?;
        Some(Token::new(&text).with_context(|| format!("bad token in {}", path.display()))?)
    } else if let Some(t) = &a.token {
        eprintln!("warning: --token is visible to other users of this machine (ps); prefer --token-file or BRICKCAST_TOKEN");
        Some(Token::new(t).context("bad --token")?)
    } else if let Some(t) = std::env::var_os("BRICKCAST_TOKEN") {
        Some(Token::new(&t.to_string_lossy()).context("bad BRICKCAST_TOKEN")?)
    } else {
        None
    };
    Ok(match given {
        Some(t) => Access::Token(t),
        None if a.host.is_loopback() => Access::Open,
        None => Access::Token(Token::generate()?),
    })
}

/// `brickcast presets`: one line per preset (name, origin, description),
/// or JSON with each transfer function, or `--export NAME -o FILE`.
fn list_presets(a: PresetsArgs) -> Result<()> {
    use brickcast_core::transfer::{presets, slicer, TransferJson};
    // The range-relative presets (gray, mr-ramp) are shown over 0..1000.
    let range = (0.0, 1000.0);
    if let (Some(name), Some(out)) = (&a.export, &a.output) {
        let tf = presets::preset(name, range)?;
        let lower = out.to_string_lossy().to_ascii_lowercase();
        let text = if lower.ends_with(".vp.json") {
            slicer::to_json(&tf, name)
        } else {
            tf.to_json()
        };
        brickcast_io::atomic::write_atomic(out, |w| std::io::Write::write_all(w, text.as_bytes()))
            .with_context(|| format!("{}", out.display()))?;
        eprintln!("wrote {} ({name})", out.display());
        return Ok(());
    }
    let all = presets::all();
    if a.json {
        let list: Vec<serde_json::Value> = all
            .iter()
            .map(|p| {
                let tf = presets::preset(p.name, range).expect("listed presets build");
                serde_json::json!({"name": p.name, "origin": p.origin, "description": p.description, "tf": TransferJson::of(&tf)})
            })
            .collect();
        println!("{}", serde_json::to_string_pretty(&list)?);
        return Ok(());
    }
    let width = all.iter().map(|p| p.name.len()).max().unwrap_or(0);
    for p in &all {
        let origin = match p.origin {
            presets::Origin::Brickcast => "brickcast",
            presets::Origin::Slicer => "slicer",
        };
        println!("{:width$}  {origin:9}  {}", p.name, p.description);
    }
    Ok(())
}
