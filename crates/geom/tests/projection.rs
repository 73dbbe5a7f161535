mod common;

use camcal_geom::distortion::{distort, distort_with_jacobian, undistort};
use camcal_geom::{Camera, DistortionModel, Intrinsics, Pose, PreparedPose, NUM_PARAMETERS};
use common::{central_diff, Rng};
use nalgebra::Vector3;

fn sample_coeffs(model: DistortionModel) -> Vec<f64> {
    match model {
        DistortionModel::Fisheye4 => return vec![0.021, -0.012, 0.0031, -0.0006],
        DistortionModel::DoubleSphere => return vec![-0.21, 0.61],
        _ => {}
    }
    let all = [-0.25, 0.08, 0.0012, -0.0008, -0.01, 0.02, -0.01, 0.005, 0.001, -0.0005, 0.0007, 0.0003];
    (0..model.dist_len()).map(|i| if model.estimates(i) { all[i] } else { 0.0 }).collect()
}

fn camera(model: DistortionModel) -> Camera {
    let k = Intrinsics { fx: 810.0, fy: 790.0, cx: 321.5, cy: 238.2, skew: 0.7 };
    Camera::new(model, &k, &sample_coeffs(model)).unwrap()
}

#[test]
fn distortion_jacobians_match_central_differences() {
    let cam = camera(DistortionModel::ThinPrism12);
    let c = cam.coefficients();
    let mut rng = Rng(1);
    for _ in 0..50 {
        let (x, y) = (rng.uniform(-0.6, 0.6), rng.uniform(-0.5, 0.5));
        let d = distort_with_jacobian(&c, x, y);
        let p = distort(&c, x, y);
        assert!((d.point[0] - p[0]).abs() < 1e-15 && (d.point[1] - p[1]).abs() < 1e-15);
        let fd = central_diff(&|p: &[f64]| distort(&c, p[0], p[1]).to_vec(), &[x, y], 1e-6);
        for i in 0..2 {
            for j in 0..2 {
                assert!((d.d_point[i][j] - fd[j][i]).abs() < 1e-8);
            }
        }
        let fdc = central_diff(
            &|q: &[f64]| {
                let mut cc = [0.0; 12];
                cc.copy_from_slice(q);
                distort(&cc, x, y).to_vec()
            },
            &c,
            1e-6,
        );
        for i in 0..2 {
            for j in 0..12 {
                assert!((d.d_coeffs[i][j] - fdc[j][i]).abs() < 1e-8, "coef {j}");
            }
        }
    }
}

#[test]
fn projection_jacobians_match_central_differences_for_every_model() {
    let mut rng = Rng(2);
    for model in DistortionModel::ALL {
        let cam = camera(model);
        let pose = Pose::new([0.2, -0.3, 0.1], [-0.05, 0.02, 0.8]);
        let prepared = PreparedPose::new(&pose);
        for _ in 0..20 {
            let x = Vector3::new(rng.uniform(-0.2, 0.2), rng.uniform(-0.15, 0.15), 0.0);
            let (pr, d_pose) = cam.project_board_with_jacobian(&prepared, &x).unwrap();
            let f_params = |p: &[f64]| {
                let mut c = cam;
                c.params.copy_from_slice(p);
                c.project_board_point(&pose, &x).unwrap().to_vec()
            };
            let fd = central_diff(&f_params, &cam.params, 1e-6);
            for j in 0..NUM_PARAMETERS {
                for i in 0..2 {
                    let tol = 1e-6 * (1.0 + pr.d_params[i][j].abs());
                    assert!((pr.d_params[i][j] - fd[j][i]).abs() < tol, "{model:?} param {j}");
                }
            }
            let f_pose = |q: &[f64]| {
                let p = Pose::new([q[0], q[1], q[2]], [q[3], q[4], q[5]]);
                cam.project_board_point(&p, &x).unwrap().to_vec()
            };
            let q0 = [0.2, -0.3, 0.1, -0.05, 0.02, 0.8];
            let fdp = central_diff(&f_pose, &q0, 1e-7);
            for j in 0..6 {
                for i in 0..2 {
                    assert!((d_pose[i][j] - fdp[j][i]).abs() < 1e-5 * (1.0 + d_pose[i][j].abs()), "{model:?} pose {j}");
                }
            }
        }
    }
}

