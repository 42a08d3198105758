//! brickcast's Python module, `brickcast._native` (re-exported by the
//! `brickcast` package): thin wrappers over brickcast-core and brickcast-io.
//!
//! Every setting is the core's own type, filled as the CLI's `settings()`
//! fills it, so a Python render and `brickcast render` with the same inputs
//! give the same pixels (python/tests checks it against the CLI binary).
//! Python-facing modules: [`volume`] (numpy in, via [`intake`]), [`transfer`],
//! [`camera`], [`renderer`], [`labels`].

mod camera;
mod errors;
mod intake;
mod labels;
mod renderer;
mod threads;
mod transfer;
mod volume;

use numpy::{PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyBytes;

/// PNG bytes of an 8-bit (height, width, 3 or 4) image (RGB or straight-alpha RGBA).
#[pyfunction]
fn encode_png<'py>(py: Python<'py>, image: PyReadonlyArray3<'py, u8>) -> PyResult<Bound<'py, PyBytes>> {
    let shape = image.shape().to_vec();
    let (h, w, c) = (shape[0], shape[1], shape[2]);
    let color = match c {
        3 => png::ColorType::Rgb,
        4 => png::ColorType::Rgba,
        _ => {
            return Err(PyValueError::new_err(format!(
                "expected (height, width, 3 or 4), got shape {shape:?}"
            )))
        }
    };
    if w == 0 || h == 0 || w > u32::MAX as usize || h > u32::MAX as usize {
        return Err(PyValueError::new_err(format!("image size {w}x{h} is invalid")));
    }
    let pixels: Vec<u8> = match image.as_slice() {
        Ok(s) => s.to_vec(),
        Err(_) => image.as_array().iter().copied().collect(),
    };
    let bytes = py
        .detach(move || -> Result<Vec<u8>, png::EncodingError> {
            let mut out = Vec::new();
            let mut enc = png::Encoder::new(&mut out, w as u32, h as u32);
            enc.set_color(color);
            enc.set_depth(png::BitDepth::Eight);
            enc.set_compression(png::Compression::Fast);
            enc.write_header()?.write_image_data(&pixels)?;
            Ok(out)
        })
        .map_err(errors::value_error)?;
    Ok(PyBytes::new(py, &bytes))
}

#[pymodule]
#[pyo3(name = "_native")]
fn native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<volume::Volume>()?;
    m.add_class::<transfer::TransferFunction>()?;
    m.add_class::<camera::Camera>()?;
    m.add_class::<renderer::Renderer>()?;
    m.add_class::<labels::Labels>()?;
    m.add_function(wrap_pyfunction!(labels::load_labels, m)?)?;
    m.add_function(wrap_pyfunction!(volume::load, m)?)?;
    m.add_function(wrap_pyfunction!(volume::phantom, m)?)?;
    m.add_function(wrap_pyfunction!(transfer::presets_dict, m)?)?;
    m.add_function(wrap_pyfunction!(encode_png, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
