//! Binding of `camcal-calib`: calibration from correspondences.

use camcal_calib::closed_form::{
    extrinsics_from_homography as pose_from_homography, intrinsics_from_homographies, Constraints,
};
use camcal_calib::homography::fit_homography;
use camcal_calib::{calibrate as run, Options, View};
use camcal_geom::{parameter_index, Camera, DistortionModel, Intrinsics, NUM_PARAMETERS};
use nalgebra::Vector3;
use numpy::{PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{from_blocks, from_matrix3, from_rows, from_vec, matrices, matrix3, rows, vector};
use crate::errors::{from_geom, invalid};

/// Calibrates; returns a dict of plain arrays (the Python layer builds the
/// `Calibration`).
#[pyfunction]
#[pyo3(signature = (object_points, image_points, image_size, model, fixed, estimate_skew, aspect_ratio, guess_k, guess_dist, max_iterations))]
#[allow(clippy::too_many_arguments)]
pub fn calibrate<'py>(
    py: Python<'py>,
    object_points: Vec<PyReadonlyArray2<'py, f64>>,
    image_points: Vec<PyReadonlyArray2<'py, f64>>,
    image_size: (f64, f64),
    model: &str,
    fixed: Vec<(String, f64)>,
    estimate_skew: bool,
    aspect_ratio: Option<f64>,
    guess_k: Option<PyReadonlyArray2<'py, f64>>,
    guess_dist: Option<PyReadonlyArray1<'py, f64>>,
    max_iterations: usize,
) -> PyResult<Bound<'py, PyDict>> {
    if object_points.len() != image_points.len() {
        return Err(invalid(format!(
            "object_points has {} views but image_points has {}; give one array of each per view",
            object_points.len(),
            image_points.len()
        )));
    }
    let model = DistortionModel::parse(model).map_err(from_geom)?;
    let mut views = Vec::with_capacity(object_points.len());
    for (i, (o, m)) in object_points.iter().zip(&image_points).enumerate() {
        let object = rows::<3>(o, &format!("object_points[{i}]"))?;
        let image = rows::<2>(m, &format!("image_points[{i}]"))?;
        views.push(View { object: object.into_iter().map(Vector3::from).collect(), image });
    }
    let mut options = Options::new(model);
    for (name, value) in &fixed {
        let index = parameter_index(name).map_err(from_geom)?;
        options.fixed.retain(|(j, _)| *j != index);
        options.fixed.push((index, *value));
    }
    options.estimate_skew = estimate_skew;
    options.aspect_ratio = aspect_ratio;
    options.refine.max_iterations = max_iterations;
    if let Some(k) = guess_k {
        let k =
            Intrinsics::from_named_matrix(&matrix3(&k, "intrinsics_guess")?, "intrinsics_guess").map_err(from_geom)?;
        let dist = guess_dist.map(|d| vector(&d)).unwrap_or_default();
        let mut full = vec![0.0; model.dist_len()];
        for (f, d) in full.iter_mut().zip(&dist) {
            *f = *d;
        }
        if dist.len() > full.len() {
            return Err(invalid(format!(
                "dist guess has {} coefficients, model {} takes {}",
                dist.len(),
                model.name(),
                full.len()
            )));
        }
        options.guess = Some(Camera::new(model, &k, &full).map_err(from_geom)?);
    }
    let size = [image_size.0, image_size.1];
    // Small problems run on one thread (handing each parallel loop to other
    // threads costs more than it gains below ~1000 points); larger ones
    // inside the global pool, so that its loops start on a worker instead
    // of being handed over each time. (On the 2-core AMD host, gopro_wide's
    // 1680 corners: 9.2 ms on one thread, 5.4 ms on two; 1080 points break
    // even; docs/benchmarks.md.)
    let points: usize = views.iter().map(|v| v.object.len()).sum();
    let result = py
        .detach(|| {
            if points < SERIAL_BELOW_POINTS {
                serial_pool().map(|pool| pool.install(|| run(&views, size, &options)))
            } else {
                None
            }
            .unwrap_or_else(|| rayon::scope(|_| run(&views, size, &options)))
        })
        .map_err(from_geom)?;
    let d = PyDict::new(py);
    let cov = &result.covariance;
    d.set_item("params", from_vec(py, result.camera.params.to_vec()))?;
    d.set_item("initial_params", from_vec(py, result.initial.params.to_vec()))?;
    d.set_item("dist", from_vec(py, result.camera.dist()))?;
    let rv: Vec<[f64; 3]> = result.poses.iter().map(|p| [p.rvec.x, p.rvec.y, p.rvec.z]).collect();
    let tv: Vec<[f64; 3]> = result.poses.iter().map(|p| [p.tvec.x, p.tvec.y, p.tvec.z]).collect();
    d.set_item("rvecs", from_rows(py, &rv))?;
    d.set_item("tvecs", from_rows(py, &tv))?;
    let residuals: Vec<_> = result.residuals.iter().map(|r| from_rows(py, r)).collect();
    d.set_item("residuals", residuals)?;
    d.set_item("rms", result.rms)?;
    d.set_item("per_view_rms", from_vec(py, result.per_view_rms.clone()))?;
    d.set_item("std", from_vec(py, cov.std.to_vec()))?;
    d.set_item("free", cov.free.clone())?;
    let m = cov.free.len();
    d.set_item("covariance", from_blocks(py, cov.camera.transpose().as_slice().to_vec(), 1, m, m))?;
    // No degrees of freedom: no noise estimate, so no finite uncertainty.
    let pose_std: Vec<[f64; 6]> = cov
        .poses
        .iter()
        .map(|c| std::array::from_fn(|k| if cov.sigma.is_finite() { c[(k, k)].max(0.0).sqrt() } else { f64::INFINITY }))
        .collect();
    d.set_item("pose_std", from_rows(py, &pose_std))?;
    let pose_cov: Vec<f64> = cov.poses.iter().flat_map(|c| c.transpose().as_slice().to_vec()).collect();
    d.set_item("pose_covariance", from_blocks(py, pose_cov, cov.poses.len(), 6, 6))?;
    let cross: Vec<f64> = cov.cross.iter().flat_map(|c| c.transpose().as_slice().to_vec()).collect();
    d.set_item("cross_covariance", from_blocks(py, cross, cov.cross.len(), NUM_PARAMETERS, 6))?;
    let sinv = cov.schur_inverse.transpose().as_slice().to_vec();
    d.set_item("schur_inverse", from_blocks(py, sinv, 1, NUM_PARAMETERS, NUM_PARAMETERS))?;
    let vinv: Vec<f64> = cov.pose_inverse.iter().flat_map(|c| c.transpose().as_slice().to_vec()).collect();
    d.set_item("pose_inverse", from_blocks(py, vinv, cov.pose_inverse.len(), 6, 6))?;
    let y: Vec<f64> = cov.coupling.iter().flat_map(|c| c.transpose().as_slice().to_vec()).collect();
    d.set_item("coupling", from_blocks(py, y, cov.coupling.len(), NUM_PARAMETERS, 6))?;
    d.set_item("sigma", cov.sigma)?;
    d.set_item("dof", cov.dof)?;
    d.set_item("aspect_ratio", result.parameterization.aspect_ratio)?;
    d.set_item("iterations", result.iterations)?;
    d.set_item("stop_reason", result.stop_reason.describe())?;
    d.set_item("converged", result.stop_reason.converged())?;
    Ok(d)
}

