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

/// The extension module.
#[pymodule]
fn _camcal(m: &Bound<'_, PyModule>) -> PyResult<()> {
    geometry::register(m)?;
    calib::register(m)?;
    detect::register(m)?;
    synth::register(m)?;
    undistort::register(m)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
