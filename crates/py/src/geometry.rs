//! Bindings of `camcal-geom`: batched rotations, poses and projection.

use camcal_geom::rotation::{self, AxisOrder, Convention};
use camcal_geom::{Camera, DistortionModel, Intrinsics, Pose, PreparedPose, NUM_PARAMETERS};
use nalgebra::Vector3;
use numpy::{PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3};
use pyo3::prelude::*;

use crate::arrays::{buffer, fixed, from_blocks, from_matrices, from_rows, from_vec, matrices, matrix3, rows, vector};
use crate::errors::from_geom;

/// A camera from `K`, `dist` and a model name.
pub fn camera(k: &PyReadonlyArray2<'_, f64>, dist: &PyReadonlyArray1<'_, f64>, model: &str) -> PyResult<Camera> {
    let model = DistortionModel::parse(model).map_err(from_geom)?;
    let k = Intrinsics::from_matrix(&matrix3(k, "K")?).map_err(from_geom)?;
    Camera::new(model, &k, &vector(dist)).map_err(from_geom)
}

fn pose(rvec: &PyReadonlyArray1<'_, f64>, tvec: &PyReadonlyArray1<'_, f64>) -> PyResult<Pose> {
    let (r, t) = (fixed::<3>(rvec, "rvec")?, fixed::<3>(tvec, "tvec")?);
    camcal_geom::error::check_finite(&[r, t].concat(), "rvec/tvec").map_err(from_geom)?;
    Ok(Pose::new(r, t))
}

#[pyfunction]
fn rodrigues<'py>(
    py: Python<'py>,
    rvecs: PyReadonlyArray2<'py, f64>,
) -> PyResult<(Bound<'py, PyArray3<f64>>, Bound<'py, PyArray3<f64>>)> {
    let rs = rows::<3>(&rvecs, "rvec")?;
    let mut mats = Vec::with_capacity(rs.len());
    let mut jac = Vec::with_capacity(rs.len() * 27);
    for r in &rs {
        let (m, j) = rotation::rodrigues_with_jacobian(&Vector3::from(*r));
        mats.push(m);
        // OpenCV layout (3 x 9): row m = d vec(R) / d r_m.
        for jm in &j {
            jac.extend((0..9).map(|k| jm[(k / 3, k % 3)]));
        }
    }
    Ok((from_matrices(py, &mats), from_blocks(py, jac, rs.len(), 3, 9)))
}

#[pyfunction]
fn rotation_to_rodrigues<'py>(
    py: Python<'py>,
    matrices_: PyReadonlyArray3<'py, f64>,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray3<f64>>)> {
    let ms = matrices(&matrices_, "R")?;
    let mut out = Vec::with_capacity(ms.len());
    let mut jac = Vec::with_capacity(ms.len() * 27);
    for m in &ms {
        camcal_geom::error::check_finite(m.as_slice(), "R").map_err(from_geom)?;
        let r = rotation::rotation_to_rodrigues(m);
        out.push([r.x, r.y, r.z]);
        let j = rotation::rotation_to_rodrigues_jacobian(m);
        // OpenCV layout (9 x 3): row k = d r / d vec(R)_k.
        for k in 0..9 {
            jac.extend((0..3).map(|c| j[c][k]));
        }
    }
    Ok((from_rows(py, &out), from_blocks(py, jac, ms.len(), 9, 3)))
}

fn convention(active: bool) -> Convention {
    if active {
        Convention::Active
    } else {
        Convention::Passive
    }
}

#[pyfunction]
fn euler_to_matrix<'py>(
    py: Python<'py>,
    angles: PyReadonlyArray2<'py, f64>,
    order: &str,
    intrinsic: bool,
    active: bool,
) -> PyResult<Bound<'py, PyArray3<f64>>> {
    let order = AxisOrder::parse(order).map_err(from_geom)?;
    let a = rows::<3>(&angles, "angles")?;
    let mats: Vec<_> = a.iter().map(|x| rotation::euler_to_matrix(*x, order, intrinsic, convention(active))).collect();
    Ok(from_matrices(py, &mats))
}

#[pyfunction]
fn matrix_to_euler<'py>(
    py: Python<'py>,
    matrices_: PyReadonlyArray3<'py, f64>,
    order: &str,
    intrinsic: bool,
    active: bool,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let order = AxisOrder::parse(order).map_err(from_geom)?;
    let ms = matrices(&matrices_, "R")?;
    let out: Vec<[f64; 3]> =
        ms.iter().map(|m| rotation::matrix_to_euler(m, order, intrinsic, convention(active))).collect();
    Ok(from_rows(py, &out))
}

#[pyfunction]
fn rotation_2d<'py>(py: Python<'py>, theta: PyReadonlyArray1<'py, f64>) -> Bound<'py, PyArray3<f64>> {
    let t = vector(&theta);
    let flat: Vec<f64> = t.iter().flat_map(|a| rotation::rotation_2d(*a).transpose().as_slice().to_vec()).collect();
    from_blocks(py, flat, t.len(), 2, 2)
}

