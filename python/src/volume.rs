//! `brickcast.Volume`: a core [`Volume`](brickcast_core::Volume) behind an
//! `Arc`, with what its source said about it, and an identity that renderers
//! key their bricked copies on.
//!
//! A Volume is immutable: its samples and geometry never change after
//! construction, so "same `Volume` object" means "same bricks" and a
//! [`crate::renderer::Renderer`] never re-bricks it. Identities come from a
//! counter and are never reused (unlike Python's `id()`).

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use brickcast_core::math::Mat3;
use brickcast_core::space::Space;
use brickcast_core::{Geometry, ValueMapping};
use brickcast_io::{LoadOptions, RawOptions, SourceInfo};
use numpy::{Element, PyArray1, PyArrayDescrMethods, PyArrayMethods, PyReadonlyArray3, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

use crate::errors::{io_error, value_error};
use crate::intake::{self, Samples};

static NEXT_ID: AtomicU64 = AtomicU64::new(1);

/// A 3D scalar volume (CT, MR, ...) placed in patient space (LPS, mm). Immutable.
///
/// `array` is indexed [z, y, x] (numpy shape (nz, ny, nx)) whatever its memory
/// order, as SimpleITK's GetArrayFromImage gives it; for nibabel's [x, y, z]
/// pass `array.T` or use `brickcast.from_nibabel`. The samples are copied
/// once, into 16-bit stored samples (2 bytes a voxel); the array is not kept.
///
/// dtypes: uint8, int8, uint16, int16 (HU exact), uint32, int32, float32,
/// float64 (integral data spanning <= 65536 values exact, others quantized to
/// 65536 levels; NaN stored as the minimum). Others raise TypeError.
///
/// `spacing` and `origin` are (x, y, z) mm; `direction` is a 3x3 matrix (or 9
/// numbers, row-major, as SimpleITK's GetDirection()) whose column c is the
/// world direction of axis c. Bad shapes or geometry raise ValueError.
/// `modality` ("CT", "MR") only steers the default transfer function.
#[pyclass(frozen, module = "brickcast", name = "Volume")]
pub struct Volume {
    pub inner: Arc<brickcast_core::Volume>,
    pub id: u64,
    pub source: SourceInfo,
}

impl Volume {
    pub fn wrap(volume: brickcast_core::Volume, source: SourceInfo) -> Self {
        Volume {
            inner: Arc::new(volume),
            id: NEXT_ID.fetch_add(1, Ordering::Relaxed),
            source,
        }
    }

    /// The numpy dtype `.array` returns: the narrowest one that holds every value exactly.
    fn array_dtype(&self) -> &'static str {
        let m = self.inner.mapping();
        let (_, hi) = self.inner.stored_range();
        if m == ValueMapping::SIGNED16 {
            "int16"
        } else if m == ValueMapping::IDENTITY {
            if self.source.dtype == "uint8" && hi <= 255 {
                "uint8"
            } else {
                "uint16"
            }
        } else if m.scale == 1.0 && m.offset == -128.0 && self.source.dtype == "int8" {
            "int8"
        } else if self.source.dtype == "float32" {
            "float32"
        } else {
            "float64"
        }
    }
}

