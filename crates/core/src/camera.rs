//! Cameras: orthographic (the paper's case) and perspective, placed in world
//! (patient LPS, mm) space.
//!
//! The view is set as in VTK: the camera starts facing the patient's anterior
//! (it sits at −y, looks towards +y, head (+z) up, so the patient's right is
//! on the image's left, the radiological convention), framed on the volume's
//! bounding sphere; then `azimuth` rotates it about the view-up axis,
//! `elevation` about the right axis (positive looks down from above), `roll`
//! about the viewing direction, and `zoom` divides the parallel scale (ortho)
//! or the view angle (perspective), all as `vtkCamera::Azimuth/Elevation/Roll/Zoom`.
//!
//! An interactive viewer (trackball) sets the orientation directly instead:
//! `orientation` is the rotation taking the anterior camera to the wanted
//! one, and `pan` shifts the camera in its image plane.
//!
//! A camera pasted from VTK, PyVista or 3D Slicer is a [`LookAt`]: position,
//! focal point and view-up in world space (`vtkCamera::SetPosition /
//! SetFocalPoint / SetViewUp`). It replaces the framing (azimuth, elevation,
//! roll, orientation, pan, dolly): a perspective eye sits exactly at the
//! position; an orthographic camera takes only the direction from it and
//! centres the image on the focal point (its rays start outside the volume's
//! bounding sphere, so a position inside the volume cuts nothing away).
//! `zoom` and `view_angle` still apply.

use crate::math::{Mat3, Point3, Vec3};

/// Projection type.
#[derive(Clone, Copy, Debug, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Projection {
    /// Also `ortho` (the names are parsed in `settings`).
    #[default]
    #[serde(alias = "ortho")]
    Orthographic,
    Perspective,
}

/// User-level view parameters (degrees, VTK meanings).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ViewSettings {
    pub projection: Projection,
    pub azimuth: f64,
    pub elevation: f64,
    pub roll: f64,
    pub zoom: f64,
    /// Full vertical view angle of the perspective camera before zoom (degrees).
    pub view_angle: f64,
    /// Moves the camera towards the focal point: the framing distance is
    /// divided by `dolly` (VTK `Dolly`). Values > ~1.5 put a perspective eye
    /// inside the volume (fly-through); for orthographic views only the
    /// near plane moves, not the image.
    pub dolly: f64,
    /// Rotation `world_from_anterior` (row-major) applied to the anterior
    /// camera instead of azimuth/elevation/roll: its columns are the
    /// camera's right, direction of projection and view-up in world space.
    /// Must be a rotation to within 1e-3 (it is re-orthonormalized).
    pub orientation: Option<[[f64; 3]; 3]>,
    /// Shift of camera and focal point in the image plane, along right and
    /// up, in units of half the visible image height at the focal point at
    /// zoom 1 (so zooming does not move the focal point).
    pub pan: [f64; 2],
    /// Position, focal point and view-up (world mm) instead of the framing
    /// above (see the module doc).
    pub look_at: Option<LookAt>,
}

/// A camera as VTK sets it: eye position, the point it looks at, and the
/// up direction of the image (world LPS mm). `view_up` need not be
/// orthogonal to the viewing direction (it is projected, as
/// `vtkCamera::OrthogonalizeViewUp`), only not parallel to it.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LookAt {
    pub position: [f64; 3],
    pub focal_point: [f64; 3],
    pub view_up: [f64; 3],
}

