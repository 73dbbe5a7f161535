//! Zhang's closed-form solution: intrinsics from `V b = 0`, extrinsics from
//! each homography.
//!
//! # Model
//!
//! With `H = [h1 h2 h3] = lambda K [r1 r2 t]` and `r1, r2` orthonormal, each
//! view gives two linear constraints on the symmetric `B = K^-T K^-1`,
//! `b = (B11, B12, B22, B13, B23, B33)`:
//!
//! ```text
//! h1^T B h2 = 0                 ->  v12^T b = 0
//! h1^T B h1 = h2^T B h2         ->  (v11 - v22)^T b = 0
//! v_ij = (hi1 hj1, hi1 hj2 + hi2 hj1, hi2 hj2,
//!         hi3 hj1 + hi1 hj3, hi3 hj2 + hi2 hj3, hi3 hj3)
//! ```
//!
//! (`hik` is the k-th entry of column `hi`). Stacking all views gives
//! `V b = 0`, a homogeneous system: `b` is the right singular vector of the
//! smallest singular value of `V`. Before that the pixels are normalised by
//! an upper-triangular `N` (centre and scale), so `K = N^-1 K_n`. What is
//! known restricts `b = P z` to a subspace, and `V P z = 0` is solved for
//! `z`: zero skew drops `B12` (Zhang adds the row `(0, 1, 0, 0, 0, 0)`
//! instead; the subspace enforces `B12 = 0` exactly); with zero skew a
//! known principal point (the centre of `N`) drops `B13, B23`, and a known
//! aspect ratio `a = fx/fy` ties `B22 = a^2 B11`. (With the skew estimated,
//! a known principal point only centres `N`; the refinement then holds it.) `K` then follows in
//! closed form (Zhang, appendix B, with the lecture's errors corrected):
//!
//! ```text
//! v0     = (B12 B13 - B11 B23) / (B11 B22 - B12^2)
//! lambda = B33 - (B13^2 + v0 (B12 B13 - B11 B23)) / B11
//! alpha  = sqrt(lambda / B11)
//! beta   = sqrt(lambda B11 / (B11 B22 - B12^2))
//! gamma  = -B12 alpha^2 beta / lambda
//! u0     = gamma v0 / beta - B13 alpha^2 / lambda
//! ```
//!
//! Extrinsics: `r1 = l K^-1 h1`, `r2 = l K^-1 h2`, `r3 = r1 x r2`,
//! `t = l K^-1 h3`, `l = 1 / |K^-1 h1|`, then `[r1 r2 r3]` is replaced by
//! its nearest rotation (Zhang, appendix C), as noise leaves it
//! non-orthonormal.

use camcal_geom::rotation::nearest_rotation;
use camcal_geom::{Error, Intrinsics, Pose, Result, MAX_DECOMPOSITION_ITERATIONS};
use nalgebra::{DMatrix, Matrix3, Vector3};

/// What the closed form may assume.
#[derive(Clone, Copy, Debug, Default)]
pub struct Constraints {
    /// Estimate the skew (otherwise it is zero).
    pub estimate_skew: bool,
    /// A known principal point.
    pub principal_point: Option<[f64; 2]>,
    /// A known aspect ratio `fx / fy` (with zero skew).
    pub aspect_ratio: Option<f64>,
}

/// `v_ij` of the constraint rows (module docs), for columns `i, j` (0, 1
/// or 2) of `h`; None for another index.
///
/// ```
/// use camcal_calib::closed_form::v_ij;
/// use nalgebra::Matrix3;
///
/// let h = Matrix3::new(1.0, 2.0, 0.0, 3.0, 4.0, 0.0, 5.0, 6.0, 1.0);
/// // h1 = (1, 3, 5), h2 = (2, 4, 6)
/// assert_eq!(v_ij(&h, 0, 1), Some([2.0, 10.0, 12.0, 16.0, 38.0, 30.0]));
/// assert_eq!(v_ij(&h, 0, 3), None);
/// ```
pub fn v_ij(h: &Matrix3<f64>, i: usize, j: usize) -> Option<[f64; 6]> {
    (i < 3 && j < 3).then(|| v_of(h, i, j))
}

