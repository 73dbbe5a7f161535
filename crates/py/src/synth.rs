//! Binding of the renderer, with camcal's camera models as the lens.

use camcal_geom::Pose;
use camcal_synth::{render, Background, Board, PoseSampler, RenderOptions};
use nalgebra::Vector3;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;

use crate::arrays::{fixed, from_rows};
use crate::errors::{from_synth, invalid};
use crate::geometry::camera;

/// Render settings from Python.
#[derive(FromPyObject)]
pub struct Look {
    supersample: usize,
    blur_sigma: f64,
    noise_sigma: f64,
    gradient: f64,
    gradient_angle: f64,
    black: u8,
    white: u8,
    background: Option<u8>,
    seed: u64,
}

/// Renders a chessboard seen by a camera; returns the image and the exact
/// pixel of every inner corner (row-major).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn render_chessboard<'py>(
    py: Python<'py>,
    pattern: (usize, usize),
    square: f64,
    margin: f64,
    image_size: (usize, usize),
    k: PyReadonlyArray2<'py, f64>,
    dist: PyReadonlyArray1<'py, f64>,
    model: &str,
    rvec: PyReadonlyArray1<'py, f64>,
    tvec: PyReadonlyArray1<'py, f64>,
    look: Look,
) -> PyResult<(Bound<'py, PyArray2<u8>>, Bound<'py, PyArray2<f64>>)> {
    let cam = camera(&k, &dist, model)?;
    let pose = Pose::new(fixed::<3>(&rvec, "rvec")?, fixed::<3>(&tvec, "tvec")?);
    let board = Board { cols: pattern.0, rows: pattern.1, square, margin };
    let options = RenderOptions {
        supersample: look.supersample,
        blur_sigma: look.blur_sigma,
        noise_sigma: look.noise_sigma,
        gradient: look.gradient,
        gradient_angle: look.gradient_angle,
        black: look.black,
        white: look.white,
        background: look.background.map(Background::Uniform).unwrap_or(Background::Texture),
        seed: look.seed,
    };
    let (w, h) = image_size;
    board.validate().map_err(from_synth)?; // before its corners are listed
    let corners: Option<Vec<[f64; 2]>> = camcal_synth::board_corners(&board)
        .iter()
        .map(|c| cam.project_board_point(&pose, &Vector3::from(*c)))
        .collect();
    let corners = corners.ok_or_else(|| invalid("a board corner is behind the camera at this pose"))?;
    let map = |u: f64, v: f64| cam.back_project_to_plane(&pose, [u, v]).map(|p| (p.x, p.y));
    let img = py.detach(|| render(&board, w, h, &map, &options)).map_err(from_synth)?;
    let arr = Array2::from_shape_vec((h, w), img).expect("shape").into_pyarray(py);
    Ok((arr, from_rows(py, &corners)))
}

/// Draws `count` poses that keep every inner corner inside the image.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn random_poses<'py>(
    py: Python<'py>,
    pattern: (usize, usize),
    square: f64,
    image_size: (usize, usize),
    k: PyReadonlyArray2<'py, f64>,
    dist: PyReadonlyArray1<'py, f64>,
    model: &str,
    count: usize,
    max_tilt_deg: f64,
    distance_range: (f64, f64),
    margin_px: f64,
    seed: u64,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>)> {
    let cam = camera(&k, &dist, model)?;
    let board = Board { cols: pattern.0, rows: pattern.1, square, margin: 1.0 };
    let mut sampler = PoseSampler::new(seed);
    let project = |x: [f64; 3]| cam.project(&Vector3::from(x));
    let (mut rv, mut tv) = (Vec::new(), Vec::new()); // count is the caller's: no allocation from it
    for _ in 0..count {
        let (r, t) = sampler
            .random_pose(&board, image_size.0, image_size.1, &project, max_tilt_deg, distance_range, margin_px)
            .map_err(from_synth)?;
        rv.push(r);
        tv.push(t);
    }
    Ok((from_rows(py, &rv), from_rows(py, &tv)))
}

/// Registers the functions.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(render_chessboard, m)?)?;
    m.add_function(wrap_pyfunction!(random_poses, m)?)?;
    Ok(())
}
