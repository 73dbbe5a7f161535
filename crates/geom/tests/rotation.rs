mod common;

use camcal_geom::rotation::*;
use common::{central_diff, Rng};
use nalgebra::{Matrix3, Vector3};

fn max_abs(m: &Matrix3<f64>) -> f64 {
    m.iter().fold(0.0f64, |a, v| a.max(v.abs()))
}

#[test]
fn passive_axis_matrices_match_the_corrected_lecture() {
    let (s, c) = 0.3f64.sin_cos();
    let ry = Matrix3::new(c, 0.0, -s, 0.0, 1.0, 0.0, s, 0.0, c);
    assert!(max_abs(&(rot_y(0.3) - ry)) < 1e-16);
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, c, s, 0.0, -s, c);
    assert!(max_abs(&(rot_x(0.3) - rx)) < 1e-16);
    let rz = Matrix3::new(c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0);
    assert!(max_abs(&(rot_z(0.3) - rz)) < 1e-16);
    // 2-D rotation is the upper block of R_z.
    let r2 = rotation_2d(0.3);
    assert!((r2[(0, 1)] - s).abs() < 1e-16 && (r2[(1, 0)] + s).abs() < 1e-16);
}

#[test]
fn intrinsic_passive_xyz_is_frame_turned_x_then_y_then_z() {
    let (a, b, c) = (0.1, -0.4, 0.7);
    let order = AxisOrder::parse("xyz").unwrap();
    let m = euler_to_matrix([a, b, c], order, true, Convention::Passive);
    assert!(max_abs(&(m - rot_z(c) * rot_y(b) * rot_x(a))) < 1e-15);
    let e = euler_to_matrix([a, b, c], order, false, Convention::Passive);
    assert!(max_abs(&(e - rot_x(a) * rot_y(b) * rot_z(c))) < 1e-15);
}

#[test]
fn euler_round_trip_all_orders() {
    let mut rng = Rng(7);
    for order in AxisOrder::all() {
        let proper = order.axes()[0] == order.axes()[2];
        for intrinsic in [true, false] {
            for conv in [Convention::Passive, Convention::Active] {
                for _ in 0..200 {
                    let pi = std::f64::consts::PI;
                    let b = if proper { rng.uniform(0.0, pi) } else { rng.uniform(-pi / 2.0, pi / 2.0) };
                    let ang = [rng.uniform(-pi, pi), b, rng.uniform(-pi, pi)];
                    let m = euler_to_matrix(ang, order, intrinsic, conv);
                    let back = matrix_to_euler(&m, order, intrinsic, conv);
                    for k in 0..3 {
                        let d = (back[k] - ang[k] + pi).rem_euclid(2.0 * pi) - pi;
                        assert!(d.abs() < 1e-12, "{order:?} {intrinsic} {conv:?} {ang:?} {back:?}");
                    }
                    let m2 = euler_to_matrix(back, order, intrinsic, conv);
                    assert!(max_abs(&(m2 - m)) < 1e-14);
                }
            }
        }
    }
}

#[test]
fn euler_near_and_at_gimbal_lock_stays_accurate() {
    let pi = std::f64::consts::PI;
    for order in AxisOrder::all() {
        let proper = order.axes()[0] == order.axes()[2];
        let locks: &[f64] = if proper { &[0.0, pi] } else { &[pi / 2.0, -pi / 2.0] };
        for &lock in locks {
            for off in [0.0, 1e-15, -1e-12, 1e-9, 1e-6, -1e-4] {
                let b = lock + off;
                for intrinsic in [true, false] {
                    let m = euler_to_matrix([0.3, b, -1.1], order, intrinsic, Convention::Passive);
                    let back = matrix_to_euler(&m, order, intrinsic, Convention::Passive);
                    assert!(back.iter().all(|v| v.is_finite()));
                    let m2 = euler_to_matrix(back, order, intrinsic, Convention::Passive);
                    assert!(max_abs(&(m2 - m)) < 1e-14, "{order:?} b={b} {:e}", max_abs(&(m2 - m)));
                }
            }
        }
    }
    // At exact lock the documented choice: first angle zero.
    let order = AxisOrder::parse("xyz").unwrap();
    let m = euler_to_matrix([0.3, pi / 2.0, -1.1], order, true, Convention::Active);
    let back = matrix_to_euler(&m, order, true, Convention::Active);
    assert!(back[0].abs() < 1e-7, "{back:?}");
}

