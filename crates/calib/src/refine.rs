//! Maximum-likelihood refinement: sparse Levenberg-Marquardt over the
//! camera parameters and every pose.
//!
//! # Model
//!
//! Minimise the reprojection cost over the free camera parameters `a`
//! (shared by all views) and the poses `b_i = (r_i, t_i)` (6 per view):
//!
//! ```text
//! F(a, b) = sum_i sum_j |m_ij - pi(a, b_i, M_j)|^2
//! ```
//!
//! (Zhang, section 3.2, with lens distortion, section 3.3). Each
//! Levenberg-Marquardt step solves `(J^T J + lambda D) delta = J^T r` with
//! `D = diag(J^T J)` (Marquardt). `J^T J` has the arrow shape
//!
//! ```text
//! [ U    W_1 ... W_n ]      U   = sum_i J_ai^T J_ai     (m x m)
//! [ W_1^T V_1        ]      W_i = J_ai^T J_bi          (m x 6)
//! [ ...       ...    ]      V_i = J_bi^T J_bi          (6 x 6)
//! [ W_n^T        V_n ]
//! ```
//!
//! so the poses are eliminated by the Schur complement (Hartley &
//! Zisserman, appendix 6.3):
//!
//! ```text
//! S delta_a = g_a - sum_i W_i V_i^-1 g_bi,   S = U - sum_i W_i V_i^-1 W_i^T
//! delta_bi  = V_i^-1 (g_bi - W_i^T delta_a)
//! ```
//!
//! Each step costs `O(n m^2 + m^3)`: linear in the number of views (the
//! blocks hold only the `m` free camera parameters, packed). The damping
//! `lambda` follows Nielsen's rule (gain ratio `rho`). It stops when a step
//! taken undamped (`lambda <= 1e-12`, the relative curvature below which
//! [`crate::covariance`] calls a direction undetermined) is negligible
//! (below `step_tolerance` of the parameters, or an actual cost decrease
//! below `cost_tolerance` of the cost); when the predicted decrease of a
//! step with `lambda < 1` is below `cost_tolerance` of the cost, the
//! undamped step promising no more (then no step is tried); or when no
//! damping finds a decrease (docs/math.md, the stop rules). The same
//! blocks, undamped, give the covariance ([`crate::covariance`]).

use camcal_geom::{Camera, Error, Pose, PreparedPose, Result, MAX_DECOMPOSITION_ITERATIONS, NUM_PARAMETERS};
use nalgebra::{DMatrix, DVector, SMatrix, SVector, SymmetricEigen, Vector3};
use rayon::prelude::*;

/// Number of camera parameters (`m` at most).
pub const M: usize = NUM_PARAMETERS;
type MatM = SMatrix<f64, M, M>;
type MatM6 = SMatrix<f64, M, 6>;
type Mat6 = SMatrix<f64, 6, 6>;
type VecM = SVector<f64, M>;
type Vec6 = SVector<f64, 6>;

/// The correspondences of one view.
#[derive(Clone, Debug, Default)]
pub struct View {
    /// Board points.
    pub object: Vec<Vector3<f64>>,
    /// Their observed pixels.
    pub image: Vec<[f64; 2]>,
}

/// Which camera parameters are estimated.
#[derive(Clone, Debug)]
pub struct Parameterization {
    /// `free[i]`: parameter `i` is estimated.
    pub free: [bool; M],
    /// Holds `fx = ratio * fy` (then `fx` is not free; `fy` carries both).
    pub aspect_ratio: Option<f64>,
}

impl Parameterization {
    /// Indices of the free parameters.
    pub fn free_indices(&self) -> Vec<usize> {
        (0..M).filter(|i| self.free[*i]).collect()
    }

    /// Number of estimated camera parameters.
    pub fn count(&self) -> usize {
        self.free.iter().filter(|f| **f).count()
    }

    /// The packed layout of the free parameters: their indices, and the
    /// packed position of `fy` with the ratio when `fx = ratio * fy`.
    pub(crate) fn packing(&self) -> (Vec<usize>, Option<(usize, f64)>) {
        let idx = self.free_indices();
        let tie = self.aspect_ratio.and_then(|a| idx.iter().position(|&i| i == 1).map(|p| (p, a)));
        (idx, tie)
    }