/// The fisheye models' Jacobians (parameters and camera point) over their
/// whole field, beyond 90 degrees, and on the axis, where the radial factor
/// takes its limit (`theta / rho -> 1 / Z`).
#[test]
fn fisheye_jacobians_match_central_differences_across_the_field_and_on_the_axis() {
    let k = Intrinsics { fx: 300.0, fy: 299.0, cx: 640.0, cy: 480.0, skew: 0.5 };
    let models = [
        (DistortionModel::Fisheye4, vec![0.021, -0.012, 0.0031, -0.0006], 100.0f64),
        (DistortionModel::DoubleSphere, vec![-0.21, 0.61], 118.0f64),
    ];
    let mut rng = Rng(12);
    for (model, dist, max_deg) in models {
        let cam = Camera::new(model, &k, &dist).unwrap();
        let mut points: Vec<Vector3<f64>> = (0..300)
            .map(|_| {
                let (theta, phi) = (rng.uniform(0.0, max_deg.to_radians()), rng.uniform(-3.2, 3.2));
                Vector3::new(theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos()) * rng.uniform(0.5, 3.0)
            })
            .collect();
        points.extend([Vector3::new(0.0, 0.0, 1.3), Vector3::new(1e-12, -2e-12, 0.7), Vector3::new(1e-6, 2e-6, 1.0)]);
        for p in points {
            let pr = cam.project_with_jacobian(&p).unwrap_or_else(|| panic!("{model:?} {p:?}"));
            let f_point = |q: &[f64]| cam.project(&Vector3::new(q[0], q[1], q[2])).unwrap().to_vec();
            let fd = central_diff(&f_point, &[p.x, p.y, p.z], 1e-7);
            for j in 0..3 {
                for i in 0..2 {
                    let tol = 1e-5 * (1.0 + pr.d_point[i][j].abs());
                    assert!((pr.d_point[i][j] - fd[j][i]).abs() < tol, "{model:?} point {j} at {p:?}");
                }
            }
            let f_params = |q: &[f64]| {
                let mut c = cam;
                c.params.copy_from_slice(q);
                c.project(&p).unwrap().to_vec()
            };
            let fd = central_diff(&f_params, &cam.params, 1e-7);
            for j in 0..NUM_PARAMETERS {
                for i in 0..2 {
                    let tol = 1e-5 * (1.0 + pr.d_params[i][j].abs());
                    assert!((pr.d_params[i][j] - fd[j][i]).abs() < tol, "{model:?} param {j} at {p:?}");
                }
            }
        }
    }
}

#[test]
fn back_projection_round_trips_inside_the_image() {
    let mut rng = Rng(4);
    for model in DistortionModel::ALL {
        let cam = camera(model);
        let pose = Pose::new([0.3, 0.2, -0.1], [-0.1, -0.08, 0.6]);
        for _ in 0..200 {
            let uv = [rng.uniform(0.0, 639.0), rng.uniform(0.0, 479.0)];
            let p = cam.back_project_to_plane(&pose, uv).expect("inside the valid region");
            let uv2 = cam.project_board_point(&pose, &p).unwrap();
            let err = (uv2[0] - uv[0]).hypot(uv2[1] - uv[1]);
            assert!(err < 1e-9, "{model:?} {uv:?} err {err:e}");
        }
    }
}

