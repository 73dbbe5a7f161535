//! Repeats one calibration for profiling (`perf record`, `perf stat`):
//! `cargo run --release -p camcal-calib --example profile_calibrate -- [views] [repeats]`.

#[path = "../tests/common/mod.rs"]
mod common;

use camcal_calib::{calibrate, Options};
use camcal_geom::DistortionModel;

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(20);
    let repeats: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(200);
    let camera = common::true_camera(DistortionModel::Brown5);
    let views = common::views(&camera, &common::poses(n, 7), 0.3, 11);
    let options = Options::new(DistortionModel::Brown5);
    let start = std::time::Instant::now();
    let mut last = None;
    for _ in 0..repeats.max(1) {
        last = Some(calibrate(&views, [640.0, 480.0], &options).expect("calibrates"));
    }
    let each = start.elapsed().as_secs_f64() / repeats.max(1) as f64;
    if let Some(c) = last {
        println!("{n} views: {:.3} ms a calibration, {} iterations, {:?}", each * 1e3, c.iterations, c.stop_reason);
    }
}
