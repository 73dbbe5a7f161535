//! Invalid input gives errors (never panics); degenerate images give
//! `Ok(None)`.

use camcal_detect::{detect_chessboard, DetectOptions, ErrorKind, GrayImage};

#[test]
fn image_construction_errors() {
    let px = vec![0u8; 100];
    let e = GrayImage::new(&px, 0, 10, 10).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::InvalidInput);
    assert!(e.to_string().contains("empty"), "{e}");
    let e = GrayImage::new(&px, 10, 0, 10).unwrap_err();
    assert!(e.to_string().contains("empty"), "{e}");
    let e = GrayImage::new(&px, 10, 10, 9).unwrap_err();
    assert!(e.to_string().contains("stride"), "{e}");
    let e = GrayImage::new(&px, 10, 11, 10).unwrap_err();
    assert!(e.to_string().contains("too short"), "{e}");
    let e = GrayImage::new(&px, usize::MAX, 3, usize::MAX).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::InvalidInput);
    // The last row need not be padded to the stride.
    assert!(GrayImage::new(&px, 10, 10, 10).is_ok());
    assert!(GrayImage::new(&px[..98], 8, 10, 10).is_ok());
}

#[test]
fn pattern_errors() {
    let px = vec![128u8; 64 * 48];
    let img = GrayImage::new(&px, 64, 48, 64).unwrap();
    let o = DetectOptions::default();
    for p in [(1, 5), (5, 1), (0, 0), (1, 1)] {
        let e = detect_chessboard(&img, p, &o).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::InvalidInput);
        assert!(e.to_string().contains("pattern"), "{e}");
    }
    // 2-pixel squares: 31 x 23 inner corners fit at most.
    let e = detect_chessboard(&img, (40, 5), &o).unwrap_err();
    assert!(e.to_string().contains("cannot fit"), "{e}");
    let e = detect_chessboard(&img, (30, 30), &o).unwrap_err();
    assert!(e.to_string().contains("cannot fit"), "{e}");
    assert_eq!(detect_chessboard(&img, (usize::MAX, 3), &o).unwrap_err().kind(), ErrorKind::InvalidInput);
    assert!(detect_chessboard(&img, (9, 6), &o).unwrap().is_none());
}

#[test]
fn tiny_images_have_no_board() {
    let px = vec![0u8; 64];
    for (w, h) in [(1, 1), (2, 7), (7, 7), (1, 64), (64, 1)] {
        let img = GrayImage::new(&px, w, h, w).unwrap();
        assert!(detect_chessboard(&img, (9, 6), &DetectOptions::default()).unwrap().is_none());
    }
}

#[test]
fn extreme_aspect_ratios() {
    for (w, h) in [(8, 100_000), (100_000, 8), (9, 70_000), (3000, 9)] {
        let px: Vec<u8> = (0..w * h).map(|i| (i * 7919 % 251) as u8).collect();
        let img = GrayImage::new(&px, w, h, w).unwrap();
        let r = detect_chessboard(&img, (2, 2), &DetectOptions::default());
        assert!(matches!(r, Ok(None) | Err(_)));
    }
}

#[test]
fn extreme_options_do_not_panic() {
    let (w, h) = (120, 90);
    let px: Vec<u8> = (0..w * h).map(|i| if ((i % w) / 15 + (i / w) / 15) % 2 == 0 { 30 } else { 220 }).collect();
    let img = GrayImage::new(&px, w, h, w).unwrap();
    for o in [
        DetectOptions { blur_sigma: f32::INFINITY, ..DetectOptions::default() },
        DetectOptions { blur_sigma: f32::NAN, min_contrast: f32::NAN, ..DetectOptions::default() },
        DetectOptions { blur_sigma: 1e30, max_refine_window: usize::MAX, ..DetectOptions::default() },
        DetectOptions { max_working_size: 0, coarse_working_size: 0, ..DetectOptions::default() },
        DetectOptions { max_working_size: usize::MAX, coarse_working_size: usize::MAX, ..DetectOptions::default() },
        DetectOptions { min_contrast: -5.0, blur_sigma: -1.0, max_refine_window: 0, ..DetectOptions::default() },
        DetectOptions { try_finer_level: false, allow_partial: true, ..DetectOptions::default() },
    ] {
        let _ = detect_chessboard(&img, (7, 5), &o);
    }
}
