//! brickcast-core: CPU direct volume rendering of large medical volumes.
//!
//! Implements Bruckner, *Efficient Volume Visualization of Large Medical
//! Datasets* (CESCG 2004). Module ↔ paper map: see ARCHITECTURE.md.
//! This crate does no file I/O; `brickcast-io` turns files into [`Volume`]s.

pub mod math;
pub mod volume;

pub use volume::{BrickShape, Geometry, ValueMapping, Volume, VolumeError};