#[test]
fn undistort_inverts_distort_and_refuses_folded_regions() {
    let c = camera(DistortionModel::Brown5).coefficients();
    let mut rng = Rng(6);
    for _ in 0..500 {
        let (x, y) = (rng.uniform(-0.7, 0.7), rng.uniform(-0.6, 0.6));
        let [xd, yd] = distort(&c, x, y);
        let [xu, yu] = undistort(&c, xd, yd).unwrap();
        assert!((xu - x).abs() < 1e-13 && (yu - y).abs() < 1e-13);
    }
    // Far beyond the fold of k1 = -0.25 (max radius of the barrel), no inverse.
    assert!(undistort(&c, 5.0, 5.0).is_none());
    assert!(undistort(&c, f64::NAN, 0.0).is_none());
}

#[test]
fn undistort_of_huge_finite_points_ends() {
    // Newton steps of such points are infinite or beyond 1e300: they used to
    // halve forever without coming inside the fold.
    let mut c = [0.0; camcal_geom::distortion::NUM_COEFFICIENTS];
    c[..5].copy_from_slice(&[-0.2, 0.05, 0.001, -0.001, 0.0]);
    for v in [1e37, 1e50, 1e200, f64::MAX] {
        assert!(undistort(&c, v, 0.0).is_none(), "{v}");
        assert!(undistort(&c, -v, v).is_none(), "{v}");
    }
    let mut big = [0.0; camcal_geom::distortion::NUM_COEFFICIENTS];
    big[..2].copy_from_slice(&[1e150, -1e150]);
    let _ = undistort(&big, 1.0, 0.5); // any answer, but an answer
    let k = Intrinsics { fx: 800.0, fy: 800.0, cx: 320.0, cy: 240.0, skew: 0.0 };
    let cam = Camera::new(DistortionModel::Brown5, &k, &[-0.2, 0.05, 0.001, -0.001, 0.0]).unwrap();
    assert!(cam.unproject_ray([1e40, 0.0]).is_none());
}

#[test]
fn points_behind_the_camera_do_not_project() {
    let cam = camera(DistortionModel::None);
    assert!(cam.project(&Vector3::new(0.0, 0.0, -1.0)).is_none());
    assert!(cam.project(&Vector3::new(0.0, 0.0, 0.0)).is_none());
}

#[test]
fn camera_rejects_wrong_dist_length_and_coefficients_outside_the_model() {
    let k = Intrinsics { fx: 1.0, fy: 1.0, cx: 0.0, cy: 0.0, skew: 0.0 };
    let e = Camera::new(DistortionModel::Brown5, &k, &[0.0; 4]).unwrap_err();
    assert!(e.message().contains("dist has 4"));
    let e = Camera::new(DistortionModel::Radial3, &k, &[0.1, 0.0, 0.01, 0.0, 0.0]).unwrap_err();
    assert!(e.message().contains("p1"));
    assert!(Camera::new(DistortionModel::Brown5, &k, &[f64::NAN, 0.0, 0.0, 0.0, 0.0]).is_err());
}

#[test]
fn intrinsics_physical_round_trip() {
    let k = Intrinsics::from_physical(4.0, [0.005, 0.0051], [320.0, 240.0], 0.0).unwrap();
    assert!((k.fx - 800.0).abs() < 1e-12);
    let (f, dy) = k.to_physical(0.005).unwrap();
    assert!((f - 4.0).abs() < 1e-15 && (dy - 0.0051).abs() < 1e-15);
    assert!(Intrinsics::from_physical(-1.0, [0.005, 0.005], [0.0, 0.0], 0.0).is_err());
    let uv = [100.0, 50.0];
    let xy = camcal_geom::intrinsics::pixel_to_image_plane(uv, [0.005, 0.0051], [320.0, 240.0]);
    let back = camcal_geom::intrinsics::image_plane_to_pixel(xy, [0.005, 0.0051], [320.0, 240.0]);
    assert!((back[0] - uv[0]).abs() < 1e-12 && (back[1] - uv[1]).abs() < 1e-12);
    let kk = Intrinsics::from_matrix(&k.matrix()).unwrap();
    assert_eq!(kk, k);
}

