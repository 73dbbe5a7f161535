//! Plane-to-image homographies: normalised DLT, then refinement of the
//! geometric error.
//!
//! # Model
//!
//! With the board on `Z = 0`, a board point `(X, Y)` and its pixel obey
//! `s [u v 1]^T = H [X Y 1]^T` (Zhang, section 2.2; the lecture's
//! `H = M1 [r1 r2 t]`).
//!
//! * DLT (Hartley & Zisserman, algorithm 4.2): both point sets are
//!   normalised (`T`: centroid to the origin, mean distance `sqrt(2)`), each
//!   correspondence gives two rows of `A h = 0`,
//!   `[X Y 1 0 0 0 -uX -uY -u]` and `[0 0 0 X Y 1 -vX -vY -v]`, `h` is the
//!   right singular vector of the smallest singular value of `A` (the
//!   eigenvector of the smallest eigenvalue of the well-conditioned 9 x 9
//!   `A^T A` of the normalised points), and
//!   `H = T_img^-1 H_n T_obj`.
//! * Refinement: Levenberg-Marquardt on the 8 free entries of `H` (`h33 = 1`
//!   in normalised coordinates) minimising `sum |x_i - pi(H X_i)|^2`, the
//!   maximum-likelihood homography under image noise.

use camcal_geom::{Error, Result, MAX_DECOMPOSITION_ITERATIONS};
use nalgebra::{Matrix3, SMatrix, SVector, SymmetricEigen, Vector3};

/// The similarity `T` that moves the centroid of `points` to the origin and
/// scales their mean distance from it to `sqrt(2)`.
pub fn normalizing_transform(points: &[[f64; 2]]) -> Matrix3<f64> {
    let n = points.len().max(1) as f64;
    let (mx, my) = points.iter().fold((0.0, 0.0), |(a, b), p| (a + p[0], b + p[1]));
    let (mx, my) = (mx / n, my / n);
    let mean_dist = points.iter().map(|p| (p[0] - mx).hypot(p[1] - my)).sum::<f64>() / n;
    let s = if mean_dist > 0.0 { std::f64::consts::SQRT_2 / mean_dist } else { 1.0 };
    Matrix3::new(s, 0.0, -s * mx, 0.0, s, -s * my, 0.0, 0.0, 1.0)
}

fn apply(t: &Matrix3<f64>, p: [f64; 2]) -> [f64; 2] {
    let q = t * Vector3::new(p[0], p[1], 1.0);
    [q.x / q.z, q.y / q.z]
}

