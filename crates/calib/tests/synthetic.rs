mod common;

use camcal_calib::{calibrate, Options, View};
use camcal_geom::{DistortionModel, ErrorKind, Pose};
use common::*;
use nalgebra::{Rotation3, Vector3};

#[test]
fn exact_correspondences_recover_every_parameter_of_every_model() {
    for model in DistortionModel::ALL {
        let mut truth = true_camera(model);
        // The rational terms (k4..k6 against k1..k3) are only identifiable
        // over a wide field: with |x| <= 0.4 they trade off to 1e-10 px, so
        // these models are checked on a wide-angle camera (|x| up to 0.9).
        let wide =
            matches!(model, DistortionModel::Rational8 | DistortionModel::ThinPrism12 | DistortionModel::DoubleSphere);
        if wide {
            truth.params[0] = 400.0;
            truth.params[1] = 398.0;
        }
        let p = if wide { poses_at(20, 1, 0.45) } else { poses(12, 1) };
        let v = views(&truth, &p, 0.0, 0);
        let r = calibrate(&v, [640.0, 480.0], &Options::new(model)).unwrap();
        for i in 0..truth.params.len() {
            let (a, b) = (r.camera.params[i], truth.params[i]);
            let tol = 1e-8 * b.abs().max(1e-3);
            assert!((a - b).abs() <= tol, "{model:?} param {i}: {a} vs {b} ({:?})", r.stop_reason);
        }
        for (pe, pt) in r.poses.iter().zip(&p) {
            assert!((pe.rvec - pt.rvec).norm() < 1e-9 && (pe.tvec - pt.tvec).norm() < 1e-9);
        }
        assert!(r.rms < 1e-8, "{model:?} rms {}", r.rms);
    }
}

#[test]
fn skew_and_held_parameters() {
    let mut truth = true_camera(DistortionModel::Brown5);
    truth.params[4] = 1.5;
    let v = views(&truth, &poses(10, 2), 0.0, 0);
    let mut o = Options::new(DistortionModel::Brown5);
    o.estimate_skew = true;
    let r = calibrate(&v, [640.0, 480.0], &o).unwrap();
    assert!((r.camera.params[4] - 1.5).abs() < 1e-8);
    // Held parameters stay at their value and are absent from the covariance.
    let o = Options::new(DistortionModel::Brown5).fix("k3", 0.0).unwrap().fix("cx", 320.0).unwrap();
    let r = calibrate(&v, [640.0, 480.0], &o).unwrap();
    assert_eq!(r.camera.params[9], 0.0);
    assert_eq!(r.camera.params[2], 320.0);
    assert!(!r.covariance.free.contains(&2) && !r.covariance.free.contains(&9));
    // Aspect ratio held.
    let mut o = Options::new(DistortionModel::Brown5);
    o.aspect_ratio = Some(1.0);
    let r = calibrate(&v, [640.0, 480.0], &o).unwrap();
    assert_eq!(r.camera.params[0], r.camera.params[1]);
    assert!(r.covariance.std[0] > 0.0 && r.covariance.std[0] == r.covariance.std[1]);
}

#[test]
fn reported_standard_deviations_match_the_spread_over_seeds() {
    let model = DistortionModel::Brown5;
    let truth = true_camera(model);
    let p = poses(12, 3);
    let noise = 0.5;
    let runs = 300;
    let mut samples: Vec<Vec<f64>> = Vec::new();
    let mut reported = vec![0.0; 17];
    for seed in 0..runs {
        let v = views(&truth, &p, noise, seed as u64 + 100);
        let r = calibrate(&v, [640.0, 480.0], &Options::new(model)).unwrap();
        samples.push(r.camera.params.to_vec());
        for i in 0..17 {
            reported[i] += r.covariance.std[i] / runs as f64;
        }
    }
    for i in [0usize, 1, 2, 3, 5, 6, 7, 8, 9] {
        let mean = samples.iter().map(|s| s[i]).sum::<f64>() / runs as f64;
        let var = samples.iter().map(|s| (s[i] - mean).powi(2)).sum::<f64>() / (runs - 1) as f64;
        let ratio = reported[i] / var.sqrt();
        assert!(
            (0.8..1.2).contains(&ratio),
            "param {i}: reported {} empirical {} ratio {ratio}",
            reported[i],
            var.sqrt()
        );
    }
}