/// Three finite-or-not numbers from any sequence (tuple, list, numpy array);
/// the core checks the values themselves.
pub fn vec3(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<[f64; 3]> {
    let bad = || PyValueError::new_err(format!("{name} must be 3 numbers (x, y, z), got {obj}"));
    if obj.is_instance_of::<pyo3::types::PyString>() {
        return Err(bad());
    }
    let v: Vec<f64> = obj
        .try_iter()
        .map_err(|_| bad())?
        .map(|x| x?.extract::<f64>())
        .collect::<PyResult<_>>()
        .map_err(|_| bad())?;
    match v.as_slice() {
        [x, y, z] => Ok([*x, *y, *z]),
        _ => Err(bad()),
    }
}

/// A 3×3 matrix from a 3×3 array-like or 9 numbers in row-major order.
pub fn matrix3(py: Python<'_>, obj: &Bound<'_, PyAny>, name: &str) -> PyResult<[[f64; 3]; 3]> {
    let np = py.import("numpy")?;
    let bad = || PyValueError::new_err(format!("{name} must be a 3x3 matrix or 9 numbers (row-major), got {obj}"));
    let a = np.call_method1("asarray", (obj, "float64")).map_err(|_| bad())?;
    let shape: Vec<usize> = a.getattr("shape")?.extract()?;
    if shape != [3, 3] && shape != [9] {
        return Err(bad());
    }
    let flat: Vec<f64> = a.call_method0("ravel")?.call_method0("tolist")?.extract()?;
    Ok([
        [flat[0], flat[1], flat[2]],
        [flat[3], flat[4], flat[5]],
        [flat[6], flat[7], flat[8]],
    ])
}

/// A direction matrix (SimpleITK's `GetDirection()` order): column c is the
/// world direction of axis c.
fn direction(py: Python<'_>, obj: &Bound<'_, PyAny>) -> PyResult<Mat3> {
    Ok(Mat3 {
        m: matrix3(py, obj, "direction")?,
    })
}

pub(crate) fn geometry(
    py: Python<'_>,
    spacing: Option<&Bound<'_, PyAny>>,
    origin: Option<&Bound<'_, PyAny>>,
    dir: Option<&Bound<'_, PyAny>>,
) -> PyResult<Geometry> {
    let mut g = Geometry::default();
    if let Some(s) = spacing {
        g.spacing = vec3(s, "spacing")?;
    }
    if let Some(o) = origin {
        g.origin = vec3(o, "origin")?;
    }
    if let Some(d) = dir {
        if !d.is_none() {
            g.direction = direction(py, d)?;
        }
    }
    g.validate().map_err(value_error)?;
    Ok(g)
}

/// The accepted dtypes, for messages.
const DTYPES: &str = "uint8, int8, uint16, int16, uint32, int32, float32, float64";

fn typed<'py, T: Element>(a: &Bound<'py, PyAny>) -> PyResult<PyReadonlyArray3<'py, T>> {
    a.extract::<PyReadonlyArray3<'py, T>>()
}

/// Builds a core volume from any 3D array-like (numpy arrays as they are;
/// anything else through `numpy.asarray`, which does not copy buffers).
fn from_array(py: Python<'_>, array: &Bound<'_, PyAny>, geometry: Geometry) -> PyResult<(brickcast_core::Volume, String)> {
    let array = if array.cast::<PyUntypedArray>().is_ok() {
        array.clone()
    } else {
        py.import("numpy")?.call_method1("asarray", (array,))?
    };
    let untyped = array
        .cast::<PyUntypedArray>()
        .map_err(|_| PyTypeError::new_err("expected a numpy array"))?;
    if untyped.ndim() != 3 {
        return Err(PyValueError::new_err(format!(
            "expected a 3D array indexed [z, y, x], got {} dimensions with shape {:?}{}",
            untyped.ndim(),
            untyped.shape(),
            if untyped.ndim() == 4 {
                " (for a 4D series pick one volume, e.g. array[t])"
            } else {
                ""
            }
        )));
    }
    let dt = untyped.dtype();
    let name: String = dt.getattr("name")?.extract()?;
    // A view whose samples are misaligned or whose strides are not whole
    // samples (a field of a structured array, a byte-offset frombuffer) can't
    // be read as a typed view: numpy makes an aligned copy first (the one
    // case with two copies).
    let itemsize = dt.itemsize() as isize;
    let aligned: bool = array.getattr("flags")?.getattr("aligned")?.extract()?;
    if !aligned || untyped.strides().iter().any(|s| s % itemsize.max(1) != 0) {
        // `copy` always makes a new (aligned, C-ordered) buffer, so this recurses once;
        // `ascontiguousarray` would hand a contiguous misaligned view back as it is.
        let copy = array.call_method1("copy", ("C",))?;
        return from_array(py, &copy, geometry);
    }
    macro_rules! pick {
        ($($t:ty => $variant:ident),*) => {
            $(if dt.is_equiv_to(&numpy::dtype::<$t>(py)) {
                let ro = typed::<$t>(&array)?;
                let v = intake::to_volume(&Samples::$variant(ro.as_array()), geometry).map_err(value_error)?;
                return Ok((v, name));
            })*
        };
    }
    pick!(u8 => U8, i8 => I8, u16 => U16, i16 => I16, u32 => U32, i32 => I32, f32 => F32, f64 => F64);
    let byteorder = dt.byteorder();
    let hint = if byteorder == b'>' || byteorder == b'<' {
        " in non-native byte order: convert with array.astype(array.dtype.newbyteorder('='))".to_string()
    } else {
        format!(" (accepted: {DTYPES}); convert with e.g. array.astype(numpy.int16) for CT or numpy.float32")
    };
    Err(PyTypeError::new_err(format!("unsupported array dtype {name}{hint}")))
}

