//! brickcast-core: CPU direct volume rendering of large medical volumes.
//!
//! Implements Bruckner, *Efficient Volume Visualization of Large Medical
//! Datasets* (CESCG 2004). Module ↔ paper map: see ARCHITECTURE.md.
//! This crate does no file I/O; `brickcast-io` turns files into [`Volume`]s.
//!
//! ```
//! use brickcast_core::{phantom::phantom, transfer::presets, RenderSettings, Renderer, LayoutChoice, BrickShape};
//! let volume = phantom([48, 48, 48]).unwrap();
//! let tf = presets::preset("bone", volume.value_range()).unwrap();
//! let settings = RenderSettings { width: 32, height: 32, ..Default::default() };
//! let renderer = Renderer::new(&volume, LayoutChoice::Bricked(BrickShape::DEFAULT));
//! let image = renderer.render(&tf, &settings).unwrap();
//! assert_eq!(image, brickcast_core::reference::render(&volume, &tf, &settings).unwrap());
//! ```

pub mod camera;
pub mod camera_path;
pub mod composite;
pub mod interpolate;
pub mod kernel;
pub mod labels;
pub mod math;
pub mod memory;
pub mod phantom;
pub mod pixels;
pub mod quality;
pub mod ray;
pub mod reference;
pub mod render;
pub mod renderer;
pub mod scheduler;
pub mod settings;
pub mod shading;
pub mod simd;
pub mod skip;
pub mod sortlast;
pub mod space;
pub mod transfer;
pub mod traversal;
pub mod volume;

pub use camera::{Projection, ViewSettings};
pub use composite::BlendMode;
pub use memory::OutOfMemory;
pub use pixels::Background;
pub use quality::Quality;
pub use render::{Image, RenderError, RenderSettings, VolumeInfo};
pub use renderer::{LayoutChoice, PixelTrace, Renderer, RendererError, RendererOptions, Traversal};
pub use scheduler::Parallelism;
pub use settings::{RenderOptions, SettingsError};
pub use transfer::{TransferError, TransferFunction};
pub use volume::{BrickShape, Geometry, ValueMapping, Volume, VolumeError};
