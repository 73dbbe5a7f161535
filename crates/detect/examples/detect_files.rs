//! Runs the detector on image files and prints one JSON line per file.
//!
//! `cargo run --release --example detect_files -- COLS ROWS [--partial] [--repeat N] FILES...`

use camcal_detect::{detect_chessboard, DetectOptions, GrayImage};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 3 {
        eprintln!("usage: detect_files COLS ROWS [--partial] [--repeat N] FILES...");
        std::process::exit(2);
    }
    let cols: usize = args[0].parse().expect("COLS");
    let rows: usize = args[1].parse().expect("ROWS");
    let mut opts = DetectOptions::default();
    let mut repeat = 1usize;
    let mut files = Vec::new();
    let mut i = 2;
    while i < args.len() {
        match args[i].as_str() {
            "--partial" => opts.allow_partial = true,
            "--coarse" => {
                i += 1;
                opts.coarse_working_size = args[i].parse().expect("N");
            }
            "--window" => {
                i += 1;
                opts.max_refine_window = args[i].parse().expect("N");
            }
            "--repeat" => {
                i += 1;
                repeat = args[i].parse().expect("N");
            }
            f => files.push(f.to_string()),
        }
        i += 1;
    }
    for f in files {
        let img = match image::open(&f) {
            Ok(im) => im.to_luma8(),
            Err(e) => {
                println!("{{\"file\":\"{f}\",\"error\":\"{e}\"}}");
                continue;
            }
        };
        let (w, h) = img.dimensions();
        let g = GrayImage::new(img.as_raw(), w as usize, h as usize, w as usize).expect("image");
        let mut times = Vec::new();
        let mut res = None;
        for _ in 0..repeat {
            let t = Instant::now();
            res = Some(detect_chessboard(&g, (cols, rows), &opts));
            times.push(t.elapsed().as_secs_f64() * 1e3);
        }
        times.sort_by(|a, b| a.total_cmp(b));
        let ms = times[0]; // the minimum: least disturbed by other load
        match res.expect("ran") {
            Err(e) => println!("{{\"file\":\"{f}\",\"ms\":{ms},\"error\":\"{e}\"}}"),
            Ok(None) => println!("{{\"file\":\"{f}\",\"ms\":{ms},\"found\":false}}"),
            Ok(Some(d)) => {
                let c: Vec<String> = d.corners.iter().map(|p| format!("[{:.4},{:.4}]", p[0], p[1])).collect();
                let ids: Vec<String> = d.ids.iter().map(|p| format!("[{},{}]", p[0], p[1])).collect();
                let q: Vec<String> = d.quality.iter().map(|q| format!("{q:.1}")).collect();
                println!(
                    "{{\"file\":\"{f}\",\"ms\":{ms},\"found\":true,\"complete\":{},\"corners\":[{}],\"ids\":[{}],\"quality\":[{}]}}",
                    d.complete,
                    c.join(","),
                    ids.join(","),
                    q.join(",")
                );
            }
        }
    }
}
