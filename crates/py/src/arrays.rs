//! Reading and making numpy arrays, with shape errors that name the argument.

use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3};
use pyo3::prelude::*;

use crate::errors::invalid;

/// An empty vector with room for `len` floats, or a Python MemoryError
/// naming `what` (an allocation the machine cannot make would abort the
/// process).
pub fn buffer(len: usize, what: &str) -> PyResult<Vec<f64>> {
    let mut v = Vec::new();
    v.try_reserve_exact(len).map_err(|_| {
        let gb = len as f64 * 8.0 / 1e9;
        pyo3::exceptions::PyMemoryError::new_err(format!(
            "not enough memory for {what} ({gb:.1} GB); pass the points in smaller pieces"
        ))
    })?;
    Ok(v)
}

/// Rows of an `(n, N)` float array.
pub fn rows<const N: usize>(a: &PyReadonlyArray2<'_, f64>, name: &str) -> PyResult<Vec<[f64; N]>> {
    let v = a.as_array();
    if v.ncols() != N {
        return Err(invalid(format!("{name} must have shape (n, {N}), got {:?}", v.shape())));
    }
    Ok(v.rows().into_iter().map(|r| std::array::from_fn(|k| r[k])).collect())
}

/// A vector of exactly `N` floats.
pub fn fixed<const N: usize>(a: &PyReadonlyArray1<'_, f64>, name: &str) -> PyResult<[f64; N]> {
    let v = a.as_array();
    if v.len() != N {
        return Err(invalid(format!("{name} must have {N} entries, got {}", v.len())));
    }
    Ok(std::array::from_fn(|k| v[k]))
}

/// All entries of a 1-D array.
pub fn vector(a: &PyReadonlyArray1<'_, f64>) -> Vec<f64> {
    a.as_array().iter().copied().collect()
}

/// A `3 x 3` matrix.
pub fn matrix3(a: &PyReadonlyArray2<'_, f64>, name: &str) -> PyResult<nalgebra::Matrix3<f64>> {
    let v = a.as_array();
    if v.shape() != [3, 3] {
        return Err(invalid(format!("{name} must be 3 x 3, got {:?}", v.shape())));
    }
    Ok(nalgebra::Matrix3::from_fn(|i, j| v[[i, j]]))
}

/// The matrices of an `(n, 3, 3)` array (one array: numpy's borrow
/// tracking of many views of one array grows with the square of their
/// number).
pub fn matrices(a: &PyReadonlyArray3<'_, f64>, name: &str) -> PyResult<Vec<nalgebra::Matrix3<f64>>> {
    let v = a.as_array();
    if v.shape()[1..] != [3, 3] {
        return Err(invalid(format!("{name} must have shape (n, 3, 3), got {:?}", v.shape())));
    }
    Ok((0..v.shape()[0]).map(|n| nalgebra::Matrix3::from_fn(|i, j| v[[n, i, j]])).collect())
}

/// An `(n, N)` array from rows.
pub fn from_rows<'py, const N: usize>(py: Python<'py>, rows: &[[f64; N]]) -> Bound<'py, PyArray2<f64>> {
    let flat: Vec<f64> = rows.iter().flatten().copied().collect();
    Array2::from_shape_vec((rows.len(), N), flat).expect("shape matches").into_pyarray(py)
}

/// A `3 x 3` array from a matrix.
pub fn from_matrix3<'py>(py: Python<'py>, m: &nalgebra::Matrix3<f64>) -> Bound<'py, PyArray2<f64>> {
    from_rows(py, &[0, 1, 2].map(|i| [m[(i, 0)], m[(i, 1)], m[(i, 2)]]))
}

/// An `(n, 3, 3)` array from matrices.
pub fn from_matrices<'py>(py: Python<'py>, mats: &[nalgebra::Matrix3<f64>]) -> Bound<'py, PyArray3<f64>> {
    let flat: Vec<f64> = mats.iter().flat_map(|m| (0..9).map(move |k| m[(k / 3, k % 3)])).collect();
    Array3::from_shape_vec((mats.len(), 3, 3), flat).expect("shape matches").into_pyarray(py)
}

/// An `(n, a, b)` array from flat row-major blocks.
pub fn from_blocks<'py>(py: Python<'py>, flat: Vec<f64>, n: usize, a: usize, b: usize) -> Bound<'py, PyArray3<f64>> {
    Array3::from_shape_vec((n, a, b), flat).expect("shape matches").into_pyarray(py)
}

/// A 1-D array.
pub fn from_vec<'py>(py: Python<'py>, v: Vec<f64>) -> Bound<'py, PyArray1<f64>> {
    Array1::from_vec(v).into_pyarray(py)
}
