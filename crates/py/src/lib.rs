//! Python bindings of camcal, built by maturin as `camcal._camcal`.
//!
//! A thin layer: it converts numpy arrays to the core's types and back,
//! releases the GIL around heavy work, and turns every core error into a
//! camcal exception (`camcal/errors.py`). The public, documented API is the
//! Python package `camcal`; nothing here is meant to be called directly.

#![deny(missing_docs)]

mod arrays;
mod calib;
mod detect;
mod errors;
mod exif;
mod geometry;
mod jpeg;
mod json;
mod synth;
mod thumbnail;
mod undistort;

use pyo3::prelude::*;

/// Loads numpy's C API (`camcal._arrays` calls it once numpy is imported;
/// the extension itself is imported without numpy, so that the command
/// line starts detecting first). The numpy bindings load it on first use,
/// running Python code, and panic if that raises, which a Ctrl-C pending
/// after a long call with the GIL released would make it do.
///
/// Here the load runs under `catch_unwind` with the panic message silenced,
/// and once more if it failed (the bindings keep no failure). Returns
/// whether the first attempt failed: the exception that stopped it (a
/// signal's) was lost, and the caller raises it again.
#[pyfunction]
fn load_numpy_api(py: Python<'_>) -> PyResult<bool> {
    let attempt = || {
        let hook = std::panic::take_hook();
        std::panic::set_hook(Box::new(|_| {}));
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            numpy::PyArray1::<f64>::zeros(py, 0, false);
        }));
        std::panic::set_hook(hook);
        result.map_err(|payload| {
            payload.downcast_ref::<String>().cloned().or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
        })
    };
    if attempt().is_ok() {
        return Ok(false);
    }
    attempt().map(|()| true).map_err(|message| {
        pyo3::exceptions::PyImportError::new_err(format!(
            "camcal cannot load numpy's C API ({}); check that numpy is installed and imports",
            message.unwrap_or_default()
        ))
    })
}

/// The extension module.
#[pymodule]
fn _camcal(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(load_numpy_api, m)?)?;
    geometry::register(m)?;
    calib::register(m)?;
    detect::register(m)?;
    synth::register(m)?;
    thumbnail::register(m)?;
    undistort::register(m)?;
    json::register(m)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
