//! Lens distortion: OpenCV's rational + thin-prism model and the named
//! models camcal calibrates.
//!
//! # Model
//!
//! (The fisheye models are in [`crate::fisheye`] and
//! [`crate::double_sphere`].) A normalised point `(x, y) = (X/Z, Y/Z)`,
//! `r^2 = x^2 + y^2`, is moved to
//!
//! ```text
//! x_d = x q + 2 p1 x y + p2 (r^2 + 2 x^2) + s1 r^2 + s2 r^4
//! y_d = y q + p1 (r^2 + 2 y^2) + 2 p2 x y + s3 r^2 + s4 r^4
//! q   = (1 + k1 r^2 + k2 r^4 + k3 r^6) / (1 + k4 r^2 + k5 r^4 + k6 r^6)
//! ```
//!
//! The coefficients are kept in OpenCV's order
//! `(k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4)` ([`COEFFICIENT_NAMES`]),
//! so arrays interchange with `cv2`. A [`DistortionModel`] names which of
//! them are estimated; the others are zero.
//!
//! # Valid region
//!
//! The radial factor maps the undistorted radius `r` to `r q(r^2)`, which
//! grows from 0 until its derivative
//! `P(s) = N D + 2 s (N' D - N D')` (with `s = r^2`,
//! `N = 1 + k1 s + k2 s^2 + k3 s^3`, `D = 1 + k4 s + k5 s^2 + k6 s^3`,
//! primes `d/ds`) or the denominator `D` first reaches zero, at
//! `s_fold` ([`fold_radius2`]). Beyond it the lens would fold back (the same
//! pixel seen at two angles, or the model rising again on a third branch):
//! [`undistort`] only returns points with `r^2 < s_fold`, and so every
//! inverse is on the branch that contains the optical axis. (The
//! tangential and thin-prism terms are small and not included in the
//! fold.)

use std::cell::Cell;

use crate::error::{Error, Result};
use crate::poly;

/// Number of distortion coefficients camcal stores.
pub const NUM_COEFFICIENTS: usize = 12;

/// Coefficient names in OpenCV's order.
pub const COEFFICIENT_NAMES: [&str; NUM_COEFFICIENTS] =
    ["k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4"];

/// The lens models camcal calibrates: a pinhole with one of OpenCV's
/// distortion models, or a fisheye projection.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DistortionModel {
    /// No distortion (the paraxial pinhole).
    None,
    /// Radial `k1, k2, k3`; `dist` has OpenCV's length 5 with `p1 = p2 = 0`.
    Radial3,
    /// Brown-Conrady `k1, k2, p1, p2, k3`.
    Brown5,
    /// Rational `k1..k6, p1, p2`.
    Rational8,
    /// Rational with thin prism, `+ s1..s4`.
    ThinPrism12,
    /// Kannala-Brandt fisheye `k1..k4` ([`crate::fisheye`], OpenCV's
    /// `cv::fisheye`); `dist = (k1, k2, k3, k4)`.
    Fisheye4,
    /// Double sphere ([`crate::double_sphere`]), beyond 180 degrees;
    /// `dist = (xi, alpha)`.
    DoubleSphere,
}

/// Parameter-vector index of each `dist` entry of the pinhole models
/// (OpenCV order, `PARAMETER_NAMES` from `k1`).
const PINHOLE_SLOTS: [usize; NUM_COEFFICIENTS] = [5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16];

impl DistortionModel {
    /// Every model.
    pub const ALL: [DistortionModel; 7] = [
        DistortionModel::None,
        DistortionModel::Radial3,
        DistortionModel::Brown5,
        DistortionModel::Rational8,
        DistortionModel::ThinPrism12,
        DistortionModel::Fisheye4,
        DistortionModel::DoubleSphere,
    ];