/// Ratio of the smaller to the larger principal spread of a point set; zero
/// for collinear points.
pub fn spread_ratio(points: &[[f64; 2]]) -> f64 {
    let n = points.len().max(1) as f64;
    let (mx, my) = points.iter().fold((0.0, 0.0), |(a, b), p| (a + p[0], b + p[1]));
    let (mx, my) = (mx / n, my / n);
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in points {
        let (dx, dy) = (p[0] - mx, p[1] - my);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    let tr = sxx + syy;
    let det = sxx * syy - sxy * sxy;
    let disc = (0.25 * tr * tr - det).max(0.0).sqrt();
    let (big, small) = (0.5 * tr + disc, (0.5 * tr - disc).max(0.0));
    if big > 0.0 {
        (small / big).sqrt()
    } else {
        0.0
    }
}

/// The homography `H` with `image ~ H object`, by the normalised DLT,
/// without refinement. `what` names the view in errors.
pub fn homography_dlt(object: &[[f64; 2]], image: &[[f64; 2]], what: &str) -> Result<Matrix3<f64>> {
    if object.len() != image.len() {
        return Err(Error::invalid(format!(
            "{what}: {} object points but {} image points; give one image point per object point",
            object.len(),
            image.len()
        )));
    }
    if object.len() < 4 {
        return Err(Error::invalid(format!("{what}: {} points; a homography needs at least 4", object.len())));
    }
    for (pts, side) in [(object, "object"), (image, "image")] {
        if spread_ratio(pts) < 1e-9 {
            return Err(Error::degenerate(format!(
                "{what}: the {side} points are collinear (or all equal); a homography needs \
                 points that span the plane: use the whole board, not one row"
            )));
        }
    }
    let to = normalizing_transform(object);
    let ti = normalizing_transform(image);
    // A^T A of the stacked rows (9 x 9); in normalised coordinates it is well
    // conditioned, and its eigenvector of the smallest eigenvalue is the
    // right singular vector of the smallest singular value of A.
    let mut ata = SMatrix::<f64, 9, 9>::zeros();
    for (o, i) in object.iter().zip(image) {
        let [x, y] = apply(&to, *o);
        let [u, v] = apply(&ti, *i);
        let r1 = SVector::<f64, 9>::from_column_slice(&[x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y, -u]);
        let r2 = SVector::<f64, 9>::from_column_slice(&[0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y, -v]);
        ata.syger(1.0, &r1, &r1, 1.0);
        ata.syger(1.0, &r2, &r2, 1.0);
    }
    ata.fill_upper_triangle_with_lower_triangle();
    let Some(eig) = SymmetricEigen::try_new(ata, f64::EPSILON, MAX_DECOMPOSITION_ITERATIONS) else {
        return Err(Error::degenerate(format!("{what}: the points are not finite or do not determine a homography")));
    };
    let ev = &eig.eigenvalues;
    let mut order: Vec<usize> = (0..9).collect();
    order.sort_by(|a, b| ev[*a].total_cmp(&ev[*b]));
    let (imin, second, largest) = (order[0], ev[order[1]], ev[order[8]]);
    // sigma_2 / sigma_max > 1e-8 (eigenvalues are squared singular values).
    if !(second > 1e-16 * largest) || !ev[imin].is_finite() {
        return Err(Error::degenerate(format!(
            "{what}: the points do not determine a homography (rank-deficient DLT); check for \
             repeated or collinear points"
        )));
    }
    let h = eig.eigenvectors.column(imin);
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let ti_inv = ti.try_inverse().ok_or_else(|| Error::degenerate(format!("{what}: normalisation failed")))?;
    let hm = ti_inv * hn * to;
    Ok(hm / hm[(2, 2)])
}

/// The homography by [`homography_dlt`], refined to the maximum-likelihood
/// estimate under Gaussian image noise.
pub fn fit_homography(object: &[[f64; 2]], image: &[[f64; 2]], what: &str) -> Result<Matrix3<f64>> {
    let h0 = homography_dlt(object, image, what)?;
    Ok(refine_homography(&h0, object, image))
}

/// Levenberg-Marquardt on the geometric error of `h` (8 parameters in the
/// normalised frames, `h33 = 1`). Returns `h` unchanged if it cannot improve.
pub fn refine_homography(h: &Matrix3<f64>, object: &[[f64; 2]], image: &[[f64; 2]]) -> Matrix3<f64> {
    let to = normalizing_transform(object);
    let ti = normalizing_transform(image);
    let (Some(to_inv), Some(ti_inv)) = (to.try_inverse(), ti.try_inverse()) else { return *h };
    let obj: Vec<[f64; 2]> = object.iter().map(|p| apply(&to, *p)).collect();
    let img: Vec<[f64; 2]> = image.iter().map(|p| apply(&ti, *p)).collect();
    let mut hn = ti * h * to_inv;
    if hn[(2, 2)].abs() < 1e-12 {
        return *h;
    }
    hn /= hn[(2, 2)];
    // Row-major order of the first 8 entries.
    let mut p = SVector::<f64, 8>::from_fn(|k, _| hn[(k / 3, k % 3)]);
    let cost = |p: &SVector<f64, 8>| -> f64 {
        obj.iter()
            .zip(&img)
            .map(|(o, i)| {
                let w = p[6] * o[0] + p[7] * o[1] + 1.0;
                let u = (p[0] * o[0] + p[1] * o[1] + p[2]) / w;
                let v = (p[3] * o[0] + p[4] * o[1] + p[5]) / w;
                (u - i[0]).powi(2) + (v - i[1]).powi(2)
            })
            .sum()
    };
    let mut c = cost(&p);
    let mut lambda = 1e-3;
    // A start for the calibration, not its result: stop once the cost
    // settles to 1e-10 (Gauss-Newton converges quadratically from the DLT).
    for _ in 0..20 {
        let mut jtj = SMatrix::<f64, 8, 8>::zeros();
        let mut jtr = SVector::<f64, 8>::zeros();
        for (o, i) in obj.iter().zip(&img) {
            let w = p[6] * o[0] + p[7] * o[1] + 1.0;
            let nu = p[0] * o[0] + p[1] * o[1] + p[2];
            let nv = p[3] * o[0] + p[4] * o[1] + p[5];
            let (u, v) = (nu / w, nv / w);
            let ju = SVector::<f64, 8>::from_column_slice(&[
                o[0] / w,
                o[1] / w,
                1.0 / w,
                0.0,
                0.0,
                0.0,
                -u * o[0] / w,
                -u * o[1] / w,
            ]);
            let jv = SVector::<f64, 8>::from_column_slice(&[
                0.0,
                0.0,
                0.0,
                o[0] / w,
                o[1] / w,
                1.0 / w,
                -v * o[0] / w,
                -v * o[1] / w,
            ]);
            jtj += ju * ju.transpose() + jv * jv.transpose();
            jtr += ju * (i[0] - u) + jv * (i[1] - v);
        }
        let mut improved = false;
        while lambda < 1e12 {
            let mut damped = jtj;
            for d in 0..8 {
                damped[(d, d)] *= 1.0 + lambda;
            }
            let Some(chol) = damped.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let step = chol.solve(&jtr);
            let trial = p + step;
            let ct = cost(&trial);
            if ct < c {
                let rel = (c - ct) / c.max(1e-300);
                p = trial;
                c = ct;
                lambda = (lambda * 0.1).max(1e-12);
                improved = rel > 1e-10 && step.norm() > 1e-12 * (1.0 + p.norm());
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    let hr = Matrix3::new(p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], 1.0);
    let out = ti_inv * hr * to;
    out / out[(2, 2)]
}
