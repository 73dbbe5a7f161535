//! Poses `[R | t]`: the lecture's extrinsic matrix `M2`.
//!
//! # Model
//!
//! A pose maps board (world) coordinates to camera coordinates,
//!
//! ```text
//! X_cam = R X_board + t,    M2 = [R | t] = [R11 R12 R13 T_X]
//!                                          [R21 R22 R23 T_Y]
//!                                          [R31 R32 R33 T_Z]
//! ```
//!
//! (the lecture's translation column and third row corrected). `R` is kept
//! as a Rodrigues vector `r` ([`crate::rotation::rodrigues`]).
//! Composition: `(a * b)(X) = a(b(X))`, so `R = R_a R_b`, `t = R_a t_b +
//! t_a`; inverse: `R^T`, `-R^T t`.

use nalgebra::{Matrix3, Vector3};

use crate::rotation::{rodrigues, rodrigues_with_jacobian, rotation_to_rodrigues};

/// A rigid transform from board to camera coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Rodrigues vector of `R`.
    pub rvec: Vector3<f64>,
    /// Translation `t`.
    pub tvec: Vector3<f64>,
}

impl Pose {
    /// A pose from a Rodrigues vector and a translation.
    pub fn new(rvec: [f64; 3], tvec: [f64; 3]) -> Pose {
        Pose { rvec: Vector3::from(rvec), tvec: Vector3::from(tvec) }
    }

    /// A pose from a rotation matrix and a translation.
    pub fn from_rotation(rotation: &Matrix3<f64>, tvec: Vector3<f64>) -> Pose {
        Pose { rvec: rotation_to_rodrigues(rotation), tvec }
    }

    /// The rotation matrix `R`.
    pub fn rotation(&self) -> Matrix3<f64> {
        rodrigues(&self.rvec)
    }

    /// `X_cam = R X + t`.
    pub fn transform(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.rotation() * x + self.tvec
    }

    /// `a * b`: first `b`, then `a`.
    pub fn compose(&self, b: &Pose) -> Pose {
        let ra = self.rotation();
        Pose::from_rotation(&(ra * b.rotation()), ra * b.tvec + self.tvec)
    }

    /// The inverse pose, camera to board.
    pub fn inverse(&self) -> Pose {
        let rt = self.rotation().transpose();
        Pose::from_rotation(&rt, -(rt * self.tvec))
    }
}

/// A pose prepared for many points: `R` and `dR/dr`.
#[derive(Clone, Copy, Debug)]
pub struct PreparedPose {
    /// `R`.
    pub rotation: Matrix3<f64>,
    /// `dR/dr_m`, m = 0..3.
    pub drotation: [Matrix3<f64>; 3],
    /// `t`.
    pub tvec: Vector3<f64>,
}

impl PreparedPose {
    /// Computes `R` and its Jacobian once.
    pub fn new(pose: &Pose) -> PreparedPose {
        let (rotation, drotation) = rodrigues_with_jacobian(&pose.rvec);
        PreparedPose { rotation, drotation, tvec: pose.tvec }
    }

    /// `X_cam = R X + t` and `d X_cam / d (r, t)` (3 x 6: columns
    /// `dR/dr_m X`, then the identity).
    #[inline]
    pub fn transform_with_jacobian(&self, x: &Vector3<f64>) -> (Vector3<f64>, [[f64; 6]; 3]) {
        let xc = self.rotation * x + self.tvec;
        let mut jac = [[0.0; 6]; 3];
        for m in 0..3 {
            let col = self.drotation[m] * x;
            for row in 0..3 {
                jac[row][m] = col[row];
            }
        }
        for row in 0..3 {
            jac[row][3 + row] = 1.0;
        }
        (xc, jac)
    }
}