    /// The model's name: `none`, `radial3`, `brown5`, `rational8`,
    /// `thin_prism12`, `fisheye4`, `double_sphere`.
    pub fn name(&self) -> &'static str {
        match self {
            DistortionModel::None => "none",
            DistortionModel::Radial3 => "radial3",
            DistortionModel::Brown5 => "brown5",
            DistortionModel::Rational8 => "rational8",
            DistortionModel::ThinPrism12 => "thin_prism12",
            DistortionModel::Fisheye4 => "fisheye4",
            DistortionModel::DoubleSphere => "double_sphere",
        }
    }

    /// The model of a name (see [`name`](DistortionModel::name)).
    pub fn parse(name: &str) -> Result<DistortionModel> {
        DistortionModel::ALL.into_iter().find(|m| m.name() == name).ok_or_else(|| {
            let names: Vec<_> = DistortionModel::ALL.iter().map(|m| m.name()).collect();
            Error::invalid(format!("unknown model {name:?}; use one of {}", names.join(", ")))
        })
    }

    /// Whether this is a pinhole with distortion (the closed form applies).
    pub fn is_pinhole(&self) -> bool {
        !matches!(self, DistortionModel::Fisheye4 | DistortionModel::DoubleSphere)
    }

    /// Length of the model's `dist` vector (OpenCV's layout for the
    /// pinhole models).
    pub fn dist_len(&self) -> usize {
        self.dist_slots().len()
    }

    /// Index in the camera parameter vector of each `dist` entry.
    pub fn dist_slots(&self) -> &'static [usize] {
        match self {
            DistortionModel::None => &[],
            DistortionModel::Radial3 | DistortionModel::Brown5 => &PINHOLE_SLOTS[..5],
            DistortionModel::Rational8 => &PINHOLE_SLOTS[..8],
            DistortionModel::ThinPrism12 => &PINHOLE_SLOTS[..],
            // k1, k2, k3, k4 share the slots (and names) of the pinhole k's.
            DistortionModel::Fisheye4 => &[5, 6, 9, 10],
            DistortionModel::DoubleSphere => &[17, 18],
        }
    }

    /// Whether the model estimates `dist` entry `index`.
    pub fn estimates(&self, index: usize) -> bool {
        match self {
            DistortionModel::Radial3 => matches!(index, 0 | 1 | 4),
            _ => index < self.dist_len(),
        }
    }

    /// Whether the model estimates camera parameter `param` (an index
    /// into the parameter vector, from 5 on).
    pub fn estimates_param(&self, param: usize) -> bool {
        self.dist_slots().iter().enumerate().any(|(i, s)| *s == param && self.estimates(i))
    }
}

/// The distorted point and its derivatives.
#[derive(Clone, Copy, Debug)]
pub struct Distorted {
    /// `(x_d, y_d)`.
    pub point: [f64; 2],
    /// `d(x_d, y_d) / d(x, y)`, row per output.
    pub d_point: [[f64; 2]; 2],
    /// `d(x_d, y_d) / d coefficients`, row per output, OpenCV order.
    pub d_coeffs: [[f64; NUM_COEFFICIENTS]; 2],
}

/// Applies the distortion to `(x, y)`.
#[inline]
pub fn distort(c: &[f64; NUM_COEFFICIENTS], x: f64, y: f64) -> [f64; 2] {
    let r2 = x * x + y * y;
    let r4 = r2 * r2;
    let r6 = r4 * r2;
    let q = (1.0 + c[0] * r2 + c[1] * r4 + c[4] * r6) / (1.0 + c[5] * r2 + c[6] * r4 + c[7] * r6);
    [
        x * q + 2.0 * c[2] * x * y + c[3] * (r2 + 2.0 * x * x) + c[8] * r2 + c[9] * r4,
        y * q + c[2] * (r2 + 2.0 * y * y) + 2.0 * c[3] * x * y + c[10] * r2 + c[11] * r4,
    ]
}

