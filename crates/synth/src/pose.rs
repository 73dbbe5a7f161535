//! Rotations (Rodrigues), rigid transforms and the seeded pose sampler.

use crate::board::{board_corners, Board};
use crate::error::{check_nonneg, Error, ErrorKind};
use crate::noise::Rng;

/// A 3x3 matrix, row-major: `m[row][col]`.
pub type Mat3 = [[f64; 3]; 3];

/// The rotation matrix of Rodrigues vector `r = theta k` (`|k| = 1`):
/// `R = I + sin(theta) K + (1 - cos(theta)) K^2`, `K = [k]_x` the
/// cross-product matrix `[[0, -kz, ky], [kz, 0, -kx], [-ky, kx, 0]]`.
/// Written with `[r]_x` as `I + (sin theta / theta) [r]_x +
/// ((1 - cos theta) / theta^2) [r]_x^2`, the coefficients taken from their
/// Taylor series below `theta = 1e-4`.
pub fn rotation_matrix(r: [f64; 3]) -> Mat3 {
    let t2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    let t = t2.sqrt();
    let (a, b) = if t < 1e-4 { (1.0 - t2 / 6.0, 0.5 - t2 / 24.0) } else { (t.sin() / t, (1.0 - t.cos()) / t2) };
    let k: Mat3 = [[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]];
    let mut m = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            let kk: f64 = (0..3).map(|l| k[i][l] * k[l][j]).sum();
            m[i][j] = if i == j { 1.0 } else { 0.0 } + a * k[i][j] + b * kk;
        }
    }
    m
}

/// `X_cam = R(rvec) X_board + t`.
pub fn transform_point(rvec: [f64; 3], t: [f64; 3], x: [f64; 3]) -> [f64; 3] {
    let r = rotation_matrix(rvec);
    mat_vec(&r, x, t)
}

fn mat_vec(r: &Mat3, x: [f64; 3], t: [f64; 3]) -> [f64; 3] {
    [
        r[0][0] * x[0] + r[0][1] * x[1] + r[0][2] * x[2] + t[0],
        r[1][0] * x[0] + r[1][1] * x[1] + r[1][2] * x[2] + t[1],
        r[2][0] * x[0] + r[2][1] * x[1] + r[2][2] * x[2] + t[2],
    ]
}

/// Unit quaternion `(w, x, y, z)` of a rotation by `angle` about unit `axis`.
fn quat(axis: [f64; 3], angle: f64) -> [f64; 4] {
    let (s, c) = (0.5 * angle).sin_cos();
    [c, s * axis[0], s * axis[1], s * axis[2]]
}

/// Hamilton product `p q` (rotation `q` first, then `p`).
fn quat_mul(p: [f64; 4], q: [f64; 4]) -> [f64; 4] {
    [
        p[0] * q[0] - p[1] * q[1] - p[2] * q[2] - p[3] * q[3],
        p[0] * q[1] + p[1] * q[0] + p[2] * q[3] - p[3] * q[2],
        p[0] * q[2] - p[1] * q[3] + p[2] * q[0] + p[3] * q[1],
        p[0] * q[3] + p[1] * q[2] - p[2] * q[1] + p[3] * q[0],
    ]
}