/// [`v_ij`] for columns known to exist.
fn v_of(h: &Matrix3<f64>, i: usize, j: usize) -> [f64; 6] {
    let (a, b) = (h.column(i), h.column(j));
    [
        a[0] * b[0],
        a[0] * b[1] + a[1] * b[0],
        a[1] * b[1],
        a[2] * b[0] + a[0] * b[2],
        a[2] * b[1] + a[1] * b[2],
        a[2] * b[2],
    ]
}

/// `K` from `b` (module docs). Fails unless `B` is positive definite.
pub fn intrinsics_from_b(b: &[f64; 6]) -> Result<Intrinsics> {
    let sign = if b[0] < 0.0 { -1.0 } else { 1.0 };
    let [b11, b12, b22, b13, b23, b33] = b.map(|v| v * sign);
    let den = b11 * b22 - b12 * b12;
    let bad = || {
        Error::degenerate(
            "the views do not determine the intrinsics (B = K^-T K^-1 is not positive definite): \
             tilt the board more between views, or hold more parameters fixed",
        )
    };
    if !(b11 > 0.0 && den > 0.0) {
        return Err(bad());
    }
    let v0 = (b12 * b13 - b11 * b23) / den;
    let lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
    if !(lambda / b11 > 0.0) {
        return Err(bad());
    }
    let alpha = (lambda / b11).sqrt();
    let beta = (lambda * b11 / den).sqrt();
    let gamma = -b12 * alpha * alpha * beta / lambda;
    let u0 = gamma * v0 / beta - b13 * alpha * alpha / lambda;
    let k = Intrinsics { fx: alpha, fy: beta, cx: u0, cy: v0, skew: gamma };
    if [k.fx, k.fy, k.cx, k.cy, k.skew].iter().all(|v| v.is_finite()) {
        Ok(k)
    } else {
        Err(bad())
    }
}

/// Basis of the `b` the constraints allow (columns): `b = P z`.
fn basis(constraints: &Constraints) -> Vec<[f64; 6]> {
    let mut basis: Vec<[f64; 6]> = Vec::new();
    let unit = |i: usize| {
        let mut e = [0.0; 6];
        e[i] = 1.0;
        e
    };
    let skew_free = constraints.estimate_skew;
    match (constraints.aspect_ratio, skew_free) {
        // b22 = a^2 b11 when skew is zero (B11 = 1/fx^2, B22 = 1/fy^2).
        (Some(a), false) => basis.push({
            let mut e = [0.0; 6];
            e[0] = 1.0;
            e[2] = a * a;
            e
        }),
        _ => {
            basis.push(unit(0));
            basis.push(unit(2));
        }
    }
    if skew_free {
        basis.push(unit(1));
    }
    if constraints.principal_point.is_none() || skew_free {
        basis.push(unit(3));
        basis.push(unit(4));
    }
    basis.push(unit(5));
    basis
}

/// The number of views the closed form needs under `constraints`: each view
/// gives two rows of `V`, and `b` has one unknown fewer than its basis (its
/// scale is free).
pub fn views_needed(constraints: &Constraints) -> usize {
    (basis(constraints).len() - 1).div_ceil(2)
}

/// A Degenerate error unless `views` views can determine the closed form's
/// free unknowns under `constraints` (see [`views_needed`]).
pub fn require_views(views: usize, constraints: &Constraints) -> Result<()> {
    let dof = basis(constraints).len() - 1;
    let needed = views_needed(constraints);
    if views < needed {
        return Err(Error::degenerate(format!(
            "{views} view(s) cannot determine the {dof} free intrinsic unknowns of the closed form; \
             need at least {needed} views (or hold more parameters fixed)"
        )));
    }
    Ok(())
}