#[test]
fn bad_orders_are_rejected() {
    for bad in ["xxy", "xy", "abc", "xyzz", "yyx"] {
        assert!(AxisOrder::parse(bad).is_err());
    }
    assert!(AxisOrder::parse("ZYZ").is_ok());
}

fn rod_flat(r: &[f64]) -> Vec<f64> {
    let m = rodrigues(&Vector3::new(r[0], r[1], r[2]));
    (0..9).map(|i| m[(i / 3, i % 3)]).collect()
}

#[test]
fn rodrigues_matches_axis_angle_and_its_jacobian_matches_central_differences() {
    let mut rng = Rng(11);
    for scale in [1e-9, 1e-5, 1e-3, 0.009, 0.011, 0.5, 2.0, 3.1] {
        for _ in 0..20 {
            let mut r = Vector3::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0));
            r *= scale / r.norm();
            let (m, jac) = rodrigues_with_jacobian(&r);
            // Closed form: cos I + (1 - cos) k k^T + sin [k]x
            let t = r.norm();
            let k = r / t;
            let direct = Matrix3::identity() * t.cos() + k * k.transpose() * (1.0 - t.cos()) + skew(&k) * t.sin();
            assert!(max_abs(&(m - direct)) < 1e-15);
            assert!((m.determinant() - 1.0).abs() < 1e-14);
            let h = 1e-6;
            let fd = central_diff(&rod_flat, r.as_slice(), h);
            for c in 0..3 {
                for i in 0..9 {
                    let a = jac[c][(i / 3, i % 3)];
                    assert!((a - fd[c][i]).abs() < 1e-8, "scale {scale}: {a} vs {}", fd[c][i]);
                }
            }
        }
    }
}

#[test]
fn rotation_vector_round_trip_near_zero_and_pi() {
    let mut rng = Rng(3);
    let pi = std::f64::consts::PI;
    for theta in [0.0, 1e-12, 1e-7, 1e-3, 0.5, 1.5, 1.6, 3.0, pi - 1e-6, pi - 1e-10, pi] {
        for _ in 0..20 {
            let mut k = Vector3::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0));
            k /= k.norm();
            let r = k * theta;
            let back = rotation_to_rodrigues(&rodrigues(&r));
            let err = if theta > pi - 1e-9 { (back - r).norm().min((back + r).norm()) } else { (back - r).norm() };
            assert!(err < 1e-12 * (1.0 + theta), "theta {theta}: {err:e}");
        }
    }
}

#[test]
fn rotation_vector_jacobian_inverts_the_forward_jacobian() {
    let mut rng = Rng(5);
    let pi = std::f64::consts::PI;
    for theta in [1e-8, 1e-4, 0.3, 1.2, 2.5, 2.99, 3.05, pi - 1e-5] {
        let mut k = Vector3::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0));
        k /= k.norm();
        let r = k * theta;
        let (m, fwd) = rodrigues_with_jacobian(&r);
        let inv = rotation_to_rodrigues_jacobian(&m);
        for a in 0..3 {
            for b in 0..3 {
                let mut s = 0.0;
                for i in 0..9 {
                    s += inv[a][i] * fwd[b][(i / 3, i % 3)];
                }
                let want = if a == b { 1.0 } else { 0.0 };
                assert!((s - want).abs() < 1e-7, "theta {theta}: ({a},{b}) {s}");
            }
        }
    }
}

