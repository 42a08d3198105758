//! `brickcast.Renderer`: a core [`Renderer`](brickcast_core::Renderer) for the
//! last volume rendered, kept between calls.
//!
//! The core renderer owns the bricked copy of one volume and its thread
//! pool. This wrapper keeps one, keyed on the Python [`Volume`]'s identity:
//! rendering the same `Volume` again reuses the bricks; a new transfer
//! function or camera changes nothing that is cached (the classification
//! table is baked per frame from the transfer function, in the core); a
//! different `Volume` replaces the bricks (the old ones are freed first).
//!
//! Everything after argument parsing runs with the GIL released: bricking,
//! the frame, and the conversion to 8-bit pixels.

use std::sync::{Arc, Mutex};
use std::time::Instant;

use brickcast_core::labels::{LabelMap, LabelMode, LabelScene, LabelTable};
use brickcast_core::ray::Clipping;
use brickcast_core::settings::{AccelOptions, RenderOptions};
use brickcast_core::space::Space;
use brickcast_core::transfer::presets;
use brickcast_core::{
    Background, BlendMode, BrickShape, LayoutChoice, Parallelism, RenderSettings, RendererOptions, TransferFunction as CoreTf, Traversal,
    ViewSettings,
};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::camera::Camera;
use crate::errors::{label_error, render_error, renderer_error, value_error};
use crate::labels::Labels;
use crate::threads::process_id;
use crate::transfer::{preset_for, TransferFunction};
use crate::volume::{vec3, Volume};

/// The cached core renderer and the volume it was built from.
struct Cached {
    volume_id: u64,
    /// The process that made `renderer` (its pool's threads die with a fork).
    pid: u32,
    renderer: Arc<brickcast_core::Renderer>,
}

/// The label scene of the last (volume, label map) pair rendered: its
/// macro cells are one pass over each, not to be redone per frame.
type Scene = LabelScene<Arc<brickcast_core::Volume>, Arc<LabelMap>>;

struct CachedScene {
    volume_id: u64,
    pid: u32,
    labels: Arc<LabelMap>,
    scene: Arc<Scene>,
}

#[derive(Default, Clone, Copy)]
struct Counters {
    brickings: u64,
    /// Label scenes built (macro cells of a volume and a label map).
    label_scenes: u64,
    frames: u64,
    last_brick_ms: f64,
    last_render_ms: f64,
    last_convert_ms: f64,
    last_samples: u64,
}

/// Renders volumes to numpy images on a persistent thread pool.
///
/// Holds the bricked copy of the last Volume rendered (keyed on the object,
/// which is immutable): rendering it again, with any transfer function or
/// camera, does not re-brick; likewise the label scene (macro cells of the
/// CT and the label map) of the last pair rendered with `labels=`. `threads` (physical cores) and `smt` (threads
/// per core) default to the detected ones (or BRICKCAST_THREADS /
/// BRICKCAST_SMT); `brick` is a power of two or three (x, y, z); `layout`
/// "bricked" or "linear"; `traversal` "block" or "ray". Every choice renders
/// the same image. One Renderer may be shared by threads (frames queue).
#[pyclass(frozen, module = "brickcast", name = "Renderer")]
pub struct Renderer {
    par: Parallelism,
    /// `threads` and `smt` as asked (None: detected), for pickling: a
    /// renderer unpickled on another machine detects that machine's cores.
    asked: (Option<usize>, Option<usize>),
    layout: LayoutChoice,
    traversal: Traversal,
    cache: Mutex<Option<Cached>>,
    scene: Mutex<Option<CachedScene>>,
    counters: Mutex<Counters>,
}

