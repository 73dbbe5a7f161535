//! Errors across the FFI boundary: every core error becomes a camcal
//! exception (defined in `camcal/errors.py`) carrying the core's message.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyType;

/// Raises `camcal.errors.<class>(message)`.
pub fn raise(class: &str, message: impl Into<String>) -> PyErr {
    let message = message.into();
    Python::attach(|py| {
        let cls = py.import("camcal.errors").and_then(|m| m.getattr(class));
        match cls.and_then(|c| c.cast_into::<PyType>().map_err(PyErr::from)) {
            Ok(t) => PyErr::from_type(t, message),
            Err(_) => PyValueError::new_err(message),
        }
    })
}

/// An invalid-input error.
pub fn invalid(message: impl Into<String>) -> PyErr {
    raise("InvalidInputError", message)
}

/// Converts a geometry/calibration error.
pub fn from_geom(e: camcal_geom::Error) -> PyErr {
    use camcal_geom::ErrorKind as K;
    let class = match e.kind() {
        K::InvalidInput => "InvalidInputError",
        K::Degenerate => "DegenerateError",
        K::NotConverged => "NotConvergedError",
        _ => "CamcalError",
    };
    raise(class, e.message())
}

/// Converts a detector error.
pub fn from_detect(e: camcal_detect::Error) -> PyErr {
    invalid(e.message())
}

/// Converts a renderer error.
pub fn from_synth(e: camcal_synth::Error) -> PyErr {
    invalid(e.message())
}
