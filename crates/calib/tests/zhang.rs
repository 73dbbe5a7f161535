//! Zhang's own data (MSR-TR-98-71): the published table, reproduced.

use std::path::PathBuf;

use camcal_calib::{calibrate, Options, View};
use camcal_geom::DistortionModel;
use nalgebra::Vector3;

fn data_dir() -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/zhang");
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!("skipping: {} not found (shared data lives beside the checkout)", dir.display());
        None
    }
}

fn points(path: &PathBuf) -> Vec<[f64; 2]> {
    let text = std::fs::read_to_string(path).unwrap();
    let v: Vec<f64> = text.split_whitespace().map(|t| t.parse().unwrap()).collect();
    v.chunks(2).map(|c| [c[0], c[1]]).collect()
}

fn views(dir: &PathBuf) -> Vec<View> {
    let model: Vec<Vector3<f64>> =
        points(&dir.join("Model.txt")).iter().map(|p| Vector3::new(p[0], p[1], 0.0)).collect();
    (1..=5).map(|i| View { object: model.clone(), image: points(&dir.join(format!("data{i}.txt"))) }).collect()
}

fn check(params: &[f64], want: [f64; 5]) {
    // alpha, gamma, beta, u0, v0 as Zhang orders them.
    let got = [params[0], params[4], params[1], params[2], params[3]];
    for (k, (g, w)) in got.iter().zip(want).enumerate() {
        let tol = if k == 1 { 1e-4 } else { 0.01 };
        assert!((g - w).abs() <= tol, "entry {k}: {g} vs published {w}");
    }
}

#[test]
fn zhang_with_radial_distortion_reproduces_the_published_table() {
    let Some(dir) = data_dir() else { return };
    let v = views(&dir);
    let mut o = Options::new(DistortionModel::Radial3).fix("k3", 0.0).unwrap();
    o.estimate_skew = true;
    let r = calibrate(&v, [640.0, 480.0], &o).unwrap();
    check(&r.camera.params, [832.50, 0.204494, 832.53, 303.959, 206.585]);
    assert!((r.camera.params[5] - -0.228601).abs() <= 1e-5, "k1 {}", r.camera.params[5]);
    assert!((r.camera.params[6] - 0.190353).abs() <= 1e-5, "k2 {}", r.camera.params[6]);
    assert!((r.rms - 0.336).abs() < 0.001, "rms {}", r.rms);
}

#[test]
fn zhang_without_distortion_reproduces_the_published_table() {
    let Some(dir) = data_dir() else { return };
    let v = views(&dir);
    let mut o = Options::new(DistortionModel::None);
    o.estimate_skew = true;
    let r = calibrate(&v, [640.0, 480.0], &o).unwrap();
    check(&r.camera.params, [867.307, 0.05411, 867.194, 299.159, 218.676]);
}
