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
mod geometry;
mod jpeg;
mod synth;
mod undistort;

use pyo3::prelude::*;

/// Loads numpy's C API (`camcal._arrays` calls it once numpy is imported;
/// the extension itself is imported without numpy, so that the command
/// line starts detecting first). The numpy bindings load it on first use,
/// running Python code, and panic if that raises, which a Ctrl-C pending
/// after a long call with the GIL released would make it do.
#[pyfunction]
fn load_numpy_api(py: Python<'_>) {
    numpy::PyArray1::<f64>::zeros(py, 0, false);
}

/// The extension module.
#[pymodule]
fn _camcal(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(load_numpy_api, m)?)?;
    geometry::register(m)?;
    calib::register(m)?;
    detect::register(m)?;
    synth::register(m)?;
    undistort::register(m)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