#[test]
fn degenerate_and_bad_input_is_named() {
    let truth = true_camera(DistortionModel::Brown5);
    let v = views(&truth, &poses(5, 4), 0.0, 0);
    let err = |views: &[View]| calibrate(views, [640.0, 480.0], &Options::new(DistortionModel::Brown5)).unwrap_err();
    // Fewer than 4 points.
    let mut short = v.clone();
    short[1].object.truncate(3);
    short[1].image.truncate(3);
    assert!(err(&short).message().contains("view 1: 3 points"));
    // Mismatched lengths.
    let mut mism = v.clone();
    mism[2].image.pop();
    assert!(err(&mism).message().contains("view 2"));
    // NaN.
    let mut nan = v.clone();
    nan[0].image[5][1] = f64::NAN;
    let e = err(&nan);
    assert_eq!(e.kind(), ErrorKind::InvalidInput);
    assert!(e.message().contains("not finite"));
    // Collinear object points.
    let mut col = v.clone();
    col[3].object = (0..9).map(|i| Vector3::new(i as f64 * 0.03, 0.0, 0.0)).collect();
    col[3].image = col[3]
        .object
        .iter()
        .map(|x| truth.project_board_point(&Pose::new([0.1, 0.2, 0.0], [0.0, 0.0, 0.5]), x).unwrap())
        .collect();
    let e = err(&col);
    assert_eq!(e.kind(), ErrorKind::Degenerate);
    assert!(e.message().contains("collinear"));
    // Non-planar without a guess.
    let mut np = v.clone();
    np[0].object[7].z = 0.01;
    assert!(err(&np).message().contains("Z = 0"));
    // Non-positive image size.
    let e = calibrate(&v, [0.0, 480.0], &Options::new(DistortionModel::Brown5)).unwrap_err();
    assert!(e.message().contains("image_size"));
    // One view cannot give four intrinsics.
    let e = err(&v[..1]);
    assert_eq!(e.kind(), ErrorKind::Degenerate);
    assert!(e.message().contains("at least 2 views"), "{}", e.message());
    // All boards parallel (only translated): focal length and distance are confounded.
    let par: Vec<Pose> = (0..5)
        .map(|i| Pose::new([0.0, 0.0, 0.1 * i as f64], [-0.1 + 0.01 * i as f64, -0.08, 0.5 + 0.05 * i as f64]))
        .collect();
    let e = err(&views(&true_camera(DistortionModel::None), &par, 0.0, 0));
    assert_eq!(e.kind(), ErrorKind::Degenerate, "{}", e.message());
    assert!(e.message().contains("parallel") || e.message().contains("tilt"), "{}", e.message());
}

#[test]
fn non_planar_target_with_a_guess() {
    let truth = true_camera(DistortionModel::Brown5);
    let p = poses(8, 5);
    let mut v = views(&truth, &p, 0.0, 0);
    for (view, pose) in v.iter_mut().zip(&p) {
        for (k, x) in view.object.iter_mut().enumerate() {
            x.z = 0.02 * ((k % 5) as f64 - 2.0);
        }
        view.image = view.object.iter().map(|x| truth.project_board_point(pose, x).unwrap()).collect();
    }
    let e = calibrate(&v, [640.0, 480.0], &Options::new(DistortionModel::Brown5)).unwrap_err();
    assert!(e.message().contains("initial camera guess"));
    let mut guess = truth;
    guess.params[0] *= 1.05;
    guess.params[1] *= 0.97;
    guess.params[5] = 0.0;
    let mut o = Options::new(DistortionModel::Brown5);
    o.guess = Some(guess);
    let r = calibrate(&v, [640.0, 480.0], &o).unwrap();
    assert!((r.camera.params[0] - truth.params[0]).abs() < 1e-6, "{:?}", r.camera.params);
    // a guess no lens gives (a focal length in mm, or 1e9) is refused with what it is, not fitted from
    for (i, value, said) in [
        (0, 1e9, "fx = 1e9 px is not a focal length"),
        (1, 4.2, "fy = 4.2 px is not"),
        (2, -1e5, "cx = -100000 px lies more than ten images away"),
    ] {
        let mut o = o.clone();
        let mut wrong = guess;
        wrong.params[i] = value;
        o.guess = Some(wrong);
        let e = calibrate(&v, [640.0, 480.0], &o).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::InvalidInput);
        assert!(e.message().starts_with(&format!("intrinsics_guess: {said}")), "{}", e.message());
        // a value the options hold replaces the guess's, which is then not judged
        let held = o.clone().fix(["fx", "fy", "cx"][i], truth.params[i]).unwrap();
        assert!(calibrate(&v, [640.0, 480.0], &held).is_ok(), "{said}");
        // and the same value held is refused alike, without a guess
        let held = Options::new(o.model).fix(["fx", "fy", "cx"][i], value).unwrap();
        let e = calibrate(&v, [640.0, 480.0], &held).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::InvalidInput);
        assert!(
            e.message().starts_with(&format!("fix: {said}")) && e.message().ends_with("or free it"),
            "{}",
            e.message()
        );
    }
}

