//! `brickcast.Camera`: the core's [`ViewSettings`] (VTK meanings, degrees),
//! validated on every change so a bad value fails where it is set; also a
//! camera given as VTK gives one (position, focal point, view-up: core's
//! [`LookAt`]), in LPS or RAS.

use brickcast_core::camera::LookAt;
use brickcast_core::space::Space;
use brickcast_core::{Projection, ViewSettings};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::errors::value_error;
use crate::volume::{matrix3, vec3};

/// View parameters with VTK's meanings (degrees), validated when set.
///
/// The default camera faces the patient's anterior, head up (patient right on
/// the image's left), framed on the volume. azimuth turns about view-up,
/// elevation about the right axis (positive looks from above), roll about the
/// view direction; zoom > 1 magnifies; projection "ortho" or "perspective"
/// (view_angle, dolly: perspective). pan shifts in the image plane (half image
/// heights); orientation, a 3x3 rotation, replaces azimuth/elevation/roll.
/// position, focal_point and view_up (world mm, in `space`: "lps" or "ras")
/// place the camera as vtkCamera does instead of the angles: a perspective
/// eye sits at position, an orthographic camera takes only the direction
/// from it; the image is centred on focal_point.
#[pyclass(module = "brickcast", name = "Camera", from_py_object)]
#[derive(Clone)]
pub struct Camera {
    pub view: ViewSettings,
}

/// A projection name, parsed by core (`ortho`, `orthographic`, `perspective`).
fn projection(name: &str) -> PyResult<Projection> {
    name.parse().map_err(value_error)
}

/// A space name, parsed by core (`lps`, `ras`).
pub fn space(name: &str) -> PyResult<Space> {
    name.parse().map_err(value_error)
}

/// `(position, focal_point, view_up)` typed in `space`, as core's LPS [`LookAt`].
fn look_at(position: [f64; 3], focal_point: [f64; 3], view_up: [f64; 3], space: Space) -> LookAt {
    LookAt {
        position: space.to_lps(position),
        focal_point: space.to_lps(focal_point),
        view_up: space.to_lps(view_up),
    }
}

