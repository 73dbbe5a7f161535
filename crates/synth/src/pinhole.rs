//! A reference ideal pinhole (no distortion) for tests and examples: the
//! projection and its exact inverse onto the board plane. It is not
//! camcal's camera model (that lives in camcal-geom); it only spares tests
//! of this crate and its users a dependency.

use crate::error::Error;
use crate::pose::{rotation_matrix, Mat3};

/// An ideal pinhole, `K = [[fx, skew, cx], [0, fy, cy], [0, 0, 1]]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pinhole {
    /// Focal length along `u`, px.
    pub fx: f64,
    /// Focal length along `v`, px.
    pub fy: f64,
    /// Principal point `u`, px (pixel (0, 0) is the centre of the top-left pixel).
    pub cx: f64,
    /// Principal point `v`, px.
    pub cy: f64,
    /// Skew, px.
    pub skew: f64,
}

impl Pinhole {
    /// `[u, v] = [fx x / z + skew y / z + cx, fy y / z + cy]` for `z > 0`,
    /// `None` otherwise.
    pub fn project(&self, p: [f64; 3]) -> Option<[f64; 2]> {
        if p[2].is_nan() || p[2] <= 0.0 {
            return None;
        }
        let (x, y) = (p[0] / p[2], p[1] / p[2]);
        Some([self.fx * x + self.skew * y + self.cx, self.fy * y + self.cy])
    }

    /// The map from image points to board-plane points for board pose
    /// `(rvec, t)`: the inverse of the homography `H = K [r1 r2 t]`.
    /// For pixel `(u, v)`, `p = H^-1 [u, v, 1]^T`, `(X, Y) = (p1 / p3,
    /// p2 / p3)`; since `[r1 r2 t] p = K^-1 [u, v, 1]^T` has `Z_cam = 1`, the
    /// hit point has `Z_cam = 1 / p3`, so the ray misses (hits behind the
    /// camera) iff `p3 <= 0`.
    ///
    /// # Errors
    ///
    /// [`crate::ErrorKind::InvalidInput`] if `K` or `H` is singular (the
    /// plane contains the camera centre) or non-finite.
    pub fn plane_map(&self, rvec: [f64; 3], t: [f64; 3]) -> Result<PlaneMap, Error> {
        let r = rotation_matrix(rvec);
        let k: Mat3 = [[self.fx, self.skew, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]];
        let a: Mat3 = [[r[0][0], r[0][1], t[0]], [r[1][0], r[1][1], t[1]], [r[2][0], r[2][1], t[2]]];
        let mut h = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                h[i][j] = (0..3).map(|l| k[i][l] * a[l][j]).sum();
            }
        }
        let hinv = invert(&h).ok_or_else(|| {
            Error::invalid(
                "the board plane homography K [r1 r2 t] is singular or not finite (plane through the camera centre?)",
            )
        })?;
        Ok(PlaneMap { hinv })
    }
}

/// Image -> board-plane map of an ideal pinhole (see [`Pinhole::plane_map`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaneMap {
    hinv: Mat3,
}

impl PlaneMap {
    /// The board point `(X, Y)` seen at image point `(u, v)`, or `None`
    /// behind the camera.
    #[inline]
    pub fn map(&self, u: f64, v: f64) -> Option<(f64, f64)> {
        let h = &self.hinv;
        let p0 = h[0][0] * u + h[0][1] * v + h[0][2];
        let p1 = h[1][0] * u + h[1][1] * v + h[1][2];
        let p2 = h[2][0] * u + h[2][1] * v + h[2][2];
        if p2 > 0.0 {
            Some((p0 / p2, p1 / p2))
        } else {
            None
        }
    }
}

#[allow(clippy::needless_range_loop)]
fn invert(m: &Mat3) -> Option<Mat3> {
    let c = |i: usize, j: usize| {
        let (i1, i2) = ((i + 1) % 3, (i + 2) % 3);
        let (j1, j2) = ((j + 1) % 3, (j + 2) % 3);
        m[i1][j1] * m[i2][j2] - m[i1][j2] * m[i2][j1]
    };
    let det = m[0][0] * c(0, 0) + m[0][1] * c(0, 1) + m[0][2] * c(0, 2);
    let norm: f64 = m.iter().flatten().map(|x| x * x).sum::<f64>().sqrt();
    if !det.is_finite() || det.abs() <= 1e-14 * norm * norm * norm || norm.is_nan() {
        return None;
    }
    let mut out = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            out[i][j] = c(j, i) / det;
        }
    }
    Some(out)
}
