//! Bindings of `camcal-undistort`.

use camcal_geom::Intrinsics;
use camcal_undistort::{
    new_camera_matrix as new_k, undistort_image as undistort_into, undistort_map as map_of, valid_roi as roi_of,
};
use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArrayDyn};
use pyo3::prelude::*;

use crate::arrays::{from_rows, matrix3};
use crate::errors::{from_geom, invalid};
use crate::geometry::camera;

fn intrinsics(m: &PyReadonlyArray2<'_, f64>) -> PyResult<Intrinsics> {
    Intrinsics::from_named_matrix(&matrix3(m, "new_K")?, "new_K").map_err(from_geom)
}

#[pyfunction]
fn new_camera_matrix<'py>(
    py: Python<'py>,
    k: PyReadonlyArray2<'py, f64>,
    dist: PyReadonlyArray1<'py, f64>,
    model: &str,
    image_size: (usize, usize),
    alpha: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let cam = camera(&k, &dist, model)?;
    let n = new_k(&cam, image_size.0, image_size.1, alpha).map_err(from_geom)?;
    Ok(from_rows(py, &[[n.fx, n.skew, n.cx], [0.0, n.fy, n.cy], [0.0, 0.0, 1.0]]))
}

/// `(x, y, width, height)` of the pixels of the undistorted image that all
/// have a source pixel (`camcal_undistort::valid_roi`).
#[pyfunction]
fn valid_roi(
    k: PyReadonlyArray2<'_, f64>,
    dist: PyReadonlyArray1<'_, f64>,
    model: &str,
    image_size: (usize, usize),
    new_k_: PyReadonlyArray2<'_, f64>,
) -> PyResult<(usize, usize, usize, usize)> {
    let cam = camera(&k, &dist, model)?;
    let r = roi_of(&cam, &intrinsics(&new_k_)?, image_size.0, image_size.1).map_err(from_geom)?;
    Ok((r.x, r.y, r.width, r.height))
}

#[pyfunction]
fn undistort_map<'py>(
    py: Python<'py>,
    k: PyReadonlyArray2<'py, f64>,
    dist: PyReadonlyArray1<'py, f64>,
    model: &str,
    image_size: (usize, usize),
    new_k_: PyReadonlyArray2<'py, f64>,
) -> PyResult<(Bound<'py, PyArray2<f32>>, Bound<'py, PyArray2<f32>>)> {
    let cam = camera(&k, &dist, model)?;
    let nk = intrinsics(&new_k_)?;
    let m = py.detach(|| map_of(&cam, &nk, image_size.0, image_size.1)).map_err(from_geom)?;
    let (w, h) = (m.width, m.height);
    Ok((
        Array2::from_shape_vec((h, w), m.u).expect("shape").into_pyarray(py),
        Array2::from_shape_vec((h, w), m.v).expect("shape").into_pyarray(py),
    ))
}

/// Undistorts a `u8` or `u16` array of shape (H, W) or (H, W, C).
fn undistort_typed<'py, T: camcal_undistort::Sample + numpy::Element>(
    py: Python<'py>,
    image: PyReadonlyArrayDyn<'py, T>,
    cam: &camcal_geom::Camera,
    nk: &Intrinsics,
) -> PyResult<Bound<'py, PyAny>> {
    let v = image.as_array();
    let shape = v.shape().to_vec();
    let (h, w, ch) = match shape.as_slice() {
        [h, w] => (*h, *w, 1),
        [h, w, c] if *c >= 1 && *c <= 4 => (*h, *w, *c),
        _ => {
            return Err(invalid(format!(
                "image must be (H, W) or (H, W, C) with C <= 4 channels (gray, gray + alpha, RGB, RGBA), got {shape:?}"
            )))
        }
    };
    let data: Vec<T> = v.iter().copied().collect();
    let out = py.detach(|| undistort_into(&data, w, h, ch, cam, nk)).map_err(from_geom)?;
    let arr = if shape.len() == 2 {
        Array2::from_shape_vec((h, w), out).expect("shape").into_dyn()
    } else {
        Array3::from_shape_vec((h, w, ch), out).expect("shape").into_dyn()
    };
    Ok(arr.into_pyarray(py).into_any())
}

#[pyfunction]
fn undistort_image<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    k: PyReadonlyArray2<'py, f64>,
    dist: PyReadonlyArray1<'py, f64>,
    model: &str,
    new_k_: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyAny>> {
    let cam = camera(&k, &dist, model)?;
    let nk = intrinsics(&new_k_)?;
    if let Ok(a) = image.extract::<PyReadonlyArrayDyn<'py, u8>>() {
        return undistort_typed(py, a, &cam, &nk);
    }
    match image.extract::<PyReadonlyArrayDyn<'py, u16>>() {
        Ok(a) => undistort_typed(py, a, &cam, &nk),
        Err(_) => Err(invalid("image must be a uint8 or uint16 numpy array")),
    }
}

/// Registers the functions.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(new_camera_matrix, m)?)?;
    m.add_function(wrap_pyfunction!(valid_roi, m)?)?;
    m.add_function(wrap_pyfunction!(undistort_map, m)?)?;
    m.add_function(wrap_pyfunction!(undistort_image, m)?)?;
    Ok(())
}
