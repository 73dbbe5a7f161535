//! The Kannala-Brandt fisheye model (`fisheye4`), as OpenCV's `cv::fisheye`.
//!
//! # Model
//!
//! A camera point `P = (X, Y, Z)` at angle `theta` from the optical axis,
//!
//! ```text
//! rho     = sqrt(X^2 + Y^2),   theta = atan2(rho, Z)          (0 <= theta <= pi)
//! theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8)
//! (x', y') = (theta_d / rho) (X, Y)
//! u = fx x' + skew y' + cx,   v = fy y' + cy
//! ```
//!
//! For `Z > 0` this is `cv::fisheye::projectPoints` exactly (OpenCV writes
//! `theta = atan(r)` with `r = |(X/Z, Y/Z)|`, and its skew `alpha` is
//! `skew / fx`); camcal's `atan2` extends it past 90 degrees.
//!
//! Valid region: where `theta_d` still grows, `d theta_d / d theta > 0`, and
//! `theta < pi`. Unprojection inverts `theta_d(theta)` by Newton's method
//! inside that region; the ray is `(sin theta x'/theta_d, sin theta
//! y'/theta_d, cos theta)`.

/// `theta_d(theta)` and `d theta_d / d theta`.
#[inline]
pub fn theta_d(k: &[f64; 4], theta: f64) -> (f64, f64) {
    let t2 = theta * theta;
    let poly = 1.0 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3])));
    let dpoly = 1.0 + t2 * (3.0 * k[0] + t2 * (5.0 * k[1] + t2 * (7.0 * k[2] + t2 * 9.0 * k[3])));
    (theta * poly, dpoly)
}

/// The normalised point `(x', y')` of `p`, with `d(x', y')/dP` and
/// `d(x', y')/d(k1..k4)`; `None` outside the valid region.
#[inline]
pub fn project(k: &[f64; 4], p: [f64; 3]) -> Option<([f64; 2], [[f64; 3]; 2], [[f64; 4]; 2])> {
    let [x, y, z] = p;
    let rho2 = x * x + y * y;
    let rho = rho2.sqrt();
    let n2 = rho2 + z * z;
    if !(n2 > 0.0) || !n2.is_finite() {
        return None;
    }
    let theta = rho.atan2(z);
    let (td, dtd) = theta_d(k, theta);
    if !(dtd > 0.0) || theta >= std::f64::consts::PI {
        return None;
    }
    // s = theta_d / rho and g with ds/dX = X g, ds/dY = Y g (series at rho -> 0).
    let (s, g) = if rho > 1e-10 * n2.sqrt() {
        let s = td / rho;
        (s, dtd * z / (rho2 * n2) - td / (rho2 * rho))
    } else if z > 0.0 {
        (1.0 / z, (2.0 * k[0] - 2.0 / 3.0) / (z * z * z))
    } else {
        return None;
    };
    let dz = -dtd / n2;
    let m = [s * x, s * y];
    let d_point = [[s + x * x * g, x * y * g, x * dz], [x * y * g, s + y * y * g, y * dz]];
    // d theta_d / d k_j = theta^(2j+3); d x'/d k_j = X / rho * that.
    let t2 = theta * theta;
    let mut pw = theta * t2;
    let mut d_k = [[0.0; 4]; 2];
    let (cx, cy) = if rho > 1e-10 * n2.sqrt() { (x / rho, y / rho) } else { (0.0, 0.0) };
    for j in 0..4 {
        d_k[0][j] = cx * pw;
        d_k[1][j] = cy * pw;
        pw *= t2;
    }
    Some((m, d_point, d_k))
}

/// The ray direction (unit vector) of a normalised point `(x', y')`;
/// `None` outside the valid region.
pub fn unproject(k: &[f64; 4], m: [f64; 2]) -> Option<[f64; 3]> {
    let td = m[0].hypot(m[1]);
    if !td.is_finite() {
        return None;
    }
    if td < 1e-300 {
        return Some([0.0, 0.0, 1.0]);
    }
    // Newton on theta_d(theta) = td from theta = td, staying where it grows:
    // a trial point where theta_d no longer grows (the start lies beyond the
    // valid region when theta_d > theta there, e.g. k1 > 0) backs off halfway
    // to the axis, where d theta_d / d theta = 1.
    let mut theta = td.min(3.0);
    for _ in 0..200 {
        let (f, df) = theta_d(k, theta);
        if !(df > 0.0) {
            theta *= 0.5;
            continue;
        }
        let step = (f - td) / df;
        let mut next = theta - step;
        if next < 0.0 {
            next = 0.5 * theta;
        }
        if next >= std::f64::consts::PI {
            next = 0.5 * (theta + std::f64::consts::PI);
        }
        let done = (next - theta).abs() <= 1e-15 * (1.0 + theta);
        theta = next;
        if done {
            break;
        }
    }
    let (f, df) = theta_d(k, theta);
    if !(df > 0.0) || (f - td).abs() > 1e-12 * (1.0 + td) || theta >= std::f64::consts::PI {
        return None;
    }
    let (st, ct) = theta.sin_cos();
    Some([st * m[0] / td, st * m[1] / td, ct])
}