impl LookAt {
    /// Unit direction of projection and unit view-up orthogonal to it, or
    /// why there are none.
    pub fn axes(&self) -> Result<(Vec3, Vec3), CameraError> {
        let all = self.position.iter().chain(&self.focal_point).chain(&self.view_up);
        if !all.clone().all(|v| v.is_finite()) || all.clone().any(|v| v.abs() > 1e12) {
            return Err(CameraError::NotFinite("camera position, focal point and view-up"));
        }
        let d = Point3::from_array(self.focal_point) - Point3::from_array(self.position);
        let scale = Vec3::from_array(self.position)
            .length()
            .max(Vec3::from_array(self.focal_point).length());
        if d.length() <= 1e-9 * scale.max(1.0) {
            return Err(CameraError::FocalIsPosition(self.position));
        }
        let dop = d.normalized();
        let up = Vec3::from_array(self.view_up);
        let len = up.length();
        // Orthogonal to the view direction; parallel (within ~0.06°) is no up at all.
        let ortho = up - dop * dop.dot(up);
        if len == 0.0 || ortho.length() <= 1e-3 * len {
            return Err(CameraError::UpAlongView(self.view_up));
        }
        Ok((dop, ortho.normalized()))
    }
}

impl Default for ViewSettings {
    fn default() -> Self {
        ViewSettings {
            projection: Projection::Orthographic,
            azimuth: 0.0,
            elevation: 0.0,
            roll: 0.0,
            zoom: 1.0,
            view_angle: 30.0,
            dolly: 1.0,
            orientation: None,
            pan: [0.0, 0.0],
            look_at: None,
        }
    }
}

/// Errors in view parameters.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CameraError {
    #[error("{0} must be finite")]
    NotFinite(&'static str),
    #[error("zoom must be in (0, 1000], got {0:?}")]
    BadZoom(f64),
    #[error("view angle must be in (0, 170) degrees, got {0:?}")]
    BadViewAngle(f64),
    #[error("dolly must be in (0, 1000], got {0:?}")]
    BadDolly(f64),
    #[error("orientation must be a finite rotation matrix (orthonormal columns, determinant +1, to within 1e-3)")]
    BadOrientation,
    #[error("pan must be finite and within ±1000, got {0:?}")]
    BadPan([f64; 2]),
    #[error("the camera position {0:?} is the focal point: the camera must look somewhere")]
    FocalIsPosition([f64; 3]),
    #[error("view-up {0:?} is zero or parallel to the viewing direction (position → focal point)")]
    UpAlongView([f64; 3]),
}

impl ViewSettings {
    pub fn validate(&self) -> Result<(), CameraError> {
        for (name, v) in [("azimuth", self.azimuth), ("elevation", self.elevation), ("roll", self.roll)] {
            if !v.is_finite() {
                return Err(CameraError::NotFinite(name));
            }
        }
        if !(self.zoom.is_finite() && self.zoom > 0.0 && self.zoom <= 1000.0) {
            return Err(CameraError::BadZoom(self.zoom));
        }
        if !(self.view_angle.is_finite() && self.view_angle > 0.0 && self.view_angle < 170.0) {
            return Err(CameraError::BadViewAngle(self.view_angle));
        }
        if !(self.dolly.is_finite() && self.dolly > 0.0 && self.dolly <= 1000.0) {
            return Err(CameraError::BadDolly(self.dolly));
        }
        if let Some(m) = self.orientation {
            let r = Mat3 { m };
            let finite = m.iter().flatten().all(|v| v.is_finite());
            let rtr = r.transpose() * r;
            let orthonormal = (0..3).all(|i| (0..3).all(|j| (rtr.m[i][j] - if i == j { 1.0 } else { 0.0 }).abs() < 1e-3));
            if !(finite && orthonormal && r.determinant() > 0.0) {
                return Err(CameraError::BadOrientation);
            }
        }
        if !self.pan.iter().all(|v| v.is_finite() && v.abs() <= 1000.0) {
            return Err(CameraError::BadPan(self.pan));
        }
        if let Some(l) = &self.look_at {
            l.axes()?;
        }
        Ok(())
    }
}

/// A camera in world space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub projection: Projection,
    /// Eye position (perspective) or a point on the near plane's normal (ortho).
    pub position: Point3,
    pub focal_point: Point3,
    /// Unit, orthogonal to the viewing direction.
    pub view_up: Vec3,
    /// Half the visible height at the focal point, mm (orthographic).
    pub parallel_scale: f64,
    /// Full vertical view angle, degrees (perspective).
    pub view_angle: f64,
}

