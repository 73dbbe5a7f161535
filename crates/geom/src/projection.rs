//! Projection of camera points to pixels and back.
//!
//! # Model
//!
//! ```text
//! (x, y)     = (X/Z, Y/Z)                      Z > 0
//! (x_d, y_d) = distort(x, y)                   crate::distortion
//! u = fx x_d + skew y_d + cx,   v = fy y_d + cy
//! ```
//!
//! With the pose of a board, `X_cam = R X_board + t`, this is the lecture's
//! `s [u v 1]^T = M1 M2 [X Y Z 1]^T` followed by the lens distortion, which
//! maps object points to pixels (up to the scale `s = Z`).
//!
//! A [`Camera`] keeps its parameters in one vector of
//! [`NUM_PARAMETERS`] entries, [`PARAMETER_NAMES`] order:
//! `fx, fy, cx, cy, skew`, then the distortion coefficients in OpenCV order.

use nalgebra::Vector3;

use crate::distortion::{distort, distort_with_jacobian, undistort, DistortionModel, NUM_COEFFICIENTS};
use crate::error::{check_finite, Error, Result};
use crate::intrinsics::Intrinsics;
use crate::pose::{Pose, PreparedPose};

/// Number of camera parameters.
pub const NUM_PARAMETERS: usize = 5 + NUM_COEFFICIENTS;

/// Parameter names, in the order of [`Camera::params`].
pub const PARAMETER_NAMES: [&str; NUM_PARAMETERS] = [
    "fx", "fy", "cx", "cy", "skew", "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6", "s1", "s2",
    "s3", "s4",
];

/// Index of a parameter name in [`PARAMETER_NAMES`].
pub fn parameter_index(name: &str) -> Result<usize> {
    PARAMETER_NAMES.iter().position(|n| *n == name).ok_or_else(|| {
        Error::invalid(format!(
            "unknown parameter {name:?}; parameters are {}",
            PARAMETER_NAMES.join(", ")
        ))
    })
}

/// A camera: a distortion model and its parameter vector.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// The distortion model; coefficients it does not estimate are zero.
    pub model: DistortionModel,
    /// `fx, fy, cx, cy, skew, k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4`.
    pub params: [f64; NUM_PARAMETERS],
}

/// A projected point with its derivatives.
#[derive(Clone, Copy, Debug)]
pub struct Projected {
    /// `(u, v)`.
    pub pixel: [f64; 2],
    /// `d(u, v) / d params` (all [`NUM_PARAMETERS`]).
    pub d_params: [[f64; NUM_PARAMETERS]; 2],
    /// `d(u, v) / d X_cam`.
    pub d_point: [[f64; 3]; 2],
}

impl Camera {
    /// A camera from `K` and an OpenCV-ordered `dist` of the model's length.
    pub fn new(model: DistortionModel, k: &Intrinsics, dist: &[f64]) -> Result<Camera> {
        if dist.len() != model.dist_len() {
            return Err(Error::invalid(format!(
                "dist has {} coefficients but model {:?} takes {} (OpenCV order k1, k2, p1, p2, k3, ...)",
                dist.len(),
                model.name(),
                model.dist_len()
            )));
        }
        check_finite(dist, "dist")?;
        let mut params = [0.0; NUM_PARAMETERS];
        params[..5].copy_from_slice(&[k.fx, k.fy, k.cx, k.cy, k.skew]);
        for (i, v) in dist.iter().enumerate() {
            if !model.estimates(i) && *v != 0.0 {
                return Err(Error::invalid(format!(
                    "dist[{i}] = {v} but model {:?} has no coefficient {}; set it to 0 or choose a larger model",
                    model.name(),
                    crate::distortion::COEFFICIENT_NAMES[i]
                )));
            }
            params[5 + i] = *v;
        }
        Ok(Camera { model, params })
    }

    /// The pinhole intrinsics.
    pub fn intrinsics(&self) -> Intrinsics {
        let p = &self.params;
        Intrinsics { fx: p[0], fy: p[1], cx: p[2], cy: p[3], skew: p[4] }
    }

    /// The distortion coefficients, all 12, OpenCV order.
    pub fn coefficients(&self) -> [f64; NUM_COEFFICIENTS] {
        let mut c = [0.0; NUM_COEFFICIENTS];
        c.copy_from_slice(&self.params[5..]);
        c
    }

    /// The `dist` vector of the model's length, OpenCV order.
    pub fn dist(&self) -> Vec<f64> {
        self.params[5..5 + self.model.dist_len()].to_vec()
    }