    /// Applies a packed step to the camera.
    fn apply(&self, camera: &Camera, step: &VecM) -> Camera {
        let mut c = *camera;
        for (p, &i) in self.free_indices().iter().enumerate() {
            c.params[i] += step[p];
        }
        if let Some(a) = self.aspect_ratio {
            c.params[0] = a * c.params[1];
        }
        c
    }
}

/// Why the refinement stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopReason {
    /// The relative decrease of the cost fell below the tolerance.
    CostConverged,
    /// The step became negligible relative to the parameters.
    StepConverged,
    /// The cost is zero to rounding (exact data).
    ExactFit,
    /// No step decreases the cost: the minimum is reached to rounding.
    NoFurtherDecrease,
    /// The iteration limit was reached first.
    MaxIterations,
}

impl StopReason {
    /// A short sentence for reports.
    pub fn describe(&self) -> &'static str {
        match self {
            StopReason::CostConverged => "converged: relative cost change below tolerance",
            StopReason::StepConverged => "converged: parameter step below tolerance",
            StopReason::ExactFit => "converged: residuals zero to rounding",
            StopReason::NoFurtherDecrease => "converged: no step decreases the cost further",
            StopReason::MaxIterations => "stopped at the iteration limit before converging",
        }
    }

    /// Whether this is a converged state.
    pub fn converged(&self) -> bool {
        !matches!(self, StopReason::MaxIterations)
    }
}

/// Settings of [`refine`].
#[derive(Clone, Copy, Debug)]
pub struct RefineOptions {
    /// Iteration limit.
    pub max_iterations: usize,
    /// Stop when an undamped step lowers the cost by less than this
    /// fraction, or a step with `lambda < 1` and the undamped one predict
    /// no more (see the module's docs).
    pub cost_tolerance: f64,
    /// Stop when an undamped step is below this fraction of the
    /// parameters.
    pub step_tolerance: f64,
}

impl Default for RefineOptions {
    fn default() -> RefineOptions {
        RefineOptions { max_iterations: 500, cost_tolerance: 1e-13, step_tolerance: 1e-13 }
    }
}

/// The outcome of [`refine`].
#[derive(Clone, Debug)]
pub struct Refined {
    /// The refined camera.
    pub camera: Camera,
    /// The refined poses.
    pub poses: Vec<Pose>,
    /// Final cost `F` (sum of squared residuals, px^2).
    pub cost: f64,
    /// Iterations taken.
    pub iterations: usize,
    /// Why it stopped.
    pub stop_reason: StopReason,
    /// The normal-equation blocks at the final point, when the last
    /// iteration computed them there (the covariance reuses them).
    pub(crate) final_blocks: Option<Vec<Blocks>>,
}

/// The normal-equation blocks of one view, camera parameters packed: row
/// `p < m` is free parameter `free_indices()[p]`, rows from `m` on are 0.
#[derive(Clone, Debug)]
pub(crate) struct Blocks {
    pub u: MatM,
    pub w: MatM6,
    pub v: Mat6,
    pub ga: VecM,
    pub gb: Vec6,
    pub cost: f64,
    /// The square-root form of the same system: the `(m + 7) x (m + 7)`
    /// upper-triangular `R` of the QR factorisation of `[J_b | J_a | r]`
    /// (pose columns first, then the `m` packed camera columns, then the
    /// residuals), zero-padded. `|J delta - r|^2 = |R (delta_b, delta_a, -1)|^2`,
    /// so steps and covariance from `R` keep the accuracy that the Gram
    /// products (condition number squared) lose on ill-conditioned models.
    /// Only computed when the problem needs it ([`ill_conditioned`]): the
    /// factorisation costs more than the rest of the view's work.
    pub r: Option<DMatrix<f64>>,
}