#[pyfunction]
fn nearest_rotation<'py>(
    py: Python<'py>,
    matrices_: PyReadonlyArray3<'py, f64>,
) -> PyResult<Bound<'py, PyArray3<f64>>> {
    let ms = matrices(&matrices_, "M")?;
    Ok(from_matrices(py, &ms.iter().map(rotation::nearest_rotation).collect::<Vec<_>>()))
}

#[pyfunction]
fn intrinsic_matrix<'py>(
    py: Python<'py>,
    focal_length: f64,
    pixel_pitch: (f64, f64),
    principal_point: (f64, f64),
    skew: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let k = Intrinsics::from_physical(
        focal_length,
        [pixel_pitch.0, pixel_pitch.1],
        [principal_point.0, principal_point.1],
        skew,
    )
    .map_err(from_geom)?;
    let m = k.matrix();
    Ok(from_rows(py, &[[m[(0, 0)], m[(0, 1)], m[(0, 2)]], [0.0, m[(1, 1)], m[(1, 2)]], [0.0, 0.0, 1.0]]))
}

#[pyfunction]
fn physical_parameters(k: PyReadonlyArray2<'_, f64>, pixel_width: f64) -> PyResult<(f64, f64)> {
    let k = Intrinsics::from_matrix(&matrix3(&k, "K")?).map_err(from_geom)?;
    k.to_physical(pixel_width).map_err(from_geom)
}

#[pyfunction]
fn pixel_to_image_plane<'py>(
    py: Python<'py>,
    pixels: PyReadonlyArray2<'py, f64>,
    pixel_pitch: (f64, f64),
    principal_point: (f64, f64),
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let p = rows::<2>(&pixels, "pixels")?;
    let out: Vec<[f64; 2]> = p
        .iter()
        .map(|uv| {
            camcal_geom::intrinsics::pixel_to_image_plane(
                *uv,
                [pixel_pitch.0, pixel_pitch.1],
                [principal_point.0, principal_point.1],
            )
        })
        .collect();
    Ok(from_rows(py, &out))
}

#[pyfunction]
fn image_plane_to_pixel<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    pixel_pitch: (f64, f64),
    principal_point: (f64, f64),
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let p = rows::<2>(&points, "points")?;
    let out: Vec<[f64; 2]> = p
        .iter()
        .map(|xy| {
            camcal_geom::intrinsics::image_plane_to_pixel(
                *xy,
                [pixel_pitch.0, pixel_pitch.1],
                [principal_point.0, principal_point.1],
            )
        })
        .collect();
    Ok(from_rows(py, &out))
}

#[pyfunction]
fn compose_poses<'py>(
    py: Python<'py>,
    rvec_a: PyReadonlyArray1<'py, f64>,
    tvec_a: PyReadonlyArray1<'py, f64>,
    rvec_b: PyReadonlyArray1<'py, f64>,
    tvec_b: PyReadonlyArray1<'py, f64>,
) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>)> {
    let c = pose(&rvec_a, &tvec_a)?.compose(&pose(&rvec_b, &tvec_b)?);
    Ok((from_vec(py, c.rvec.as_slice().to_vec()), from_vec(py, c.tvec.as_slice().to_vec())))
}

#[pyfunction]
fn invert_pose<'py>(
    py: Python<'py>,
    rvec: PyReadonlyArray1<'py, f64>,
    tvec: PyReadonlyArray1<'py, f64>,
) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>)> {
    let c = pose(&rvec, &tvec)?.inverse();
    Ok((from_vec(py, c.rvec.as_slice().to_vec()), from_vec(py, c.tvec.as_slice().to_vec())))
}

type Projection<'py> = (Bound<'py, PyArray2<f64>>, Option<(Bound<'py, PyArray3<f64>>, Bound<'py, PyArray3<f64>>)>);

#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn project_points<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    rvec: PyReadonlyArray1<'py, f64>,
    tvec: PyReadonlyArray1<'py, f64>,
    k: PyReadonlyArray2<'py, f64>,
    dist: PyReadonlyArray1<'py, f64>,
    model: &str,
    jacobian: bool,
) -> PyResult<Projection<'py>> {
    let cam = camera(&k, &dist, model)?;
    let p = pose(&rvec, &tvec)?;
    let pts = rows::<3>(&points, "object_points")?;
    let prepared = PreparedPose::new(&p);
    let n = pts.len();
    let mut out = Vec::with_capacity(n);
    let (mut jp, mut jk) = if jacobian {
        (buffer(n * 12, "the pose Jacobians")?, buffer(n * 2 * NUM_PARAMETERS, "the parameter Jacobians")?)
    } else {
        (Vec::new(), Vec::new())
    };
    for x in &pts {
        let x = Vector3::from(*x);
        match cam.project_board_with_jacobian(&prepared, &x) {
            Some((pr, dpose)) => {
                out.push(pr.pixel);
                if jacobian {
                    jp.extend(dpose.iter().flatten());
                    jk.extend(pr.d_params.iter().flatten());
                }
            }
            None => {
                out.push([f64::NAN; 2]);
                if jacobian {
                    jp.extend([f64::NAN; 12]);
                    jk.extend([f64::NAN; 2 * NUM_PARAMETERS]);
                }
            }
        }
    }
    let jac = jacobian.then(|| (from_blocks(py, jp, n, 2, 6), from_blocks(py, jk, n, 2, NUM_PARAMETERS)));
    Ok((from_rows(py, &out), jac))
}