/// Zhang's closed-form intrinsics from the homographies of the views.
/// `image_size` sets the normalisation `N`.
pub fn intrinsics_from_homographies(
    homographies: &[Matrix3<f64>],
    image_size: [f64; 2],
    constraints: &Constraints,
) -> Result<Intrinsics> {
    let scale = 2.0 / (image_size[0] + image_size[1]);
    let centre = constraints.principal_point.unwrap_or([0.5 * (image_size[0] - 1.0), 0.5 * (image_size[1] - 1.0)]);
    let n = Matrix3::new(scale, 0.0, -scale * centre[0], 0.0, scale, -scale * centre[1], 0.0, 0.0, 1.0);
    let skew_free = constraints.estimate_skew;
    let basis = basis(constraints);
    require_views(homographies.len(), constraints)?;
    let rows = 2 * homographies.len();
    let mut v = DMatrix::<f64>::zeros(rows.max(basis.len()), basis.len());
    for (k, h) in homographies.iter().enumerate() {
        let hn = n * h;
        let hn = hn / hn.norm();
        let v12 = v_of(&hn, 0, 1);
        let v11 = v_of(&hn, 0, 0);
        let v22 = v_of(&hn, 1, 1);
        for (c, e) in basis.iter().enumerate() {
            let dot = |w: &[f64; 6]| w.iter().zip(e).map(|(a, b)| a * b).sum::<f64>();
            v[(2 * k, c)] = dot(&v12);
            let d: [f64; 6] = std::array::from_fn(|i| v11[i] - v22[i]);
            v[(2 * k + 1, c)] = dot(&d);
        }
    }
    if !v.iter().all(|x| x.is_finite()) {
        return Err(Error::degenerate("the closed form's V is not finite (a homography or a held value overflowed)"));
    }
    // V = Q R: V's right singular vectors are R's (a few columns square),
    // without the SVD's cost growing with the square of the rows.
    let svd = v
        .qr()
        .r()
        .try_svd(false, true, f64::EPSILON, MAX_DECOMPOSITION_ITERATIONS)
        .ok_or_else(|| Error::degenerate("the SVD of V did not converge"))?;
    let v_t = svd.v_t.ok_or_else(|| Error::degenerate("the SVD of V failed"))?;
    let sv = &svd.singular_values;
    let mut order: Vec<usize> = (0..sv.len()).collect();
    order.sort_by(|a, b| sv[*a].total_cmp(&sv[*b]));
    let smallest = order[0];
    if order.len() > 1 && !(sv[order[1]] > 1e-9 * sv.max()) {
        return Err(Error::degenerate(format!(
            "the {} views leave the intrinsics undetermined (V has a second null direction): \
             the boards are (nearly) parallel or too few; tilt the board by 20-45 degrees \
             in different directions between views",
            homographies.len()
        )));
    }
    let z = v_t.row(smallest);
    let mut b = [0.0; 6];
    for (c, e) in basis.iter().enumerate() {
        for i in 0..6 {
            b[i] += z[c] * e[i];
        }
    }
    let kn = intrinsics_from_b(&b)?;
    let mut kn = kn;
    if !skew_free {
        kn.skew = 0.0;
    }
    let k = n.try_inverse().ok_or_else(|| Error::invalid("image_size must be positive"))? * kn.matrix();
    let mut out = Intrinsics { fx: k[(0, 0)], fy: k[(1, 1)], cx: k[(0, 2)], cy: k[(1, 2)], skew: k[(0, 1)] };
    if let Some(pp) = constraints.principal_point {
        if !skew_free {
            out.cx = pp[0];
            out.cy = pp[1];
        }
    }
    Ok(out)
}

/// The pose of a view from its homography and `K` (module docs).
pub fn extrinsics_from_homography(k: &Intrinsics, h: &Matrix3<f64>) -> Result<Pose> {
    let k_inv = k.matrix().try_inverse().ok_or_else(|| Error::invalid("K is singular"))?;
    let m = k_inv * h;
    let (c1, c2, c3): (Vector3<f64>, Vector3<f64>, Vector3<f64>) =
        (m.column(0).into(), m.column(1).into(), m.column(2).into());
    let norm = c1.norm();
    if !(norm > 0.0) {
        return Err(Error::degenerate("a homography maps the board to a line"));
    }
    // lambda = 1/|K^-1 h1|, signed so that the board is in front (t_z > 0).
    let lambda = if c3.z < 0.0 { -1.0 / norm } else { 1.0 / norm };
    let r1 = c1 * lambda;
    let r2 = c2 * lambda;
    let r3 = r1.cross(&r2);
    let r = Matrix3::from_columns(&[r1, r2, r3]);
    Ok(Pose::from_rotation(&nearest_rotation(&r), c3 * lambda))
}
