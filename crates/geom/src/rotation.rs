//! Rotations: 2-D, Euler (all 12 axis orders), Rodrigues, nearest rotation.
//!
//! # Conventions
//!
//! The lecture writes its elementary rotations as *passive* (frame)
//! rotations: the matrix gives the coordinates of a fixed point in a frame
//! turned by the angle. camcal keeps that convention for Euler angles, with
//! the lecture's `R_y` corrected (see `docs/math.md`):
//!
//! ```text
//! R_x(a) = [1 0 0; 0 c s; 0 -s c]
//! R_y(a) = [c 0 -s; 0 1 0; s 0 c]
//! R_z(a) = [c s 0; -s c 0; 0 0 1]        c = cos a, s = sin a
//! ```
//!
//! Each passive matrix is the transpose of the *active* matrix that turns a
//! vector by `a` about the axis. For an axis order `(i, j, k)` and angles
//! `(a, b, c)`:
//!
//! * intrinsic (each turn about the axis of the frame turned so far):
//!   `R = R_k(c) R_j(b) R_i(a)` (passive), the transpose of the active
//!   `R_i(a) R_j(b) R_k(c)`;
//! * extrinsic (each turn about the fixed original axis):
//!   `R = R_i(a) R_j(b) R_k(c)` (passive), the transpose of the active
//!   `R_k(c) R_j(b) R_i(a)`.
//!
//! A passive Euler matrix is therefore the rotation part of a pose,
//! `X_cam = R X_world + t`, for a camera frame reached by turning the world
//! frame. With [`Convention::Active`] the same functions return and accept
//! the transposes (the convention of `scipy.spatial.transform`).
//!
//! Rodrigues vectors follow OpenCV: `r = theta k` with unit axis `k`, and
//! the *active* matrix `R = I + sin(theta) [k]x + (1 - cos(theta)) [k]x^2`.

use nalgebra::{Matrix2, Matrix3, Vector3};

use crate::error::{Error, Result};

/// The 2-D rotation by `theta` in the lecture's passive form: the
/// coordinates `(x', y')` of a fixed point in axes turned by `theta`,
/// `x' = x cos(theta) + y sin(theta)`, `y' = -x sin(theta) + y cos(theta)`.
pub fn rotation_2d(theta: f64) -> Matrix2<f64> {
    let (s, c) = theta.sin_cos();
    Matrix2::new(c, s, -s, c)
}

/// Whether a rotation matrix turns vectors (active) or frames (passive).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Convention {
    /// The matrix turns the frame; it maps coordinates in the original frame
    /// to coordinates in the turned frame. The lecture's (and camcal's
    /// default) convention.
    Passive,
    /// The matrix turns vectors within one frame (scipy's convention).
    Active,
}

/// An Euler axis order: three axes (0 = x, 1 = y, 2 = z), consecutive axes
/// different. The 6 Tait-Bryan orders (`xyz`, ...) and the 6 proper Euler
/// orders (`xyx`, ...) make the 12.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AxisOrder([usize; 3]);

impl AxisOrder {
    /// Parses an order such as `"xyz"` or `"zyz"` (case-insensitive).
    pub fn parse(order: &str) -> Result<AxisOrder> {
        let bad = || {
            Error::invalid(format!(
                "order {order:?} is not an Euler axis order; use three of x, y, z with no axis \
                 twice in a row, e.g. \"xyz\" or \"zyz\""
            ))
        };
        let mut axes = [0usize; 3];
        let chars: Vec<char> = order.chars().collect();
        if chars.len() != 3 {
            return Err(bad());
        }
        for (slot, ch) in axes.iter_mut().zip(chars) {
            *slot = match ch.to_ascii_lowercase() {
                'x' => 0,
                'y' => 1,
                'z' => 2,
                _ => return Err(bad()),
            };
        }
        if axes[0] == axes[1] || axes[1] == axes[2] {
            return Err(bad());
        }
        Ok(AxisOrder(axes))
    }

    /// The three axes.
    pub fn axes(&self) -> [usize; 3] {
        self.0
    }

    /// All 12 orders.
    pub fn all() -> [AxisOrder; 12] {
        let names = ["xyz", "xzy", "yxz", "yzx", "zxy", "zyx", "xyx", "xzx", "yxy", "yzy", "zxz", "zyz"];
        names.map(|n| AxisOrder::parse(n).expect("valid order"))
    }