/// Rodrigues vector of unit quaternion `q`: `theta k` with
/// `theta = 2 atan2(|v|, w)` (`w >= 0` chosen, so `theta <= pi`).
fn quat_to_rvec(q: [f64; 4]) -> [f64; 3] {
    let q = if q[0] < 0.0 { [-q[0], -q[1], -q[2], -q[3]] } else { q };
    let s = (q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    if s < 1e-300 {
        return [0.0; 3];
    }
    let f = 2.0 * s.atan2(q[0]) / s;
    [f * q[1], f * q[2], f * q[3]]
}

/// Angle between the board normal and the camera's optical axis, in
/// degrees: `acos(|R_33|)`, 0 for a fronto-parallel board.
pub fn tilt_deg(rvec: [f64; 3]) -> f64 {
    rotation_matrix(rvec)[2][2].abs().min(1.0).acos().to_degrees()
}

/// Draws board poses that keep the board in view; seeded and
/// deterministic.
#[derive(Clone, Debug)]
pub struct PoseSampler {
    rng: Rng,
    attempts: usize,
}

impl PoseSampler {
    /// A sampler seeded with `seed`, trying up to 1000 poses per call.
    pub fn new(seed: u64) -> PoseSampler {
        PoseSampler { rng: Rng::new(seed), attempts: 1000 }
    }

    /// Sets the number of poses tried per call (at least 1).
    pub fn with_attempts(mut self, attempts: usize) -> PoseSampler {
        self.attempts = attempts.max(1);
        self
    }

    /// Draws a pose `(rvec, t)` (board -> camera,
    /// `X_cam = R(rvec) X_board + t`) such that every inner corner of `board` projects, through the
    /// caller's `project(X_cam) -> Option<[u, v]>`, inside the image with
    /// `margin_px` to spare: `margin_px - 1/2 <= u <= width - 1/2 -
    /// margin_px`, same for `v` (pixel `(0, 0)` is the centre of the
    /// top-left pixel). Every corner must also be in front of the camera
    /// (`Z_cam > 0`) and `project` must return `Some`.
    ///
    /// The rotation is `R = R_axis(psi, tau) R_z(phi)`: roll `phi` uniform
    /// in `[0, 2 pi)` about the board normal, then tilt `tau` uniform in
    /// `[0, max_tilt_deg]` about the in-plane axis `(cos psi, sin psi, 0)`,
    /// `psi` uniform. With `R = I` the board faces the camera with `X` to
    /// the right and `Y` down. The board centre `c` (the centre of its inner
    /// corners) is put at distance `d` uniform in `distance_range` from the
    /// camera centre, along the ray of a uniformly drawn pixel (the pixel
    /// is mapped to a direction with the local scale of `project` around
    /// the optical axis): `t = d n - R c`, `|n| = 1`. Drawing repeats,
    /// with the target pixel drawn ever closer to the image centre, until
    /// the corners are in view.
    ///
    /// # Errors
    ///
    /// [`ErrorKind::InvalidInput`] for an invalid board, a zero image size,
    /// `max_tilt_deg` outside `[0, 90)`, a distance range that is not
    /// `0 < near <= far` (finite) or a negative margin;
    /// [`ErrorKind::NotInView`] if no pose was found within the attempts.
    #[allow(clippy::too_many_arguments)]
    pub fn random_pose(
        &mut self,
        board: &Board,
        width: usize,
        height: usize,
        project: &dyn Fn([f64; 3]) -> Option<[f64; 2]>,
        max_tilt_deg: f64,
        distance_range: (f64, f64),
        margin_px: f64,
    ) -> Result<([f64; 3], [f64; 3]), Error> {
        board.validate()?;
        if width == 0 || height == 0 {
            return Err(Error::invalid(format!("image size must be at least 1x1, got {}x{}", width, height)));
        }
        if !(max_tilt_deg.is_finite() && (0.0..90.0).contains(&max_tilt_deg)) {
            return Err(Error::invalid(format!("max_tilt_deg must be in [0, 90), got {}", max_tilt_deg)));
        }
        let (near, far) = distance_range;
        if !(near.is_finite() && far.is_finite() && near > 0.0 && near <= far) {
            return Err(Error::invalid(format!(
                "distance_range must satisfy 0 < near <= far (finite), got ({}, {})",
                near, far
            )));
        }
        check_nonneg("margin_px", margin_px)?;
        let (umin, umax) = (margin_px - 0.5, width as f64 - 0.5 - margin_px);
        let (vmin, vmax) = (margin_px - 0.5, height as f64 - 0.5 - margin_px);
        if umin > umax || vmin > vmax {
            return Err(Error::invalid(format!(
                "margin_px {} leaves no room in a {}x{} image",
                margin_px, width, height
            )));
        }

        // Local pinhole approximation of `project` on the optical axis.
        let eps = 1e-3;
        let scale = match (project([0.0, 0.0, 1.0]), project([eps, 0.0, 1.0]), project([0.0, eps, 1.0])) {
            (Some(p0), Some(px), Some(py)) => {
                let fx = (px[0] - p0[0]) / eps;
                let fy = (py[1] - p0[1]) / eps;
                if p0.iter().all(|x| x.is_finite()) && fx.is_finite() && fy.is_finite() && fx > 0.0 && fy > 0.0 {
                    Some((p0, fx, fy))
                } else {
                    None
                }
            }
            _ => None,
        };

        let corners = board_corners(board);
        let c = [(board.cols as f64 - 1.0) * board.square * 0.5, (board.rows as f64 - 1.0) * board.square * 0.5, 0.0];
        let max_tilt = max_tilt_deg.to_radians();
        for attempt in 0..self.attempts {
            let roll = self.rng.range(0.0, std::f64::consts::TAU);
            let psi = self.rng.range(0.0, std::f64::consts::TAU);
            let tilt = self.rng.range(0.0, max_tilt);
            let d = self.rng.range(near, far);
            let (ru, rv) = (self.rng.uniform(), self.rng.uniform());
            let q = quat_mul(quat([psi.cos(), psi.sin(), 0.0], tilt), quat([0.0, 0.0, 1.0], roll));
            let rvec = quat_to_rvec(q);
            let r = rotation_matrix(rvec);
            // Spread of the target pixel shrinks to 0 over 3/4 of the attempts.
            let spread = (1.0 - attempt as f64 / (0.75 * self.attempts as f64)).max(0.0);
            let (ox, oy) = match scale {
                Some((p0, fx, fy)) => {
                    let tu = umin + (umax - umin) * ru;
                    let tv = vmin + (vmax - vmin) * rv;
                    (spread * (tu - p0[0]) / fx, spread * (tv - p0[1]) / fy)
                }
                None => (0.0, 0.0),
            };
            let nrm = (ox * ox + oy * oy + 1.0).sqrt();
            let n = [ox / nrm, oy / nrm, 1.0 / nrm];
            let rc = mat_vec(&r, c, [0.0; 3]);
            let t = [d * n[0] - rc[0], d * n[1] - rc[1], d * n[2] - rc[2]];
            let ok = corners.iter().all(|&x| {
                let p = mat_vec(&r, x, t);
                if p[2].is_nan() || p[2] <= 0.0 {
                    return false;
                }
                match project(p) {
                    Some([u, v]) => u >= umin && u <= umax && v >= vmin && v <= vmax,
                    None => false,
                }
            });
            if ok {
                return Ok((rvec, t));
            }
        }
        Err(Error::new(
            ErrorKind::NotInView,
            format!(
                "no pose with all {} corners inside the {}x{} image (margin {} px) after {} attempts; \
                 increase distance_range, reduce max_tilt_deg or margin_px",
                corners.len(),
                width,
                height,
                margin_px,
                self.attempts
            ),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rodrigues_matches_quaternion() {
        let mut rng = Rng::new(1);
        for _ in 0..1000 {
            let axis = {
                let v = [rng.normal(), rng.normal(), rng.normal()];
                let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                [v[0] / n, v[1] / n, v[2] / n]
            };
            let angle = rng.range(0.0, 3.1);
            let rv = quat_to_rvec(quat(axis, angle));
            for k in 0..3 {
                assert!((rv[k] - angle * axis[k]).abs() < 1e-9);
            }
            let m = rotation_matrix(rv);
            // Orthonormal, det +1.
            for i in 0..3 {
                for j in 0..3 {
                    let d: f64 = (0..3).map(|l| m[i][l] * m[j][l]).sum();
                    assert!((d - if i == j { 1.0 } else { 0.0 }).abs() < 1e-12);
                }
            }
            // Axis is fixed.
            let p = mat_vec(&m, axis, [0.0; 3]);
            for k in 0..3 {
                assert!((p[k] - axis[k]).abs() < 1e-12);
            }
        }
        // Small angles: R ~ I + [r]_x.
        let m = rotation_matrix([1e-7, 0.0, 0.0]);
        assert!((m[2][1] - 1e-7).abs() < 1e-20);
        // Rotation by 90 deg about z maps x to y.
        let m = rotation_matrix([0.0, 0.0, std::f64::consts::FRAC_PI_2]);
        assert!((m[1][0] - 1.0).abs() < 1e-15);
    }

    #[test]
    fn composition_order() {
        let a = quat([1.0, 0.0, 0.0], 0.4);
        let b = quat([0.0, 0.0, 1.0], 1.1);
        let ab = rotation_matrix(quat_to_rvec(quat_mul(a, b)));
        let ma = rotation_matrix([0.4, 0.0, 0.0]);
        let mb = rotation_matrix([0.0, 0.0, 1.1]);
        for i in 0..3 {
            for j in 0..3 {
                let p: f64 = (0..3).map(|l| ma[i][l] * mb[l][j]).sum();
                assert!((p - ab[i][j]).abs() < 1e-12);
            }
        }
    }
}
