//! `brickcast.TransferFunction`: the core's piecewise-linear colour and
//! opacity over data values (HU for CT), immutable. Its revision is the
//! core's, so anything cached on a transfer function can key on it.

use brickcast_core::transfer::presets;
use brickcast_core::TransferFunction as CoreTf;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::value_error;
use crate::volume::Volume;

/// Piecewise-linear colour and opacity over data values (HU for CT). Immutable.
///
/// colors: rows (value, r, g, b), components in [0, 1]; opacities: rows
/// (value, alpha); values non-decreasing. alpha holds over unit_distance mm and
/// is corrected for the sample distance (VTK's scalar opacity unit distance).
/// Bad points raise ValueError naming the point.
#[pyclass(frozen, module = "brickcast", name = "TransferFunction")]
pub struct TransferFunction {
    pub inner: CoreTf,
}

/// Points from any iterable of rows (list of tuples, an (N, k) numpy array).
fn rows(obj: &Bound<'_, PyAny>, k: usize, what: &str) -> PyResult<Vec<Vec<f64>>> {
    let bad = |i: usize| PyValueError::new_err(format!("{what} point {i} must be {k} numbers"));
    let mut out = Vec::new();
    for (i, row) in obj
        .try_iter()
        .map_err(|_| PyValueError::new_err(format!("{what} must be a sequence of points")))?
        .enumerate()
    {
        let row = row?;
        let v: Vec<f64> = row.extract().map_err(|_| bad(i))?;
        if v.len() != k {
            return Err(bad(i));
        }
        out.push(v);
    }
    Ok(out)
}

/// The preset `name` over `value_range` (used by the range-relative `gray` and `mr-ramp`).
pub fn preset_for(name: &str, value_range: Option<(f64, f64)>) -> PyResult<CoreTf> {
    let relative = matches!(name, "gray" | "mr-ramp");
    let range = match value_range {
        Some(r) => r,
        None if relative => {
            return Err(PyValueError::new_err(format!(
                "preset '{name}' is relative to the volume's value range: pass volume= or value_range="
            )))
        }
        None => (0.0, 1.0),
    };
    presets::preset(name, range).map_err(value_error)
}

