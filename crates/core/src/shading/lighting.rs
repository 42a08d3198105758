//! Blinn–Phong lighting with a headlight (light at the eye, so the halfway
//! vector equals the light vector). Two-sided: a surface is lit from
//! whichever side the viewer sees, as VTK does for volumes.

use super::gradient::world_gradient;

/// Lighting coefficients (VTK's `vtkVolumeProperty` names).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Lighting {
    pub ambient: f32,
    pub diffuse: f32,
    pub specular: f32,
    pub specular_power: f32,
}

impl Default for Lighting {
    fn default() -> Self {
        Lighting {
            ambient: 0.25,
            diffuse: 0.75,
            specular: 0.3,
            specular_power: 24.0,
        }
    }
}

/// `cos^power`: repeated multiplication for whole powers up to 128 (the
/// usual case, several times cheaper than `powf`), `powf` otherwise. Every
/// renderer calls this, so the choice never changes an image between them.
#[inline(always)]
pub fn specular_term(cos: f32, power: f32) -> f32 {
    if power.fract() == 0.0 && (0.0..=128.0).contains(&power) {
        cos.powi(power as i32)
    } else {
        cos.powf(power)
    }
}

/// Shades `color` at a sample with voxel-space gradient `g`.
/// `normal_from_gradient` maps voxel-space gradients to world space;
/// `to_eye` is the unit world direction to the viewer. A zero gradient
/// (homogeneous material) is lit as if facing the viewer, without highlight.
#[inline(always)]
pub fn shade(color: [f32; 3], g: [f32; 3], normal_from_gradient: &[[f32; 3]; 3], to_eye: [f32; 3], l: &Lighting) -> [f32; 3] {
    let (n, len2) = world_gradient(normal_from_gradient, g);
    let (diffuse, spec) = if len2 > 1e-12 {
        let cos = ((n[0] * to_eye[0] + n[1] * to_eye[1] + n[2] * to_eye[2]) / len2.sqrt())
            .abs()
            .min(1.0);
        (cos, specular_term(cos, l.specular_power))
    } else {
        (1.0, 0.0)
    };
    let k = l.ambient + l.diffuse * diffuse;
    let s = l.specular * spec;
    [color[0] * k + s, color[1] * k + s, color[2] * k + s]
}
