//! What the flags ask for, shared by `render`, `bench`, `info` and `view`:
//! the volume, the transfer function, the render settings and the renderer.
//!
//! The policy itself lives in core (`presets::default_for`,
//! `settings::RenderOptions`); this file only turns clap's values into it.

use anyhow::{bail, Context, Result};
use brickcast_core::camera::LookAt;
use brickcast_core::phantom::phantom;
use brickcast_core::render::VolumeInfo;
use brickcast_core::settings::{AccelBase, AccelOptions, RenderOptions};
use brickcast_core::shading::GradientEstimator;
use brickcast_core::skip::GradientCache;
use brickcast_core::transfer::{presets, slicer};
use brickcast_core::{
    BrickShape, Image, LayoutChoice, Parallelism, RenderSettings, Renderer, RendererOptions, TransferFunction, Traversal, ViewSettings,
    Volume,
};
use brickcast_io::{LoadOptions, RawOptions, SourceInfo};

use crate::args::*;

/// Loads the input, or makes the phantom when there is none.
pub fn load_input(a: &InputArgs) -> Result<(Volume, SourceInfo)> {
    let Some(path) = &a.input else {
        if a.raw_dims.is_some() || a.raw_type.is_some() {
            bail!("--raw-dims/--raw-type need an input file");
        }
        if a.frame.is_some_and(|f| f > 0) {
            bail!(
                "--frame {}: the built-in phantom is a single volume (frame 0)",
                a.frame.unwrap_or(0)
            );
        }
        if a.level.is_some_and(|l| l > 0) || a.memory_budget.is_some() {
            bail!("--level/--memory-budget pick an OME-Zarr pyramid level; the built-in phantom has one level");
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
    let opts = LoadOptions {
        raw: raw_options(a)?,
        series: a.series.clone(),
        frame: a.frame,
        nifti_transform: a.nifti_transform,
        level: a.level,
        memory_budget: a.memory_budget,
    };
    // A spinner on a terminal (indicatif draws nothing when stderr is not one).
    let spinner = indicatif::ProgressBar::new_spinner().with_message(format!("loading {}", path.display()));
    spinner.enable_steady_tick(std::time::Duration::from_millis(120));
    let loaded = brickcast_io::load(path, &opts);
    spinner.finish_and_clear();
    let loaded = loaded?;
    for w in loaded.info.warnings() {
        if a.strict {
            bail!("{}: {} (--strict)", path.display(), w.trim_start_matches(brickcast_io::WARNING));
        }
        crate::output::eprint_line(w); // every rank under mpirun prints it
    }
    Ok((loaded.volume, loaded.info))
}

/// `--raw-*`: both or neither of dims and type.
fn raw_options(a: &InputArgs) -> Result<Option<RawOptions>> {
    Ok(match (&a.raw_dims, &a.raw_type) {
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
    })
}

/// The transfer function the flags ask for: `--tf` (any format
/// [`slicer::parse_any`] reads; `--preset` picks from an MRML file),
/// `--preset`, or core's default for this volume and blend mode
/// ([`presets::default_for`]).
pub fn transfer_function(v: &ViewArgs, volume: &Volume, info: &SourceInfo) -> Result<TransferFunction> {
    if let Some(path) = &v.tf {
        let text = brickcast_io::text::read_text_capped(path, brickcast_io::text::MAX_TF_BYTES)?;
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        return slicer::parse_any(&text, &name, v.preset.as_deref()).with_context(|| format!("{}", path.display()));
    }
    let range = volume.value_range();
    let name = match &v.preset {
        Some(n) => n.as_str(),
        None => presets::default_for(info.modality.as_deref(), range, v.mode),
    };
    Ok(presets::preset(name, range)?)
}

/// The flags as core's front-end options.
pub fn render_options(v: &ViewArgs) -> RenderOptions {
    let on = |o: Option<OnOff>| o.map(|o| o == OnOff::On);
    RenderOptions {
        size: [v.size.0, v.size.1],
        blend: v.mode,
        sample_distance: v.sample_distance,
        quality: v.quality,
        shading: on(v.shading),
        lighting: brickcast_core::transfer::LightingOptions {
            ambient: v.ambient,
            diffuse: v.diffuse,
            specular: v.specular,
            specular_power: v.specular_power,
        },
        gradient: match v.gradient {
            GradientArg::Central => GradientEstimator::CentralDifference,
            GradientArg::Sobel => GradientEstimator::Sobel26,
        },
        interpolation: v.interpolation,
        ert: v.ert,
        jitter: v.jitter == OnOff::On,
        // What the user typed in --space, in brickcast's LPS world.
        clipping: brickcast_core::ray::Clipping {
            crop: v.crop.map(|b| v.space.box_to_lps(b)),
            plane: v.clip.map(|[p, n]| [v.space.to_lps(p), v.space.to_lps(n)]),
        },
        accel: AccelOptions {
            base: match v.accel {
                AccelArg::All => AccelBase::All,
                AccelArg::None => AccelBase::None,
            },
            skip_blocks: on(v.skip_blocks),
            skip_octree: on(v.skip_octree),
            invisibility_cache: on(v.invisibility_cache),
            entry_points: on(v.entry_points),
            gradient_cache: v.gradient_cache.map(|g| match g {
                GradientCacheArg::None => GradientCache::None,
                GradientCacheArg::Cell => GradientCache::Cell,
                GradientCacheArg::Block => GradientCache::Block,
            }),
        },
        view: ViewSettings {
            projection: v.projection,
            azimuth: v.azimuth,
            elevation: v.elevation,
            roll: v.roll,
            zoom: v.zoom,
            dolly: v.dolly,
            look_at: v.camera_position.zip(v.focal_point).map(|(position, focal)| LookAt {
                position: v.space.to_lps(position),
                focal_point: v.space.to_lps(focal),
                view_up: v.space.to_lps(v.view_up.unwrap_or([0.0, 0.0, 1.0])),
            }),
            ..Default::default()
        },
    }
}

/// The render settings the flags ask for with `tf` (whose material fills
/// in what the flags leave open), checked against the volume.
pub fn settings(v: &ViewArgs, volume: &Volume, tf: &TransferFunction) -> Result<RenderSettings> {
    Ok(render_options(v).settings(&VolumeInfo::of(volume), tf)?)
}

/// The renderer the flags ask for (`--renderer`): the fast one, which owns
/// the bricked volume, or the reference raycaster over the plain volume.
pub enum Target {
    Fast(Box<Renderer>),
    Reference(Volume),
}

impl Target {
    /// Takes the volume: the fast renderer moves its samples into its layout.
    pub fn new(v: &ViewArgs, volume: Volume) -> Result<Target> {
        Ok(match v.renderer {
            RendererArg::Fast => Target::Fast(Box::new(fast_renderer(v, volume)?)),
            RendererArg::Reference => Target::Reference(volume),
        })
    }

    /// One frame, and the samples the fast renderer classified (0 for the reference).
    pub fn render(&self, tf: &TransferFunction, settings: &RenderSettings) -> Result<(Image, u64)> {
        Ok(match self {
            Target::Fast(r) => {
                let (image, stats) = r.render_with_stats(tf, settings)?;
                (image, stats.samples())
            }
            Target::Reference(v) => (brickcast_core::reference::render(v, tf, settings)?, 0),
        })
    }

    /// The fast renderer, if that is the one.
    pub fn fast(&self) -> Option<&Renderer> {
        match self {
            Target::Fast(r) => Some(r),
            Target::Reference(_) => None,
        }
    }
}

/// The fast renderer the flags ask for.
/// Takes the volume: its samples move into the renderer's layout.
pub fn fast_renderer(v: &ViewArgs, volume: Volume) -> Result<Renderer> {
    let defaults = RendererOptions::default();
    let options = RendererOptions {
        layout: layout_choice(v)?,
        parallelism: parallelism(v)?,
        traversal: match v.traversal {
            TraversalArg::Block => Traversal::Auto,
            TraversalArg::Ray => Traversal::RayByRay,
        },
        isa: v.isa.unwrap_or(defaults.isa),
    };
    Ok(Renderer::from_volume(volume, options)?)
}

/// `--threads` and `--smt`, each defaulting to what the machine has.
pub fn parallelism(v: &ViewArgs) -> Result<Parallelism> {
    let detected = Parallelism::detect();
    Ok(Parallelism::new(
        v.threads.unwrap_or(detected.cores()),
        v.smt.unwrap_or(detected.smt()),
    )?)
}

fn layout_choice(v: &ViewArgs) -> Result<LayoutChoice> {
    Ok(match v.layout {
        LayoutArg::Linear => LayoutChoice::Linear,
        LayoutArg::Bricked => LayoutChoice::Bricked(BrickShape::new(v.brick)?),
    })
}