fn raw_options(
    dims: Option<&Bound<'_, PyAny>>,
    dtype: Option<&str>,
    endian: &str,
    spacing: Option<&Bound<'_, PyAny>>,
    offset: u64,
) -> PyResult<Option<RawOptions>> {
    match (dims, dtype) {
        (None, None) => Ok(None),
        (Some(d), Some(t)) => {
            let d: Vec<usize> = d
                .extract()
                .map_err(|_| PyValueError::new_err("raw_dims must be 3 integers (x, y, z)"))?;
            let dims: [usize; 3] = d
                .try_into()
                .map_err(|_| PyValueError::new_err("raw_dims must be 3 integers (x, y, z)"))?;
            brickcast_core::volume::check_dims(dims).map_err(value_error)?;
            let spacing = match spacing {
                Some(s) => vec3(s, "raw_spacing")?,
                None => [1.0; 3],
            };
            Ok(Some(RawOptions {
                dims,
                dtype: t.parse().map_err(|e| PyValueError::new_err(format!("raw_type: {e}")))?,
                endian: match endian {
                    "little" => brickcast_io::Endian::Little,
                    "big" => brickcast_io::Endian::Big,
                    _ => {
                        return Err(PyValueError::new_err(format!(
                            "raw_endian must be 'little' or 'big', got '{endian}'"
                        )))
                    }
                },
                spacing,
                header_offset: offset,
            }))
        }
        _ => Err(PyValueError::new_err("raw input needs both raw_dims and raw_type")),
    }
}

