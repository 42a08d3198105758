//! The fast renderer: the reference's arithmetic over a chosen layout.
//!
//! `Renderer` owns the volume's samples in the layout it was built with (the
//! caller may drop its `Volume` afterwards) and renders frames from
//! [`RenderSettings`]. With the linear layout it is the paper's "common
//! raycaster"; with the bricked layout it addresses neighbours through the
//! §3.2 tables. Both give the reference image bit for bit.

use rayon::prelude::*;

use crate::kernel::{march, RayState, Unbounded};
use crate::render::{Frame, Image, RenderError, RenderSettings, VolumeInfo};
use crate::transfer::TransferFunction;
use crate::volume::{BrickShape, BrickedLayout, LinearLayout, Volume, VoxelLayout};

/// Which memory layout a renderer uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LayoutChoice {
    Linear,
    Bricked(BrickShape),
}

enum Storage {
    Linear(LinearLayout),
    Bricked(BrickedLayout),
}

/// A renderer holding one volume in one layout.
pub struct Renderer {
    info: VolumeInfo,
    storage: Storage,
}

impl Renderer {
    /// Copies `volume` into `layout`.
    pub fn new(volume: &Volume, layout: LayoutChoice) -> Self {
        let storage = match layout {
            LayoutChoice::Linear => Storage::Linear(LinearLayout::new(volume)),
            LayoutChoice::Bricked(shape) => Storage::Bricked(BrickedLayout::new(volume, shape)),
        };
        Renderer {
            info: VolumeInfo::of(volume),
            storage,
        }
    }

    pub fn info(&self) -> &VolumeInfo {
        &self.info
    }

    /// Bytes of sample storage (padding included).
    pub fn layout_bytes(&self) -> usize {
        match &self.storage {
            Storage::Linear(l) => l.size_bytes(),
            Storage::Bricked(b) => b.size_bytes(),
        }
    }

    /// The bricked layout, when this renderer uses one.
    pub fn bricked(&self) -> Option<&BrickedLayout> {
        match &self.storage {
            Storage::Bricked(b) => Some(b),
            Storage::Linear(_) => None,
        }
    }

    /// Renders one frame, ray by ray (rows in parallel).
    pub fn render(&self, tf: &TransferFunction, settings: &RenderSettings) -> Result<Image, RenderError> {
        let frame = Frame::new(&self.info, tf, settings)?;
        Ok(match &self.storage {
            Storage::Linear(l) => render_rays(l, &frame),
            Storage::Bricked(b) => render_rays(b, &frame),
        })
    }
}

fn render_rays<L: VoxelLayout>(layout: &L, frame: &Frame) -> Image {
    let (w, h) = (frame.rays.width(), frame.rays.height());
    let mut image = Image::new(w, h);
    image.pixels.par_chunks_mut(w).enumerate().for_each(|(py, row)| {
        for (px, out) in row.iter_mut().enumerate() {
            let mut s = RayState {
                ray: frame.rays.ray(px, py),
                m: 0,
                pixel: (py * w + px) as u32,
                acc: crate::composite::initial(frame.blend),
            };
            march(layout, frame, &mut s, &Unbounded);
            *out = crate::composite::finish(s.acc, frame.blend, &frame.table);
        }
    });
    image
}
