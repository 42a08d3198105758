//! The core's integration tests, one binary (one link of the crate instead
//! of four): each module is one concern, as the files were before.
//!
//! * [`render`]: the renderers against the reference raycaster (bit for
//!   bit) and against known answers on procedural volumes;
//! * [`accel`]: the §5 acceleration structures change no image;
//! * [`traversal`]: block lists and block-wise traversal (§3.3);
//! * [`golden`]: presets and blend modes on the phantom against PNGs.
//!
//! `cargo test -p brickcast-core --test it render::` runs one module.

mod accel;
mod golden;
mod labels;
mod quality;
mod render;
mod sortlast;
mod traversal;
