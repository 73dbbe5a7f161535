//! Renders one view to a PGM file and prints its ground-truth corners:
//! `cargo run --release -p camcal-synth --example write_pgm -- out.pgm [seed]`.
//! Prints `u v` per inner corner, row-major (camcal's pixel convention).

use camcal_synth::*;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args.next().unwrap_or_else(|| "board.pgm".into());
    let seed: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(1);
    let (w, h) = (1280, 960);
    let board = Board::new(9, 6, 25.0);
    let cam = Pinhole { fx: 1100.0, fy: 1100.0, cx: 639.5, cy: 479.5, skew: 0.0 };
    let (rvec, t) =
        PoseSampler::new(seed).random_pose(&board, w, h, &|p| cam.project(p), 45.0, (350.0, 700.0), 40.0)?;
    let map = cam.plane_map(rvec, t)?;
    let o = RenderOptions {
        supersample: 8,
        blur_sigma: 0.8,
        noise_sigma: 2.0,
        background: Background::Texture,
        seed,
        ..RenderOptions::default()
    };
    let img = render(&board, w, h, &|u, v| map.map(u, v), &o)?;
    let mut out = format!("P5\n{} {}\n255\n", w, h).into_bytes();
    out.extend_from_slice(&img);
    std::fs::write(&path, out)?;
    for x in board_corners(&board) {
        let p = cam.project(transform_point(rvec, t, x)).ok_or("corner behind camera")?;
        println!("{:.6} {:.6}", p[0], p[1]);
    }
    Ok(())
}