#[test]
fn one_view_with_known_principal_point() {
    let truth = true_camera(DistortionModel::None);
    let v = views(&truth, &poses(1, 6), 0.0, 0);
    let o = Options::new(DistortionModel::None).fix("cx", truth.params[2]).unwrap().fix("cy", truth.params[3]).unwrap();
    let r = calibrate(&v, [640.0, 480.0], &o).unwrap();
    assert!((r.camera.params[0] - truth.params[0]).abs() < 1e-6);
}

#[test]
fn result_does_not_depend_on_the_number_of_threads() {
    // Sums over views are taken in fixed chunks in view order, so the
    // refinement gives the same bits on one thread and on several.
    let truth = true_camera(DistortionModel::Brown5);
    let views = views(&truth, &poses(150, 5), 0.3, 9);
    let options = Options::new(DistortionModel::Brown5);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| calibrate(&views, [640.0, 480.0], &options).unwrap())
    };
    let (one, four) = (run(1), run(4));
    assert_eq!(one.camera.params, four.camera.params);
    assert_eq!(one.iterations, four.iterations);
    for (a, b) in one.poses.iter().zip(&four.poses) {
        assert_eq!((a.rvec, a.tvec), (b.rvec, b.tvec));
    }
    assert_eq!(one.covariance.std, four.covariance.std);
}

/// Poses tilted by at most `max_tilt` radians about x and y.
fn weak_poses(n: usize, seed: u64, max_tilt: f64) -> Vec<Pose> {
    let mut rng = Rng(seed);
    (0..n)
        .map(|_| {
            let r = [rng.uniform(-max_tilt, max_tilt), rng.uniform(-max_tilt, max_tilt), rng.uniform(-0.3, 0.3)];
            Pose::new(r, [rng.uniform(-0.15, -0.09), rng.uniform(-0.1, -0.06), rng.uniform(0.45, 0.6)])
        })
        .collect()
}

#[test]
fn parallel_boards_are_degenerate_for_every_model_even_with_noise() {
    // Parallel boards (Zhang's degenerate configuration): facing the camera,
    // or all tilted alike. Noise used to hide it from the closed form's
    // test, and the fisheye models have no closed form.
    for model in DistortionModel::ALL {
        let truth = true_camera(model);
        for tilt in [0.0, 0.3] {
            // The same normal: a turn about the board's own normal, then the tilt.
            let p: Vec<Pose> = (0..8)
                .map(|k| {
                    let r = Rotation3::from_scaled_axis(Vector3::new(tilt, 0.0, 0.0))
                        * Rotation3::from_scaled_axis(Vector3::new(0.0, 0.0, 0.1 * k as f64));
                    let r = r.scaled_axis();
                    Pose::new([r.x, r.y, r.z], [-0.12 + 0.01 * k as f64, -0.08, 0.5 + 0.03 * k as f64])
                })
                .collect();
            for seed in 0..3 {
                let v = views(&truth, &p, 0.2, seed);
                let e = calibrate(&v, [640.0, 480.0], &Options::new(model)).unwrap_err();
                assert_eq!(e.kind(), ErrorKind::Degenerate, "{model:?} tilt {tilt} seed {seed}: {}", e.message());
            }
        }
    }
}

