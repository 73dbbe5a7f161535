//! Times 4000x3000 renders: `cargo run --release -p camcal-synth --example render_bench`.

use camcal_synth::*;
use std::time::Instant;

fn main() -> Result<(), Error> {
    let (w, h) = (4000, 3000);
    let board = Board::new(11, 8, 30.0);
    let cam = Pinhole { fx: 3200.0, fy: 3200.0, cx: 1999.5, cy: 1499.5, skew: 0.0 };
    let (rvec, t) = PoseSampler::new(5).random_pose(&board, w, h, &|p| cam.project(p), 40.0, (450.0, 600.0), 50.0)?;
    let map = cam.plane_map(rvec, t)?;
    println!("threads: {}", rayon::current_num_threads());
    let cases = [
        ("ss4 clean", RenderOptions { supersample: 4, ..RenderOptions::default() }),
        ("ss8 clean", RenderOptions { supersample: 8, ..RenderOptions::default() }),
        (
            "ss4 blur1 noise2 gradient texture",
            RenderOptions {
                supersample: 4,
                blur_sigma: 1.0,
                noise_sigma: 2.0,
                gradient: 0.3,
                background: Background::Texture,
                ..RenderOptions::default()
            },
        ),
    ];
    for (name, o) in cases {
        let mut best = f64::MAX;
        for _ in 0..3 {
            let t0 = Instant::now();
            let img = render(&board, w, h, &|u, v| map.map(u, v), &o)?;
            best = best.min(t0.elapsed().as_secs_f64());
            std::hint::black_box(img);
        }
        println!("{:40} {:.3} s (best of 3)", name, best);
    }
    Ok(())
}
