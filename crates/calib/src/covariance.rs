//! Uncertainty of the estimate: `Cov = sigma^2 (J^T J)^-1`.
//!
//! # Model
//!
//! With residuals of independent Gaussian noise of standard deviation
//! `sigma` per coordinate, the maximum-likelihood estimate has covariance
//! `sigma^2 (J^T J)^-1` (Hartley & Zisserman, section 5.2), estimated with
//!
//! ```text
//! sigma^2 = F / (2N - m - 6n)       (N points, m camera parameters, n views)
//! ```
//!
//! The camera block of `(J^T J)^-1` is `S^-1`, the inverse of the Schur
//! complement `S = U - sum_i W_i V_i^-1 W_i^T` ([`crate::refine`]); the pose
//! blocks are `V_i^-1 + V_i^-1 W_i^T S^-1 W_i V_i^-1`, and the cross blocks
//! `-S^-1 W_i V_i^-1`.
//!
//! `S` is inverted after scaling to unit diagonal, by its eigenvalues.
//! Directions whose eigenvalue is below `1e-12` of the largest are not
//! determined by the data: a parameter with a share of such a direction is
//! reported with an infinite standard deviation, never NaN.

use camcal_geom::{Camera, Error, Pose, Result, MAX_DECOMPOSITION_ITERATIONS};
use nalgebra::{DMatrix, DVector, SMatrix, SymmetricEigen};

use crate::refine::{ill_conditioned, view_blocks, Blocks, Parameterization, View, M};

/// Covariance of a calibration.
#[derive(Clone, Debug)]
pub struct Covariance {
    /// Noise estimate per coordinate, px (`NaN`-free: infinite when there
    /// are no degrees of freedom).
    pub sigma: f64,
    /// Degrees of freedom `2N - m - 6n`.
    pub dof: i64,
    /// Indices of the free camera parameters, the order of `camera`.
    pub free: Vec<usize>,
    /// Covariance of the free camera parameters.
    pub camera: DMatrix<f64>,
    /// Standard deviation of every camera parameter (`0` for held ones, the
    /// tied `fx` from `fy`; `inf` where undetermined).
    pub std: [f64; M],
    /// Whether each free parameter is determined by the data.
    pub determined: Vec<bool>,
    /// Per view: covariance of `(r, t)`.
    pub poses: Vec<SMatrix<f64, 6, 6>>,
    /// Per view: the cross covariance of the camera parameters (rows, all
    /// `M`, held ones zero) with the pose (columns).
    pub cross: Vec<SMatrix<f64, M, 6>>,
    /// `S^+` over all `M` parameters (held ones zero), unscaled: the joint
    /// covariance is `sigma^2` times the blocks `S^+`, `-S^+ Y_i`,
    /// `V_i^-1 delta_ij + Y_i^T S^+ Y_j`.
    pub schur_inverse: SMatrix<f64, M, M>,
    /// Per view: `V_i^-1`, unscaled.
    pub pose_inverse: Vec<SMatrix<f64, 6, 6>>,
    /// Per view: `Y_i = W_i V_i^-1`.
    pub coupling: Vec<SMatrix<f64, M, 6>>,
}

/// Computes the covariance at a solution: from the Gram blocks, or, where
/// they are ill-conditioned (`refine::ill_conditioned`), from the
/// views' QR factors.
pub fn covariance(camera: &Camera, poses: &[Pose], views: &[View], par: &Parameterization) -> Result<Covariance> {
    let blocks_of = |root: bool| -> Result<Vec<Blocks>> {
        let blocks: Option<Vec<Blocks>> =
            views.iter().zip(poses).map(|(v, p)| view_blocks(camera, par, p, v, root)).collect();
        blocks.ok_or_else(|| Error::degenerate("a board point is behind the camera at the solution"))
    };
    let mut blocks = blocks_of(false)?;
    if ill_conditioned(&blocks, par) {
        blocks = blocks_of(true)?;
    }
    covariance_from_blocks(&blocks, views, par)
}