/// [`distort`] with its Jacobians.
#[inline]
pub fn distort_with_jacobian(c: &[f64; NUM_COEFFICIENTS], x: f64, y: f64) -> Distorted {
    let r2 = x * x + y * y;
    let r4 = r2 * r2;
    let r6 = r4 * r2;
    let num = 1.0 + c[0] * r2 + c[1] * r4 + c[4] * r6;
    let den = 1.0 + c[5] * r2 + c[6] * r4 + c[7] * r6;
    let inv_den = 1.0 / den;
    let q = num * inv_den;
    // dq/d(r^2)
    let dnum = c[0] + 2.0 * c[1] * r2 + 3.0 * c[4] * r4;
    let dden = c[5] + 2.0 * c[6] * r2 + 3.0 * c[7] * r4;
    let dq = (dnum - q * dden) * inv_den;
    let sx = c[8] + 2.0 * c[9] * r2; // d(s1 r^2 + s2 r^4)/d(r^2)
    let sy = c[10] + 2.0 * c[11] * r2;
    let point = [
        x * q + 2.0 * c[2] * x * y + c[3] * (r2 + 2.0 * x * x) + c[8] * r2 + c[9] * r4,
        y * q + c[2] * (r2 + 2.0 * y * y) + 2.0 * c[3] * x * y + c[10] * r2 + c[11] * r4,
    ];
    let d_point = [
        [
            q + 2.0 * x * x * dq + 2.0 * c[2] * y + 6.0 * c[3] * x + 2.0 * x * sx,
            2.0 * x * y * dq + 2.0 * c[2] * x + 2.0 * c[3] * y + 2.0 * y * sx,
        ],
        [
            2.0 * x * y * dq + 2.0 * c[2] * x + 2.0 * c[3] * y + 2.0 * x * sy,
            q + 2.0 * y * y * dq + 6.0 * c[2] * y + 2.0 * c[3] * x + 2.0 * y * sy,
        ],
    ];
    let (xn, yn) = (x * inv_den, y * inv_den);
    let (xq, yq) = (x * q * inv_den, y * q * inv_den);
    let d_coeffs = [
        [xn * r2, xn * r4, 2.0 * x * y, r2 + 2.0 * x * x, xn * r6, -xq * r2, -xq * r4, -xq * r6, r2, r4, 0.0, 0.0],
        [yn * r2, yn * r4, r2 + 2.0 * y * y, 2.0 * x * y, yn * r6, -yq * r2, -yq * r4, -yq * r6, 0.0, 0.0, r2, r4],
    ];
    Distorted { point, d_point, d_coeffs }
}

/// The squared undistorted radius `s_fold` where the radial distortion
/// stops growing (module docs, "Valid region"): the first root in
/// `(0, 1e4]` of its derivative's numerator `P(s)` or of its denominator
/// `D(s)`, or infinity if there is none (`1e4`: 89.4 degrees from the axis).
pub fn fold_radius2(c: &[f64; NUM_COEFFICIENTS]) -> f64 {
    let n = [1.0, c[0], c[1], c[4]];
    let d = [1.0, c[5], c[6], c[7]];
    if n.iter().chain(&d).any(|v| !v.is_finite()) {
        return 0.0;
    }
    let dn = [c[0], 2.0 * c[1], 3.0 * c[4]];
    let dd = [c[5], 2.0 * c[6], 3.0 * c[7]];
    // P = N D + 2 s (N' D - N D')
    let nd = poly::mul(&n, &d);
    let cross: Vec<f64> = poly::mul(&dn, &d).iter().zip(poly::mul(&n, &dd)).map(|(a, b)| a - b).collect();
    let mut p = nd.clone();
    for (i, v) in cross.iter().enumerate() {
        p[i + 1] += 2.0 * v;
    }
    const S_MAX: f64 = 1e4;
    let first = |c: &[f64]| poly::roots_in(c, 0.0, S_MAX).first().copied().unwrap_or(f64::INFINITY);
    first(&p).min(first(&d))
}

thread_local! {
    /// The last coefficients and their [`fold_radius2`] on this thread
    /// (undistortion runs over many points of one camera).
    static FOLD: Cell<([f64; NUM_COEFFICIENTS], f64)> = const { Cell::new(([0.0; NUM_COEFFICIENTS], f64::INFINITY)) };
}

/// [`fold_radius2`], cached for the last coefficients used on this thread.
pub fn fold_limit2(c: &[f64; NUM_COEFFICIENTS]) -> f64 {
    FOLD.with(|f| {
        let (key, value) = f.get();
        if key == *c {
            return value;
        }
        let value = fold_radius2(c);
        f.set((*c, value));
        value
    })
}