/// Blocks of one view; `None` if a point falls outside the camera's valid
/// region.
///
/// The view's Jacobian `J = [J_a | J_b]` (packed camera parameters, then
/// the pose; two rows per point) and its residuals `r` are stored by rows
/// as `[J | r]`; one matrix product `[J | r]^T [J | r]` then holds `U`,
/// `W`, `V`, the gradients `J^T r` and the cost `r^T r`.
pub(crate) fn view_blocks(
    camera: &Camera,
    par: &Parameterization,
    pose: &Pose,
    view: &View,
    root: bool,
) -> Option<Blocks> {
    let (idx, tie) = par.packing();
    let m = idx.len().min(M);
    let n = m + 6;
    let rows = 2 * view.object.len();
    let prepared = PreparedPose::new(pose);
    // Row k of [J | r] is jac[k * (n + 1)..(k + 1) * (n + 1)].
    let mut jac = vec![0.0f64; (n + 1) * rows];
    for ((x, obs), block) in view.object.iter().zip(&view.image).zip(jac.chunks_exact_mut(2 * (n + 1))) {
        let (pr, dpose) = camera.project_board_with_jacobian(&prepared, x)?;
        for (r, row) in block.chunks_exact_mut(n + 1).enumerate() {
            for (p, &i) in idx.iter().take(m).enumerate() {
                row[p] = pr.d_params[r][i];
            }
            if let Some((p, a)) = tie {
                row[p] += a * pr.d_params[r][0];
            }
            row[m..n].copy_from_slice(&dpose[r]);
            row[n] = obs[r] - pr.pixel[r];
        }
    }
    let h = gram(&jac, rows, n + 1);
    let at = |i: usize, k: usize| h[i * (n + 1) + k];
    // [J_b | J_a | r], pose columns first, factorised by Householder QR.
    let r_factor = root.then(|| {
        let reorder = |c: usize| {
            if c < 6 {
                m + c
            } else if c < n {
                c - 6
            } else {
                n
            }
        };
        let stacked = DMatrix::<f64>::from_fn(rows, n + 1, |i, c| jac[i * (n + 1) + reorder(c)]);
        upper_square(stacked.qr().r(), n + 1)
    });
    let mut b = Blocks {
        u: MatM::zeros(),
        w: MatM6::zeros(),
        v: Mat6::zeros(),
        ga: VecM::zeros(),
        gb: Vec6::zeros(),
        cost: at(n, n),
        r: r_factor,
    };
    for i in 0..m {
        for k in 0..m {
            b.u[(i, k)] = at(i, k);
        }
        for k in 0..6 {
            b.w[(i, k)] = at(i, m + k);
        }
        b.ga[i] = at(i, n);
    }
    for i in 0..6 {
        for k in 0..6 {
            b.v[(i, k)] = at(m + i, m + k);
        }
        b.gb[i] = at(m + i, n);
    }
    Some(b)
}

/// `A^T A` (row-major, `cols x cols`) of the `rows x cols` matrix stored
/// by rows in `a`, by `matrixmultiply` (blocked, with the CPU's vector
/// instructions chosen at run time).
fn gram(a: &[f64], rows: usize, cols: usize) -> Vec<f64> {
    assert_eq!(a.len(), rows * cols, "gram: storage does not match the shape");
    let mut c = vec![0.0f64; cols * cols];
    // SAFETY: `a` holds `rows * cols` elements (asserted); A^T is read with
    // row stride 1 and column stride `cols`, A with row stride `cols` and
    // column stride 1, both within `a`; `c` holds `cols * cols` elements
    // written with row stride `cols`, column stride 1; `c` does not alias `a`.
    unsafe {
        matrixmultiply::dgemm(
            cols,
            rows,
            cols,
            1.0,
            a.as_ptr(),
            1,
            cols as isize,
            a.as_ptr(),
            cols as isize,
            1,
            0.0,
            c.as_mut_ptr(),
            cols as isize,
            1,
        );
    }
    c
}

/// The first `size` rows of an upper-triangular factor, zero-padded to
/// `size x size` (a view with fewer rows than columns has a short `R`).
pub(crate) fn upper_square(r: DMatrix<f64>, size: usize) -> DMatrix<f64> {
    let mut out = DMatrix::<f64>::zeros(size, size);
    let rows = r.nrows().min(size);
    let cols = r.ncols().min(size);
    out.view_mut((0, 0), (rows, cols)).copy_from(&r.view((0, 0), (rows, cols)));
    out
}

