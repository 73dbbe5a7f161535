//! Times `detect_chessboard` on binary PGM files, one thread: per group of
//! files (the name up to its last `_`), the median over files of the
//! minimum over repetitions (thread CPU time), and how many boards were found.
//!
//! `cargo run --release --example time_sets -- [--reps N] [--pattern CxR] FILES...`

use camcal_detect::{detect_chessboard, DetectOptions, GrayImage};
use std::collections::BTreeMap;

/// `struct timespec` of the C library.
#[repr(C)]
struct Timespec {
    sec: i64,
    nsec: i64,
}

extern "C" {
    fn clock_gettime(clock: i32, ts: *mut Timespec) -> i32;
}

/// CPU time of the calling thread in seconds (less disturbed by other jobs
/// than wall time).
fn thread_time() -> f64 {
    const CLOCK_THREAD_CPUTIME_ID: i32 = 3;
    let mut ts = Timespec { sec: 0, nsec: 0 };
    // SAFETY: `ts` is a valid, writable timespec.
    unsafe { clock_gettime(CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.sec as f64 + ts.nsec as f64 * 1e-9
}

/// Reads a binary (P5) 8-bit PGM file: (pixels, width, height).
fn read_pgm(path: &str) -> Option<(Vec<u8>, usize, usize)> {
    let b = std::fs::read(path).ok()?;
    let mut fields = Vec::new();
    let mut i = 0;
    while fields.len() < 4 && i < b.len() {
        while i < b.len() && b[i].is_ascii_whitespace() {
            i += 1;
        }
        if i < b.len() && b[i] == b'#' {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
            continue;
        }
        let s = i;
        while i < b.len() && !b[i].is_ascii_whitespace() {
            i += 1;
        }
        fields.push(String::from_utf8_lossy(&b[s..i]).to_string());
    }
    if fields.len() < 4 || fields[0] != "P5" {
        return None;
    }
    let (w, h): (usize, usize) = (fields[1].parse().ok()?, fields[2].parse().ok()?);
    let data = b.get(i + 1..i + 1 + w * h)?.to_vec();
    Some((data, w, h))
}

fn main() {
    let mut reps = 5;
    let mut pattern = (9, 6);
    let mut files = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--reps" => reps = args.next().and_then(|s| s.parse().ok()).unwrap_or(reps),
            "--pattern" => {
                let s = args.next().unwrap_or_default();
                let mut it = s.split('x').filter_map(|t| t.parse().ok());
                pattern = (it.next().unwrap_or(9), it.next().unwrap_or(6));
            }
            _ => files.push(a),
        }
    }
    let opts = DetectOptions::default();
    let mut groups: BTreeMap<String, (Vec<f64>, usize)> = BTreeMap::new();
    for f in &files {
        let Some((data, w, h)) = read_pgm(f) else {
            eprintln!("cannot read {f}");
            continue;
        };
        let img = GrayImage::new(&data, w, h, w).expect("image");
        let mut best = f64::INFINITY;
        let mut found = false;
        let mut last = None;
        for _ in 0..reps {
            let t = thread_time();
            let d = detect_chessboard(&img, pattern, &opts).expect("detect");
            best = best.min(thread_time() - t);
            found = d.as_ref().is_some_and(|d| d.complete);
            last = d;
        }
        if std::env::var_os("DUMP").is_some() {
            match &last {
                None => println!("{f} none"),
                Some(d) => {
                    let c: Vec<String> = d
                        .corners
                        .iter()
                        .zip(&d.ids)
                        .map(|(p, i)| format!("{},{}:{:.6},{:.6}", i[0], i[1], p[0], p[1]))
                        .collect();
                    println!("{f} {} {}", d.complete, c.join(" "));
                }
            }
        }
        let name = std::path::Path::new(f).file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
        let key = name.rsplit_once('_').map(|(a, _)| a.to_string()).unwrap_or(name.clone());
        if std::env::var_os("VERBOSE").is_some() {
            println!("{name}: {:.3} ms found {found}", best * 1e3);
        }
        let g = groups.entry(key).or_default();
        g.0.push(best);
        g.1 += found as usize;
    }
    for (k, (mut t, n)) in groups {
        t.sort_by(f64::total_cmp);
        let med = if t.len() % 2 == 1 { t[t.len() / 2] } else { 0.5 * (t[t.len() / 2 - 1] + t[t.len() / 2]) };
        println!(
            "{k:>14}: median {:8.3} ms  min {:8.3}  max {:8.3}  found {n}/{}",
            med * 1e3,
            t[0] * 1e3,
            t[t.len() - 1] * 1e3,
            t.len()
        );
    }
}
