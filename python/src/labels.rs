//! `brickcast.Labels`: a label map (segmentation) and its label table, for
//! `Renderer.render(..., labels=...)`.
//!
//! Like [`crate::volume::Volume`] a Labels is immutable: the map sits behind
//! an `Arc`, so [`Labels::edit`] makes a new Labels with another table that
//! shares the voxels. The table crosses into Python as a dict
//! `{value: {"name", "color", "opacity", "visible"}}`, and edits go the other
//! way in the CLI's `--label-colors` JSON form, through the same parser
//! (`LabelTable::apply_json`), so a bad edit gets the CLI's message.

use std::path::PathBuf;
use std::sync::Arc;

use brickcast_core::labels::{Label, LabelMap, LabelTable};
use brickcast_io::LoadOptions;
use numpy::{PyReadonlyArrayDyn, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::errors::{io_error, value_error};

/// A label map (organs, structures) in patient space, on its own grid, with
/// a name, colour, opacity and visibility per label. Immutable.
///
/// `array`: whole numbers 0..65535 (0 is background), indexed [z, y, x] as a
/// Volume's, or [layer, z, y, x] for overlapping segments (one layer each);
/// any integer or bool dtype. `spacing`, `origin`, `direction` as for
/// Volume, or `like=volume` to take a volume's grid. `table`: edits as
/// accepted by :meth:`edit`. Labels are drawn from a stable palette,
/// named "label N", unless edited.
#[pyclass(frozen, module = "brickcast", name = "Labels")]
pub struct Labels {
    pub map: Arc<LabelMap>,
    pub table: LabelTable,
    format: String,
    notes: Vec<String>,
}

/// Every whole-number dtype numpy has (bool too: a mask).
const INTEGER_KINDS: &str = "biu";

/// The layers of a 3-D or 4-D integer array as u16 (values checked first).
fn layers_of(py: Python<'_>, array: &Bound<'_, PyAny>) -> PyResult<([usize; 3], Vec<Vec<u16>>)> {
    let np = py.import("numpy")?;
    let array = if array.cast::<PyUntypedArray>().is_ok() {
        array.clone()
    } else {
        np.call_method1("asarray", (array,))?
    };
    let untyped = array
        .cast::<PyUntypedArray>()
        .map_err(|_| PyTypeError::new_err("expected a numpy array of labels"))?;
    let kind: String = untyped.dtype().getattr("kind")?.extract()?;
    if !INTEGER_KINDS.contains(kind.as_str()) {
        let name: String = untyped.dtype().getattr("name")?.extract()?;
        return Err(PyTypeError::new_err(format!(
            "labels must be whole numbers (an integer or bool dtype), got {name}; for a float mask use array.round().astype(numpy.uint16)"
        )));
    }
    let shape = untyped.shape().to_vec();
    let (n, zyx) = match shape.as_slice() {
        [z, y, x] => (1, [*z, *y, *x]),
        [l, z, y, x] => (*l, [*z, *y, *x]),
        _ => {
            return Err(PyValueError::new_err(format!(
                "expected labels indexed [z, y, x] or [layer, z, y, x], got shape {shape:?}"
            )))
        }
    };
    let dims = [zyx[2], zyx[1], zyx[0]];
    brickcast_core::volume::check_dims(dims).map_err(value_error)?;
    if n == 0 || n > brickcast_core::labels::MAX_LAYERS {
        return Err(PyValueError::new_err(format!(
            "a label map has 1 to {} layers, got {n}",
            brickcast_core::labels::MAX_LAYERS
        )));
    }
    if untyped.len() > 0 {
        let (lo, hi): (i128, i128) = (
            array.call_method0("min")?.call_method0("item")?.extract::<i128>()?,
            array.call_method0("max")?.call_method0("item")?.extract::<i128>()?,
        );
        if lo < 0 || hi > u16::MAX as i128 {
            return Err(PyValueError::new_err(format!(
                "label values must be in 0..65535, the array holds {lo}..{hi}"
            )));
        }
    }
    // One C-ordered uint16 copy (none when it already is one).
    let u16s = np.call_method1("ascontiguousarray", (array, "uint16"))?;
    let ro: PyReadonlyArrayDyn<'_, u16> = u16s.extract()?;
    let flat = ro.as_slice().map_err(value_error)?;
    let per = dims.iter().product::<usize>();
    Ok((dims, flat.chunks_exact(per).map(<[u16]>::to_vec).collect()))
}

/// `{"name", "color", "opacity", "visible"}` of one label.
fn label_dict<'py>(py: Python<'py>, l: &Label) -> PyResult<Bound<'py, PyDict>> {
    let e = PyDict::new(py);
    e.set_item("name", &l.name)?;
    e.set_item("color", (l.color[0], l.color[1], l.color[2]))?;
    e.set_item("opacity", l.opacity)?;
    e.set_item("visible", l.visible)?;
    Ok(e)
}

impl Labels {
    fn wrap(map: LabelMap, table: LabelTable, format: String, notes: Vec<String>) -> Self {
        Labels {
            map: Arc::new(map),
            table,
            format,
            notes,
        }
    }

    /// The table with `edits` (a dict, a JSON string, or None) applied.
    pub fn table_with(&self, py: Python<'_>, edits: Option<&Bound<'_, PyAny>>) -> PyResult<LabelTable> {
        let mut t = self.table.clone();
        if let Some(e) = edits.filter(|e| !e.is_none()) {
            let json: String = if let Ok(s) = e.extract::<String>() {
                s
            } else if e.is_instance_of::<PyDict>() {
                py.import("json")?.call_method1("dumps", (e,))?.extract()?
            } else {
                return Err(PyTypeError::new_err(format!(
                    "label edits must be a dict {{value or name: {{\"name\", \"color\", \"opacity\", \"visible\"}}}}, got {}",
                    e.get_type().name()?
                )));
            };
            t.apply_json(&json).map_err(value_error)?;
        }
        Ok(t)
    }
}