#[pymethods]
impl TransferFunction {
    #[new]
    /// colors [(value, r, g, b)], opacities [(value, alpha)], unit_distance (mm over which
    /// alpha holds); optional gradient_opacities [(magnitude in value units per mm, factor)]
    /// (VTK's gradient opacity, multiplied into the opacity), shading (bool) and lighting
    /// ({"ambient", "diffuse", "specular", "specular_power"}), used when render() leaves them open.
    #[pyo3(signature = (colors, opacities, unit_distance=1.0, *, gradient_opacities=None, shading=None, lighting=None))]
    fn py_new(
        colors: &Bound<'_, PyAny>,
        opacities: &Bound<'_, PyAny>,
        unit_distance: f64,
        gradient_opacities: Option<&Bound<'_, PyAny>>,
        shading: Option<bool>,
        lighting: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let c = rows(colors, 4, "colors")?
            .into_iter()
            .map(|r| (r[0], [r[1] as f32, r[2] as f32, r[3] as f32]))
            .collect();
        let pairs = |obj: &Bound<'_, PyAny>, what: &str| -> PyResult<Vec<(f64, f32)>> {
            Ok(rows(obj, 2, what)?.into_iter().map(|r| (r[0], r[1] as f32)).collect())
        };
        let o = pairs(opacities, "opacities")?;
        let g = gradient_opacities
            .map(|g| pairs(g, "gradient_opacities"))
            .transpose()?
            .unwrap_or_default();
        let lighting = lighting
            .map(|l| {
                let json = l.py().import("json")?.call_method1("dumps", (l,))?.extract::<String>()?;
                serde_json::from_str::<brickcast_core::shading::Lighting>(&json).map_err(|e| value_error(format!("lighting: {e}")))
            })
            .transpose()?;
        let inner = CoreTf::new(c, o, unit_distance)
            .and_then(|t| t.with_gradient_opacity(g))
            .and_then(|t| t.with_material(brickcast_core::transfer::Material { shading, lighting }))
            .map_err(value_error)?;
        Ok(TransferFunction { inner })
    }

    /// A Slicer volume property: a `.vp.json` document, a `.vp` file's text, or an MRML
    /// document of presets (`name` picks one of several). Raises ValueError otherwise.
    #[staticmethod]
    #[pyo3(signature = (text, *, name=None, vp=false))]
    fn from_slicer(text: &str, name: Option<&str>, vp: bool) -> PyResult<Self> {
        let file = if vp { "file.vp" } else { "file" };
        let inner = brickcast_core::transfer::slicer::parse_any(text, file, name).map_err(value_error)?;
        Ok(TransferFunction { inner })
    }

    /// This transfer function as a Slicer `.vp.json` document.
    #[pyo3(signature = (name="brickcast"))]
    fn to_slicer_json(&self, name: &str) -> String {
        brickcast_core::transfer::slicer::to_json(&self.inner, name)
    }

    /// [(gradient magnitude, factor), ...]; empty when there is none.
    #[getter]
    fn gradient_opacities(&self) -> Vec<(f64, f32)> {
        self.inner.gradient_opacities().to_vec()
    }

    /// The shading this function asks for (None: the renderer's default, on).
    #[getter]
    fn shading(&self) -> Option<bool> {
        self.inner.material().shading
    }

    /// The lighting this function asks for, as a dict, or None.
    #[getter]
    fn lighting<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(l) = self.inner.material().lighting else { return Ok(None) };
        let d = PyDict::new(py);
        d.set_item("ambient", l.ambient)?;
        d.set_item("diffuse", l.diffuse)?;
        d.set_item("specular", l.specular)?;
        d.set_item("specular_power", l.specular_power)?;
        Ok(Some(d))
    }

    /// A named preset (see `brickcast.presets()`).
    #[staticmethod]
    #[pyo3(signature = (name, *, volume=None, value_range=None))]
    fn preset(name: &str, volume: Option<PyRef<'_, Volume>>, value_range: Option<(f64, f64)>) -> PyResult<Self> {
        let range = value_range.or(volume.map(|v| v.inner.value_range()));
        Ok(TransferFunction {
            inner: preset_for(name, range)?,
        })
    }

    /// Parses the CLI's `--tf` JSON.
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        Ok(TransferFunction {
            inner: CoreTf::from_json(text).map_err(value_error)?,
        })
    }

    fn to_json(&self) -> String {
        self.inner.to_json()
    }

    /// Pickles as its JSON (points, gradient opacity, material), so a
    /// transfer function reaches dask or multiprocessing workers; the copy
    /// gets a revision of the process that unpickles it.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        Ok((slf.get_type().getattr("from_json")?, (slf.get().inner.to_json(),)))
    }

    /// [(value, r, g, b), ...]
    #[getter]
    fn colors(&self) -> Vec<(f64, f32, f32, f32)> {
        self.inner.colors().iter().map(|(v, c)| (*v, c[0], c[1], c[2])).collect()
    }

    /// [(value, alpha), ...]; alpha holds over `unit_distance` mm.
    #[getter]
    fn opacities(&self) -> Vec<(f64, f32)> {
        self.inner.opacities().to_vec()
    }

    #[getter]
    fn unit_distance(&self) -> f64 {
        self.inner.unit_distance()
    }

    /// Changes with every new transfer function; caches key on it.
    #[getter]
    fn revision(&self) -> u64 {
        self.inner.revision()
    }

    fn __repr__(&self) -> String {
        format!(
            "TransferFunction({} colors, {} opacities, unit_distance={})",
            self.inner.colors().len(),
            self.inner.opacities().len(),
            self.inner.unit_distance()
        )
    }
}

/// {name: description} of every preset, in the CLI's order.
#[pyfunction]
pub fn presets_dict(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    for p in presets::all() {
        d.set_item(p.name, p.description.as_ref())?;
    }
    Ok(d)
}
