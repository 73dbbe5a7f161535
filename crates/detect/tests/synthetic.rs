//! Rendered boards with exact ground truth: accuracy, order, robustness to
//! perspective, distortion, blur, noise, lighting; partial and wrong boards.

mod common;

use camcal_detect::{detect_chessboard, detect_chessboards, DetectOptions, Detection, GrayImage};
use common::{Rng, Scene};
use std::f64::consts::{FRAC_PI_2, PI};

fn detect(scene: &Scene, px: &[u8], pattern: (usize, usize), opts: &DetectOptions) -> Option<Detection> {
    let img = GrayImage::new(px, scene.w, scene.h, scene.w).unwrap();
    detect_chessboard(&img, pattern, opts).unwrap()
}

/// RMS and max error of a complete detection against the scene, assuming
/// ids equal the board's own corner indices.
fn errors(scene: &Scene, d: &Detection) -> (f64, f64) {
    let mut s = 0.0;
    let mut m: f64 = 0.0;
    for (p, id) in d.corners.iter().zip(&d.ids) {
        let t = scene.corner(id[0] as usize, id[1] as usize);
        let e = (p[0] - t[0]).hypot(p[1] - t[1]);
        s += e * e;
        m = m.max(e);
    }
    ((s / d.corners.len() as f64).sqrt(), m)
}

fn check_row_major(d: &Detection, cols: usize, rows: usize) {
    assert!(d.complete);
    assert_eq!(d.corners.len(), cols * rows);
    assert_eq!(d.quality.len(), cols * rows);
    for (k, id) in d.ids.iter().enumerate() {
        assert_eq!(*id, [(k % cols) as u32, (k / cols) as u32]);
    }
}

#[test]
fn accurate_and_ordered_under_rotation() {
    // (9, 6): exactly one dimension even, so the board's colours fix the
    // origin: ids must equal the board's own indices whatever the roll.
    let mut rng = Rng(7);
    let mut worst: f64 = 0.0;
    for (i, roll) in [0.1f64, 1.2, FRAC_PI_2, 2.6, PI, -FRAC_PI_2, -0.7].iter().enumerate() {
        let mut sc = Scene::new(640, 480, 9, 6, 25.0, i as f64, *roll, 0.6);
        sc.blur = 0.5 + 0.15 * i as f64;
        sc.noise = 1.0 + 0.4 * i as f64;
        let px = sc.render(&mut rng);
        let d = detect(&sc, &px, (9, 6), &DetectOptions::default()).unwrap_or_else(|| panic!("roll {roll}: no board"));
        check_row_major(&d, 9, 6);
        let (rms, max) = errors(&sc, &d);
        assert!(rms < 0.05 && max < 0.2, "roll {roll}: rms {rms} max {max}");
        worst = worst.max(rms);
        assert!(d.quality.iter().all(|&q| q > 5.0), "{:?}", d.quality);
    }
    println!("worst RMS {worst:.4} px");
}

#[test]
fn strong_perspective() {
    let mut rng = Rng(11);
    for (i, tilt) in [45.0, 55.0, 60.0].iter().enumerate() {
        let mut sc = Scene::new(640, 480, 9, 6, *tilt, 0.3 + i as f64, 0.2, 0.55);
        sc.blur = 1.0;
        sc.noise = 2.0;
        let px = sc.render(&mut rng);
        let d = detect(&sc, &px, (9, 6), &DetectOptions::default()).unwrap_or_else(|| panic!("tilt {tilt}: no board"));
        check_row_major(&d, 9, 6);
        let (rms, _) = errors(&sc, &d);
        assert!(rms < 0.08, "tilt {tilt}: rms {rms}");
    }
}

#[test]
fn barrel_distortion() {
    let mut rng = Rng(13);
    for k1 in [-0.2, -0.35] {
        let mut sc = Scene::new(640, 480, 9, 6, 20.0, 0.5, 0.1, 0.8);
        sc.k1 = k1;
        let px = sc.render(&mut rng);
        let d = detect(&sc, &px, (9, 6), &DetectOptions::default()).unwrap_or_else(|| panic!("k1 {k1}: no board"));
        check_row_major(&d, 9, 6);
        let (rms, _) = errors(&sc, &d);
        assert!(rms < 0.08, "k1 {k1}: rms {rms}");
    }
}