impl Camera {
    /// Frames a world-space bounding box (`lo`, `hi` corners) and applies the view.
    pub fn frame(lo: Point3, hi: Point3, view: &ViewSettings) -> Camera {
        let center = Point3::new((lo.x + hi.x) / 2.0, (lo.y + hi.y) / 2.0, (lo.z + hi.z) / 2.0);
        let radius = ((hi - lo).length() / 2.0).max(1e-6);
        if let Some(look) = &view.look_at {
            if let Ok(axes) = look.axes() {
                return Self::looking(look, axes, center, radius, view);
            }
        }
        let (dop, up) = match view.orientation {
            Some(m) => {
                // Gram–Schmidt, so that a matrix accumulated in f32 by a
                // trackball still gives an exactly orthonormal camera.
                let r = Mat3 { m };
                let dop = r.col(1).normalized();
                let up = r.col(2);
                (dop, (up - dop * dop.dot(up)).normalized())
            }
            None => Self::anterior_rotated(view),
        };
        let half_angle = (view.view_angle / 2.0).to_radians();
        let distance = match view.projection {
            Projection::Orthographic => 3.0 * radius,
            Projection::Perspective => radius / half_angle.sin() / view.dolly,
        };
        let zoom = view.zoom;
        // Pan: half the visible height at the focal point at zoom 1 is the
        // framing radius (ortho) or distance · tan(half angle) (perspective).
        let half_height = match view.projection {
            Projection::Orthographic => radius,
            Projection::Perspective => distance * half_angle.tan(),
        };
        let right = dop.cross(up).normalized();
        let focal_point = center + (right * view.pan[0] + up * view.pan[1]) * half_height;
        Camera {
            projection: view.projection,
            position: focal_point - dop * distance,
            focal_point,
            view_up: up,
            parallel_scale: radius / zoom,
            view_angle: (2.0 * (half_angle.tan() / zoom).atan()).to_degrees(),
        }
    }

    /// The camera of a [`LookAt`] (`axes` = its checked direction and up).
    fn looking(look: &LookAt, (dop, up): (Vec3, Vec3), center: Point3, radius: f64, view: &ViewSettings) -> Camera {
        let half_angle = (view.view_angle / 2.0).to_radians();
        let (position, focal_point) = match view.projection {
            Projection::Perspective => (Point3::from_array(look.position), Point3::from_array(look.focal_point)),
            Projection::Orthographic => {
                // The focal point moved along the view to the plane through
                // the centre; the rays start 3 radii before it, as framed views.
                let f = Point3::from_array(look.focal_point);
                let f = f + dop * (center - f).dot(dop);
                (f - dop * (3.0 * radius), f)
            }
        };
        Camera {
            projection: view.projection,
            position,
            focal_point,
            view_up: up,
            parallel_scale: radius / view.zoom,
            view_angle: (2.0 * (half_angle.tan() / view.zoom).atan()).to_degrees(),
        }
    }

    /// Direction of projection and view-up: the anterior view turned by
    /// azimuth, elevation and roll.
    fn anterior_rotated(view: &ViewSettings) -> (Vec3, Vec3) {
        // Anterior view: from −y looking towards +y, head (+z) up.
        let mut dop = Vec3::new(0.0, 1.0, 0.0);
        let mut up = Vec3::new(0.0, 0.0, 1.0);
        // Azimuth: about view-up. Rotating the camera position p = −dop by +a
        // about up is rotating dop by the same rotation.
        let r = Mat3::rotation(up, view.azimuth);
        dop = r * dop;
        // Elevation: about −right (VTK), so positive elevation raises the camera.
        let right = dop.cross(up).normalized();
        let r = Mat3::rotation(-right, view.elevation);
        dop = r * dop;
        up = r * up;
        // Roll: about the direction of projection.
        let r = Mat3::rotation(dop, -view.roll);
        up = (r * up).normalized();
        (dop, up)
    }