    /// Pixel of a camera point, `None` if it is not in front (`Z <= 0`).
    #[inline]
    pub fn project(&self, p: &Vector3<f64>) -> Option<[f64; 2]> {
        if !(p.z > 0.0) {
            return None;
        }
        let c = self.coefficients();
        let [xd, yd] = distort(&c, p.x / p.z, p.y / p.z);
        Some(self.intrinsics().to_pixel(xd, yd))
    }

    /// [`project`](Camera::project) with the Jacobians.
    #[inline]
    pub fn project_with_jacobian(&self, p: &Vector3<f64>) -> Option<Projected> {
        if !(p.z > 0.0) {
            return None;
        }
        let k = self.intrinsics();
        let c = self.coefficients();
        let iz = 1.0 / p.z;
        let (x, y) = (p.x * iz, p.y * iz);
        let d = distort_with_jacobian(&c, x, y);
        let [xd, yd] = d.point;
        let mut d_params = [[0.0; NUM_PARAMETERS]; 2];
        d_params[0][0] = xd;
        d_params[0][2] = 1.0;
        d_params[0][4] = yd;
        d_params[1][1] = yd;
        d_params[1][3] = 1.0;
        for j in 0..NUM_COEFFICIENTS {
            d_params[0][5 + j] = k.fx * d.d_coeffs[0][j] + k.skew * d.d_coeffs[1][j];
            d_params[1][5 + j] = k.fy * d.d_coeffs[1][j];
        }
        // d(u,v)/d(x,y) = [[fx, skew], [0, fy]] d(x_d,y_d)/d(x,y)
        let [[a, b], [cc, dd]] = d.d_point;
        let duv = [[k.fx * a + k.skew * cc, k.fx * b + k.skew * dd], [k.fy * cc, k.fy * dd]];
        // d(x,y)/dX = [[1/Z, 0, -x/Z], [0, 1/Z, -y/Z]]
        let mut d_point = [[0.0; 3]; 2];
        for r in 0..2 {
            d_point[r] = [duv[r][0] * iz, duv[r][1] * iz, -(duv[r][0] * x + duv[r][1] * y) * iz];
        }
        Some(Projected { pixel: k.to_pixel(xd, yd), d_params, d_point })
    }

    /// The ray `(x, y, 1)` of a pixel (undistorted normalised coordinates),
    /// `None` outside the model's valid region (see
    /// [`undistort`](crate::distortion::undistort)).
    pub fn unproject(&self, uv: [f64; 2]) -> Option<Vector3<f64>> {
        let [xd, yd] = self.intrinsics().from_pixel(uv[0], uv[1]);
        let [x, y] = undistort(&self.coefficients(), xd, yd)?;
        Some(Vector3::new(x, y, 1.0))
    }

    /// Pixel of a board point seen at `pose`.
    pub fn project_board_point(&self, pose: &Pose, x: &Vector3<f64>) -> Option<[f64; 2]> {
        self.project(&pose.transform(x))
    }

    /// The point of the plane `Z = 0` of the board at `pose` seen at pixel
    /// `uv` (board coordinates), `None` if the ray misses the plane in front
    /// of the camera.
    pub fn back_project_to_plane(&self, pose: &Pose, uv: [f64; 2]) -> Option<Vector3<f64>> {
        let ray = self.unproject(uv)?;
        let rt = pose.rotation().transpose();
        // Camera centre and ray direction in board coordinates.
        let centre = -(rt * pose.tvec);
        let dir = rt * ray;
        if dir.z.abs() < 1e-300 {
            return None;
        }
        let lambda = -centre.z / dir.z;
        if !(lambda > 0.0) {
            return None;
        }
        let mut p = centre + dir * lambda;
        p.z = 0.0;
        Some(p)
    }

    /// [`project`](Camera::project) of a board point through a prepared
    /// pose, with Jacobians w.r.t. the camera parameters and the 6 pose
    /// parameters `(r, t)`.
    #[inline]
    pub fn project_board_with_jacobian(
        &self,
        pose: &PreparedPose,
        x: &Vector3<f64>,
    ) -> Option<(Projected, [[f64; 6]; 2])> {
        let (xc, dxc) = pose.transform_with_jacobian(x);
        let pr = self.project_with_jacobian(&xc)?;
        let mut d_pose = [[0.0; 6]; 2];
        for r in 0..2 {
            for c in 0..6 {
                d_pose[r][c] =
                    pr.d_point[r][0] * dxc[0][c] + pr.d_point[r][1] * dxc[1][c] + pr.d_point[r][2] * dxc[2][c];
            }
        }
        Some((pr, d_pose))
    }
}
