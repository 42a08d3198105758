//! `brickcast.Camera`: the core's [`ViewSettings`] (VTK meanings, degrees),
//! validated on every change so a bad value fails where it is set.

use brickcast_core::{Projection, ViewSettings};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::errors::value_error;
use crate::volume::matrix3;

/// View parameters with VTK's meanings (degrees), validated when set.
///
/// The default camera faces the patient's anterior, head up (patient right on
/// the image's left), framed on the volume. azimuth turns about view-up,
/// elevation about the right axis (positive looks from above), roll about the
/// view direction; zoom > 1 magnifies; projection "ortho" or "perspective"
/// (view_angle, dolly: perspective). pan shifts in the image plane (half image
/// heights); orientation, a 3x3 rotation, replaces azimuth/elevation/roll.
#[pyclass(module = "brickcast", name = "Camera", from_py_object)]
#[derive(Clone)]
pub struct Camera {
    pub view: ViewSettings,
}

fn projection(name: &str) -> PyResult<Projection> {
    match name {
        "ortho" | "orthographic" => Ok(Projection::Orthographic),
        "perspective" => Ok(Projection::Perspective),
        _ => Err(PyValueError::new_err(format!(
            "projection must be 'ortho' or 'perspective', got '{name}'"
        ))),
    }
}

impl Camera {
    fn update(&mut self, f: impl FnOnce(&mut ViewSettings)) -> PyResult<()> {
        let mut v = self.view;
        f(&mut v);
        v.validate().map_err(value_error)?;
        self.view = v;
        Ok(())
    }
}

#[pymethods]
impl Camera {
    #[new]
    #[pyo3(signature = (azimuth=0.0, elevation=0.0, roll=0.0, zoom=1.0, projection="ortho", *, view_angle=30.0, dolly=1.0, pan=(0.0, 0.0), orientation=None))]
    fn py_new(
        py: Python<'_>,
        azimuth: f64,
        elevation: f64,
        roll: f64,
        zoom: f64,
        projection: &str,
        view_angle: f64,
        dolly: f64,
        pan: (f64, f64),
        orientation: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        // `..Default::default()` keeps this compiling as the core adds view fields.
        #[allow(clippy::needless_update)]
        let view = ViewSettings {
            projection: self::projection(projection)?,
            azimuth,
            elevation,
            roll,
            zoom,
            view_angle,
            dolly,
            pan: [pan.0, pan.1],
            orientation: orientation
                .filter(|o| !o.is_none())
                .map(|o| matrix3(py, o, "orientation"))
                .transpose()?,
            ..Default::default()
        };
        view.validate().map_err(value_error)?;
        Ok(Camera { view })
    }

    #[getter]
    fn azimuth(&self) -> f64 {
        self.view.azimuth
    }
    #[setter]
    fn set_azimuth(&mut self, v: f64) -> PyResult<()> {
        self.update(|s| s.azimuth = v)
    }
    #[getter]
    fn elevation(&self) -> f64 {
        self.view.elevation
    }
    #[setter]
    fn set_elevation(&mut self, v: f64) -> PyResult<()> {
        self.update(|s| s.elevation = v)
    }
    #[getter]
    fn roll(&self) -> f64 {
        self.view.roll
    }
    #[setter]
    fn set_roll(&mut self, v: f64) -> PyResult<()> {
        self.update(|s| s.roll = v)
    }
    #[getter]
    fn zoom(&self) -> f64 {
        self.view.zoom
    }
    #[setter]
    fn set_zoom(&mut self, v: f64) -> PyResult<()> {
        self.update(|s| s.zoom = v)
    }
    #[getter]
    fn view_angle(&self) -> f64 {
        self.view.view_angle
    }
    #[setter]
    fn set_view_angle(&mut self, v: f64) -> PyResult<()> {
        self.update(|s| s.view_angle = v)
    }
    #[getter]
    fn dolly(&self) -> f64 {
        self.view.dolly
    }
    #[setter]
    fn set_dolly(&mut self, v: f64) -> PyResult<()> {
        self.update(|s| s.dolly = v)
    }
    /// Shift in the image plane (right, up), in half image heights.
    #[getter]
    fn pan(&self) -> (f64, f64) {
        (self.view.pan[0], self.view.pan[1])
    }
    #[setter]
    fn set_pan(&mut self, v: (f64, f64)) -> PyResult<()> {
        self.update(|s| s.pan = [v.0, v.1])
    }
    /// None, or the 3x3 rotation (row-major nested lists) used instead of azimuth/elevation/roll.
    #[getter]
    fn orientation(&self) -> Option<[[f64; 3]; 3]> {
        self.view.orientation
    }
    #[setter]
    fn set_orientation(&mut self, py: Python<'_>, o: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        let m = o.filter(|o| !o.is_none()).map(|o| matrix3(py, o, "orientation")).transpose()?;
        self.update(|s| s.orientation = m)
    }
    #[getter]
    fn projection(&self) -> &'static str {
        match self.view.projection {
            Projection::Orthographic => "ortho",
            Projection::Perspective => "perspective",
        }
    }
    #[setter]
    fn set_projection(&mut self, name: &str) -> PyResult<()> {
        let p = projection(name)?;
        self.update(|s| s.projection = p)
    }

    /// A copy with `degrees` added to the azimuth (one turntable step).
    fn orbited(&self, degrees: f64) -> PyResult<Self> {
        let mut c = self.clone();
        c.update(|s| s.azimuth += degrees)?;
        Ok(c)
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.view == other.view
    }

    fn __repr__(&self) -> String {
        let v = &self.view;
        format!(
            "Camera(azimuth={}, elevation={}, roll={}, zoom={}, projection='{}', view_angle={}, dolly={}, pan={:?}{})",
            v.azimuth,
            v.elevation,
            v.roll,
            v.zoom,
            self.projection(),
            v.view_angle,
            v.dolly,
            (v.pan[0], v.pan[1]),
            match v.orientation {
                Some(m) => format!(", orientation={m:?}"),
                None => String::new(),
            }
        )
    }
}
