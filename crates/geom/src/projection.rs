//! Projection of camera points to pixels and back.
//!
//! # Model
//!
//! Every model maps a camera point `P = (X, Y, Z)` to a normalised point
//! `m = (x', y')`, then through the pinhole intrinsics:
//!
//! ```text
//! u = fx x' + skew y' + cx,   v = fy y' + cy
//! ```
//!
//! * pinhole models: `m = distort(X/Z, Y/Z)` for `Z > 0` ([`crate::distortion`]);
//! * `fisheye4`: Kannala-Brandt ([`crate::fisheye`]);
//! * `double_sphere` ([`crate::double_sphere`]).
//!
//! With the pose of a board, `P = R X_board + t`, the pinhole case is the
//! lecture's `s [u v 1]^T = M1 M2 [X Y Z 1]^T` followed by the lens
//! distortion, which maps object points to pixels (up to the scale `s = Z`).
//!
//! A [`Camera`] keeps its parameters in one vector of [`NUM_PARAMETERS`]
//! entries, [`PARAMETER_NAMES`] order: `fx, fy, cx, cy, skew`, the pinhole
//! distortion coefficients in OpenCV order (`fisheye4` uses the slots of
//! `k1, k2, k3, k4`), then `xi, alpha` of the double sphere.

use nalgebra::Vector3;

use crate::distortion::{distort, distort_with_jacobian, undistort, DistortionModel, NUM_COEFFICIENTS};
use crate::error::{check_finite, Error, Result};
use crate::intrinsics::Intrinsics;
use crate::pose::{Pose, PreparedPose};
use crate::{double_sphere, fisheye};

/// Number of camera parameters.
pub const NUM_PARAMETERS: usize = 5 + NUM_COEFFICIENTS + 2;

/// Parameter names, in the order of [`Camera::params`].
pub const PARAMETER_NAMES: [&str; NUM_PARAMETERS] = [
    "fx", "fy", "cx", "cy", "skew", "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4", "xi",
    "alpha",
];

/// Index of a parameter name in [`PARAMETER_NAMES`].
pub fn parameter_index(name: &str) -> Result<usize> {
    PARAMETER_NAMES.iter().position(|n| *n == name).ok_or_else(|| {
        Error::invalid(format!("unknown parameter {name:?}; parameters are {}", PARAMETER_NAMES.join(", ")))
    })
}

/// A normalised point with its derivatives.
struct Normalized {
    m: [f64; 2],
    d_point: [[f64; 3]; 2],
    /// Derivatives w.r.t. the lens parameters (slots from 5 on; the rest 0).
    d_params: [[f64; NUM_PARAMETERS]; 2],
}

