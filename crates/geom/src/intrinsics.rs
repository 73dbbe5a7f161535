//! The intrinsic matrix and the pixel <-> image-plane coordinates.
//!
//! # Model
//!
//! A point `(x, y)` of the image plane (metric, e.g. mm, origin at the
//! principal point, axes along the pixel rows and columns) has pixel
//! coordinates
//!
//! ```text
//! u = x / dx + c,    v = y / dy + d
//! ```
//!
//! with pixel pitch `dx, dy` and principal point `(c, d)` in pixels. A camera
//! point `(X, Y, Z)` reaches the image plane at `x = f X / Z, y = f Y / Z`
//! (similar triangles, focal length `f`), so
//!
//! ```text
//! s [u v 1]^T = K [X Y Z]^T,   K = [f/dx  gamma  c]
//!                                  [0     f/dy   d]
//!                                  [0     0      1]
//! ```
//!
//! (the lecture's `M1`, with its second diagonal entry corrected to `f/dy`
//! and Zhang's skew `gamma` added). camcal writes `fx = f/dx`, `fy = f/dy`,
//! `cx = c`, `cy = d`, `skew = gamma`.
//!
//! Pixel convention (OpenCV's): `(0, 0)` is the centre of the top-left
//! pixel, `u` grows to the right, `v` down.

use nalgebra::Matrix3;

use crate::error::{check_finite, Error, Result};

/// The five pinhole intrinsics, in pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics {
    /// Focal length in pixel widths, `f / dx`.
    pub fx: f64,
    /// Focal length in pixel heights, `f / dy`.
    pub fy: f64,
    /// Principal point, horizontal.
    pub cx: f64,
    /// Principal point, vertical.
    pub cy: f64,
    /// Skew `gamma` (zero for rectangular pixels).
    pub skew: f64,
}

impl Intrinsics {
    /// `fx = f/dx, fy = f/dy` from a focal length and pixel pitch in the same
    /// unit (e.g. mm), the principal point `(c, d)` and skew in pixels.
    pub fn from_physical(
        focal_length: f64,
        pixel_pitch: [f64; 2],
        principal_point: [f64; 2],
        skew: f64,
    ) -> Result<Intrinsics> {
        check_finite(&[focal_length, pixel_pitch[0], pixel_pitch[1]], "focal_length/pixel_pitch")?;
        check_finite(&[principal_point[0], principal_point[1], skew], "principal_point/skew")?;
        if focal_length <= 0.0 || pixel_pitch[0] <= 0.0 || pixel_pitch[1] <= 0.0 {
            return Err(Error::invalid(format!(
                "focal_length ({focal_length}) and pixel_pitch ({}, {}) must be positive",
                pixel_pitch[0], pixel_pitch[1]
            )));
        }
        Ok(Intrinsics {
            fx: focal_length / pixel_pitch[0],
            fy: focal_length / pixel_pitch[1],
            cx: principal_point[0],
            cy: principal_point[1],
            skew,
        })
    }

    /// The focal length `f = fx dx` in the unit of `pixel_width`, and the
    /// pixel height `dy = f / fy` this implies (the inverse of
    /// [`from_physical`](Intrinsics::from_physical), given one pitch).
    pub fn to_physical(&self, pixel_width: f64) -> Result<(f64, f64)> {
        if !(pixel_width > 0.0) || !pixel_width.is_finite() {
            return Err(Error::invalid(format!("pixel_width must be positive and finite, got {pixel_width}")));
        }
        let f = self.fx * pixel_width;
        Ok((f, f / self.fy))
    }

    /// The matrix `K = [[fx, skew, cx], [0, fy, cy], [0, 0, 1]]`.
    pub fn matrix(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx, self.skew, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }

    /// Reads `K`; it must be upper triangular with `K33 = 1` and positive
    /// focal lengths.
    pub fn from_matrix(k: &Matrix3<f64>) -> Result<Intrinsics> {
        Intrinsics::from_named_matrix(k, "K")
    }

    /// [`from_matrix`](Intrinsics::from_matrix), naming the argument `name`
    /// in errors.
    pub fn from_named_matrix(k: &Matrix3<f64>, name: &str) -> Result<Intrinsics> {
        check_finite(k.as_slice(), name)?;
        let lower = [k[(1, 0)], k[(2, 0)], k[(2, 1)]];
        if lower.iter().any(|v| *v != 0.0) || (k[(2, 2)] - 1.0).abs() > 1e-12 {
            return Err(Error::invalid(format!(
                "{name} must be [[fx, skew, cx], [0, fy, cy], [0, 0, 1]]: zeros below the diagonal and {name}[2,2] = 1"
            )));
        }
        if k[(0, 0)] <= 0.0 || k[(1, 1)] <= 0.0 {
            return Err(Error::invalid(format!(
                "{name} has non-positive focal lengths fx = {}, fy = {}; they must be positive",
                k[(0, 0)],
                k[(1, 1)]
            )));
        }
        Ok(Intrinsics { fx: k[(0, 0)], fy: k[(1, 1)], cx: k[(0, 2)], cy: k[(1, 2)], skew: k[(0, 1)] })
    }

    /// Pixel of a normalised (distorted) image point `(x, y) = (X/Z, Y/Z)`:
    /// `u = fx x + skew y + cx`, `v = fy y + cy`.
    #[inline]
    pub fn to_pixel(&self, x: f64, y: f64) -> [f64; 2] {
        [self.fx * x + self.skew * y + self.cx, self.fy * y + self.cy]
    }

    /// The normalised image point of a pixel, the inverse of
    /// [`to_pixel`](Intrinsics::to_pixel).
    #[inline]
    pub fn from_pixel(&self, u: f64, v: f64) -> [f64; 2] {
        let y = (v - self.cy) / self.fy;
        [(u - self.cx - self.skew * y) / self.fx, y]
    }
}

/// Image-plane point of a pixel: `x = (u - c) dx`, `y = (v - d) dy`.
pub fn pixel_to_image_plane(uv: [f64; 2], pixel_pitch: [f64; 2], principal_point: [f64; 2]) -> [f64; 2] {
    [(uv[0] - principal_point[0]) * pixel_pitch[0], (uv[1] - principal_point[1]) * pixel_pitch[1]]
}

/// Pixel of an image-plane point: `u = x/dx + c`, `v = y/dy + d`.
pub fn image_plane_to_pixel(xy: [f64; 2], pixel_pitch: [f64; 2], principal_point: [f64; 2]) -> [f64; 2] {
    [xy[0] / pixel_pitch[0] + principal_point[0], xy[1] / pixel_pitch[1] + principal_point[1]]
}