#[test]
fn pose_compose_and_inverse() {
    let a = Pose::new([0.1, 0.2, 0.3], [1.0, 2.0, 3.0]);
    let b = Pose::new([-0.4, 0.1, 0.0], [0.5, -1.0, 2.0]);
    let x = Vector3::new(0.3, -0.2, 0.7);
    let ab = a.compose(&b);
    assert!((ab.transform(&x) - a.transform(&b.transform(&x))).norm() < 1e-14);
    let id = a.compose(&a.inverse());
    assert!(id.rvec.norm() < 1e-15 && id.tvec.norm() < 1e-14);
}

#[test]
fn fisheye_models_round_trip_beyond_ninety_degrees() {
    let k = Intrinsics { fx: 300.0, fy: 299.0, cx: 640.0, cy: 480.0, skew: 0.0 };
    let models = [
        (DistortionModel::Fisheye4, vec![0.021, -0.012, 0.0031, -0.0006], 100.0f64),
        (DistortionModel::DoubleSphere, vec![-0.21, 0.61], 110.0f64),
    ];
    let mut rng = Rng(8);
    for (model, dist, max_deg) in models {
        let cam = Camera::new(model, &k, &dist).unwrap();
        for _ in 0..500 {
            let theta = rng.uniform(0.0, max_deg.to_radians());
            let phi = rng.uniform(-3.2, 3.2);
            let p = Vector3::new(theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos()) * rng.uniform(0.5, 5.0);
            let uv = cam.project(&p).unwrap_or_else(|| panic!("{model:?} theta {theta}"));
            let ray = cam.unproject_ray(uv).unwrap();
            let uv2 = cam.project(&ray).unwrap();
            assert!((uv2[0] - uv[0]).hypot(uv2[1] - uv[1]) < 1e-9, "{model:?} theta {theta}");
            assert!((ray.normalize() - p.normalize()).norm() < 1e-9);
        }
        // Behind the camera, on the axis: no projection.
        assert!(cam.project(&Vector3::new(0.0, 0.0, -1.0)).is_none());
    }
}

#[test]
fn fisheye4_unprojects_up_to_the_end_of_its_valid_region() {
    // gopro_wide's calibration: theta_d > theta near the edge of the valid
    // region (about 97.7 degrees), so Newton's start theta = theta_d lies
    // beyond it; unprojection must still succeed wherever projection does.
    let k = Intrinsics { fx: 563.6, fy: 564.7, cx: 651.3, cy: 499.2, skew: 0.0 };
    let d = [0.0713, -0.0186, 0.0187, -0.0063];
    let cam = Camera::new(DistortionModel::Fisheye4, &k, &d).unwrap();
    let mut projected = 0;
    for i in 0..=2000 {
        let theta = (120.0f64 * i as f64 / 2000.0).to_radians();
        let p = Vector3::new(theta.sin() * 0.6, theta.sin() * 0.8, theta.cos());
        let Some(uv) = cam.project(&p) else { continue };
        projected += 1;
        let ray = cam.unproject_ray(uv).unwrap_or_else(|| panic!("theta {} deg", theta.to_degrees()));
        assert!((ray.normalize() - p.normalize()).norm() < 1e-9, "theta {}", theta.to_degrees());
        let uv2 = cam.project(&ray).unwrap();
        assert!((uv2[0] - uv[0]).hypot(uv2[1] - uv[1]) < 1e-9);
    }
    assert!(projected > 1600, "{projected}");
}