/// A camera: a distortion model and its parameter vector.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// The distortion model; coefficients it does not estimate are zero.
    pub model: DistortionModel,
    /// `fx, fy, cx, cy, skew, k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4,
    /// xi, alpha` ([`PARAMETER_NAMES`]).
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
                "dist has {} coefficients but model {:?} takes {} (pinhole models: OpenCV order k1, k2, p1, p2, k3, ...; fisheye4: k1..k4; double_sphere: xi, alpha)",
                dist.len(),
                model.name(),
                model.dist_len()
            )));
        }
        check_finite(dist, "dist")?;
        let mut params = [0.0; NUM_PARAMETERS];
        params[..5].copy_from_slice(&[k.fx, k.fy, k.cx, k.cy, k.skew]);
        for (i, (v, slot)) in dist.iter().zip(model.dist_slots()).enumerate() {
            if !model.estimates(i) && *v != 0.0 {
                return Err(Error::invalid(format!(
                    "dist[{i}] = {v} but model {:?} has no coefficient {}; set it to 0 or choose a larger model",
                    model.name(),
                    PARAMETER_NAMES[*slot]
                )));
            }
            params[*slot] = *v;
        }
        Ok(Camera { model, params })
    }

    /// The pinhole intrinsics.
    pub fn intrinsics(&self) -> Intrinsics {
        let p = &self.params;
        Intrinsics { fx: p[0], fy: p[1], cx: p[2], cy: p[3], skew: p[4] }
    }

    /// The pinhole distortion coefficients, all 12, OpenCV order.
    pub fn coefficients(&self) -> [f64; NUM_COEFFICIENTS] {
        let mut c = [0.0; NUM_COEFFICIENTS];
        c.copy_from_slice(&self.params[5..5 + NUM_COEFFICIENTS]);
        c
    }

    /// The `dist` vector of the model (OpenCV order for the pinhole models).
    pub fn dist(&self) -> Vec<f64> {
        self.model.dist_slots().iter().map(|s| self.params[*s]).collect()
    }

    fn fisheye_k(&self) -> [f64; 4] {
        let p = &self.params;
        [p[5], p[6], p[9], p[10]]
    }

    /// The normalised point of `p` (module docs), `None` outside the valid region.
    #[inline]
    fn normalize(&self, p: &Vector3<f64>) -> Option<[f64; 2]> {
        match self.model {
            DistortionModel::Fisheye4 => fisheye::project(&self.fisheye_k(), [p.x, p.y, p.z]).map(|r| r.0),
            DistortionModel::DoubleSphere => {
                double_sphere::project(self.params[17], self.params[18], [p.x, p.y, p.z]).map(|r| r.0)
            }
            _ => {
                if !(p.z > 0.0) {
                    return None;
                }
                Some(distort(&self.coefficients(), p.x / p.z, p.y / p.z))
            }
        }
    }

    #[inline]
    fn normalize_with_jacobian(&self, p: &Vector3<f64>) -> Option<Normalized> {
        let mut d_params = [[0.0; NUM_PARAMETERS]; 2];
        match self.model {
            DistortionModel::Fisheye4 => {
                let (m, d_point, d_k) = fisheye::project(&self.fisheye_k(), [p.x, p.y, p.z])?;
                for (j, slot) in [5usize, 6, 9, 10].iter().enumerate() {
                    d_params[0][*slot] = d_k[0][j];
                    d_params[1][*slot] = d_k[1][j];
                }
                Some(Normalized { m, d_point, d_params })
            }
            DistortionModel::DoubleSphere => {
                let (m, d_point, d) = double_sphere::project(self.params[17], self.params[18], [p.x, p.y, p.z])?;
                for r in 0..2 {
                    d_params[r][17] = d[r][0];
                    d_params[r][18] = d[r][1];
                }
                Some(Normalized { m, d_point, d_params })
            }
            _ => {
                if !(p.z > 0.0) {
                    return None;
                }
                let iz = 1.0 / p.z;
                let (x, y) = (p.x * iz, p.y * iz);
                let d = distort_with_jacobian(&self.coefficients(), x, y);
                for r in 0..2 {
                    d_params[r][5..5 + NUM_COEFFICIENTS].copy_from_slice(&d.d_coeffs[r]);
                }
                // d(x,y)/dP = [[1/Z, 0, -x/Z], [0, 1/Z, -y/Z]]
                let mut d_point = [[0.0; 3]; 2];
                for r in 0..2 {
                    let [a, b] = d.d_point[r];
                    d_point[r] = [a * iz, b * iz, -(a * x + b * y) * iz];
                }
                Some(Normalized { m: d.point, d_point, d_params })
            }
        }
    }

    /// Pixel of a camera point, `None` outside the model's valid region
    /// (for the pinhole models: not in front, `Z <= 0`).
    #[inline]
    pub fn project(&self, p: &Vector3<f64>) -> Option<[f64; 2]> {
        let [x, y] = self.normalize(p)?;
        Some(self.intrinsics().to_pixel(x, y))
    }

    /// [`project`](Camera::project) with the Jacobians.
    #[inline]
    pub fn project_with_jacobian(&self, p: &Vector3<f64>) -> Option<Projected> {
        let k = self.intrinsics();
        let n = self.normalize_with_jacobian(p)?;
        let [xd, yd] = n.m;
        let mut d_params = [[0.0; NUM_PARAMETERS]; 2];
        d_params[0][0] = xd;
        d_params[0][2] = 1.0;
        d_params[0][4] = yd;
        d_params[1][1] = yd;
        d_params[1][3] = 1.0;
        for j in 5..NUM_PARAMETERS {
            d_params[0][j] = k.fx * n.d_params[0][j] + k.skew * n.d_params[1][j];
            d_params[1][j] = k.fy * n.d_params[1][j];
        }
        let mut d_point = [[0.0; 3]; 2];
        for c in 0..3 {
            d_point[0][c] = k.fx * n.d_point[0][c] + k.skew * n.d_point[1][c];
            d_point[1][c] = k.fy * n.d_point[1][c];
        }
        Some(Projected { pixel: k.to_pixel(xd, yd), d_params, d_point })
    }

    /// The viewing direction of a pixel: `(x, y, 1)` for the pinhole models
    /// (undistorted normalised coordinates), a unit vector for the fisheye
    /// models (which see beyond 90 degrees); `None` outside the valid region.
    pub fn unproject_ray(&self, uv: [f64; 2]) -> Option<Vector3<f64>> {
        let m = self.intrinsics().from_pixel(uv[0], uv[1]);
        match self.model {
            DistortionModel::Fisheye4 => fisheye::unproject(&self.fisheye_k(), m).map(Vector3::from),
            DistortionModel::DoubleSphere => {
                double_sphere::unproject(self.params[17], self.params[18], m).map(Vector3::from)
            }
            _ => {
                let [x, y] = undistort(&self.coefficients(), m[0], m[1])?;
                Some(Vector3::new(x, y, 1.0))
            }
        }
    }

    /// The ray `(x, y, 1)` of a pixel (undistorted normalised coordinates),
    /// `None` outside the model's valid region (see
    /// [`undistort`]) or, for the fisheye
    /// models, beyond 90 degrees from the axis.
    pub fn unproject(&self, uv: [f64; 2]) -> Option<Vector3<f64>> {
        let r = self.unproject_ray(uv)?;
        if !(r.z > 1e-12 * r.norm()) {
            return None;
        }
        Some(r / r.z)
    }

    /// Pixel of a board point seen at `pose`.
    pub fn project_board_point(&self, pose: &Pose, x: &Vector3<f64>) -> Option<[f64; 2]> {
        self.project(&pose.transform(x))
    }

    /// The point of the plane `Z = 0` of the board at `pose` seen at pixel
    /// `uv` (board coordinates), `None` if the ray misses the plane in front
    /// of the camera, runs along it, or the camera lies in it (both to
    /// `1e-12` relative: rounding decides those).
    pub fn back_project_to_plane(&self, pose: &Pose, uv: [f64; 2]) -> Option<Vector3<f64>> {
        let ray = self.unproject_ray(uv)?;
        let rt = pose.rotation().transpose();
        // Camera centre and ray direction in board coordinates.
        let centre = -(rt * pose.tvec);
        let dir = rt * ray;
        if dir.z.abs() <= 1e-12 * dir.norm() || centre.z.abs() <= 1e-12 * centre.norm() {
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