/// Problems of fewer points than this are solved on one thread
/// ([`serial_pool`]). Measured on 2 cores; with many, the hand-off to the
/// other threads costs more and the break-even lies higher.
const SERIAL_BELOW_POINTS: usize = 1_000;

/// A one-thread pool for small problems (`None` if it cannot be made).
fn serial_pool() -> Option<&'static rayon::ThreadPool> {
    static POOL: std::sync::OnceLock<Option<rayon::ThreadPool>> = std::sync::OnceLock::new();
    POOL.get_or_init(|| rayon::ThreadPoolBuilder::new().num_threads(1).build().ok()).as_ref()
}

/// The homography of one view, board `(X, Y)` to pixels (normalised DLT,
/// then maximum likelihood): `camcal_calib::homography::fit_homography`.
#[pyfunction]
fn find_homography<'py>(
    py: Python<'py>,
    object_points: PyReadonlyArray2<'py, f64>,
    image_points: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    let object = rows::<2>(&object_points, "object_points")?;
    let image = rows::<2>(&image_points, "image_points")?;
    let h = fit_homography(&object, &image, "find_homography").map_err(from_geom)?;
    Ok(from_matrix3(py, &h))
}

/// Zhang's closed-form intrinsics (`V b = 0` by SVD) from the homographies
/// of the views: `camcal_calib::closed_form::intrinsics_from_homographies`.
#[pyfunction]
fn closed_form_intrinsics<'py>(
    py: Python<'py>,
    homographies: PyReadonlyArray3<'py, f64>,
    image_size: (f64, f64),
    estimate_skew: bool,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    let hs = matrices(&homographies, "homographies")?;
    let constraints = Constraints { estimate_skew, principal_point: None, aspect_ratio: None };
    let k = intrinsics_from_homographies(&hs, [image_size.0, image_size.1], &constraints).map_err(from_geom)?;
    Ok(from_matrix3(py, &k.matrix()))
}

/// The pose of a view from its homography and `K`:
/// `camcal_calib::closed_form::extrinsics_from_homography`.
#[pyfunction]
fn extrinsics_from_homography<'py>(
    py: Python<'py>,
    homography: PyReadonlyArray2<'py, f64>,
    k: PyReadonlyArray2<'py, f64>,
) -> PyResult<(Bound<'py, numpy::PyArray1<f64>>, Bound<'py, numpy::PyArray1<f64>>)> {
    let h = matrix3(&homography, "homography")?;
    let k = Intrinsics::from_named_matrix(&matrix3(&k, "K")?, "K").map_err(from_geom)?;
    let pose = pose_from_homography(&k, &h).map_err(from_geom)?;
    Ok((from_vec(py, pose.rvec.iter().copied().collect()), from_vec(py, pose.tvec.iter().copied().collect())))
}

/// Registers the functions.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(calibrate, m)?)?;
    m.add_function(wrap_pyfunction!(find_homography, m)?)?;
    m.add_function(wrap_pyfunction!(closed_form_intrinsics, m)?)?;
    m.add_function(wrap_pyfunction!(extrinsics_from_homography, m)?)?;
    m.add("PARAMETER_NAMES", camcal_geom::PARAMETER_NAMES.to_vec())?;
    Ok(())
}