/// Solves the upper-triangular `r x = b`; `None` when a pivot is zero or
/// the solution is not finite.
pub(crate) fn solve_upper(r: &DMatrix<f64>, b: &DVector<f64>) -> Option<DVector<f64>> {
    let x = r.solve_upper_triangular(b)?;
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Sum of squared residuals; `None` if a point falls outside the camera's
/// valid region or the cost is not finite.
pub fn total_cost(camera: &Camera, poses: &[Pose], views: &[View]) -> Option<f64> {
    let costs: Option<Vec<f64>> = views
        .par_iter()
        .zip(poses)
        .map(|(view, pose)| {
            let rot = pose.rotation();
            let mut c = 0.0;
            for (x, m) in view.object.iter().zip(&view.image) {
                let p = camera.project(&(rot * x + pose.tvec))?;
                c += (m[0] - p[0]).powi(2) + (m[1] - p[1]).powi(2);
            }
            Some(c)
        })
        .collect();
    let total: f64 = costs?.iter().sum();
    total.is_finite().then_some(total)
}

/// The sums over the views of `U_i` and `g_ai` (fixed while the damping
/// changes within an iteration).
fn camera_sums(blocks: &[Blocks]) -> (MatM, VecM) {
    blocks.iter().fold((MatM::zeros(), VecM::zeros()), |(u, g), b| (u + b.u, g + b.ga))
}

/// Views per chunk of the Schur sums: each chunk is summed in view order on
/// one thread and the chunk sums in chunk order, so the result does not
/// depend on the number of threads or on their scheduling.
const CHUNK: usize = 32;

/// Solves the damped system: in square-root form where the blocks carry
/// their QR factors (ill-conditioned problems, [`damped_step_root`]),
/// otherwise by the normal equations' Schur complement
/// ([`damped_step_gram`]). Returns the camera step, the pose steps and the
/// predicted cost decrease. `sums` are [`camera_sums`] of `blocks`.
fn damped_step(
    blocks: &[Blocks],
    sums: &(MatM, VecM),
    par: &Parameterization,
    lambda: f64,
) -> Option<(VecM, Vec<Vec6>, f64)> {
    if blocks.iter().all(|b| b.r.is_some()) {
        damped_step_root(blocks, sums, par, lambda)
    } else {
        damped_step_gram(blocks, sums, par, lambda)
    }
}

/// The damped step by the Schur complement of the normal equations.
fn damped_step_gram(
    blocks: &[Blocks],
    sums: &(MatM, VecM),
    par: &Parameterization,
    lambda: f64,
) -> Option<(VecM, Vec<Vec6>, f64)> {
    let damp6 = |v: &Mat6| {
        let mut d = *v;
        for k in 0..6 {
            d[(k, k)] += lambda * v[(k, k)].max(1e-12);
        }
        d
    };
    // Per view: V*^-1; then the sums of Y W^T and Y g_b with Y = W V*^-1.
    let vinv: Option<Vec<Mat6>> = blocks.par_iter().map(|b| damp6(&b.v).cholesky().map(|c| c.inverse())).collect();
    let vinv = vinv?;
    let chunk_sums: Vec<(MatM, VecM)> = blocks
        .par_chunks(CHUNK)
        .zip(vinv.par_chunks(CHUNK))
        .map(|(bs, vs)| {
            bs.iter().zip(vs).fold((MatM::zeros(), VecM::zeros()), |(sy, ry), (b, vi)| {
                let y = b.w * vi;
                (sy + y * b.w.transpose(), ry + y * b.gb)
            })
        })
        .collect();
    let (mut s, mut rhs) = *sums;
    let diag: Vec<f64> = (0..M).map(|k| s[(k, k)]).collect();
    for (sy, ry) in &chunk_sums {
        s -= sy;
        rhs -= ry;
    }
    let m = par.count();
    for k in 0..M {
        if k < m {
            s[(k, k)] += lambda * diag[k].max(1e-12);
        } else {
            // Held parameters: a unit pivot keeps S invertible; their step is 0.
            s.row_mut(k).fill(0.0);
            s.column_mut(k).fill(0.0);
            s[(k, k)] = 1.0;
            rhs[k] = 0.0;
        }
    }
    let da = s.cholesky()?.solve(&rhs);
    let db: Vec<Vec6> = blocks.iter().zip(&vinv).map(|(b, vi)| vi * (b.gb - b.w.transpose() * da)).collect();
    // Predicted decrease: delta^T g + lambda delta^T D delta.
    let mut pred = da.dot(&sums.1);
    for k in 0..m {
        pred += lambda * diag[k].max(1e-12) * da[k] * da[k];
    }
    for (b, d) in blocks.iter().zip(&db) {
        pred += d.dot(&b.gb);
        for k in 0..6 {
            pred += lambda * b.v[(k, k)].max(1e-12) * d[k] * d[k];
        }
    }
    Some((da, db, pred))
}

/// Whether the normal equations are too ill-conditioned to be solved in
/// Gram form: the Schur complement `S` of the poses, scaled to unit
/// diagonal, has eigenvalues spread by more than `1e10`. Forming `J^T J`
/// squares the condition number of `J`, so its smallest eigenvalues would
/// be rounding noise near the `1e-12` below which [`crate::covariance`]
/// calls a direction undetermined; such problems (rational and
/// thin-prism models on some sets) are solved from QR factors instead.
pub(crate) fn ill_conditioned(blocks: &[Blocks], par: &Parameterization) -> bool {
    let m = par.count().min(M);
    if m == 0 {
        return false;
    }
    let mut s = DMatrix::<f64>::zeros(m, m);
    for b in blocks {
        let Some(vi) = b.v.cholesky().map(|c| c.inverse()) else { return true };
        let sv = b.u - b.w * vi * b.w.transpose();
        for r in 0..m {
            for c in 0..m {
                s[(r, c)] += sv[(r, c)];
            }
        }
    }
    let d: Vec<f64> = (0..m).map(|k| s[(k, k)]).collect();
    if d.iter().any(|&x| !(x > 0.0 && x.is_finite())) {
        return true;
    }
    for r in 0..m {
        for c in 0..m {
            s[(r, c)] /= (d[r] * d[c]).sqrt();
        }
    }
    let Some(e) = SymmetricEigen::try_new(s, f64::EPSILON, MAX_DECOMPOSITION_ITERATIONS).map(|e| e.eigenvalues) else {
        return true;
    };
    let max = e.iter().cloned().fold(0.0, f64::max);
    let min = e.iter().cloned().fold(f64::INFINITY, f64::min);
    !(min > 1e-10 * max)
}

/// The damped step in square-root form (blocks with QR factors).
///
/// The system `min |J delta - r|^2 + lambda delta^T D delta` is solved in
/// square-root form (the same solution as the damped normal equations and
/// their Schur complement, without squaring the condition number): per
/// view, the QR of `[R_i ; sqrt(lambda D_b) 0]` eliminates the pose and
/// leaves `m + 1` camera rows; the camera rows of all views, with
/// `sqrt(lambda D_a)`, are factorised once more and solved for the camera
/// step; each pose step follows by back-substitution.
fn damped_step_root(
    blocks: &[Blocks],
    sums: &(MatM, VecM),
    par: &Parameterization,
    lambda: f64,
) -> Option<(VecM, Vec<Vec6>, f64)> {
    let m = par.count().min(M);
    let n = m + 6;
    // Per view: the pose rows [R_bb R_ba z_b] and the camera rows [R_aa z_a].
    let reduced: Option<Vec<(DMatrix<f64>, DMatrix<f64>)>> = blocks
        .par_iter()
        .map(|b| {
            let mut t = DMatrix::<f64>::zeros(n + 1 + 6, n + 1);
            t.view_mut((0, 0), (n + 1, n + 1)).copy_from(b.r.as_ref()?);
            for k in 0..6 {
                t[(n + 1 + k, k)] = (lambda * b.v[(k, k)].max(1e-12)).sqrt();
            }
            let r = upper_square(t.qr().r(), n + 1);
            let pose_rows = r.rows(0, 6).into_owned();
            let camera_rows = r.view((6, 6), (m + 1, m + 1)).into_owned();
            (pose_rows.iter().all(|v| v.is_finite())).then_some((pose_rows, camera_rows))
        })
        .collect();
    let reduced = reduced?;
    let diag: Vec<f64> = (0..m).map(|k| sums.0[(k, k)].max(1e-12)).collect();
    let mut stack = DMatrix::<f64>::zeros(reduced.len() * (m + 1) + m, m + 1);
    for (i, (_, c)) in reduced.iter().enumerate() {
        stack.view_mut((i * (m + 1), 0), (m + 1, m + 1)).copy_from(c);
    }
    let base = reduced.len() * (m + 1);
    for k in 0..m {
        stack[(base + k, k)] = (lambda * diag[k]).sqrt();
    }
    let rc = upper_square(stack.qr().r(), m + 1);
    let da_packed =
        solve_upper(&rc.view((0, 0), (m, m)).into_owned(), &rc.view((0, m), (m, 1)).column(0).into_owned())?;
    let mut da = VecM::zeros();
    for k in 0..m {
        da[k] = da_packed[k];
    }
    let db: Option<Vec<Vec6>> = reduced
        .iter()
        .map(|(p, _)| {
            let rbb = p.view((0, 0), (6, 6)).into_owned();
            let rhs = p.column(n).into_owned() - p.view((0, 6), (6, m)) * &da_packed;
            let x = solve_upper(&rbb, &rhs)?;
            Some(Vec6::from_iterator(x.iter().copied()))
        })
        .collect();
    let db = db?;
    // Predicted decrease: delta^T g + lambda delta^T D delta.
    let mut pred = da.dot(&sums.1);
    for k in 0..m {
        pred += lambda * diag[k] * da[k] * da[k];
    }
    for (b, d) in blocks.iter().zip(&db) {
        pred += d.dot(&b.gb);
        for k in 0..6 {
            pred += lambda * b.v[(k, k)].max(1e-12) * d[k] * d[k];
        }
    }
    Some((da, db, pred))
}

/// Smallest damping (the Gauss-Newton step, with a trace of damping that
/// keeps the system definite).
const LAMBDA_FLOOR: f64 = 1e-15;

/// Largest damping of a step that counts as undamped for the convergence
/// tests: the relative eigenvalue below which [`crate::covariance`] calls a
/// direction undetermined.
const UNDAMPED: f64 = 1e-12;

/// Refines `camera` and `poses` (one per view) by Levenberg-Marquardt.
pub fn refine(
    camera: &Camera,
    poses: &[Pose],
    views: &[View],
    par: &Parameterization,
    options: &RefineOptions,
) -> Result<Refined> {
    if poses.len() != views.len() {
        return Err(Error::invalid("refine: one pose per view is required"));
    }
    let mut camera = par.apply(camera, &VecM::zeros());
    let mut poses = poses.to_vec();
    let mut cost = total_cost(&camera, &poses, views).ok_or_else(|| {
        Error::degenerate(
            "the initial estimate puts board points outside the camera's view (behind it or \
             outside the lens model's valid region): check that the object and image points \
             correspond, or give a closer initial camera",
        )
    })?;
    let mut lambda = 1e-3;
    let mut nu = 2.0;
    let mut iterations = 0;
    let npoints: usize = views.iter().map(|v| v.object.len()).sum();
    // Square-root (QR) form for ill-conditioned problems, decided on the
    // first iteration's blocks.
    let mut root = None;
    let (stop, final_blocks) = loop {
        if cost <= 1e-28 * npoints.max(1) as f64 {
            break (StopReason::ExactFit, None);
        }
        if iterations >= options.max_iterations {
            break (StopReason::MaxIterations, None);
        }
        iterations += 1;
        let with_root = root.unwrap_or(false);
        let blocks: Option<Vec<Blocks>> =
            views.par_iter().zip(&poses).map(|(v, p)| view_blocks(&camera, par, p, v, with_root)).collect();
        let Some(mut blocks) = blocks else {
            return Err(Error::degenerate("a board point fell behind the camera during refinement"));
        };
        if root.is_none() {
            let ill = ill_conditioned(&blocks, par);
            root = Some(ill);
            if ill {
                let again: Option<Vec<Blocks>> =
                    views.par_iter().zip(&poses).map(|(v, p)| view_blocks(&camera, par, p, v, true)).collect();
                blocks = again.ok_or_else(|| Error::degenerate("a board point fell behind the camera"))?;
            }
        }
        let sums = camera_sums(&blocks);
        let mut accepted = None;
        let mut converged_by_prediction = false;
        let mut tried_undamped = false;
        let mut step_lambda = lambda;
        while lambda < 1e20 {
            let Some((da, db, pred)) = damped_step(&blocks, &sums, par, lambda) else {
                lambda *= nu;
                nu *= 2.0;
                continue;
            };
            // A nearly undamped step that promises less than the tolerance:
            // the minimum is reached (no need to try it, nor to damp more),
            // unless the damping itself hides the decrease. On an
            // ill-conditioned problem (rational and thin-prism models) a
            // damping of lambda shrinks the step along a direction of
            // relative curvature below lambda by that ratio, so a damped
            // step can promise nothing far from the minimum. The undamped
            // (Gauss-Newton) model decides; it is tried once per iteration.
            if lambda < 1.0 && pred <= options.cost_tolerance * cost {
                if !tried_undamped && lambda > LAMBDA_FLOOR {
                    tried_undamped = true;
                    if let Some((_, _, p0)) = damped_step(&blocks, &sums, par, LAMBDA_FLOOR) {
                        if p0 > options.cost_tolerance * cost {
                            lambda = LAMBDA_FLOOR;
                            continue;
                        }
                    }
                }
                converged_by_prediction = true;
                break;
            }
            step_lambda = lambda;
            let trial_cam = par.apply(&camera, &da);
            let trial_poses: Vec<Pose> = poses
                .iter()
                .zip(&db)
                .map(|(p, d)| Pose {
                    rvec: p.rvec + Vector3::new(d[0], d[1], d[2]),
                    tvec: p.tvec + Vector3::new(d[3], d[4], d[5]),
                })
                .collect();
            let trial_cost = total_cost(&trial_cam, &trial_poses, views);
            match trial_cost {
                Some(tc) if tc < cost => {
                    let rho = if pred > 0.0 { (cost - tc) / pred } else { 0.0 };
                    lambda *= (1.0f64 / 3.0).max(1.0 - (2.0 * rho - 1.0).powi(3));
                    lambda = lambda.max(LAMBDA_FLOOR);
                    nu = 2.0;
                    let step_norm = da.norm_squared() + db.iter().map(|d| d.norm_squared()).sum::<f64>();
                    let param_norm = camera.params.iter().map(|v| v * v).sum::<f64>()
                        + poses.iter().map(|p| p.rvec.norm_squared() + p.tvec.norm_squared()).sum::<f64>();
                    accepted = Some((trial_cam, trial_poses, tc, step_norm.sqrt(), param_norm.sqrt()));
                    break;
                }
                _ => {
                    lambda *= nu;
                    nu *= 2.0;
                }
            }
        }
        if converged_by_prediction {
            break (StopReason::CostConverged, Some(blocks));
        }
        let Some((c, p, tc, step, norm)) = accepted else {
            break (StopReason::NoFurtherDecrease, Some(blocks));
        };
        let decrease = (cost - tc) / cost;
        camera = c;
        poses = p;
        cost = tc;
        // Convergence tests only count for undamped (Gauss-Newton) steps:
        // a damped step is small without being final (see above). Damping
        // up to UNDAMPED shrinks only directions whose relative curvature
        // is below the one the covariance calls undetermined. Otherwise the
        // next iteration's prediction test (with its Gauss-Newton check)
        // decides.
        if step_lambda <= UNDAMPED {
            if step <= options.step_tolerance * (norm + options.step_tolerance) {
                break (StopReason::StepConverged, None);
            }
            if decrease <= options.cost_tolerance {
                break (StopReason::CostConverged, None);
            }
        }
    };
    Ok(Refined { camera, poses, cost, iterations, stop_reason: stop, final_blocks })
}