#[test]
fn weak_tilts_start_from_the_focal_search_where_the_closed_form_fails() {
    use camcal_calib::closed_form::{intrinsics_from_homographies, Constraints};
    use camcal_calib::homography::fit_homography;
    let truth = true_camera(DistortionModel::Brown5);
    let (mut failed, mut z) = (0, Vec::new());
    for seed in 0..12 {
        let v = views(&truth, &weak_poses(10, seed, 0.04), 0.05, seed);
        let hs: Vec<_> = v
            .iter()
            .map(|w| fit_homography(&w.object.iter().map(|x| [x.x, x.y]).collect::<Vec<_>>(), &w.image, "v").unwrap())
            .collect();
        if intrinsics_from_homographies(&hs, [640.0, 480.0], &Constraints::default()).is_ok() {
            continue;
        }
        failed += 1;
        match calibrate(&v, [640.0, 480.0], &Options::new(DistortionModel::Brown5)) {
            Ok(r) => z.push((r.camera.params[0] - truth.params[0]) / r.covariance.std[0]),
            Err(e) => assert_eq!(e.kind(), ErrorKind::Degenerate, "{}", e.message()),
        }
    }
    // Boards tilted at most 2.3 degrees about each axis: the closed form
    // fails on most of these sets (B not positive definite); most of those
    // calibrate from the focal-length search, to within their standard
    // deviations (which the fallback's 5 % limit keeps small).
    assert!(failed >= 4, "closed form failed on {failed} of 12");
    assert!(z.len() * 2 >= failed, "{} of {failed} calibrated", z.len());
    assert!(z.iter().all(|z| z.abs() < 4.0), "{z:?}");
}

#[test]
fn held_values_no_camera_has_are_refused() {
    let v = views(&true_camera(DistortionModel::Brown5), &poses(5, 4), 0.1, 0);
    let refused = |o: Options| {
        let e = calibrate(&v, [640.0, 480.0], &o).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::InvalidInput, "{}", e.message());
        e.message().to_string()
    };
    let o = Options::new(DistortionModel::Brown5);
    assert!(refused(o.clone().fix("fx", -800.0).unwrap()).contains("fx = -800 px is not a focal length"));
    assert!(refused(o.clone().fix("fy", 0.0).unwrap()).contains("fy = 0 px"));
    // These made the closed form's SVD of a NaN matrix loop for ever.
    assert!(refused(o.clone().fix("fx", 1e300).unwrap().fix("fy", 1e-300).unwrap()).contains("not a focal length"));
    assert!(refused(o.clone().fix("fx", 5e5).unwrap().fix("fy", 10.0).unwrap()).contains("fx/fy"));
    // a held skew beyond any focal length (it was blamed on board points outside the view)
    let said = refused(o.clone().fix("skew", 1e9).unwrap());
    assert!(said.starts_with("fix: skew = 1e9 px is not a skew of a 640x480 image"), "{said}");
    // a focal length the aspect-ratio tie sets is judged too, named as such
    let mut tied = o.clone().fix("fy", 1000.0).unwrap();
    tied.aspect_ratio = Some(900.0);
    let said = refused(tied);
    assert!(said.starts_with("fix: fx (the held fy times the held aspect ratio) = 900000 px is not a focal"), "{said}");
    let mut a = o.clone();
    a.aspect_ratio = Some(1e200);
    assert!(refused(a).contains("aspect ratio"));
    // A held aspect ratio that the held fx and fy contradict.
    let mut a = o.clone().fix("fx", 700.0).unwrap().fix("fy", 600.0).unwrap();
    a.aspect_ratio = Some(1.0);
    assert!(refused(a).contains("but the aspect ratio is held at 1.0"));
    let mut a = o.clone().fix("fx", 800.0).unwrap().fix("fy", 800.0).unwrap();
    a.aspect_ratio = Some(1.0);
    assert!(calibrate(&v, [640.0, 480.0], &a).is_ok()); // agreeing: nothing to tie
                                                        // `fixed` is a public field: an index no parameter has is an error, not a panic
    for (i, value) in [(19, 0.0), (100, f64::NAN), (usize::MAX, 1.0)] {
        let mut a = o.clone();
        a.fixed.push((i, value));
        assert!(refused(a).contains(&format!("parameter index {i} does not exist")));
    }
}