#[test]
fn fisheye4_matches_the_opencv_formula_in_front() {
    // cv::fisheye: a = X/Z, r = |a|, theta = atan(r), theta_d = theta (1 + k1 theta^2 + ...).
    let k = Intrinsics { fx: 300.0, fy: 299.0, cx: 640.0, cy: 480.0, skew: 0.6 };
    let d: [f64; 4] = [0.021, -0.012, 0.0031, -0.0006];
    let cam = Camera::new(DistortionModel::Fisheye4, &k, &d).unwrap();
    let p: Vector3<f64> = Vector3::new(0.3, -0.2, 0.5);
    let (a, b): (f64, f64) = (p.x / p.z, p.y / p.z);
    let r = a.hypot(b);
    let t = r.atan();
    let td = t * (1.0 + d[0] * t.powi(2) + d[1] * t.powi(4) + d[2] * t.powi(6) + d[3] * t.powi(8));
    let (xp, yp) = (td / r * a, td / r * b);
    let want = [k.fx * (xp + (k.skew / k.fx) * yp) + k.cx, k.fy * yp + k.cy];
    let got = cam.project(&p).unwrap();
    assert!((got[0] - want[0]).abs() < 1e-10 && (got[1] - want[1]).abs() < 1e-10);
}

#[test]
fn fisheye4_valid_region_ends_at_the_first_zero_of_the_slope() {
    use camcal_geom::fisheye::theta_max;
    use std::f64::consts::PI;
    // No zero: the whole (0, pi).
    assert_eq!(theta_max(&[0.0; 4]), PI);
    assert_eq!(theta_max(&[0.021, 0.012, 0.0031, 0.0006]), PI);
    // q(t) = 1 - t + 0.2 t^2 (k1 = -1/3, k2 = 0.04): zeros at
    // t = (1 -+ sqrt(0.2)) / 0.4 by the quadratic formula; theta_d rises
    // again beyond the second.
    let k = [-1.0 / 3.0, 0.04, 0.0, 0.0];
    let t1 = (1.0 - 0.2f64.sqrt()) / 0.4;
    assert!((theta_max(&k) - t1.sqrt()).abs() < 1e-12, "{}", theta_max(&k));
    // A dip 0.001 wide in t: q(t) = (t - 2)(t - 2.001) / 4.002.
    let k = [-4.001 / 4.002 / 3.0, 1.0 / 4.002 / 5.0, 0.0, 0.0];
    assert!((theta_max(&k) - 2.0f64.sqrt()).abs() < 1e-9, "{}", theta_max(&k));
    // Random coefficients against a dense scan of the slope.
    let mut rng = Rng(21);
    for _ in 0..300 {
        let k = [rng.uniform(-0.4, 0.4), rng.uniform(-0.1, 0.1), rng.uniform(-0.02, 0.02), rng.uniform(-0.004, 0.004)];
        let slope = |theta: f64| camcal_geom::fisheye::theta_d(&k, theta).1;
        let n = 200_000;
        let scan = (1..=n).map(|i| PI * i as f64 / n as f64).find(|&th| slope(th) <= 0.0).unwrap_or(PI);
        let got = theta_max(&k);
        assert!((got - scan).abs() <= PI / n as f64 + 1e-12, "{k:?}: {got} vs scan {scan}");
        assert!(got == PI || slope(got).abs() < 1e-9);
    }
}

#[test]
fn fisheye4_does_not_project_onto_a_second_rising_branch() {
    // k1 = -1/3, k2 = 0.04: theta_d rises to theta = 1.1756, falls, and
    // rises again from 1.902 on. Points beyond the first turn are outside
    // the valid region even where the slope is positive again.
    let k = Intrinsics { fx: 300.0, fy: 300.0, cx: 320.0, cy: 240.0, skew: 0.0 };
    let cam = Camera::new(DistortionModel::Fisheye4, &k, &[-1.0 / 3.0, 0.04, 0.0, 0.0]).unwrap();
    let at = |theta: f64| Vector3::new(theta.sin(), 0.0, theta.cos());
    assert!(camcal_geom::fisheye::theta_d(&[-1.0 / 3.0, 0.04, 0.0, 0.0], 2.2).1 > 0.0);
    assert!(cam.project(&at(2.2)).is_none());
    assert!(cam.project(&at(1.5)).is_none());
    let uv = cam.project(&at(1.0)).unwrap();
    let ray = cam.unproject_ray(uv).unwrap();
    assert!((ray.normalize() - at(1.0)).norm() < 1e-9);
    // A radius reached on both rising branches unprojects to the first.
    let td = camcal_geom::fisheye::theta_d(&[-1.0 / 3.0, 0.04, 0.0, 0.0], 0.9).0;
    let ray = cam.unproject_ray([320.0 + 300.0 * td, 240.0]).unwrap();
    assert!((ray.normalize() - at(0.9)).norm() < 1e-9);
}