#[test]
fn low_contrast_uneven_light_and_blur() {
    let mut rng = Rng(17);
    let mut sc = Scene::new(640, 480, 9, 6, 30.0, 1.0, 0.3, 0.6);
    sc.dark = 95.0;
    sc.bright = 135.0;
    sc.background = 120.0;
    sc.shade = 0.8;
    sc.blur = 2.0;
    sc.noise = 3.0;
    let px = sc.render(&mut rng);
    let d = detect(&sc, &px, (9, 6), &DetectOptions::default()).expect("low contrast board");
    check_row_major(&d, 9, 6);
    let (rms, max) = errors(&sc, &d);
    let mut bias = [0.0, 0.0];
    for (p, id) in d.corners.iter().zip(&d.ids) {
        let t = sc.corner(id[0] as usize, id[1] as usize);
        bias[0] += (p[0] - t[0]) / 54.0;
        bias[1] += (p[1] - t[1]) / 54.0;
    }
    println!("low contrast: rms {rms} max {max} bias {bias:?}");
    // Noise limited (contrast 40, noise 3, blur 2): the bias stays small.
    assert!(rms < 0.25 && bias[0].hypot(bias[1]) < 0.06, "rms {rms} bias {bias:?}");
}

#[test]
fn odd_odd_pattern_origin_rule() {
    // Both dimensions odd: the origin is chosen so the column axis points
    // most to the right, and the labelling is right-handed.
    let mut rng = Rng(19);
    for roll in [0.3f64, 2.0, 3.5, -2.0] {
        let sc = Scene::new(640, 480, 7, 5, 20.0, 0.0, roll, 0.6);
        let px = sc.render(&mut rng);
        let d = detect(&sc, &px, (7, 5), &DetectOptions::default()).expect("board");
        check_row_major(&d, 7, 5);
        let p = |c: usize, r: usize| d.corners[r * 7 + c];
        let ax = [p(6, 0)[0] - p(0, 0)[0], p(6, 0)[1] - p(0, 0)[1]];
        let ay = [p(0, 4)[0] - p(0, 0)[0], p(0, 4)[1] - p(0, 0)[1]];
        let n = ax[0].hypot(ax[1]);
        // The most rightward of the two candidate directions (+-ax).
        assert!(ax[0] / n >= -1e-9, "roll {roll}: column axis {ax:?}");
        assert!(ax[0] * ay[1] - ax[1] * ay[0] > 0.0, "roll {roll}: left-handed");
    }
}

#[test]
fn partial_board() {
    for (shift, roll) in [(260.0, 0.05), (-230.0, 0.05), (250.0, 3.1), (-240.0, 1.2)] {
        partial_board_case(shift, roll);
    }
}

fn partial_board_case(shift: f64, roll: f64) {
    let mut rng = Rng(23);
    let mut sc = Scene::new(640, 480, 9, 6, 10.0, 0.0, roll, 0.9);
    // Shift the board sideways so that a part of it leaves the image.
    for j in 0..3 {
        sc.hom[0][j] += shift * sc.hom[2][j];
    }
    let px = sc.render(&mut rng);
    assert!(detect(&sc, &px, (9, 6), &DetectOptions::default()).is_none());
    let opts = DetectOptions { allow_partial: true, ..DetectOptions::default() };
    let d = detect(&sc, &px, (9, 6), &opts).expect("partial board");
    assert!(!d.complete);
    assert!(d.corners.len() >= 12 && d.corners.len() < 54, "{}", d.corners.len());
    // (9, 6) has one even dimension: the square between (c, r) and
    // (c + 1, r + 1) is dark exactly when c + r is even, as on complete
    // boards.
    for (k, id) in d.ids.iter().enumerate() {
        let find = |c: u32, r: u32| d.ids.iter().position(|q| *q == [c, r]).map(|i| d.corners[i]);
        if let (Some(b), Some(c), Some(e)) =
            (find(id[0] + 1, id[1]), find(id[0], id[1] + 1), find(id[0] + 1, id[1] + 1))
        {
            let a = d.corners[k];
            let m = [(a[0] + b[0] + c[0] + e[0]) / 4.0, (a[1] + b[1] + c[1] + e[1]) / 4.0];
            let v = px[m[1].round() as usize * sc.w + m[0].round() as usize] as f64;
            let dark = v < 0.5 * (sc.dark + sc.bright);
            assert_eq!(dark, (id[0] + id[1]) % 2 == 0, "cell at id {id:?}");
        }
    }
    // Ids are unique and consistent with the geometry: a fixed offset maps
    // them onto the board's indices (up to the labelling rule).
    let mut ids = d.ids.clone();
    ids.sort();
    ids.dedup();
    assert_eq!(ids.len(), d.ids.len());
    for (p, id) in d.corners.iter().zip(&d.ids) {
        assert!(id[0] < 9 && id[1] < 6);
        // Neighbouring ids are about one square apart.
        if let Some(k) = d.ids.iter().position(|q| *q == [id[0] + 1, id[1]]) {
            let q = d.corners[k];
            let dist = (q[0] - p[0]).hypot(q[1] - p[1]);
            assert!(dist > 20.0 && dist < 120.0, "{dist}");
        }
    }
}