    /// Unit direction of projection.
    pub fn direction(&self) -> Vec3 {
        (self.focal_point - self.position).normalized()
    }

    /// Unit right vector of the image plane.
    pub fn right(&self) -> Vec3 {
        self.direction().cross(self.view_up).normalized()
    }

    /// World-space ray through the centre of pixel (px, py) of a
    /// width×height image (py = 0 is the top row): origin and unit direction.
    pub fn ray(&self, px: usize, py: usize, width: usize, height: usize) -> (Point3, Vec3) {
        let dop = self.direction();
        let right = self.right();
        let up = right.cross(dop);
        let aspect = width as f64 / height as f64;
        let u = ((px as f64 + 0.5) / width as f64) * 2.0 - 1.0;
        let v = 1.0 - ((py as f64 + 0.5) / height as f64) * 2.0;
        match self.projection {
            Projection::Orthographic => {
                let s = self.parallel_scale;
                (self.position + right * (u * s * aspect) + up * (v * s), dop)
            }
            Projection::Perspective => {
                let t = (self.view_angle / 2.0).to_radians().tan();
                let d = dop + right * (u * t * aspect) + up * (v * t);
                (self.position, d.normalized())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_view_faces_anterior_head_up() {
        let c = Camera::frame(Point3::new(-1.0, -1.0, -1.0), Point3::new(1.0, 1.0, 1.0), &ViewSettings::default());
        let d = c.direction();
        assert!((d.y - 1.0).abs() < 1e-12);
        assert!((c.view_up.z - 1.0).abs() < 1e-12);
        // Patient left (+x) on the image's right.
        assert!((c.right().x - 1.0).abs() < 1e-12);
    }

    #[test]
    fn azimuth_and_elevation_follow_vtk() {
        // Azimuth 90: camera moves to the patient's left (+x) ... VTK rotates the
        // position about view-up by +90°: from −y to +x? (−y rotated +90° about z is +x.)
        let v = ViewSettings {
            azimuth: 90.0,
            ..Default::default()
        };
        let c = Camera::frame(Point3::new(-1.0, -1.0, -1.0), Point3::new(1.0, 1.0, 1.0), &v);
        assert!((c.position.x - c.focal_point.x) > 0.0, "{:?}", c.position);
        let v = ViewSettings {
            elevation: 90.0,
            ..Default::default()
        };
        let c = Camera::frame(Point3::new(-1.0, -1.0, -1.0), Point3::new(1.0, 1.0, 1.0), &v);
        assert!((c.position.z - c.focal_point.z) > 0.0, "positive elevation looks from above");
    }

    #[test]
    fn orientation_matches_azimuth_elevation_roll_and_pan_shifts_in_the_image_plane() {
        let (lo, hi) = (Point3::new(-1.0, -2.0, -3.0), Point3::new(4.0, 2.0, 3.0));
        for (az, el, roll) in [(0.0, 0.0, 0.0), (30.0, 0.0, 0.0), (-70.0, 40.0, 15.0), (200.0, -89.0, 90.0)] {
            let angles = ViewSettings {
                azimuth: az,
                elevation: el,
                roll,
                ..Default::default()
            };
            let a = Camera::frame(lo, hi, &angles);
            // The same camera as a rotation: columns right, dop, up.
            let r = Mat3::from_cols(a.right(), a.direction(), a.view_up);
            let explicit = ViewSettings {
                orientation: Some(r.m),
                azimuth: 123.0, // ignored
                ..Default::default()
            };
            explicit.validate().unwrap();
            let b = Camera::frame(lo, hi, &explicit);
            assert!((a.position - b.position).length() < 1e-9, "{az} {el} {roll}");
            assert!((a.view_up - b.view_up).length() < 1e-12);
        }
        // Pan [1, 0]: the focal point moves right by half the visible height at zoom 1.
        for projection in [Projection::Orthographic, Projection::Perspective] {
            let v = ViewSettings {
                projection,
                zoom: 2.0,
                ..Default::default()
            };
            let c0 = Camera::frame(lo, hi, &v);
            let c1 = Camera::frame(lo, hi, &ViewSettings { pan: [1.0, -0.5], ..v });
            let shift = c1.focal_point - c0.focal_point;
            assert!(
                (c1.position - c0.position - shift).length() < 1e-9,
                "camera and focal point move together"
            );
            let half_height = v.zoom
                * match projection {
                    Projection::Orthographic => c0.parallel_scale,
                    Projection::Perspective => (c0.focal_point - c0.position).length() * (c0.view_angle / 2.0).to_radians().tan(),
                };
            assert!((shift.dot(c0.right()) - half_height).abs() < 1e-9);
            assert!((shift.dot(c0.view_up) + 0.5 * half_height).abs() < 1e-9);
        }
        // Not a rotation: rejected.
        let mirror = ViewSettings {
            orientation: Some([[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
            ..Default::default()
        };
        assert_eq!(mirror.validate(), Err(CameraError::BadOrientation));
        let nan = ViewSettings {
            pan: [f64::NAN, 0.0],
            ..Default::default()
        };
        assert!(nan.validate().is_err());
    }

    #[test]
    fn look_at_gives_the_camera_of_the_same_position_focal_point_and_up() {
        let (lo, hi) = (Point3::new(-10.0, -20.0, -5.0), Point3::new(30.0, 25.0, 40.0));
        for projection in [Projection::Orthographic, Projection::Perspective] {
            for (az, el, roll) in [(0.0, 0.0, 0.0), (35.0, 20.0, 0.0), (-120.0, -45.0, 30.0)] {
                let v = ViewSettings {
                    projection,
                    azimuth: az,
                    elevation: el,
                    roll,
                    zoom: 1.3,
                    ..Default::default()
                };
                let a = Camera::frame(lo, hi, &v);
                let look = LookAt {
                    position: a.position.to_array(),
                    focal_point: a.focal_point.to_array(),
                    // Not orthogonal to the view: projected, as VTK does.
                    view_up: (a.view_up * 2.0 + a.direction() * 0.5).to_array(),
                };
                let b = Camera::frame(lo, hi, &ViewSettings { look_at: Some(look), ..v });
                assert!((a.position - b.position).length() < 1e-9, "{projection:?} {az} {el}");
                assert!((a.focal_point - b.focal_point).length() < 1e-9);
                assert!((a.view_up - b.view_up).length() < 1e-12);
                assert_eq!((a.parallel_scale, a.view_angle), (b.parallel_scale, b.view_angle));
            }
        }
        // Orthographic: a position inside the volume only gives the direction.
        let inside = LookAt {
            position: [0.0, -1.0, 0.0],
            focal_point: [0.0, 0.0, 0.0],
            view_up: [0.0, 0.0, 1.0],
        };
        let c = Camera::frame(
            lo,
            hi,
            &ViewSettings {
                look_at: Some(inside),
                ..Default::default()
            },
        );
        assert!(c.position.y < lo.y, "{:?}", c.position);
        let bad = |position, focal_point, view_up| {
            let v = ViewSettings {
                look_at: Some(LookAt {
                    position,
                    focal_point,
                    view_up,
                }),
                ..Default::default()
            };
            v.validate().unwrap_err()
        };
        assert_eq!(bad([1.0; 3], [1.0; 3], [0.0, 0.0, 1.0]), CameraError::FocalIsPosition([1.0; 3]));
        assert_eq!(
            bad([0.0; 3], [0.0, 0.0, 5.0], [0.0, 0.0, -2.0]),
            CameraError::UpAlongView([0.0, 0.0, -2.0])
        );
        assert_eq!(bad([0.0; 3], [0.0, 1.0, 0.0], [0.0; 3]), CameraError::UpAlongView([0.0; 3]));
        assert!(matches!(
            bad([f64::NAN, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]),
            CameraError::NotFinite(_)
        ));
    }
}