#[test]
fn pinhole_fold_radius_is_where_the_radial_distortion_stops_growing() {
    use camcal_geom::distortion::{distort, fold_radius2, undistort};
    // Dense scan of the radial distortion r q(r^2) along the x axis (an
    // independent computation: no derivative, no polynomial algebra).
    let scan = |c: &[f64; 12]| {
        let mut prev = 0.0;
        for i in 1..=400_000 {
            let r = 1e-4 * i as f64;
            let rd = distort(c, r, 0.0)[0];
            if !(rd > prev) || !rd.is_finite() {
                return (r - 1e-4) * (r - 1e-4);
            }
            prev = rd;
        }
        f64::INFINITY
    };
    let mut c = [0.0; 12];
    assert_eq!(fold_radius2(&c), f64::INFINITY);
    // brown5 of gopro_wide, k1 < 0 with k2 > 0 rising again (a third branch),
    // a rational model with a denominator zero.
    for k in [
        [-0.24581, 0.07593, -0.01189, 0.0, 0.0, 0.0],
        [-0.4, 0.05, 0.0, 0.0, 0.0, 0.0],
        [0.1, 0.0, 0.0, -0.5, 0.0, 0.0],
    ] {
        c[0] = k[0];
        c[1] = k[1];
        c[4] = k[2];
        c[5] = k[3];
        c[6] = k[4];
        c[7] = k[5];
        let (exact, dense) = (fold_radius2(&c), scan(&c));
        assert!((exact.sqrt() - dense.sqrt()).abs() < 2e-4, "{k:?}: {exact} vs scan {dense}");
        // Inside: undistortion inverts distortion; beyond: no inverse, even
        // where the polynomial rises again and Newton's method has a root.
        let r_in = 0.7 * exact.sqrt();
        let [xd, yd] = distort(&c, r_in * 0.6, r_in * 0.8);
        let [x, y] = undistort(&c, xd, yd).expect("inside the fold");
        assert!((x - r_in * 0.6).abs() < 1e-12 && (y - r_in * 0.8).abs() < 1e-12);
        // A pixel beyond the largest distorted radius of the first branch has
        // no inverse on it (a later branch may still reach it).
        let rd_max = distort(&c, exact.sqrt(), 0.0)[0];
        assert!(undistort(&c, 1.1 * rd_max, 0.0).is_none(), "{k:?}: inverted beyond the fold");
        // A point beyond the fold maps to a pixel also seen inside it: the
        // inverse is the point inside.
        let [xd, yd] = distort(&c, 1.5 * exact.sqrt(), 0.0);
        if let Some([x, y]) = undistort(&c, xd, yd) {
            assert!(x * x + y * y < exact, "{k:?}: an inverse beyond the fold");
        }
    }
    // The third branch exists for k1 = -0.4, k2 = 0.05: Newton's method
    // alone would find a root there for pixels beyond rd_max.
    let mut c = [0.0; 12];
    c[0] = -0.4;
    c[1] = 0.05;
    let rd_max = distort(&c, fold_radius2(&c).sqrt(), 0.0)[0];
    assert!(distort(&c, 3.0, 0.0)[0] > 1.1 * rd_max);
}