#[test]
fn wrong_pattern_is_rejected() {
    let mut rng = Rng(29);
    let sc = Scene::new(640, 480, 9, 6, 15.0, 0.0, 0.1, 0.6);
    let px = sc.render(&mut rng);
    let opts = DetectOptions::default();
    assert!(detect(&sc, &px, (9, 6), &opts).is_some());
    for p in [(8, 6), (9, 5), (10, 6), (9, 7), (5, 8), (5, 4)] {
        assert!(detect(&sc, &px, p, &opts).is_none(), "pattern {p:?} found on a 9x6 board");
    }
}

#[test]
fn rotated_pattern_and_batch() {
    // A board of 6 x 9 inner corners in the image (long axis vertical)
    // detected as pattern (9, 6).
    let mut rng = Rng(31);
    // (Not exactly 90 degrees: axis-aligned edges would expose the
    // renderer's supersampling quantization, not the detector's error.)
    let mut sc = Scene::new(480, 640, 9, 6, 15.0, 0.0, FRAC_PI_2 - 0.04, 0.8);
    sc.ss = 6;
    let px = sc.render(&mut rng);
    let img = GrayImage::new(&px, sc.w, sc.h, sc.w).unwrap();
    let d = detect_chessboard(&img, (9, 6), &DetectOptions::default()).unwrap().expect("board");
    check_row_major(&d, 9, 6);
    let (rms, max) = errors(&sc, &d);
    println!("rotated: rms {rms} max {max}");
    assert!(rms < 0.05, "rms {rms}");
    let all = detect_chessboards(&[img, img], (9, 6), &DetectOptions::default());
    assert_eq!(all.len(), 2);
    for r in all {
        assert_eq!(r.unwrap().as_ref(), Some(&d));
    }
}

#[test]
fn multi_scale_high_resolution() {
    let mut rng = Rng(37);
    let mut sc = Scene::new(2400, 1800, 9, 6, 30.0, 0.7, 0.2, 0.5);
    sc.ss = 1;
    sc.blur = 1.5;
    let px = sc.render(&mut rng);
    let t = std::time::Instant::now();
    let d = detect(&sc, &px, (9, 6), &DetectOptions::default()).expect("board at 2400x1800");
    println!("2400x1800: {:?}", t.elapsed());
    check_row_major(&d, 9, 6);
    let (rms, _) = errors(&sc, &d);
    assert!(rms < 0.1, "rms {rms}");
}

/// Boards 88 to 100 degrees off-axis in a 194-degree double-sphere fisheye:
/// the squares shrink and bend strongly towards the image circle. Any
/// returned corner must be at its own true position (the growth once
/// pulled grid holes onto neighbouring junctions, giving "complete" boards
/// with duplicated corners or corners 14 px off).
#[test]
fn wide_fisheye_edge_never_wrong() {
    use common::FisheyeScene;
    let mut complete = 0;
    for (k, &(theta, phi)) in
        [(100.0, 135.0), (88.0, 45.0), (88.0, 135.0), (100.0, 225.0), (95.0, 315.0), (92.0, 200.0)].iter().enumerate()
    {
        let scene = FisheyeScene::facing(9, 6, theta, phi, phi);
        let px = scene.render(&mut Rng(0x9e37_79b9 + k as u64));
        let img = GrayImage::new(&px, scene.w, scene.h, scene.w).unwrap();
        let truth: Vec<[f64; 2]> =
            (0..6).flat_map(|r| (0..9).map(move |c| (c, r))).map(|(c, r)| scene.corner(c, r)).collect();
        for partial in [false, true] {
            let opts = DetectOptions { allow_partial: partial, ..Default::default() };
            let Some(d) = detect_chessboard(&img, (9, 6), &opts).unwrap() else {
                continue;
            };
            if d.complete && theta < 90.0 {
                complete += 1;
            }
            // Each corner at its own true position, no two on the same one.
            let mut hit = vec![false; truth.len()];
            for (p, id) in d.corners.iter().zip(&d.ids) {
                let (j, e) = truth
                    .iter()
                    .map(|t| (p[0] - t[0]).hypot(p[1] - t[1]))
                    .enumerate()
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .unwrap();
                assert!(e < 0.5, "theta {theta} phi {phi} partial {partial}: corner {id:?} is {e:.2} px from the nearest true corner");
                assert!(!hit[j], "theta {theta} phi {phi} partial {partial}: two corners on true corner {j}");
                hit[j] = true;
                if d.complete {
                    let t = truth[id[1] as usize * 9 + id[0] as usize];
                    assert!(
                        (p[0] - t[0]).hypot(p[1] - t[1]) < 0.5,
                        "theta {theta} phi {phi}: corner {id:?} mislabelled"
                    );
                }
            }
        }
    }
    // The boards at 88 degrees are fully visible and must be found, also
    // with allow_partial (a partial grid on a coarse level must not hide
    // the complete one on a finer level).
    assert_eq!(complete, 4, "complete detections at 88 degrees");
}
