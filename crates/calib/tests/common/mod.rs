//! Synthetic views for the calibration tests.
#![allow(dead_code)]

use camcal_calib::View;
use camcal_geom::{Camera, DistortionModel, Intrinsics, Pose};
use nalgebra::Vector3;

/// splitmix64 with Box-Muller normals.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform(1e-300, 1.0);
        let u2 = self.uniform(0.0, 1.0);
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

pub fn board(cols: usize, rows: usize, square: f64) -> Vec<Vector3<f64>> {
    (0..rows).flat_map(|j| (0..cols).map(move |i| Vector3::new(i as f64 * square, j as f64 * square, 0.0))).collect()
}

pub fn true_coeffs(model: DistortionModel) -> Vec<f64> {
    match model {
        DistortionModel::Fisheye4 => return vec![0.021, -0.012, 0.0031, -0.0006],
        DistortionModel::DoubleSphere => return vec![-0.21, 0.61],
        _ => {}
    }
    let all = [-0.21, 0.07, 0.0011, -0.0007, -0.02, 0.05, -0.02, 0.01, 0.0012, -0.0004, 0.0009, 0.0003];
    (0..model.dist_len()).map(|i| if model.estimates(i) { all[i] } else { 0.0 }).collect()
}

pub fn true_camera(model: DistortionModel) -> Camera {
    let k = Intrinsics { fx: 812.5, fy: 808.25, cx: 318.4, cy: 243.7, skew: 0.0 };
    Camera::new(model, &k, &true_coeffs(model)).unwrap()
}

/// Views of a 9x6 board (30 mm) from varied tilts, covering the image.
pub fn poses(n: usize, seed: u64) -> Vec<Pose> {
    poses_at(n, seed, 1.0)
}

/// Like [`poses`], with distances scaled by `scale` (closer boards fill a
/// wide-angle view).
pub fn poses_at(n: usize, seed: u64, scale: f64) -> Vec<Pose> {
    let mut rng = Rng(seed);
    (0..n)
        .map(|_| {
            let r = [rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6), rng.uniform(-0.4, 0.4)];
            let z = rng.uniform(0.45, 0.7) * scale;
            let t = [
                rng.uniform(-0.17, -0.07) * scale.sqrt().max(0.75),
                rng.uniform(-0.12, -0.04) * scale.sqrt().max(0.75),
                z,
            ];
            Pose::new(r, t)
        })
        .collect()
}

pub fn views(camera: &Camera, poses: &[Pose], noise: f64, seed: u64) -> Vec<View> {
    let object = board(9, 6, 0.03);
    let mut rng = Rng(seed ^ 0xABCDEF);
    poses
        .iter()
        .map(|p| {
            let image = object
                .iter()
                .map(|x| {
                    let uv = camera.project_board_point(p, x).unwrap();
                    [uv[0] + noise * rng.normal(), uv[1] + noise * rng.normal()]
                })
                .collect();
            View { object: object.clone(), image }
        })
        .collect()
}