/// [`covariance`] from the normal-equation blocks at the solution.
pub(crate) fn covariance_from_blocks(blocks: &[Blocks], views: &[View], par: &Parameterization) -> Result<Covariance> {
    let free = par.free_indices();
    let m = free.len();
    let n_points: usize = views.iter().map(|v| v.object.len()).sum();
    let dof = 2 * n_points as i64 - m as i64 - 6 * views.len() as i64;
    let cost: f64 = blocks.iter().map(|b| b.cost).sum();
    let sigma = if dof > 0 { (cost / dof as f64).sqrt() } else { f64::INFINITY };

    // Per view, from the square-root factor R_i = [[R_bb, R_ba], [0, R_aa]]
    // of [J_b | J_a] (see `Blocks::r`): V_i = R_bb^T R_bb, W_i = R_ba^T R_bb,
    // and the view's share of the Schur complement is exactly R_aa^T R_aa.
    // A degenerate view (singular R_bb) falls back to the pseudo-inverse of
    // V_i and the Gram form of its share.
    let mut vinv: Vec<SMatrix<f64, 6, 6>> = Vec::with_capacity(blocks.len());
    let mut ys: Vec<SMatrix<f64, M, 6>> = Vec::with_capacity(blocks.len());
    let mut roots = DMatrix::<f64>::zeros(blocks.len() * m, m);
    let mut gram_part = DMatrix::<f64>::zeros(m, m);
    let mut all_roots = true;
    for (k, b) in blocks.iter().enumerate() {
        let inv = b.r.as_ref().and_then(|r| {
            let rbb = SMatrix::<f64, 6, 6>::from_fn(|i, j| r[(i, j)]);
            let dmax = (0..6).map(|i| rbb[(i, i)].abs()).fold(0.0, f64::max);
            let dmin = (0..6).map(|i| rbb[(i, i)].abs()).fold(f64::INFINITY, f64::min);
            if dmin > 1e-10 * dmax {
                rbb.solve_upper_triangular(&SMatrix::<f64, 6, 6>::identity())
            } else {
                None
            }
        });
        match (b.r.as_ref(), inv.filter(|x| x.iter().all(|v| v.is_finite()))) {
            (Some(br), Some(ri)) => {
                vinv.push(ri * ri.transpose());
                // Y = W V^-1 = R_ba^T R_bb^-T (packed rows, zeros beyond m)
                let mut y = SMatrix::<f64, M, 6>::zeros();
                for r in 0..m {
                    for c in 0..6 {
                        y[(r, c)] = (0..6).map(|t| br[(t, 6 + r)] * ri[(c, t)]).sum();
                    }
                }
                ys.push(y);
                roots.view_mut((k * m, 0), (m, m)).copy_from(&br.view((6, 6), (m, m)));
            }
            _ => {
                all_roots = false;
                let vi = sym_pinv6(&b.v);
                vinv.push(vi);
                ys.push(b.w * vi);
                let sfull = b.u - b.w * vi * b.w.transpose();
                for r in 0..m {
                    for c in 0..m {
                        gram_part[(r, c)] += sfull[(r, c)];
                    }
                }
            }
        }
    }
    let (sinv, determined) =
        if all_roots { root_pinv(&roots) } else { scaled_pinv(&(roots.transpose() * &roots + gram_part)) };
    let var = if sigma.is_finite() { sigma * sigma } else { f64::INFINITY };
    // No degrees of freedom: no noise estimate, so no finite covariance. An
    // undetermined parameter has infinite variance and covariances: the
    // pseudo-inverse's finite entries would understate it (they leave out
    // the directions the data do not fix).
    let mut camera_cov = if var.is_finite() { &sinv * var } else { DMatrix::from_element(m, m, f64::INFINITY) };
    for r in 0..m {
        if !determined[r] {
            camera_cov.row_mut(r).fill(f64::INFINITY);
            camera_cov.column_mut(r).fill(f64::INFINITY);
        }
    }
    let mut std = [0.0; M];
    for (r, &i) in free.iter().enumerate() {
        std[i] = if determined[r] && var.is_finite() { (sinv[(r, r)] * var).max(0.0).sqrt() } else { f64::INFINITY };
    }
    if let Some(a) = par.aspect_ratio {
        std[0] = a * std[1];
    }
    // S^+ in the packed layout (zeros beyond m), and the map back to
    // parameter order.
    let mut sinv_packed = SMatrix::<f64, M, M>::zeros();
    let mut sinv_full = SMatrix::<f64, M, M>::zeros();
    for (r, &i) in free.iter().enumerate() {
        for (c, &j) in free.iter().enumerate() {
            sinv_packed[(r, c)] = sinv[(r, c)];
            sinv_full[(i, j)] = sinv[(r, c)];
        }
    }
    let unpack = |packed: &SMatrix<f64, M, 6>| {
        let mut out = SMatrix::<f64, M, 6>::zeros();
        for (r, &i) in free.iter().enumerate() {
            out.set_row(i, &packed.row(r));
        }
        out
    };
    let scale = if var.is_finite() { var } else { 1.0 };
    let mut pose_cov = Vec::with_capacity(blocks.len());
    let mut cross = Vec::with_capacity(blocks.len());
    let mut coupling = Vec::with_capacity(blocks.len());
    for (y, vi) in ys.iter().zip(&vinv) {
        let y = *y; // packed M x 6
        let c_ab = -(sinv_packed * y);
        let c_bb = vi + y.transpose() * sinv_packed * y;
        if var.is_finite() {
            pose_cov.push(c_bb * scale);
            cross.push(unpack(&c_ab) * scale);
        } else {
            pose_cov.push(SMatrix::<f64, 6, 6>::from_element(f64::INFINITY));
            cross.push(SMatrix::<f64, M, 6>::from_element(f64::INFINITY));
        }
        coupling.push(unpack(&y));
    }
    Ok(Covariance {
        sigma,
        dof,
        free,
        camera: camera_cov,
        std,
        determined,
        poses: pose_cov,
        cross,
        schur_inverse: sinv_full,
        pose_inverse: vinv,
        coupling,
    })
}