    fn reversed(&self) -> AxisOrder {
        AxisOrder([self.0[2], self.0[1], self.0[0]])
    }
}

/// The active rotation by `angle` about axis `axis` (0 = x, 1 = y, 2 = z).
pub fn active_axis_rotation(axis: usize, angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    match axis {
        0 => Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c),
        1 => Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c),
        _ => Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0),
    }
}

/// The lecture's passive `R_x(a)`.
pub fn rot_x(a: f64) -> Matrix3<f64> {
    active_axis_rotation(0, a).transpose()
}

/// The lecture's passive `R_y(a) = [c 0 -s; 0 1 0; s 0 c]` (corrected).
pub fn rot_y(a: f64) -> Matrix3<f64> {
    active_axis_rotation(1, a).transpose()
}

/// The lecture's passive `R_z(a)`.
pub fn rot_z(a: f64) -> Matrix3<f64> {
    active_axis_rotation(2, a).transpose()
}

/// The matrix of Euler angles `(a, b, c)` about the axes of `order`; see the
/// module docs for the intrinsic/extrinsic products.
pub fn euler_to_matrix(angles: [f64; 3], order: AxisOrder, intrinsic: bool, convention: Convention) -> Matrix3<f64> {
    let [i, j, k] = order.axes();
    let [a, b, c] = angles;
    // Active intrinsic R_i(a) R_j(b) R_k(c); extrinsic is the reverse product.
    let active = if intrinsic {
        active_axis_rotation(i, a) * active_axis_rotation(j, b) * active_axis_rotation(k, c)
    } else {
        active_axis_rotation(k, c) * active_axis_rotation(j, b) * active_axis_rotation(i, a)
    };
    match convention {
        Convention::Active => active,
        Convention::Passive => active.transpose(),
    }
}

/// The Euler angles of a rotation matrix, the inverse of
/// [`euler_to_matrix`].
///
/// Ranges: Tait-Bryan orders give `a, c` in `(-pi, pi]` and the middle angle
/// `b` in `[-pi/2, pi/2]`; proper Euler orders give `b` in `[0, pi]`.
///
/// The first angle of the (active, intrinsic) sequence comes from entries
/// scaled by `cos(b)` (Tait-Bryan) or `sin(b)` (proper); the middle and
/// third angles are then computed from the matrix with the first turn
/// removed, from entries not so scaled, so they absorb its error and the
/// matrix round trip stays accurate to rounding right up to gimbal lock.
/// At gimbal lock itself (the middle angle at `+-pi/2`, resp. `0` or `pi`,
/// to machine precision) the first and third axes coincide and only their
/// combination is defined: camcal then sets the first angle of the active
/// intrinsic sequence to 0, which is `a = 0` for intrinsic orders and
/// `c = 0` for extrinsic ones (solved as the reversed intrinsic order); the
/// other angle carries the whole turn. No NaN is produced for any rotation
/// matrix.
pub fn matrix_to_euler(matrix: &Matrix3<f64>, order: AxisOrder, intrinsic: bool, convention: Convention) -> [f64; 3] {
    let active = match convention {
        Convention::Active => *matrix,
        Convention::Passive => matrix.transpose(),
    };
    if intrinsic {
        active_intrinsic_angles(&active, order)
    } else {
        // Active extrinsic (i, j, k) = active intrinsic (k, j, i), angles reversed.
        let [c, b, a] = active_intrinsic_angles(&active, order.reversed());
        [a, b, c]
    }
}

/// Parity of the permutation (i, j, k) of (0, 1, 2): +1 cyclic, -1 not.
fn parity(i: usize, j: usize) -> f64 {
    if (i + 1) % 3 == j {
        1.0
    } else {
        -1.0
    }
}

