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
//! Valid region: `theta < theta_max`, where `theta_max` is the first angle
//! in `(0, pi]` at which `d theta_d / d theta` reaches zero ([`theta_max`];
//! `pi` if it stays positive). Inside it `theta_d` grows strictly, so the
//! lens maps each angle to its own radius; a second rising branch beyond a
//! dip (possible for some `k`) is outside. Unprojection inverts
//! `theta_d(theta)` by Newton's method, bracketed inside that region
//! (bisection where a step would leave the bracket); the ray is
//! `(sin theta x'/theta_d, sin theta y'/theta_d, cos theta)`.

use std::cell::Cell;
use std::f64::consts::PI;

/// `theta_d(theta)` and `d theta_d / d theta`.
#[inline]
pub fn theta_d(k: &[f64; 4], theta: f64) -> (f64, f64) {
    let t2 = theta * theta;
    let poly = 1.0 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3])));
    let dpoly = 1.0 + t2 * (3.0 * k[0] + t2 * (5.0 * k[1] + t2 * (7.0 * k[2] + t2 * 9.0 * k[3])));
    (theta * poly, dpoly)
}

/// The end of the valid region (module docs): the smallest `theta` in
/// `(0, pi]` with `d theta_d / d theta = 0`, or `pi` if there is none.
///
/// `d theta_d / d theta = q(t)`, `q(t) = 1 + 3 k1 t + 5 k2 t^2 + 7 k3 t^3 +
/// 9 k4 t^4` with `t = theta^2`, and `q(0) = 1`. Its real roots in
/// `(0, pi^2]` are isolated exactly: between consecutive roots of `q'`
/// (found the same way, down to a linear polynomial) `q` is monotone, so it
/// has a root there only if it changes sign, which bisection then locates.
/// No root is missed, however narrow the dip.
pub fn theta_max(k: &[f64; 4]) -> f64 {
    let q = [1.0, 3.0 * k[0], 5.0 * k[1], 7.0 * k[2], 9.0 * k[3]];
    if q.iter().any(|c| !c.is_finite()) {
        return 0.0;
    }
    match crate::poly::roots_in(&q, 0.0, PI * PI).first() {
        Some(&t) => t.sqrt(),
        None => PI,
    }
}

thread_local! {
    /// The last `(k, theta_max(k))` on this thread: projection runs over
    /// many points with the same coefficients.
    static LIMIT: Cell<([f64; 4], f64)> = const { Cell::new(([0.0; 4], PI)) };
}

/// [`theta_max`], cached for the last coefficients used on this thread.
fn limit(k: &[f64; 4]) -> f64 {
    LIMIT.with(|c| {
        let (key, value) = c.get();
        if key == *k {
            return value;
        }
        let value = theta_max(k);
        c.set((*k, value));
        value
    })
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
    if !(dtd > 0.0) || !(theta < limit(k)) {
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
    // theta_d grows on [0, end): Newton on theta_d(theta) = td inside the
    // bracket [lo, hi] that holds the root, bisecting where a step would
    // leave it (a full step from a point where the slope is small can
    // overshoot the end of the valid region).
    let end = limit(k);
    if !(theta_d(k, end).0 > td) {
        return None;
    }
    let (mut lo, mut hi) = (0.0, end);
    let mut theta = td.min(0.5 * end);
    for _ in 0..200 {
        let (f, df) = theta_d(k, theta);
        let e = f - td;
        if e.abs() <= 1e-15 * (1.0 + td) {
            break;
        }
        if e < 0.0 {
            lo = theta;
        } else {
            hi = theta;
        }
        let newton = theta - e / df;
        let next = if df > 0.0 && newton > lo && newton < hi { newton } else { 0.5 * (lo + hi) };
        if next <= lo || next >= hi {
            break; // the bracket is down to rounding
        }
        theta = next;
    }
    let (f, df) = theta_d(k, theta);
    if !(df > 0.0) || (f - td).abs() > 1e-12 * (1.0 + td) || !(theta < end) {
        return None;
    }
    let (st, ct) = theta.sin_cos();
    Some([st * m[0] / td, st * m[1] / td, ct])
}