/// Pseudo-inverse of a symmetric positive semi-definite 6 x 6 matrix.
fn sym_pinv6(v: &SMatrix<f64, 6, 6>) -> SMatrix<f64, 6, 6> {
    if let Some(ch) = v.cholesky() {
        return ch.inverse();
    }
    let Some(eig) = SymmetricEigen::try_new(*v, f64::EPSILON, MAX_DECOMPOSITION_ITERATIONS) else {
        return SMatrix::<f64, 6, 6>::from_element(f64::INFINITY); // not finite: undetermined
    };
    let max = eig.eigenvalues.max();
    let mut out = SMatrix::<f64, 6, 6>::zeros();
    for k in 0..6 {
        let l = eig.eigenvalues[k];
        if l > 1e-12 * max {
            let e = eig.eigenvectors.column(k);
            out += e * e.transpose() / l;
        }
    }
    out
}

/// Pseudo-inverse of `S = A^T A` from its square root `A` (rows: the
/// stacked `R_aa` of the views), after scaling the columns of `A` to unit
/// length (`S` to unit diagonal), by the SVD of `A`: the eigenvalues of the
/// scaled `S` are the squared singular values, accurate where forming `S`
/// would lose them. The same rule as [`scaled_pinv`] marks the parameters
/// not determined.
fn root_pinv(a: &DMatrix<f64>) -> (DMatrix<f64>, Vec<bool>) {
    let m = a.ncols();
    if m == 0 {
        return (DMatrix::zeros(0, 0), Vec::new());
    }
    let d: Vec<f64> = (0..m)
        .map(|j| {
            let n = a.column(j).norm();
            if n > 0.0 && n.is_finite() {
                1.0 / n
            } else {
                0.0
            }
        })
        .collect();
    let mut sc = a.clone();
    for j in 0..m {
        sc.column_mut(j).scale_mut(d[j]);
    }
    // Thin SVD of a tall matrix through its R factor (m x m).
    let r = crate::refine::upper_square(sc.qr().r(), m);
    let Some(v_t) = r.try_svd(false, true, f64::EPSILON, MAX_DECOMPOSITION_ITERATIONS).and_then(|svd| {
        let v_t = svd.v_t?;
        Some((v_t, svd.singular_values))
    }) else {
        return scaled_pinv(&(a.transpose() * a));
    };
    let (v_t, singular_values) = v_t;
    let modes = singular_values.iter().enumerate().map(|(k, s)| (s * s, v_t.row(k).transpose())).collect();
    pinv_of_modes(modes, &d)
}

/// The pseudo-inverse `D P D` from the eigenpairs `(lambda_k, e_k)` of a
/// matrix scaled by `D = diag(d)`: `P = sum e_k e_k^T / lambda_k` over the
/// eigenvalues above `1e-12 lambda_max`; a parameter is determined when its
/// squared share of the other (null) directions is below `1e-6` and its
/// scale is not zero.
fn pinv_of_modes(modes: Vec<(f64, DVector<f64>)>, d: &[f64]) -> (DMatrix<f64>, Vec<bool>) {
    let m = d.len();
    let max = modes.iter().map(|(l, _)| *l).fold(0.0, f64::max);
    let mut pinv = DMatrix::<f64>::zeros(m, m);
    let mut null_share = vec![0.0; m];
    for (l, e) in &modes {
        if *l > 1e-12 * max && max > 0.0 {
            pinv += e * e.transpose() / *l;
        } else {
            for i in 0..m {
                null_share[i] += e[i] * e[i];
            }
        }
    }
    for i in 0..m {
        for j in 0..m {
            pinv[(i, j)] *= d[i] * d[j];
        }
    }
    let determined = (0..m).map(|i| d[i] > 0.0 && null_share[i] < 1e-6).collect();
    (pinv, determined)
}

/// Pseudo-inverse of a symmetric PSD matrix after scaling to unit diagonal,
/// and whether each parameter lies outside its null space.
fn scaled_pinv(s: &DMatrix<f64>) -> (DMatrix<f64>, Vec<bool>) {
    let m = s.nrows();
    if m == 0 {
        return (DMatrix::zeros(0, 0), Vec::new());
    }
    let d: Vec<f64> = (0..m).map(|i| if s[(i, i)] > 0.0 { 1.0 / s[(i, i)].sqrt() } else { 0.0 }).collect();
    let mut sc = s.clone();
    for i in 0..m {
        for j in 0..m {
            sc[(i, j)] *= d[i] * d[j];
        }
    }
    let Some(eig) = SymmetricEigen::try_new(sc, f64::EPSILON, MAX_DECOMPOSITION_ITERATIONS) else {
        return (DMatrix::from_element(m, m, f64::INFINITY), vec![false; m]); // not finite: undetermined
    };
    let modes = (0..m).map(|k| (eig.eigenvalues[k], eig.eigenvectors.column(k).into_owned())).collect();
    pinv_of_modes(modes, &d)
}