/// Inverts the distortion: the `(x, y)` with `distort(x, y) = (x_d, y_d)`,
/// by damped Newton iterations from `(x_d, y_d)` to full precision.
///
/// Every step stays inside the fold radius (module docs, "Valid region").
/// Returns `None` where no inverse is found: a pixel that no point inside
/// the fold radius reaches, where the distortion folds back
/// (`det d(x_d, y_d)/d(x, y) <= 0` on the way) or where the denominator of
/// `q` vanishes.
pub fn undistort(c: &[f64; NUM_COEFFICIENTS], xd: f64, yd: f64) -> Option<[f64; 2]> {
    let fold = fold_limit2(c);
    // Newton starts at (x_d, y_d), or, where that lies beyond the fold (a
    // strong pincushion, a denominator pole), halfway to the fold radius.
    let rd2 = xd * xd + yd * yd;
    let start = if rd2 < 0.5 * fold { 1.0 } else { (0.5 * fold / rd2).sqrt() };
    let [x, y] = undistort_from(c, xd, yd, [xd * start, yd * start], fold)?;
    (x * x + y * y < fold).then_some([x, y])
}

/// Newton's method for [`undistort`] from `start`, with every step kept
/// inside `r^2 < fold` (a full step from a point where the slope is small
/// can land beyond the fold, on a later branch, with a smaller residual).
fn undistort_from(c: &[f64; NUM_COEFFICIENTS], xd: f64, yd: f64, start: [f64; 2], fold: f64) -> Option<[f64; 2]> {
    if !(xd.is_finite() && yd.is_finite() && start[0].is_finite() && start[1].is_finite()) {
        return None;
    }
    let [mut x, mut y] = start;
    let scale = 1.0 + xd.abs().max(yd.abs());
    let mut err_prev = f64::INFINITY;
    // Consecutive steps cut short by the fold: a pixel beyond the largest
    // radius inside it pushes every step there, a pixel inside it at most
    // the first few (where the slope is small).
    let mut at_fold = 0;
    for _ in 0..100 {
        let d = distort_with_jacobian(c, x, y);
        let (ex, ey) = (d.point[0] - xd, d.point[1] - yd);
        let err = ex.hypot(ey);
        if !err.is_finite() {
            return None;
        }
        if err <= 1e-15 * scale {
            return Some([x, y]);
        }
        let [[a, b], [cc, dd]] = d.d_point;
        let det = a * dd - b * cc;
        if !(det > 0.0) {
            return None;
        }
        let mut sx = (dd * ex - b * ey) / det;
        let mut sy = (-cc * ex + a * ey) / det;
        if !(sx.is_finite() && sy.is_finite()) {
            return None; // (an infinite step never halves into the fold)
        }
        if sx.abs().max(sy.abs()) <= 1e-15 * (1.0 + x.abs().max(y.abs())) {
            // A step below rounding: where the slope is steep (near a
            // denominator zero) the residual cannot get below 1e-15.
            return (err <= 1e-12 * scale).then_some([x, y]);
        }
        // Backtrack while the step leaves the fold radius or the residual
        // grows (keeps the iteration on the branch that contains the origin).
        // Up to 30 halvings for the residual, more while the trial point
        // lies beyond the fold (it may be far beyond).
        let mut accepted = false;
        let mut cut = false;
        let mut tries = 0;
        // (a finite step of at most ~2^1024 reaches the fold, or rounding,
        // within 2100 halvings)
        for _ in 0..2100 {
            if tries >= 30 {
                break;
            }
            let (nx, ny) = (x - sx, y - sy);
            if nx == x && ny == y {
                break; // the step is below rounding
            }
            if nx * nx + ny * ny < fold {
                tries += 1;
                let p = distort(c, nx, ny);
                let e = (p[0] - xd).hypot(p[1] - yd);
                if e.is_finite() && e < err {
                    accepted = true;
                    break;
                }
            } else {
                cut = true;
            }
            sx *= 0.5;
            sy *= 0.5;
        }
        at_fold = if cut { at_fold + 1 } else { 0 };
        if !accepted || at_fold > 8 {
            // No decrease possible (converged to rounding, or stuck), or
            // pressed against the fold.
            return if err <= 1e-12 * scale && err <= err_prev { Some([x, y]) } else { None };
        }
        x -= sx;
        y -= sy;
        err_prev = err;
    }
    None
}