#[test]
fn rotation_vector_jacobian_is_the_derivative_of_the_opencv_form() {
    // g(R) = theta(c) / (2 sin theta(c)) vee(R - R^T), c = (tr R - 1)/2.
    let g = |m: &[f64]| -> Vec<f64> {
        let c = (m[0] + m[4] + m[8] - 1.0) / 2.0;
        let t = c.acos();
        let h = t / (2.0 * t.sin());
        vec![h * (m[7] - m[5]), h * (m[2] - m[6]), h * (m[3] - m[1])]
    };
    let mut rng = Rng(9);
    for theta in [0.05, 0.7, 1.9, 2.8] {
        let mut k = Vector3::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0));
        k /= k.norm();
        let m = rodrigues(&(k * theta));
        let flat: Vec<f64> = (0..9).map(|i| m[(i / 3, i % 3)]).collect();
        let fd = central_diff(&g, &flat, 1e-7);
        let jac = rotation_to_rodrigues_jacobian(&m);
        for i in 0..9 {
            for a in 0..3 {
                assert!((jac[a][i] - fd[i][a]).abs() < 1e-7, "theta {theta}");
            }
        }
    }
}

#[test]
fn nearest_rotation_is_orthonormal() {
    let m = Matrix3::new(1.01, 0.02, 0.0, -0.01, 0.98, 0.03, 0.0, -0.02, 1.02);
    let r = nearest_rotation(&m);
    assert!(max_abs(&(r * r.transpose() - Matrix3::identity())) < 1e-14);
    assert!((r.determinant() - 1.0).abs() < 1e-14);
    // the answer of any positive multiple, also where the decomposition would overflow or underflow
    for scale in [1e300, 1e-300, 1e-310, 3.0] {
        assert!(max_abs(&(nearest_rotation(&(m * scale)) - r)) < 1e-12, "{scale}");
    }
    assert_eq!(nearest_rotation(&(Matrix3::identity() * 1e308)), Matrix3::identity());
}

#[test]
fn rodrigues_of_a_vector_whose_square_overflows_is_a_rotation() {
    for r in [Vector3::new(1e300, 0.0, 0.0), Vector3::new(3e200, -4e200, 0.0), Vector3::new(0.0, 0.0, -1e160)] {
        let m = rodrigues(&r);
        assert!((m.transpose() * m - Matrix3::identity()).amax() < 1e-12, "{r:?}: {m}");
        assert!((m.determinant() - 1.0).abs() < 1e-12);
        // the axis is r's direction, the angle |r| (libm reduces it exactly)
        let axis = (r / r.amax()).normalize();
        assert!((m * axis - axis).amax() < 1e-12);
        let theta = r.amax() * (r / r.amax()).norm();
        assert!((m.trace() - (1.0 + 2.0 * theta.cos())).abs() < 1e-12);
    }
}

#[test]
fn rodrigues_jacobian_of_a_vector_whose_square_overflows_is_finite() {
    let r = Vector3::new(3e200, -4e200, 0.0);
    let (m, jac) = rodrigues_with_jacobian(&r);
    assert_eq!(m, rodrigues(&r));
    assert!(jac.iter().all(|j| j.iter().all(|x| x.is_finite())));
    // along the axis, dR/dr is dR/dtheta: compare with a central difference in the angle
    let u = Vector3::new(0.6, -0.8, 0.0);
    let theta = r.amax() * (r / r.amax()).norm(); // as the library computes it: an ulp here is 1e184 rad
    let d = u[0] * jac[0] + u[1] * jac[1] + u[2] * jac[2];
    let k = skew(&u);
    let h = 1e-6;
    let (s, c) = theta.sin_cos();
    let numeric = (at_offset(&k, s, c, h) - at_offset(&k, s, c, -h)) / (2.0 * h);
    assert!((d - numeric).amax() < 1e-6, "{d} vs {numeric}");
}

/// R at the angle theta + h, from sin(theta), cos(theta) (theta itself too large to add h to).
fn at_offset(k: &Matrix3<f64>, s: f64, c: f64, h: f64) -> Matrix3<f64> {
    let (sh, ch) = h.sin_cos();
    let (st, ct) = (s * ch + c * sh, c * ch - s * sh);
    Matrix3::identity() + k * st + k * k * (1.0 - ct)
}