/// The undistorted radius `r` in `[0, hi]` with `distort(r, 0) = rd`, by
/// bisection (an independent inverse: no derivative, no start).
fn radial_root(c: &[f64; 12], rd: f64, hi: f64) -> f64 {
    let (mut lo, mut hi) = (0.0, hi);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if distort(c, mid, 0.0)[0] < rd {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[test]
fn undistort_inverts_every_radius_up_to_the_fold() {
    use camcal_geom::distortion::fold_radius2;
    // A wide-angle brown5 lens whose first Newton step from the image corner
    // lands beyond the fold, where the residual is smaller; then random
    // barrel lenses (k2 > 0 rises again beyond the fold) and rational ones
    // with a denominator zero.
    let mut lenses = vec![[-0.4171, 0.1332, -0.0123, 0.0, 0.0, 0.0]];
    let mut rng = Rng(40);
    for _ in 0..150 {
        lenses.push([rng.uniform(-0.5, -0.05), rng.uniform(0.0, 0.2), rng.uniform(-0.05, 0.02), 0.0, 0.0, 0.0]);
        lenses.push([rng.uniform(-0.1, 0.3), 0.0, 0.0, rng.uniform(-0.8, -0.1), 0.0, 0.0]);
    }
    for k in lenses {
        let mut c = [0.0; 12];
        (c[0], c[1], c[4], c[5], c[6], c[7]) = (k[0], k[1], k[2], k[3], k[4], k[5]);
        let fold = fold_radius2(&c);
        let r_fold = fold.min(1e4).sqrt();
        let rd_max = distort(&c, r_fold, 0.0)[0];
        for i in 1..=200 {
            // Radii up to the fold; near a denominator zero only up to
            // rd = 200 r (89.7 degrees), beyond which rounding alone moves
            // the pixel by more than the tolerance.
            let t = (i as f64 / 200.0).min(1.0 - 1e-6);
            let rd = distort(&c, r_fold * t, 0.0)[0];
            if rd > 200.0 * r_fold {
                continue;
            }
            let r = radial_root(&c, rd, r_fold);
            let (cos, sin) = (0.6, 0.8);
            let [x, y] = undistort(&c, rd * cos, rd * sin).unwrap_or_else(|| panic!("{k:?}: rd {rd} (max {rd_max})"));
            assert!((x.hypot(y) - r).abs() < 1e-9 * (1.0 + r), "{k:?}: rd {rd}: {} vs {r}", x.hypot(y));
            let [xd, yd] = distort(&c, x, y);
            assert!((xd - rd * cos).hypot(yd - rd * sin) < 1e-12 * (1.0 + rd));
        }
        if rd_max < 1e3 {
            assert!(undistort(&c, 1.001 * rd_max, 0.0).is_none(), "{k:?}: inverted beyond the fold");
        }
    }
}

#[test]
fn fisheye4_unprojects_every_angle_where_theta_d_grows() {
    use camcal_geom::fisheye::{project, theta_d, theta_max, unproject};
    // Coefficients where an unbracketed Newton iteration did not converge
    // near 84 degrees, then random ones.
    let mut lenses = vec![[0.0784, 0.0812, 0.0017, -0.0099]];
    let mut rng = Rng(41);
    for _ in 0..300 {
        lenses.push([
            rng.uniform(-0.1, 0.1),
            rng.uniform(-0.1, 0.1),
            rng.uniform(-0.02, 0.02),
            rng.uniform(-0.01, 0.01),
        ]);
    }
    for k in lenses {
        let end = theta_max(&k);
        for i in 1..2000 {
            let theta = end * i as f64 / 2000.0;
            assert!(theta_d(&k, theta).1 > 0.0);
            let p = [theta.sin() * 0.6, theta.sin() * 0.8, theta.cos()];
            let (m, _, _) = project(&k, p).unwrap();
            let ray = unproject(&k, m).unwrap_or_else(|| panic!("{k:?}: theta {} deg", theta.to_degrees()));
            let err = (0..3).map(|j| (ray[j] - p[j]).powi(2)).sum::<f64>().sqrt();
            assert!(err < 1e-9, "{k:?}: theta {} deg: {ray:?}", theta.to_degrees());
        }
        if end < std::f64::consts::PI {
            let beyond = 1.0001 * theta_d(&k, end).0;
            assert!(unproject(&k, [beyond, 0.0]).is_none(), "{k:?}");
        }
    }
}
