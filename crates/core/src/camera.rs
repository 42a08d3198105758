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

use crate::math::{Mat3, Point3, Vec3};

/// Projection type.
#[derive(Clone, Copy, Debug, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Projection {
    #[default]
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
        }
    }
}

/// Errors in view parameters.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CameraError {
    #[error("{0} must be finite")]
    NotFinite(&'static str),
    #[error("zoom must be in (0, 1000], got {0}")]
    BadZoom(f64),
    #[error("view angle must be in (0, 170) degrees, got {0}")]
    BadViewAngle(f64),
    #[error("dolly must be in (0, 1000], got {0}")]
    BadDolly(f64),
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
        let half_angle = (view.view_angle / 2.0).to_radians();
        let distance = match view.projection {
            Projection::Orthographic => 3.0 * radius,
            Projection::Perspective => radius / half_angle.sin() / view.dolly,
        };
        let zoom = view.zoom;
        Camera {
            projection: view.projection,
            position: center - dop * distance,
            focal_point: center,
            view_up: up,
            parallel_scale: radius / zoom,
            view_angle: (2.0 * (half_angle.tan() / zoom).atan()).to_degrees(),
        }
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
}