impl Camera {
    /// PyVista's `camera_position`: `[(position), (focal_point), (view_up)]`.
    pub fn from_triple(obj: &Bound<'_, PyAny>, space: Space) -> PyResult<Self> {
        let t: Vec<Bound<'_, PyAny>> = obj.try_iter()?.collect::<PyResult<_>>()?;
        if t.len() != 3 {
            return Err(PyValueError::new_err(format!(
                "a camera position is [position, focal_point, view_up] (3 points), got {} items",
                t.len()
            )));
        }
        let view = ViewSettings {
            look_at: Some(look_at(
                vec3(&t[0], "position")?,
                vec3(&t[1], "focal_point")?,
                vec3(&t[2], "view_up")?,
                space,
            )),
            ..Default::default()
        };
        view.validate().map_err(value_error)?;
        Ok(Camera { view })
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
    #[pyo3(signature = (azimuth=0.0, elevation=0.0, roll=0.0, zoom=1.0, projection="ortho", *, view_angle=30.0, dolly=1.0, pan=(0.0, 0.0),
        orientation=None, position=None, focal_point=None, view_up=None, space="lps"))]
    #[allow(clippy::too_many_arguments)]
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
        position: Option<&Bound<'_, PyAny>>,
        focal_point: Option<&Bound<'_, PyAny>>,
        view_up: Option<&Bound<'_, PyAny>>,
        space: &str,
    ) -> PyResult<Self> {
        let point = |o: Option<&Bound<'_, PyAny>>, name| o.filter(|o| !o.is_none()).map(|o| vec3(o, name)).transpose();
        let (position, focal_point, view_up) = (
            point(position, "position")?,
            point(focal_point, "focal_point")?,
            point(view_up, "view_up")?,
        );
        let look = match (position, focal_point) {
            (Some(p), Some(f)) => {
                let framed = [azimuth, elevation, roll, dolly - 1.0, pan.0, pan.1].iter().any(|v| *v != 0.0)
                    || orientation.is_some_and(|o| !o.is_none());
                if framed {
                    return Err(PyValueError::new_err(
                        "position/focal_point place the camera: drop azimuth, elevation, roll, dolly, pan and orientation",
                    ));
                }
                Some(look_at(p, f, view_up.unwrap_or([0.0, 0.0, 1.0]), self::space(space)?))
            }
            (None, None) if view_up.is_none() => None,
            _ => {
                return Err(PyValueError::new_err(
                    "a camera by position needs both position and focal_point (view_up optional, default head up)",
                ))
            }
        };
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
            look_at: look,
            ..Default::default()
        };
        view.validate().map_err(value_error)?;
        Ok(Camera { view })
    }

    /// The camera of a vtkCamera (or anything with GetPosition, GetFocalPoint,
    /// GetViewUp, GetParallelProjection and GetViewAngle, e.g. a PyVista
    /// plotter's `.camera`), its coordinates in `space`.
    #[staticmethod]
    #[pyo3(signature = (camera, *, space="lps"))]
    fn from_vtk(camera: &Bound<'_, PyAny>, space: &str) -> PyResult<Self> {
        let get = |m: &str| -> PyResult<[f64; 3]> { vec3(&camera.call_method0(m)?, m) };
        let parallel: bool = camera.call_method0("GetParallelProjection")?.extract::<i64>()? != 0;
        let view = ViewSettings {
            projection: if parallel {
                Projection::Orthographic
            } else {
                Projection::Perspective
            },
            view_angle: camera.call_method0("GetViewAngle")?.extract()?,
            look_at: Some(look_at(
                get("GetPosition")?,
                get("GetFocalPoint")?,
                get("GetViewUp")?,
                self::space(space)?,
            )),
            ..Default::default()
        };
        view.validate().map_err(value_error)?;
        Ok(Camera { view })
    }

    /// PyVista's `plotter.camera_position`, `[(position), (focal_point), (view_up)]`,
    /// in `space`; `projection` as in the constructor.
    #[staticmethod]
    #[pyo3(signature = (camera_position, *, projection="ortho", space="lps"))]
    fn from_camera_position(camera_position: &Bound<'_, PyAny>, projection: &str, space: &str) -> PyResult<Self> {
        let mut c = Camera::from_triple(camera_position, self::space(space)?)?;
        let p = self::projection(projection)?;
        c.update(|s| s.projection = p)?;
        Ok(c)
    }

    /// (position, focal_point, view_up) in LPS when the camera was given so, else None.
    #[getter]
    fn camera_position(&self) -> Option<([f64; 3], [f64; 3], [f64; 3])> {
        self.view.look_at.map(|l| (l.position, l.focal_point, l.view_up))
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
    /// A camera given by position turns its position about view-up through
    /// the focal point, as vtkCamera::Azimuth.
    fn orbited(&self, degrees: f64) -> PyResult<Self> {
        use brickcast_core::math::{Mat3, Point3, Vec3};
        let mut c = self.clone();
        match self.view.look_at {
            Some(l) => {
                let f = Point3::from_array(l.focal_point);
                let r = Mat3::rotation(Vec3::from_array(l.view_up).normalized(), degrees);
                let p = f + r * (Point3::from_array(l.position) - f);
                c.update(|s| {
                    s.look_at = Some(LookAt {
                        position: p.to_array(),
                        ..l
                    })
                })?;
            }
            None => c.update(|s| s.azimuth += degrees)?,
        }
        Ok(c)
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.view == other.view
    }

    /// Pickles as the core's view settings in JSON (every field, exact:
    /// floats print as the shortest string that reads back to them).
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let state = serde_json::to_string(&slf.borrow().view).map_err(value_error)?;
        Ok((slf.get_type().getattr("_from_state")?, (state,)))
    }

    /// The camera of a pickled state (validated as every setter validates).
    #[staticmethod]
    fn _from_state(state: &str) -> PyResult<Self> {
        let view: ViewSettings = serde_json::from_str(state).map_err(|e| value_error(format!("camera state: {e}")))?;
        view.validate().map_err(value_error)?;
        Ok(Camera { view })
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
            match (v.orientation, v.look_at) {
                (_, Some(l)) => format!(
                    ", position={:?}, focal_point={:?}, view_up={:?}",
                    l.position, l.focal_point, l.view_up
                ),
                (Some(m), None) => format!(", orientation={m:?}"),
                (None, None) => String::new(),
            }
        )
    }
}