#[pymethods]
impl Labels {
    #[new]
    #[pyo3(signature = (array, spacing=None, origin=None, direction=None, *, like=None, table=None))]
    fn py_new(
        py: Python<'_>,
        array: &Bound<'_, PyAny>,
        spacing: Option<&Bound<'_, PyAny>>,
        origin: Option<&Bound<'_, PyAny>>,
        direction: Option<&Bound<'_, PyAny>>,
        like: Option<PyRef<'_, crate::volume::Volume>>,
        table: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let g = match like {
            Some(v) => {
                if spacing.is_some() || origin.is_some() || direction.is_some() {
                    return Err(PyValueError::new_err("give like= or spacing/origin/direction, not both"));
                }
                *v.inner.geometry()
            }
            None => crate::volume::geometry(py, spacing, origin, direction)?,
        };
        let (dims, layers) = layers_of(py, array)?;
        let map = crate::threads::run(py, || -> Result<_, String> {
            let map = LabelMap::new(dims, layers, g).map_err(|e| e.to_string())?;
            let values: Vec<u16> = map.counts().into_keys().collect();
            Ok((map, values))
        });
        let (map, values) = map.map_err(PyValueError::new_err)?;
        let l = Labels::wrap(map, LabelTable::with_palette(values), "numpy".into(), vec![]);
        let t = l.table_with(py, table)?;
        Ok(Labels { table: t, ..l })
    }

    /// A new Labels sharing this one's voxels, with `edits` applied to the
    /// table: a dict `{value or name or "*": {"name": str, "color": (r, g, b),
    /// "opacity": a, "visible": bool}}` (every field optional; colours in
    /// [0, 1] or 0-255), as the CLI's --label-colors JSON.
    fn edit(&self, py: Python<'_>, edits: &Bound<'_, PyAny>) -> PyResult<Labels> {
        Ok(Labels {
            map: self.map.clone(),
            table: self.table_with(py, Some(edits))?,
            format: self.format.clone(),
            notes: self.notes.clone(),
        })
    }

    /// The label table: `{value: {"name", "color", "opacity", "visible"}}`.
    #[getter]
    fn table<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (v, l) in self.table.iter() {
            d.set_item(v, label_dict(py, l)?)?;
        }
        Ok(d)
    }

    /// One dict per label: value, name, color, opacity, visible, voxels and
    /// ml (volume in millilitres), as `brickcast info --labels --json`.
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let rows = PyList::empty(py);
        for r in crate::threads::run(py, || self.map.rows(&self.table)) {
            let e = label_dict(py, &r.label)?;
            e.set_item("value", r.value)?;
            e.set_item("voxels", r.voxels)?;
            e.set_item("ml", r.ml)?;
            rows.append(e)?;
        }
        Ok(rows)
    }

    /// (x, y, z) voxel counts of the label grid.
    #[getter]
    fn dims(&self) -> (usize, usize, usize) {
        let d = self.map.dims();
        (d[0], d[1], d[2])
    }

    /// Number of layers (overlapping segments sit in different layers).
    #[getter]
    fn layers(&self) -> usize {
        self.map.layers().len()
    }

    #[getter]
    fn spacing(&self) -> (f64, f64, f64) {
        let s = self.map.geometry().spacing;
        (s[0], s[1], s[2])
    }

    #[getter]
    fn origin(&self) -> (f64, f64, f64) {
        let o = self.map.geometry().origin;
        (o[0], o[1], o[2])
    }

    /// "seg.nrrd", "numpy", or the format of the file read as labels.
    #[getter]
    fn format(&self) -> &str {
        &self.format
    }

    /// What the loader noticed (e.g. how a class list applied).
    #[getter]
    fn notes(&self) -> Vec<String> {
        self.notes.clone()
    }

    fn __len__(&self) -> usize {
        self.table.len()
    }

    /// Not pickled, as a Volume is not: raises TypeError saying what to send instead.
    fn __reduce__(&self) -> PyResult<()> {
        Err(pyo3::exceptions::PyTypeError::new_err(
            "brickcast.Labels is not pickled (it holds the voxels): send the file's path and call \
             brickcast.load_labels(path) in the worker, or send the numpy array and build the Labels there",
        ))
    }

    fn __repr__(&self) -> String {
        let d = self.map.dims();
        format!(
            "Labels({} labels, {} layer(s), {}x{}x{}, {})",
            self.table.len(),
            self.map.layers().len(),
            d[0],
            d[1],
            d[2],
            self.format
        )
    }
}

/// Loads a label map: a Slicer `.seg.nrrd` (segment names, colours, layers)
/// or any volume of whole-number labels brickcast reads (a TotalSegmentator
/// NIfTI mask, NRRD, MetaImage, ...). `colors`: files applied in order, as
/// the CLI's --label-colors (JSON edits, or a class list: CSV
/// `value,name[,r,g,b[,a]]`, a Slicer colour table, an ITK-SNAP label
/// description). The GIL is released while loading. Missing files raise
/// FileNotFoundError, bad contents ValueError.
#[pyfunction]
#[pyo3(signature = (path, *, colors=None))]
pub fn load_labels(py: Python<'_>, path: PathBuf, colors: Option<Vec<PathBuf>>) -> PyResult<Labels> {
    let mut l = crate::threads::run(py, || brickcast_io::labels::load_labels(&path, &LoadOptions::default())).map_err(io_error)?;
    for c in colors.unwrap_or_default() {
        l.apply_colors_file(&c).map_err(io_error)?;
    }
    Ok(Labels::wrap(l.map, l.table, l.format, l.notes))
}
