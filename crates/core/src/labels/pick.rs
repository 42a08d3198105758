//! Picking: which label is under a pixel. For pixel (x, y) of a frame
//! ([`LabelScene::pick`]) it marches the very ray the label render marches
//! for that pixel (same samples, same skipping, same early termination:
//! [`March::trace`]) and stops at the first sample where the ray enters a
//! visible label, returning that label's value and layer, the sample's
//! world position (LPS, mm) and its depth along the ray. `None` when the
//! ray enters no visible label before it ends or turns opaque (so a label
//! behind opaque CT in the fused mode is not picked: it is not seen).
//!
//! In [`LabelMode::Alone`] with opaque labels a pixel is drawn (not the
//! background) exactly when its pick is `Some`, in the picked label's
//! colour when unshaded (tested in `tests/it/labels.rs`).

use std::borrow::Borrow;
use std::ops::ControlFlow;

use super::render::{Entry, March};
use super::{LabelError, LabelMap, LabelMode, LabelScene, LabelTable};
use crate::math::Point3;
use crate::render::RenderSettings;
use crate::transfer::TransferFunction;
use crate::volume::Volume;

/// The label under a pixel.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Pick {
    /// The label's value.
    pub value: u16,
    /// The layer of the label map it is in.
    pub layer: usize,
    /// Where the ray enters it: world (LPS) mm.
    pub world: [f64; 3],
    /// Distance from the ray's start (the eye in perspective, the image
    /// plane in orthographic projection) to `world`, mm.
    pub depth: f64,
}

impl<V: Borrow<Volume>, L: Borrow<LabelMap>> LabelScene<V, L> {
    /// The first visible label that the ray of pixel (`x`, `y`) of the
    /// frame `settings` describe enters, as [`Self::render`] would draw it
    /// with `tf`, `table` and `mode`; `None` if it enters none. The pixel
    /// must be inside the frame.
    pub fn pick(
        &self,
        tf: &TransferFunction,
        settings: &RenderSettings,
        table: &LabelTable,
        mode: LabelMode,
        x: usize,
        y: usize,
    ) -> Result<Option<Pick>, LabelError> {
        let (width, height) = (settings.width, settings.height);
        if x >= width || y >= height {
            return Err(LabelError::BadPixel { x, y, width, height });
        }
        let frame = self.frame(tf, settings)?;
        let march = March::new(self, table, mode, &frame);
        let (ray, t0) = frame.rays.ray_with_t0(x, y);
        let mut found = None;
        march.trace(self.volume(), &ray, |e: Entry| {
            found = Some(e);
            ControlFlow::Break(())
        });
        Ok(found.map(|e| {
            let p = ray.position(e.m).map(f64::from);
            let world = self.volume().geometry().world_from_voxel().apply_point(Point3::from_array(p));
            Pick {
                value: e.label,
                layer: e.layer,
                world: world.to_array(),
                depth: (t0 + e.m as f64) * frame.sample_distance_mm,
            }
        }))
    }
}