/// Loads any input the CLI opens: NRRD, NIfTI, MetaImage, VTK .vti, an OME-Zarr store (a folder or
/// an `http(s)://` URL), a DICOM file or
/// series directory (`series`: SeriesInstanceUID), raw with `raw_dims`,
/// `raw_type`, `raw_endian`, `raw_spacing`, `raw_offset`; `frame` picks one
/// volume of 4D data; `nifti_transform` is whose rule picks a NIfTI file's
/// sform or qform: "itk" (SimpleITK, 3D Slicer; the default) or "nibabel"
/// (the sform whenever sform_code > 0); for an OME-Zarr store, `level` picks
/// a pyramid level (0 = full resolution) and `memory_budget` (bytes, or a
/// string such as "2GiB") loads the finest level that renders within it.
/// The GIL is released while loading.
/// Missing files raise FileNotFoundError, bad or unsupported contents ValueError.
#[pyfunction]
#[pyo3(signature = (path, *, series=None, frame=None, raw_dims=None, raw_type=None, raw_endian="little", raw_spacing=None, raw_offset=0, nifti_transform="itk", level=None, memory_budget=None))]
#[allow(clippy::too_many_arguments)]
pub fn load(
    py: Python<'_>,
    path: PathBuf,
    series: Option<String>,
    frame: Option<usize>,
    raw_dims: Option<&Bound<'_, PyAny>>,
    raw_type: Option<&str>,
    raw_endian: &str,
    raw_spacing: Option<&Bound<'_, PyAny>>,
    raw_offset: u64,
    nifti_transform: &str,
    level: Option<usize>,
    memory_budget: Option<&Bound<'_, PyAny>>,
) -> PyResult<Volume> {
    let memory_budget = match memory_budget {
        None => None,
        Some(b) => Some(match b.extract::<u64>() {
            Ok(n) if n > 0 => n,
            Ok(_) => return Err(PyValueError::new_err("memory_budget must be at least 1 byte")),
            Err(_) => {
                let s: String = b
                    .extract()
                    .map_err(|_| PyValueError::new_err("memory_budget is a byte count or a size such as '2GiB'"))?;
                brickcast_io::parse_bytes(&s).map_err(|e| PyValueError::new_err(format!("memory_budget: {e}")))?
            }
        }),
    };
    let opts = LoadOptions {
        raw: raw_options(raw_dims, raw_type, raw_endian, raw_spacing, raw_offset)?,
        series,
        frame,
        nifti_transform: nifti_transform.parse().map_err(PyValueError::new_err)?,
        level,
        memory_budget,
    };
    let loaded = crate::threads::run(py, || brickcast_io::load(&path, &opts)).map_err(io_error)?;
    Ok(Volume::wrap(loaded.volume, loaded.info))
}

/// The CLI's built-in procedural CT phantom (HU), `size` as (x, y, z).
#[pyfunction]
#[pyo3(signature = (size=(256, 256, 256)))]
pub fn phantom(py: Python<'_>, size: (usize, usize, usize)) -> PyResult<Volume> {
    let dims = [size.0, size.1, size.2];
    let v = crate::threads::run(py, || brickcast_core::phantom::phantom(dims)).map_err(value_error)?;
    // The same SourceInfo as the CLI's, so the default transfer function matches.
    let info = SourceInfo {
        format: "phantom".into(),
        dtype: "int16".into(),
        modality: Some("CT".into()),
        description: Some(format!("built-in procedural CT phantom {dims:?}")),
        has_patient_orientation: true,
        notes: vec![],
    };
    Ok(Volume::wrap(v, info))
}

impl Volume {
    /// The voxel → world affine with its rows in `space`.
    fn affine_in<'py>(&self, py: Python<'py>, space: Space) -> PyResult<Bound<'py, PyAny>> {
        let a = self.inner.geometry().world_from_voxel();
        let (l, t) = (a.linear.m, a.translation.to_array());
        let rows = [0, 1, 2].map(|r| [l[r][0], l[r][1], l[r][2], t[r]]);
        // Each column (and the translation) is a world vector: flip it as a point.
        let cols = [0, 1, 2, 3].map(|c| space.from_lps([rows[0][c], rows[1][c], rows[2][c]]));
        let mut flat: Vec<f64> = (0..3).flat_map(|r| cols.map(|c| c[r])).collect();
        flat.extend([0.0, 0.0, 0.0, 1.0]);
        Ok(PyArray1::from_vec(py, flat).reshape([4, 4])?.into_any())
    }
}

