//! Detection counts on the real photo sets in `../shared/data` (beside the
//! repository). Skipped, with a message, when the data is absent.

use camcal_detect::{detect_chessboards, DetectOptions, GrayImage};
use std::path::PathBuf;

fn data_dir() -> Option<PathBuf> {
    let d = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
    if d.is_dir() {
        Some(d)
    } else {
        println!("skipping: real data not found at {}", d.display());
        None
    }
}

fn count(set: &str, pattern: (usize, usize)) -> Option<(usize, usize)> {
    count_with(set, pattern, true)
}

fn count_with(set: &str, pattern: (usize, usize), right_pattern: bool) -> Option<(usize, usize)> {
    let dir = data_dir()?.join(set);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "jpg" || e == "png"))
        .collect();
    files.sort();
    let grays: Vec<image::GrayImage> = files.iter().map(|f| image::open(f).expect("decode").to_luma8()).collect();
    let imgs: Vec<GrayImage> = grays
        .iter()
        .map(|g| GrayImage::new(g.as_raw(), g.width() as usize, g.height() as usize, g.width() as usize).unwrap())
        .collect();
    let res = detect_chessboards(&imgs, pattern, &DetectOptions::default());
    let mut found = 0;
    for (f, r) in files.iter().zip(&res) {
        match r {
            Ok(Some(d)) => {
                assert!(d.complete);
                assert_eq!(d.corners.len(), pattern.0 * pattern.1);
                found += 1;
            }
            Ok(None) if right_pattern => println!("{set}: no board in {}", f.display()),
            Ok(None) => {}
            Err(e) => panic!("{}: {e}", f.display()),
        }
    }
    println!("{set}: {found}/{}", files.len());
    Some((found, files.len()))
}

#[test]
fn boofcv_sony_chess() {
    // 5 x 7 squares = 4 x 6 inner corners; the board lies with its long
    // side horizontal, so this also exercises the rotated-pattern case.
    if let Some((n, total)) = count("boofcv_sony_chess", (4, 6)) {
        assert_eq!((n, total), (13, 13));
    }
}

#[test]
fn gopro_wide() {
    if let Some((n, total)) = count("gopro_wide", (8, 6)) {
        assert_eq!(total, 36);
        assert!(n >= 35, "{n}/36");
    }
}

#[test]
fn wide_11x8() {
    if let Some((n, total)) = count("wide_11x8", (11, 8)) {
        assert_eq!(total, 20);
        assert!(n >= 18, "{n}/20");
    }
}

#[test]
fn wrong_patterns_are_not_reported() {
    // A board with one more (or fewer) inner corners than the pattern is a
    // different board: never a detection, also when the larger board's
    // extra line is hard to see (small or foreshortened squares).
    for (set, pattern) in [
        ("gopro_wide", (7, 6)),
        ("gopro_wide", (8, 5)),
        ("wide_11x8", (10, 8)),
        ("wide_11x8", (11, 7)),
        ("boofcv_sony_chess", (3, 6)),
        ("boofcv_sony_chess", (4, 5)),
    ] {
        if let Some((n, _)) = count_with(set, pattern, false) {
            assert_eq!(n, 0, "{set} as {pattern:?}");
        }
    }
}
