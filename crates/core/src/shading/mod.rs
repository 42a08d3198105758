//! Shading: gradient estimation at grid points and Blinn–Phong lighting.
//!
//! Gradients are estimated at the grid points (voxel centres) and
//! interpolated trilinearly to the sample position, so that they can be
//! cached per block (§5.1) without changing the image.

pub mod gradient;
pub mod lighting;

pub use gradient::GradientEstimator;
pub use lighting::Lighting;