/// Angles of `R = A_i(a) A_j(b) A_k(c)` (active matrices).
fn active_intrinsic_angles(r: &Matrix3<f64>, order: AxisOrder) -> [f64; 3] {
    let [i, j, k3] = order.axes();
    let proper = i == k3;
    // The axis that is neither i nor j.
    let k = 3 - i - j;
    let e = parity(i, j);
    const LOCK: f64 = 4.0 * f64::EPSILON;
    // First angle from the i-th column (proper) or k-th column (Tait-Bryan),
    // whose entries outside row i are (sin b or cos b) times (sin a, cos a).
    let (sa_num, ca_num) = if proper { (r[(j, i)], -e * r[(k, i)]) } else { (-e * r[(j, k)], r[(k, k)]) };
    let a = if sa_num.hypot(ca_num) <= LOCK { 0.0 } else { sa_num.atan2(ca_num) };
    // Remove the first turn: M = A_i(a)^T R = A_j(b) A_k3(c).
    let m = active_axis_rotation(i, a).transpose() * r;
    // Row j of M is row j of A_k3(c), unaffected by A_j(b).
    let c = if proper {
        // A_i(c) row j: (cos c at column j, -e sin c at column k)
        (-e * m[(j, k)]).atan2(m[(j, j)])
    } else {
        // A_k(c) row j: (e sin c at column i, cos c at column j)
        (e * m[(j, i)]).atan2(m[(j, j)])
    };
    // Remove the third turn: N = M A_k3(c)^T = A_j(b). With (j, p, q)
    // cyclic, the active A_j(b) has N[p][p] = cos b and N[q][p] = sin b.
    let n = m * active_axis_rotation(k3, c).transpose();
    let (p, q) = ((j + 1) % 3, (j + 2) % 3);
    let b = n[(q, p)].atan2(n[(p, p)]);
    [a, b, c]
}

/// `[v]x`, the cross-product matrix: `[v]x w = v x w`.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// The vector of an antisymmetric part: `vee(A) = (A32, A13, A21)`.
fn vee(a: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(a[(2, 1)], a[(0, 2)], a[(1, 0)])
}

/// Coefficients of the Rodrigues matrix `R = I + A [r]x + B [r]x^2` as
/// functions of `theta = |r|`, with their derivatives divided by theta:
/// `(A, B, A'/theta, B'/theta)`; series for small theta.
fn rodrigues_coefficients(theta: f64) -> (f64, f64, f64, f64) {
    let t2 = theta * theta;
    if theta < 1e-2 {
        // Taylor series, error below 1e-17 for theta < 1e-2.
        let a = 1.0 - t2 / 6.0 * (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0));
        let b = 0.5 - t2 / 24.0 * (1.0 - t2 / 30.0 * (1.0 - t2 / 56.0));
        let da = -1.0 / 3.0 + t2 / 30.0 * (1.0 - t2 / 28.0 * (1.0 - t2 / 54.0));
        let db = -1.0 / 12.0 + t2 / 180.0 * (1.0 - 3.0 * t2 / 112.0 * (1.0 - t2 / 67.5));
        (a, b, da, db)
    } else {
        let (s, c) = theta.sin_cos();
        let a = s / theta;
        let b = (1.0 - c) / t2;
        let da = (theta * c - s) / (t2 * theta);
        let db = (theta * s - 2.0 * (1.0 - c)) / (t2 * t2);
        (a, b, da, db)
    }
}

/// Rodrigues' formula: the rotation matrix of the rotation vector `r`,
/// `R = I + (sin(theta)/theta) [r]x + ((1 - cos(theta))/theta^2) [r]x^2`,
/// `theta = |r|`, equivalently `cos(theta) I + (1 - cos(theta)) k k^T +
/// sin(theta) [k]x` with `k = r/theta` (the lecture's matrix form,
/// corrected). Accurate for all theta, including theta -> 0 and lengths whose square
/// overflows (1e300 rad: a rotation, not NaN).
pub fn rodrigues(r: &Vector3<f64>) -> Matrix3<f64> {
    let theta = r.norm();
    if theta < 1e150 {
        let (a, b, _, _) = rodrigues_coefficients(theta);
        let k = skew(r);
        return Matrix3::identity() + k * a + k * k * b;
    }
    // |r|^2 overflows: the unit axis form.
    let (k, s, c) = large_angle(r);
    Matrix3::identity() + k * s + k * k * (1.0 - c)
}

/// For a rotation vector whose `|r|^2` overflows (the angle then has no
/// meaning left, but is a rotation): `[u]x`, `sin(theta)`, `cos(theta)` with
/// `u = r / theta` and `theta` computed with the length scaled.
fn large_angle(r: &Vector3<f64>) -> (Matrix3<f64>, f64, f64) {
    let m = r.amax();
    let theta = m * (r / m).norm();
    let (s, c) = theta.sin_cos();
    (skew(&(r / theta)), s, c)
}