type CameraProjection<'py> =
    (Bound<'py, PyArray2<f64>>, Option<(Bound<'py, PyArray3<f64>>, Bound<'py, PyArray3<f64>>)>);

/// Pixels of camera-frame points, with `jacobian` also `d(u,v)/d params`
/// (n, 2, 19) and `d(u,v)/d X_cam` (n, 2, 3); NaN for points not in front.
#[pyfunction]
fn project_camera_points<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    k: PyReadonlyArray2<'py, f64>,
    dist: PyReadonlyArray1<'py, f64>,
    model: &str,
    jacobian: bool,
) -> PyResult<CameraProjection<'py>> {
    let cam = camera(&k, &dist, model)?;
    let pts = rows::<3>(&points, "points")?;
    let n = pts.len();
    let mut uv = Vec::with_capacity(n);
    let (mut jk, mut jx) = if jacobian {
        (buffer(n * 2 * NUM_PARAMETERS, "the parameter Jacobians")?, buffer(n * 6, "the point Jacobians")?)
    } else {
        (Vec::new(), Vec::new())
    };
    for x in &pts {
        let x = Vector3::from(*x);
        if !jacobian {
            uv.push(cam.project(&x).unwrap_or([f64::NAN; 2]));
            continue;
        }
        match cam.project_with_jacobian(&x) {
            Some(p) => {
                uv.push(p.pixel);
                jk.extend(p.d_params.iter().flatten());
                jx.extend(p.d_point.iter().flatten());
            }
            None => {
                uv.push([f64::NAN; 2]);
                jk.extend([f64::NAN; 2 * NUM_PARAMETERS]);
                jx.extend([f64::NAN; 6]);
            }
        }
    }
    let jac = jacobian.then(|| (from_blocks(py, jk, n, 2, NUM_PARAMETERS), from_blocks(py, jx, n, 2, 3)));
    Ok((from_rows(py, &uv), jac))
}

#[pyfunction]
fn unproject_points<'py>(
    py: Python<'py>,
    pixels: PyReadonlyArray2<'py, f64>,
    k: PyReadonlyArray2<'py, f64>,
    dist: PyReadonlyArray1<'py, f64>,
    model: &str,
    normalize: bool,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let cam = camera(&k, &dist, model)?;
    let px = rows::<2>(&pixels, "image_points")?;
    let ray =
        |uv: &[f64; 2]| if normalize { cam.unproject_ray(*uv).map(|r| r.normalize()) } else { cam.unproject(*uv) };
    let out: Vec<[f64; 3]> = px.iter().map(|uv| ray(uv).map(|r| [r.x, r.y, r.z]).unwrap_or([f64::NAN; 3])).collect();
    Ok(from_rows(py, &out))
}

#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn back_project_to_plane<'py>(
    py: Python<'py>,
    pixels: PyReadonlyArray2<'py, f64>,
    rvec: PyReadonlyArray1<'py, f64>,
    tvec: PyReadonlyArray1<'py, f64>,
    k: PyReadonlyArray2<'py, f64>,
    dist: PyReadonlyArray1<'py, f64>,
    model: &str,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let cam = camera(&k, &dist, model)?;
    let p = pose(&rvec, &tvec)?;
    let px = rows::<2>(&pixels, "image_points")?;
    let out: Vec<[f64; 3]> = px
        .iter()
        .map(|uv| cam.back_project_to_plane(&p, *uv).map(|x| [x.x, x.y, x.z]).unwrap_or([f64::NAN; 3]))
        .collect();
    Ok(from_rows(py, &out))
}

/// Registers the functions.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(rodrigues, m)?)?;
    m.add_function(wrap_pyfunction!(rotation_to_rodrigues, m)?)?;
    m.add_function(wrap_pyfunction!(euler_to_matrix, m)?)?;
    m.add_function(wrap_pyfunction!(matrix_to_euler, m)?)?;
    m.add_function(wrap_pyfunction!(rotation_2d, m)?)?;
    m.add_function(wrap_pyfunction!(nearest_rotation, m)?)?;
    m.add_function(wrap_pyfunction!(intrinsic_matrix, m)?)?;
    m.add_function(wrap_pyfunction!(physical_parameters, m)?)?;
    m.add_function(wrap_pyfunction!(pixel_to_image_plane, m)?)?;
    m.add_function(wrap_pyfunction!(image_plane_to_pixel, m)?)?;
    m.add_function(wrap_pyfunction!(compose_poses, m)?)?;
    m.add_function(wrap_pyfunction!(invert_pose, m)?)?;
    m.add_function(wrap_pyfunction!(project_points, m)?)?;
    m.add_function(wrap_pyfunction!(unproject_points, m)?)?;
    m.add_function(wrap_pyfunction!(project_camera_points, m)?)?;
    m.add_function(wrap_pyfunction!(back_project_to_plane, m)?)?;
    Ok(())
}