fn brick_shape(obj: Option<&Bound<'_, PyAny>>) -> PyResult<[usize; 3]> {
    let Some(obj) = obj else { return Ok(BrickShape::DEFAULT.dims()) };
    if let Ok(n) = obj.extract::<usize>() {
        return Ok([n; 3]);
    }
    let v: Vec<usize> = obj
        .extract()
        .map_err(|_| PyValueError::new_err(format!("brick must be an int or 3 ints (x, y, z), got {obj}")))?;
    v.try_into()
        .map_err(|_| PyValueError::new_err("brick must be an int or 3 ints (x, y, z)"))
}

/// The transfer function the CLI would choose: `tf` as given, a preset by
/// name over the volume's range, or (None) core's default for this volume
/// and blend mode (`presets::default_for`: `bone`/`ct-gray` for CT-like
/// data, `mr-ramp`/`gray` otherwise).
fn resolve_tf(tf: Option<&Bound<'_, PyAny>>, volume: &Volume, blend: BlendMode) -> PyResult<CoreTf> {
    let range = volume.inner.value_range();
    match tf {
        Some(t) if !t.is_none() => {
            if let Ok(t) = t.cast::<TransferFunction>() {
                return Ok(t.get().inner.clone());
            }
            if let Ok(name) = t.extract::<String>() {
                return preset_for(&name, Some(range));
            }
            Err(pyo3::exceptions::PyTypeError::new_err(format!(
                "tf must be a TransferFunction, a preset name or None, got {}",
                t.get_type().name()?
            )))
        }
        _ => preset_for(presets::default_for(volume.source.modality.as_deref(), range, blend), Some(range)),
    }
}

/// `accel`: None or "all" (the CLI's default), "none", or a dict of the
/// core's `AccelSettings` fields (the missing ones as in "all"), read
/// through serde into core's `AccelOptions`, so new switches need no code here.
fn accel_options(py: Python<'_>, accel: Option<&Bound<'_, PyAny>>) -> PyResult<AccelOptions> {
    let Some(a) = accel.filter(|a| !a.is_none()) else {
        return Ok(AccelOptions::default());
    };
    if let Ok(name) = a.extract::<String>() {
        let base = name
            .parse()
            .map_err(|_| PyValueError::new_err(format!("accel must be 'all', 'none' or a dict, got '{name}'")))?;
        return Ok(AccelOptions {
            base,
            ..Default::default()
        });
    }
    if !a.is_instance_of::<PyDict>() {
        return Err(pyo3::exceptions::PyTypeError::new_err("accel must be 'all', 'none' or a dict"));
    }
    let json: String = py.import("json")?.call_method1("dumps", (a,))?.extract()?;
    serde_json::from_str(&json).map_err(|e| PyValueError::new_err(format!("accel: {e}")))
}

