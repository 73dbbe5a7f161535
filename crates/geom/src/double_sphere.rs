//! The double sphere model (Usenko, Demmel and Cremers, 3DV 2018), for
//! fields of view beyond 180 degrees (`double_sphere`).
//!
//! # Model
//!
//! A camera point `P = (X, Y, Z)` is projected onto a unit sphere, then onto
//! a second unit sphere shifted by `xi` along the axis, then by a pinhole
//! shifted by `alpha / (1 - alpha)`:
//!
//! ```text
//! d1 = |P|,   w = xi d1 + Z,   d2 = sqrt(X^2 + Y^2 + w^2)
//! (x', y') = (X, Y) / (alpha d2 + (1 - alpha) w)
//! u = fx x' + skew y' + cx,   v = fy y' + cy
//! ```
//!
//! Parameters `xi` (usually in `(-1, 1)`) and `alpha` in `[0, 1]`. Valid
//! region: `Z > -w2 d1` with `w1 = alpha/(1 - alpha)` if `alpha <= 1/2`, else
//! `(1 - alpha)/alpha`, and `w2 = (w1 + xi) / sqrt(2 w1 xi + xi^2 + 1)`.
//! Unprojection is closed form: with `r^2 = x'^2 + y'^2` (and `r^2 <=
//! 1/(2 alpha - 1)` when `alpha > 1/2`),
//!
//! ```text
//! m_z = (1 - alpha^2 r^2) / (alpha sqrt(1 - (2 alpha - 1) r^2) + 1 - alpha)
//! P  ~ (m_z xi + sqrt(m_z^2 + (1 - xi^2) r^2)) / (m_z^2 + r^2) (x', y', m_z) - (0, 0, xi)
//! ```

/// Whether `p` is in the valid region of `(xi, alpha)`.
#[inline]
fn valid(xi: f64, alpha: f64, p: [f64; 3], d1: f64) -> bool {
    if !(0.0..=1.0).contains(&alpha) {
        return false;
    }
    let w1 = if alpha <= 0.5 { alpha / (1.0 - alpha) } else { (1.0 - alpha) / alpha };
    let w2 = (w1 + xi) / (2.0 * w1 * xi + xi * xi + 1.0).sqrt();
    p[2] > -w2 * d1
}

/// The normalised point `(x', y')` of `p`, with `d(x', y')/dP` and
/// `d(x', y')/d(xi, alpha)`; `None` outside the valid region.
#[inline]
pub fn project(xi: f64, alpha: f64, p: [f64; 3]) -> Option<([f64; 2], [[f64; 3]; 2], [[f64; 2]; 2])> {
    let [x, y, z] = p;
    let d1 = (x * x + y * y + z * z).sqrt();
    if !(d1 > 0.0) || !d1.is_finite() || !valid(xi, alpha, p, d1) {
        return None;
    }
    let w = xi * d1 + z;
    let d2 = (x * x + y * y + w * w).sqrt();
    let den = alpha * d2 + (1.0 - alpha) * w;
    if !(den > 0.0) {
        return None;
    }
    let inv = 1.0 / den;
    let m = [x * inv, y * inv];
    // d w/dP = xi P/d1 + e_z; d d2/dP = (X, Y, 0)/d2 + w/d2 dw/dP.
    let dw = [xi * x / d1, xi * y / d1, xi * z / d1 + 1.0];
    let dd2 = [(x + w * dw[0]) / d2, (y + w * dw[1]) / d2, w * dw[2] / d2];
    let dden: [f64; 3] = std::array::from_fn(|i| alpha * dd2[i] + (1.0 - alpha) * dw[i]);
    let mut d_point = [[0.0; 3]; 2];
    for i in 0..3 {
        d_point[0][i] = -x * dden[i] * inv * inv;
        d_point[1][i] = -y * dden[i] * inv * inv;
    }
    d_point[0][0] += inv;
    d_point[1][1] += inv;
    let dden_xi = alpha * w * d1 / d2 + (1.0 - alpha) * d1;
    let dden_alpha = d2 - w;
    let d_params = [
        [-x * dden_xi * inv * inv, -x * dden_alpha * inv * inv],
        [-y * dden_xi * inv * inv, -y * dden_alpha * inv * inv],
    ];
    Some((m, d_point, d_params))
}

/// The ray direction (unit vector) of a normalised point; `None` outside
/// the valid region.
pub fn unproject(xi: f64, alpha: f64, m: [f64; 2]) -> Option<[f64; 3]> {
    let r2 = m[0] * m[0] + m[1] * m[1];
    if !r2.is_finite() || !(0.0..=1.0).contains(&alpha) {
        return None;
    }
    let q = 1.0 - (2.0 * alpha - 1.0) * r2;
    if q < 0.0 {
        return None;
    }
    let mz = (1.0 - alpha * alpha * r2) / (alpha * q.sqrt() + 1.0 - alpha);
    let disc = mz * mz + (1.0 - xi * xi) * r2;
    if disc < 0.0 || !(mz * mz + r2 > 0.0) {
        return None;
    }
    let f = (mz * xi + disc.sqrt()) / (mz * mz + r2);
    let v = [f * m[0], f * m[1], f * mz - xi];
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if !(n > 0.0) {
        return None;
    }
    let dir = [v[0] / n, v[1] / n, v[2] / n];
    // Reject the other branch: the ray must project back to m.
    let (back, _, _) = project(xi, alpha, dir)?;
    if (back[0] - m[0]).abs() > 1e-9 * (1.0 + m[0].abs()) || (back[1] - m[1]).abs() > 1e-9 * (1.0 + m[1].abs()) {
        return None;
    }
    Some(dir)
}