#[pymethods]
impl Volume {
    #[new]
    #[pyo3(signature = (array, spacing=None, origin=None, direction=None, *, modality=None),
        text_signature = "(array, spacing=(1.0, 1.0, 1.0), origin=(0.0, 0.0, 0.0), direction=None, *, modality=None)")]
    fn py_new(
        py: Python<'_>,
        array: &Bound<'_, PyAny>,
        spacing: Option<&Bound<'_, PyAny>>,
        origin: Option<&Bound<'_, PyAny>>,
        direction: Option<&Bound<'_, PyAny>>,
        modality: Option<String>,
    ) -> PyResult<Self> {
        let g = geometry(py, spacing, origin, direction)?;
        let (v, dtype) = from_array(py, array, g)?;
        let info = SourceInfo {
            format: "numpy".into(),
            dtype,
            modality,
            has_patient_orientation: direction.is_some_and(|d| !d.is_none()),
            ..Default::default()
        };
        Ok(Volume::wrap(v, info))
    }

    /// (x, y, z) voxel counts.
    #[getter]
    fn dims(&self) -> (usize, usize, usize) {
        let d = self.inner.dims();
        (d[0], d[1], d[2])
    }

    /// numpy shape of `.array`: (z, y, x).
    #[getter]
    fn shape(&self) -> (usize, usize, usize) {
        let d = self.inner.dims();
        (d[2], d[1], d[0])
    }

    #[getter]
    fn spacing(&self) -> (f64, f64, f64) {
        let s = self.inner.geometry().spacing;
        (s[0], s[1], s[2])
    }

    #[getter]
    fn origin(&self) -> (f64, f64, f64) {
        let o = self.inner.geometry().origin;
        (o[0], o[1], o[2])
    }

    /// 3×3 float64 array; column c is the world (LPS) direction of axis c (x, y, z).
    #[getter]
    fn direction<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let m = self.inner.geometry().direction.m;
        let flat: Vec<f64> = m.iter().flatten().copied().collect();
        Ok(PyArray1::from_vec(py, flat).reshape([3, 3])?.into_any())
    }

    /// 4×4 float64 affine: world (LPS mm) = affine @ (i, j, k, 1), with
    /// (i, j, k) the voxel index along x, y, z (`array[k, j, i]`).
    #[getter]
    fn affine<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.affine_in(py, Space::Lps)
    }

    /// 4×4 float64 affine in RAS, nibabel's convention: (x, y, z) RAS mm =
    /// affine_ras @ (i, j, k, 1), i.e. `affine` with its x and y rows negated.
    /// (i, j, k) index x, y, z — nibabel's array order; this package's
    /// `array` is [z, y, x], so voxel `array[k, j, i]` is at index (i, j, k).
    #[getter]
    fn affine_ras<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.affine_in(py, Space::Ras)
    }

    /// Element type of the source ("int16", "float32", ...).
    #[getter]
    fn dtype(&self) -> &str {
        &self.source.dtype
    }

    #[getter]
    fn modality(&self) -> Option<&str> {
        self.source.modality.as_deref()
    }

    /// (min, max) data value (HU for CT).
    #[getter]
    fn value_range(&self) -> (f64, f64) {
        self.inner.value_range()
    }

    /// Bytes this volume's samples take (2 per voxel).
    #[getter]
    fn nbytes(&self) -> usize {
        self.inner.size_bytes()
    }

    /// The data values as a new numpy array indexed [z, y, x] (C order).
    #[getter]
    fn array<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v = &self.inner;
        let d = v.dims();
        let shape = [d[2], d[1], d[0]];
        let m = v.mapping();
        let a = match self.array_dtype() {
            "int16" => PyArray1::from_vec(py, intake::values(v, |s| (s ^ 0x8000) as i16))
                .reshape(shape)?
                .into_any(),
            "uint8" => PyArray1::from_vec(py, intake::values(v, |s| s as u8)).reshape(shape)?.into_any(),
            "uint16" => PyArray1::from_vec(py, v.data().to_vec()).reshape(shape)?.into_any(),
            "int8" => PyArray1::from_vec(py, intake::values(v, |s| (s as u8 ^ 0x80) as i8))
                .reshape(shape)?
                .into_any(),
            "float32" => PyArray1::from_vec(py, intake::values(v, |s| m.to_value(s as f64) as f32))
                .reshape(shape)?
                .into_any(),
            _ => PyArray1::from_vec(py, intake::values(v, |s| m.to_value(s as f64)))
                .reshape(shape)?
                .into_any(),
        };
        Ok(a)
    }

    /// A Volume from a 3D `vtkImageData` or `pyvista.ImageData` (duck-typed; VTK is
    /// imported only here), keeping origin, spacing and direction; its active
    /// point scalars (else the first one-component point array). Keyword
    /// arguments go to `Volume` (e.g. `modality="CT"`). See `brickcast._vtk`.
    #[staticmethod]
    #[pyo3(signature = (image, **kwargs))]
    fn from_vtk<'py>(py: Python<'py>, image: &Bound<'py, PyAny>, kwargs: Option<&Bound<'py, PyDict>>) -> PyResult<Bound<'py, PyAny>> {
        py.import("brickcast._vtk")?.getattr("from_vtk")?.call((image,), kwargs)
    }

    /// This volume as a `pyvista.ImageData`: `.array` as point data `name`
    /// (the active scalars), with origin, spacing and direction. Raises
    /// ImportError when pyvista is not installed.
    #[pyo3(signature = (name="values"))]
    fn to_pyvista<'py>(slf: &Bound<'py, Self>, name: &str) -> PyResult<Bound<'py, PyAny>> {
        let py = slf.py();
        py.import("brickcast._vtk")?.getattr("to_pyvista")?.call1((slf, name))
    }

    /// What `brickcast info --json` prints, as a dict.
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let v = &self.inner;
        let g = v.geometry();
        let d = PyDict::new(py);
        d.set_item("format", &self.source.format)?;
        d.set_item("dims", v.dims().to_vec())?;
        d.set_item("spacing", g.spacing.to_vec())?;
        d.set_item("origin", g.origin.to_vec())?;
        d.set_item("direction", g.direction.m.iter().flatten().copied().collect::<Vec<f64>>())?;
        d.set_item("dtype", &self.source.dtype)?;
        let (lo, hi) = v.value_range();
        d.set_item("value_range", vec![lo, hi])?;
        let m = PyDict::new(py);
        m.set_item("scale", v.mapping().scale)?;
        m.set_item("offset", v.mapping().offset)?;
        d.set_item("value_mapping", m)?;
        d.set_item("memory_bytes", v.size_bytes())?;
        d.set_item("modality", &self.source.modality)?;
        d.set_item("description", &self.source.description)?;
        d.set_item("notes", &self.source.notes)?;
        Ok(d)
    }

    /// Jupyter's picture of the volume (the last expression of a cell): a
    /// 256×256 PNG rendered by the shared default renderer with the default
    /// transfer function and view, as `brickcast.render(volume, size=(256, 256))`.
    /// The renderer keeps the bricks, so rendering this volume next is quick.
    fn _repr_png_<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyBytes>> {
        let py = slf.py();
        let brickcast = py.import("brickcast")?;
        let kwargs = PyDict::new(py);
        kwargs.set_item("size", (256, 256))?;
        let image = brickcast.call_method("render", (slf,), Some(&kwargs))?;
        Ok(brickcast.call_method1("encode_png", (image,))?.cast_into::<PyBytes>()?)
    }

    /// Not pickled: a volume is hundreds of MB that a scheduler should not
    /// carry. Raises TypeError saying what to send instead.
    fn __reduce__(&self) -> PyResult<()> {
        Err(pyo3::exceptions::PyTypeError::new_err(
            "brickcast.Volume is not pickled (it holds the voxels): send the file's path and call \
             brickcast.load(path) in the worker, or send the numpy array and build the Volume there",
        ))
    }

    fn __repr__(&self) -> String {
        let d = self.inner.dims();
        let s = self.inner.geometry().spacing;
        let (lo, hi) = self.inner.value_range();
        format!(
            "Volume(dims=(x={}, y={}, z={}), dtype={}, spacing=({:.4}, {:.4}, {:.4}), value_range=({lo}, {hi}), source={})",
            d[0], d[1], d[2], self.source.dtype, s[0], s[1], s[2], self.source.format
        )
    }
}