fn six(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<[[f64; 3]; 2]> {
    let v: Vec<f64> = obj
        .extract()
        .map_err(|_| PyValueError::new_err(format!("{name} must be 6 numbers")))?;
    if v.len() != 6 {
        return Err(PyValueError::new_err(format!("{name} must be 6 numbers, got {}", v.len())));
    }
    Ok([[v[0], v[1], v[2]], [v[3], v[4], v[5]]])
}

/// `mode=`/`blending=` and `shading=`/`shade=` (PyVista's words): either
/// name, or both when they agree.
/// Shading stays `None` when neither is given: the transfer function's
/// material decides (core's `Material::resolve`).
fn aliases(mode: Option<&str>, blending: Option<&str>, shading: Option<bool>, shade: Option<bool>) -> PyResult<(BlendMode, Option<bool>)> {
    let blend: BlendMode = match (mode.map(str::parse).transpose(), blending.map(str::parse).transpose()) {
        (Err(e), _) | (_, Err(e)) => return Err(value_error(e)),
        (Ok(Some(a)), Ok(Some(b))) if a != b => {
            return Err(PyValueError::new_err(format!(
                "mode='{}' and blending='{}' disagree (blending is an alias of mode: give one)",
                mode.unwrap_or_default(),
                blending.unwrap_or_default()
            )))
        }
        (Ok(a), Ok(b)) => a.or(b).unwrap_or_default(),
    };
    let shading = match (shading, shade) {
        (Some(a), Some(b)) if a != b => {
            return Err(PyValueError::new_err(format!(
                "shading={a} and shade={b} disagree (shade is an alias of shading: give one)"
            )))
        }
        (a, b) => a.or(b),
    };
    Ok((blend, shading))
}

/// `camera=`: None (the anterior view), a `Camera`, or PyVista's
/// `camera_position` triple in `space`.
fn view_of(camera: Option<&Bound<'_, PyAny>>, space: Space) -> PyResult<ViewSettings> {
    let Some(c) = camera.filter(|c| !c.is_none()) else {
        return Ok(ViewSettings::default());
    };
    if let Ok(c) = c.cast::<Camera>() {
        return Ok(c.borrow().view);
    }
    if c.is_instance_of::<pyo3::types::PyString>() {
        return Err(pyo3::exceptions::PyTypeError::new_err(
            "camera must be a Camera or [position, focal_point, view_up]",
        ));
    }
    Camera::from_triple(c, space)
        .map(|c| c.view)
        .map_err(|e| PyValueError::new_err(format!("camera: {e} (a Camera, or [position, focal_point, view_up])")))
}

/// `crop=` and `clip=` typed in `space`, in LPS: the box re-sorted after
/// the flip, the plane's point and normal flipped.
fn clipping(crop: Option<&Bound<'_, PyAny>>, clip: Option<&Bound<'_, PyAny>>, space: Space) -> PyResult<Clipping> {
    let crop = crop.filter(|c| !c.is_none()).map(|c| six(c, "crop")).transpose()?;
    let plane = clip.filter(|c| !c.is_none()).map(|c| six(c, "clip")).transpose()?;
    Ok(Clipping {
        crop: crop.map(|b| space.box_to_lps(b)),
        plane: plane.map(|[p, n]| [space.to_lps(p), space.to_lps(n)]),
    })
}

/// What the output array holds.
#[derive(Clone, Copy, PartialEq)]
enum Output {
    /// RGBA8 over an opaque background (alpha 255): the CLI's PNG plus alpha.
    Opaque([f32; 3]),
    /// RGBA8 with the accumulated opacity as alpha, colour un-premultiplied.
    Transparent,
    /// The renderer's premultiplied RGBA, float32.
    Float,
}

/// `background` (None, an RGB colour or "transparent"), `transparent` and
/// `dtype` as one output kind.
fn output_kind(background: Option<&Bound<'_, PyAny>>, transparent: bool, dtype: &str) -> PyResult<Output> {
    let background = background.filter(|b| !b.is_none());
    let named_transparent = match background.map(|b| b.extract::<String>()) {
        Some(Ok(name)) if name.eq_ignore_ascii_case("transparent") => true,
        Some(Ok(name)) => {
            return Err(PyValueError::new_err(format!(
                "background must be (r, g, b) in [0, 1] or 'transparent', got '{name}'"
            )))
        }
        _ => false,
    };
    let bg = match background {
        Some(b) if !named_transparent => {
            if transparent {
                return Err(PyValueError::new_err(
                    "background=(r, g, b) and transparent=True contradict each other: give one",
                ));
            }
            let c = vec3(b, "background")?;
            if c.iter().any(|x| !(0.0..=1.0).contains(x)) {
                return Err(PyValueError::new_err(format!("background components must be in [0, 1], got {c:?}")));
            }
            c.map(|x| x as f32)
        }
        _ => [0.0; 3],
    };
    match (dtype, transparent || named_transparent) {
        ("uint8", false) => Ok(Output::Opaque(bg)),
        ("uint8", true) => Ok(Output::Transparent),
        ("float32", false) => Ok(Output::Float),
        ("float32", true) => Err(PyValueError::new_err(
            "dtype='float32' is the premultiplied RGBA image: its alpha is already the opacity (drop the transparent background)",
        )),
        _ => Err(PyValueError::new_err(format!("dtype must be 'uint8' or 'float32', got '{dtype}'"))),
    }
}

/// The frame's label map, its table with `label_table`'s edits, and the mode.
fn frame_labels(
    py: Python<'_>,
    labels: Option<PyRef<'_, Labels>>,
    label_table: Option<&Bound<'_, PyAny>>,
    label_mode: &str,
) -> PyResult<Option<(Arc<LabelMap>, LabelTable, LabelMode)>> {
    match labels {
        Some(l) => Ok(Some((
            l.map.clone(),
            l.table_with(py, label_table)?,
            label_mode.parse::<LabelMode>().map_err(PyValueError::new_err)?,
        ))),
        None if label_table.is_some_and(|t| !t.is_none()) => Err(PyValueError::new_err(
            "label_table= edits the labels= of the frame: give labels= too",
        )),
        None => Ok(None),
    }
}

impl Renderer {
    /// One frame of `volume` with a label map, on this renderer's thread
    /// count, from the cached scene when the pair is the last one rendered.
    /// Called with the GIL released.
    #[allow(clippy::too_many_arguments)]
    fn render_labels(
        &self,
        volume: &Arc<brickcast_core::Volume>,
        id: u64,
        tf: &CoreTf,
        settings: &RenderSettings,
        map: &Arc<LabelMap>,
        table: &LabelTable,
        mode: LabelMode,
    ) -> PyResult<brickcast_core::Image> {
        let scene = {
            let mut cache = self.scene.lock().unwrap_or_else(|e| e.into_inner());
            match cache
                .as_ref()
                .filter(|c| c.volume_id == id && c.pid == process_id() && Arc::ptr_eq(&c.labels, map))
            {
                Some(c) => c.scene.clone(),
                None => {
                    *cache = None;
                    // Macro cells on this process's pool (no lock is taken inside).
                    let scene = crate::threads::install(|| LabelScene::new(volume.clone(), map.clone()))
                        .map_err(label_error)?
                        .with_parallelism(self.par)
                        .map_err(value_error)?;
                    let scene = Arc::new(scene);
                    self.counters.lock().unwrap_or_else(|e| e.into_inner()).label_scenes += 1;
                    *cache = Some(CachedScene {
                        volume_id: id,
                        pid: process_id(),
                        labels: map.clone(),
                        scene: scene.clone(),
                    });
                    scene
                }
            }
        };
        scene.render(tf, settings, table, mode).map_err(label_error)
    }

    /// The core renderer for `volume`, bricking it if it is not the cached one.
    /// Called with the GIL released.
    fn core_for(&self, volume: &Arc<brickcast_core::Volume>, id: u64) -> PyResult<Arc<brickcast_core::Renderer>> {
        let mut cache = self.cache.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(c) = cache.as_ref().filter(|c| c.volume_id == id && c.pid == process_id()) {
            return Ok(c.renderer.clone());
        }
        // Free the old bricks (unless a frame in flight still holds them) before making new ones.
        *cache = None;
        let t = Instant::now();
        let options = RendererOptions {
            layout: self.layout,
            parallelism: self.par,
            traversal: self.traversal,
            ..Default::default()
        };
        let r = brickcast_core::Renderer::with_options(volume, options).map_err(renderer_error)?;
        let r = Arc::new(r);
        *cache = Some(Cached {
            volume_id: id,
            pid: process_id(),
            renderer: r.clone(),
        });
        let mut c = self.counters.lock().unwrap_or_else(|e| e.into_inner());
        c.brickings += 1;
        c.last_brick_ms = t.elapsed().as_secs_f64() * 1e3;
        Ok(r)
    }
}

#[pymethods]
impl Renderer {
    #[new]
    #[pyo3(signature = (threads=None, smt=None, brick=None, *, layout="bricked", traversal="block"))]
    fn py_new(
        threads: Option<usize>,
        smt: Option<usize>,
        brick: Option<&Bound<'_, PyAny>>,
        layout: &str,
        traversal: &str,
    ) -> PyResult<Self> {
        let detected = Parallelism::detect();
        let par = Parallelism::new(threads.unwrap_or(detected.cores()), smt.unwrap_or(detected.smt())).map_err(value_error)?;
        let layout = match layout {
            "bricked" => LayoutChoice::Bricked(BrickShape::new(brick_shape(brick)?).map_err(value_error)?),
            "linear" => LayoutChoice::Linear,
            _ => {
                return Err(PyValueError::new_err(format!(
                    "layout must be 'bricked' or 'linear', got '{layout}'"
                )))
            }
        };
        let traversal = match traversal {
            "block" => Traversal::Auto,
            "ray" => Traversal::RayByRay,
            _ => {
                return Err(PyValueError::new_err(format!(
                    "traversal must be 'block' or 'ray', got '{traversal}'"
                )))
            }
        };
        Ok(Renderer {
            par,
            asked: (threads, smt),
            layout,
            traversal,
            cache: Mutex::new(None),
            scene: Mutex::new(None),
            counters: Mutex::new(Counters::default()),
        })
    }

    /// Renders one frame of `volume` with the GIL released; returns (height, width, 4).
    ///
    /// tf: a TransferFunction, a preset name (over this volume's value range), or
    ///     None for the CLI's default (bone / ct-gray for CT-like data, mr-ramp / gray otherwise).
    /// camera: a Camera (default: anterior view, head up), or PyVista's
    ///     camera_position [(position), (focal_point), (view_up)] (orthographic, in `space`).
    /// size: (width, height), each 1..16384. mode: composite, mip (or maximum), minip (or
    ///     minimum) or average; blending= is an alias of mode= (PyVista's word), shade= of shading=.
    /// shading, ambient, diffuse, specular, specular_power: None takes the transfer
    ///     function's (Slicer's presets carry them), else on and brickcast's lighting.
    /// background: RGB in [0, 1] under an opaque uint8 image (default black): then
    ///     image[..., :3] is exactly what `brickcast render` writes to PNG; or
    ///     "transparent" (as transparent=True): uint8 RGBA with the opacity as alpha
    ///     (straight colour), what `brickcast render --background transparent` writes.
    /// dtype="float32": the renderer's premultiplied RGBA.
    /// interpolation: "linear" (trilinear, default) or "nearest" (true voxels).
    /// sample_distance (mm; default half the smallest spacing), gradient ("central" or
    ///     "sobel"), ert (early ray termination, 1 = off), jitter, crop (x0, y0, z0, x1, y1, z1
    ///     world mm), clip (px, py, pz, nx, ny, nz; the side the normal points to is kept): as the
    ///     CLI's flags, in `space`: "lps" (DICOM, ITK; the default) or "ras" (3D Slicer, nibabel). accel: "all" (default), "none", or a dict of the core's switches
    ///     (skip_blocks, skip_octree, invisibility_cache, entry_points, gradient_cache); the
    ///     image is the same either way.
    /// quality: "exact" (default: point samples, the reference image) or "high"
    ///     (pre-integrated segments; experimental, as the CLI's --quality).
    /// labels: a Labels drawn with the volume (composite only), as the CLI's --labels;
    ///     label_table: this frame's edits of its table (as Labels.edit); label_mode: "fused"
    ///     (default), "alone" or "colorize", as --label-mode.
    /// Bad values raise ValueError, wrong argument types TypeError.
    #[pyo3(signature = (volume, tf=None, camera=None, *, size=(512, 512), mode=None, shading=None, background=None,
        transparent=false, dtype="uint8", sample_distance=None, gradient="central", interpolation="linear", ert=0.99, jitter=true, crop=None, clip=None, accel=None,
        quality="exact", space="lps", blending=None, shade=None, ambient=None, diffuse=None, specular=None, specular_power=None, labels=None, label_table=None, label_mode="fused"),
        text_signature = "($self, volume, tf=None, camera=None, *, size=(512, 512), mode='composite', shading=None, background=None, transparent=False, dtype='uint8', sample_distance=None, gradient='central', interpolation='linear', ert=0.99, jitter=True, crop=None, clip=None, accel=None, quality='exact', space='lps', blending=None, shade=None, ambient=None, diffuse=None, specular=None, specular_power=None, labels=None, label_table=None, label_mode='fused')")]
    fn render<'py>(
        &self,
        py: Python<'py>,
        volume: PyRef<'py, Volume>,
        tf: Option<&Bound<'py, PyAny>>,
        camera: Option<&Bound<'py, PyAny>>,
        size: (usize, usize),
        mode: Option<&str>,
        shading: Option<bool>,
        background: Option<&Bound<'py, PyAny>>,
        transparent: bool,
        dtype: &str,
        sample_distance: Option<f64>,
        gradient: &str,
        interpolation: &str,
        ert: f32,
        jitter: bool,
        crop: Option<&Bound<'py, PyAny>>,
        clip: Option<&Bound<'py, PyAny>>,
        accel: Option<&Bound<'py, PyAny>>,
        quality: &str,
        space: &str,
        blending: Option<&str>,
        shade: Option<bool>,
        ambient: Option<f32>,
        diffuse: Option<f32>,
        specular: Option<f32>,
        specular_power: Option<f32>,
        labels: Option<PyRef<'py, Labels>>,
        label_table: Option<&Bound<'py, PyAny>>,
        label_mode: &str,
    ) -> PyResult<Bound<'py, PyAny>> {
        let labels = frame_labels(py, labels, label_table, label_mode)?;
        let accel = accel_options(py, accel)?;
        let space = crate::camera::space(space)?;
        let (blend, shading) = aliases(mode, blending, shading, shade)?;
        let view = view_of(camera, space)?;
        let tf = resolve_tf(tf, &volume, blend)?;
        let (gradient, interpolation) = (gradient.parse().map_err(value_error)?, interpolation.parse().map_err(value_error)?);
        let output = output_kind(background, transparent, dtype)?;
        let clipping = clipping(crop, clip, space)?;
        let settings = RenderOptions {
            size: [size.0, size.1],
            blend,
            sample_distance,
            shading,
            lighting: brickcast_core::transfer::LightingOptions {
                ambient,
                diffuse,
                specular,
                specular_power,
            },
            gradient,
            interpolation,
            ert,
            jitter,
            clipping,
            accel,
            view,
            quality: quality.parse().map_err(value_error)?,
        }
        .settings(&brickcast_core::render::VolumeInfo::of(&volume.inner), &tf)
        .map_err(value_error)?;
        let (vol, id) = (volume.inner.clone(), volume.id);
        drop(volume);
        enum Pixels {
            U8(Vec<u8>),
            F32(Vec<f32>),
        }
        // Not `threads::run`: a frame takes locks (see `threads`); core renderers use their own pools.
        let (pixels, w, h) = py.detach(|| -> PyResult<_> {
            let t = Instant::now();
            let (image, samples) = match &labels {
                Some((map, table, mode)) => (self.render_labels(&vol, id, &tf, &settings, map, table, *mode)?, 0),
                None => {
                    let (image, stats) = self.core_for(&vol, id)?.render_with_stats(&tf, &settings).map_err(render_error)?;
                    (image, stats.samples())
                }
            };
            let render_ms = t.elapsed().as_secs_f64() * 1e3;
            let t = Instant::now();
            let (w, h) = (image.width, image.height);
            let pixels = match output {
                Output::Opaque(bg) => Pixels::U8(image.to_rgba8(bg)),
                Output::Transparent => Pixels::U8(image.try_to_u8(Background::Transparent).map_err(render_error)?),
                Output::Float => Pixels::F32(image.pixels.into_flattened()),
            };
            let mut c = self.counters.lock().unwrap_or_else(|e| e.into_inner());
            c.frames += 1;
            c.last_render_ms = render_ms;
            c.last_convert_ms = t.elapsed().as_secs_f64() * 1e3;
            c.last_samples = samples;
            Ok((pixels, w, h))
        })?;
        // The Vec becomes the array's buffer: no copy.
        Ok(match pixels {
            Pixels::U8(v) => PyArray1::from_vec(py, v).reshape([h, w, 4])?.into_any(),
            Pixels::F32(v) => PyArray1::from_vec(py, v).reshape([h, w, 4])?.into_any(),
        })
    }

    /// Drops the bricked copy and the label scene (rebuilt by the next render).
    fn clear(&self) {
        *self.cache.lock().unwrap_or_else(|e| e.into_inner()) = None;
        *self.scene.lock().unwrap_or_else(|e| e.into_inner()) = None;
    }

    #[getter]
    fn threads(&self) -> usize {
        self.par.cores()
    }

    #[getter]
    fn smt(&self) -> usize {
        self.par.smt()
    }

    /// Cache and timing counters: brickings, label_scenes, frames, bytes held, last frame's times.
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let c = *self.counters.lock().unwrap_or_else(|e| e.into_inner());
        let (held, bytes) = match self.cache.lock().unwrap_or_else(|e| e.into_inner()).as_ref() {
            Some(k) => (Some(k.volume_id), k.renderer.layout_bytes()),
            None => (None, 0),
        };
        let d = PyDict::new(py);
        d.set_item("brickings", c.brickings)?;
        d.set_item("label_scenes", c.label_scenes)?;
        d.set_item("frames", c.frames)?;
        d.set_item("cached_volume", held)?;
        d.set_item("layout_bytes", bytes)?;
        d.set_item("threads", self.par.cores())?;
        d.set_item("smt", self.par.smt())?;
        d.set_item("last_brick_ms", c.last_brick_ms)?;
        d.set_item("last_render_ms", c.last_render_ms)?;
        d.set_item("last_convert_ms", c.last_convert_ms)?;
        d.set_item("last_samples", c.last_samples)?;
        Ok(d)
    }

    /// Pickles as its constructor's arguments (threads and smt as asked),
    /// without the cached bricks: each worker bricks its own volumes.
    #[allow(clippy::type_complexity)]
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(
        Bound<'py, PyAny>,
        (Option<usize>, Option<usize>, Option<[usize; 3]>, &'static str, &'static str),
    )> {
        let r = slf.get();
        let (brick, layout) = match r.layout {
            LayoutChoice::Linear => (None, "linear"),
            LayoutChoice::Bricked(b) => (Some(b.dims()), "bricked"),
        };
        let traversal = match r.traversal {
            Traversal::RayByRay => "ray",
            _ => "block",
        };
        let args = (r.asked.0, r.asked.1, brick, layout, traversal);
        Ok((slf.get_type().getattr("_from_state")?, args))
    }

    /// The renderer of a pickled state.
    #[staticmethod]
    fn _from_state(
        threads: Option<usize>,
        smt: Option<usize>,
        brick: Option<&Bound<'_, PyAny>>,
        layout: &str,
        traversal: &str,
    ) -> PyResult<Self> {
        Self::py_new(threads, smt, brick, layout, traversal)
    }

    fn __repr__(&self) -> String {
        let layout = match self.layout {
            LayoutChoice::Linear => "linear".to_string(),
            LayoutChoice::Bricked(b) => format!("bricked {:?}", b.dims()),
        };
        format!("Renderer(threads={}, smt={}, layout={layout})", self.par.cores(), self.par.smt())
    }
}