/// [`rodrigues`] and its Jacobian: `jac[m]` is `dR/dr_m`,
/// `dR/dr_m = A [e_m]x + B ([e_m]x [r]x + [r]x [e_m]x) + r_m (A'/theta [r]x + B'/theta [r]x^2)`.
pub fn rodrigues_with_jacobian(r: &Vector3<f64>) -> (Matrix3<f64>, [Matrix3<f64>; 3]) {
    let theta = r.norm();
    if !(theta < 1e150) {
        // As in `rodrigues`: with u = r / theta, dR/dr = dR/dtheta u^T + O(1 / theta),
        // dR/dtheta = cos(theta) [u]x + sin(theta) [u]x^2.
        let (k, s, c) = large_angle(r);
        let u = vee(&k);
        let d = k * c + k * k * s;
        return (Matrix3::identity() + k * s + k * k * (1.0 - c), [0usize, 1, 2].map(|i| d * u[i]));
    }
    let (a, b, da, db) = rodrigues_coefficients(theta);
    let k = skew(r);
    let k2 = k * k;
    let rot = Matrix3::identity() + k * a + k2 * b;
    let jac = [0usize, 1, 2].map(|m| {
        let mut e = Vector3::zeros();
        e[m] = 1.0;
        let em = skew(&e);
        em * a + (em * k + k * em) * b + (k * da + k2 * db) * r[m]
    });
    (rot, jac)
}

/// The rotation vector of a rotation matrix, the inverse of [`rodrigues`],
/// with `theta` in `[0, pi]`.
///
/// `theta = atan2(|vee(R - R^T)| / 2, (trace R - 1) / 2)`. For `theta <=
/// pi/2` the axis comes from the antisymmetric part, `r = theta /
/// (2 sin(theta)) vee(R - R^T)` (a series as theta -> 0); beyond, from the
/// symmetric part, `(R + R^T)/2 - cos(theta) I = (1 - cos(theta)) k k^T`,
/// which stays accurate as theta -> pi. The input is first replaced by its
/// nearest rotation ([`nearest_rotation`]) unless it is one to rounding.
pub fn rotation_to_rodrigues(matrix: &Matrix3<f64>) -> Vector3<f64> {
    let r = orthonormalized(matrix);
    let w = vee(&(r - r.transpose()));
    let s = 0.5 * w.norm();
    let c = 0.5 * (r.trace() - 1.0);
    let theta = s.atan2(c);
    if c >= 0.0 {
        w * (0.5 * theta_over_sin(theta))
    } else {
        let sym = (r + r.transpose()) * 0.5 - Matrix3::identity() * c;
        // Largest diagonal entry gives the best-conditioned column of k k^T.
        let (mut col, mut best) = (0, sym[(0, 0)]);
        for d in 1..3 {
            if sym[(d, d)] > best {
                col = d;
                best = sym[(d, d)];
            }
        }
        let mut k: Vector3<f64> = sym.column(col).into();
        k /= k.norm();
        if k.dot(&w) < 0.0 {
            k = -k;
        }
        k * theta
    }
}

/// `theta / sin(theta)` for theta in `[0, pi)`, by series near 0.
fn theta_over_sin(theta: f64) -> f64 {
    if theta < 1e-3 {
        let t2 = theta * theta;
        1.0 + t2 / 6.0 * (1.0 + 7.0 * t2 / 60.0)
    } else {
        theta / theta.sin()
    }
}

/// The Jacobian `d r / d R` (3 x 9, `R` entries in row-major order) of
/// [`rotation_to_rodrigues`], in OpenCV's convention: the derivative of
/// `g(R) = h(c) vee(R - R^T)` with `c = (trace R - 1)/2`, `h(c) = theta /
/// (2 sin(theta))`, `theta = acos(c)`, the nine entries taken as
/// independent. `g` equals the rotation vector on rotations, so any
/// rotation-preserving change `dR` gives `dr = J vec(dR)`.
///
/// Below `theta` of about `1e-5` OpenCV returns `r = 0` (dropping the
/// rotation) with the Jacobian of `theta = 0`, and its formula loses digits
/// to cancellation for `theta` below about 0.1; camcal uses the series
/// `h'(c) -> -1/6` there and stays exact. Near `theta =
/// pi`, where `h` blows up, camcal returns instead the Jacobian through the
/// tangent space, `dr = J_l^{-1}(r) vee((dR R^T - R dR^T)/2)`, valid for
/// rotation-preserving `dR`.
pub fn rotation_to_rodrigues_jacobian(matrix: &Matrix3<f64>) -> [[f64; 9]; 3] {
    let r = orthonormalized(matrix);
    let w = vee(&(r - r.transpose()));
    let s = 0.5 * w.norm();
    let c = 0.5 * (r.trace() - 1.0);
    let theta = s.atan2(c);
    let mut jac = [[0.0; 9]; 3];
    if theta < 3.0 {
        let h = 0.5 * theta_over_sin(theta);
        // h'(c) = -(sin t - t cos t) / (2 sin^3 t) (series near 0).
        let dh = if theta < 1e-3 {
            let t2 = theta * theta;
            -1.0 / 6.0 - t2 / 15.0
        } else {
            let (st, ct) = theta.sin_cos();
            -(st - theta * ct) / (2.0 * st * st * st)
        };
        // d vee(R - R^T): r_x <- R21 - R12, r_y <- R02 - R20, r_z <- R10 - R01.
        let pairs = [[(2, 1), (1, 2)], [(0, 2), (2, 0)], [(1, 0), (0, 1)]];
        for (row, [plus, minus]) in pairs.iter().enumerate() {
            jac[row][plus.0 * 3 + plus.1] += h;
            jac[row][minus.0 * 3 + minus.1] -= h;
            for d in 0..3 {
                // dc/dR_dd = 1/2.
                jac[row][d * 4] += dh * 0.5 * w[row];
            }
        }
    } else {
        let rv = rotation_to_rodrigues(&r);
        let jl_inv = left_jacobian_inverse(&rv);
        // omega = vee((dR R^T - R dR^T)/2); d omega / d R_ab.
        for a in 0..3 {
            for b in 0..3 {
                let mut d = Matrix3::zeros();
                d[(a, b)] = 1.0;
                let om = vee(&((d * r.transpose() - r * d.transpose()) * 0.5));
                let dr = jl_inv * om;
                for row in 0..3 {
                    jac[row][a * 3 + b] = dr[row];
                }
            }
        }
    }
    jac
}

/// `J_l^{-1}(r) = I - [r]x / 2 + (1/theta^2 - (1 + cos theta) / (2 theta sin theta)) [r]x^2`,
/// the inverse left Jacobian of SO(3): `d r = J_l^{-1} omega` for a
/// perturbation `R -> exp([omega]x) R`.
fn left_jacobian_inverse(r: &Vector3<f64>) -> Matrix3<f64> {
    let theta = r.norm();
    let k = skew(r);
    let coef = if theta < 1e-3 {
        1.0 / 12.0 + theta * theta / 720.0
    } else {
        1.0 / (theta * theta) - (1.0 + theta.cos()) / (2.0 * theta * theta.sin())
    };
    Matrix3::identity() - k * 0.5 + k * k * coef
}

/// `m` itself if it is a rotation to rounding (so tiny angles keep their
/// relative precision), else its [`nearest_rotation`].
fn orthonormalized(m: &Matrix3<f64>) -> Matrix3<f64> {
    let err = (m * m.transpose() - Matrix3::identity()).abs().max();
    if err <= 1e-14 && m.determinant() > 0.0 {
        *m
    } else {
        nearest_rotation(m)
    }
}

/// The rotation nearest to `m` in the Frobenius norm (Zhang, appendix C):
/// with `m = U S V^T`, `R = U diag(1, 1, det(U V^T)) V^T`.
pub fn nearest_rotation(m: &Matrix3<f64>) -> Matrix3<f64> {
    // The answer does not depend on a positive scale: far from 1 (1e300 I,
    // which overflows in the decomposition, or 1e-300 I) it is taken out,
    // by a power of two (exact), in two steps (2^±1074 is no f64).
    let scale = m.amax();
    let m = if scale.is_finite() && scale > 0.0 && !(2f64.powi(-500)..2f64.powi(500)).contains(&scale) {
        let half = 2f64.powi(-(scale.log2().round() as i32) / 2);
        m * half * half
    } else {
        *m
    };
    let Some(svd) = m.try_svd(true, true, f64::EPSILON, crate::MAX_DECOMPOSITION_ITERATIONS) else {
        return Matrix3::from_element(f64::NAN); // NaN or inf in m
    };
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Matrix3::from_element(f64::NAN);
    };
    let d = (u * v_t).determinant().signum();
    u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * v_t
}
