//! Checks the rendered images against independent measurements: exact
//! polygon-clipping area coverage, square means, symmetry, statistics.

use camcal_synth::*;

fn cam() -> Pinhole {
    Pinhole { fx: 400.0, fy: 410.0, cx: 159.5, cy: 119.5, skew: 0.0 }
}

fn clean(n: usize) -> RenderOptions {
    RenderOptions {
        supersample: n,
        black: 10,
        white: 250,
        background: Background::Uniform(100),
        ..RenderOptions::default()
    }
}

type Poly = Vec<[f64; 2]>;

fn area(p: &Poly) -> f64 {
    let n = p.len();
    let mut a = 0.0;
    for i in 0..n {
        let (x0, y0) = (p[i][0], p[i][1]);
        let (x1, y1) = (p[(i + 1) % n][0], p[(i + 1) % n][1]);
        a += x0 * y1 - x1 * y0;
    }
    0.5 * a.abs()
}

/// Sutherland-Hodgman: `subject` clipped by convex `clip` (any orientation).
fn clip(subject: &Poly, clip: &Poly) -> Poly {
    let orient = {
        let a = clip.len();
        let mut s = 0.0;
        for i in 0..a {
            s += clip[i][0] * clip[(i + 1) % a][1] - clip[(i + 1) % a][0] * clip[i][1];
        }
        s.signum()
    };
    let mut out = subject.clone();
    for i in 0..clip.len() {
        if out.is_empty() {
            break;
        }
        let a = clip[i];
        let b = clip[(i + 1) % clip.len()];
        let side = |p: [f64; 2]| orient * ((b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]));
        let input = std::mem::take(&mut out);
        for j in 0..input.len() {
            let p = input[j];
            let q = input[(j + 1) % input.len()];
            let (sp, sq) = (side(p), side(q));
            if sp >= 0.0 {
                out.push(p);
            }
            if (sp >= 0.0) != (sq >= 0.0) {
                let t = sp / (sp - sq);
                out.push([p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])]);
            }
        }
    }
    out
}

/// Exact expected image (area-weighted levels) of a board under a pinhole,
/// all of whose board points are in front of the camera.
fn analytic(
    board: &Board,
    w: usize,
    h: usize,
    cam: &Pinhole,
    rvec: [f64; 3],
    t: [f64; 3],
    o: &RenderOptions,
) -> Vec<f64> {
    let s = board.square;
    let proj = |x: f64, y: f64| cam.project(transform_point(rvec, t, [x, y, 0.0])).unwrap();
    let quad =
        |x0: f64, y0: f64, x1: f64, y1: f64| -> Poly { vec![proj(x0, y0), proj(x1, y0), proj(x1, y1), proj(x0, y1)] };
    let mut blacks = Vec::new();
    for b in 0..=board.rows {
        for a in 0..=board.cols {
            if (a + b) % 2 == 0 {
                let (x0, y0) = ((a as f64 - 1.0) * s, (b as f64 - 1.0) * s);
                blacks.push(quad(x0, y0, x0 + s, y0 + s));
            }
        }
    }
    let (ex0, ey0, ex1, ey1) = board.extent();
    let outline = quad(ex0, ey0, ex1, ey1);
    let bbox = |p: &Poly| {
        let mut bb = [f64::MAX, f64::MAX, f64::MIN, f64::MIN];
        for q in p {
            bb = [bb[0].min(q[0]), bb[1].min(q[1]), bb[2].max(q[0]), bb[3].max(q[1])];
        }
        bb
    };
    let bboxes: Vec<_> = blacks.iter().map(bbox).collect();
    let bg = match o.background {
        Background::Uniform(g) => g as f64,
        _ => unreachable!(),
    };
    let mut out = vec![0.0; w * h];
    for v in 0..h {
        for u in 0..w {
            let (uf, vf) = (u as f64, v as f64);
            let px: Poly = vec![[uf - 0.5, vf - 0.5], [uf + 0.5, vf - 0.5], [uf + 0.5, vf + 0.5], [uf - 0.5, vf + 0.5]];
            let on = area(&clip(&px, &outline));
            let mut black = 0.0;
            for (q, bb) in blacks.iter().zip(&bboxes) {
                if bb[0] <= uf + 0.5 && bb[2] >= uf - 0.5 && bb[1] <= vf + 0.5 && bb[3] >= vf - 0.5 {
                    black += area(&clip(&px, q));
                }
            }
            out[v * w + u] = o.black as f64 * black + o.white as f64 * (on - black) + bg * (1.0 - on);
        }
    }
    out
}

#[test]
fn coverage_matches_exact_polygon_area() {
    let board = Board { cols: 7, rows: 5, square: 30.0, margin: 0.5 };
    let (w, h) = (320, 240);
    let cam = cam();
    let mut poses = PoseSampler::new(11);
    let n = 16;
    let o = clean(n);
    let contrast = (o.white - o.black) as f64;
    for _ in 0..4 {
        let (rvec, t) = poses.random_pose(&board, w, h, &|p| cam.project(p), 55.0, (500.0, 900.0), 5.0).unwrap();
        let map = cam.plane_map(rvec, t).unwrap();
        let img = render_f32(&board, w, h, &|u, v| map.map(u, v), &o).unwrap();
        let truth = analytic(&board, w, h, &cam, rvec, t, &o);
        let mut max_err: f64 = 0.0;
        let (mut sum_err, mut sum_abs, mut mixed) = (0.0, 0.0, 0usize);
        for (a, b) in img.iter().zip(&truth) {
            let e = *a as f64 - b;
            max_err = max_err.max(e.abs());
            let pure = [o.black as f64, o.white as f64, 100.0].iter().any(|l| (b - l).abs() < 1e-9);
            if pure {
                assert!(e.abs() < 1e-3, "pure pixel off by {}", e);
            } else {
                mixed += 1;
                sum_err += e;
                sum_abs += e.abs();
            }
        }
        // One edge through a pixel: error <= contrast / n; two (a corner): 2/n.
        assert!(max_err <= 2.0 * contrast / n as f64 + 1e-3, "max err {}", max_err);
        assert!(mixed > 500);
        let (bias, mae) = (sum_err / mixed as f64, sum_abs / mixed as f64);
        assert!(bias.abs() < 0.3, "bias {}", bias);
        assert!(mae < 0.25 * contrast / n as f64, "mean abs err {}", mae);
    }
}

/// Fronto-parallel board, 20 px squares, pixel edges on square edges.
fn fronto(board: &Board, shift: f64) -> impl Fn(f64, f64) -> Option<(f64, f64)> + Sync + '_ {
    // X = (u - u0) * square / 20 with the outer corner (-s, -s) at pixel
    // boundary (9.5 + shift, 9.5).
    let s = board.square;
    move |u, v| Some(((u - 9.5 - shift) * s / 20.0 - s, (v - 9.5) * s / 20.0 - s))
}

#[test]
fn square_interiors_have_their_colour() {
    let board = Board { cols: 6, rows: 4, square: 25.0, margin: 0.25 };
    let (w, h) = (160, 120);
    let o = clean(4);
    let img = render(&board, w, h, &fronto(&board, 0.0), &o).unwrap();
    for b in 0..=board.rows {
        for a in 0..=board.cols {
            let (u0, v0) = (10 + 20 * a, 10 + 20 * b);
            let mut sum = 0u64;
            for v in v0..v0 + 20 {
                for u in u0..u0 + 20 {
                    sum += img[v * w + u] as u64;
                }
            }
            let mean = sum as f64 / 400.0;
            let expect = if (a + b) % 2 == 0 { 10.0 } else { 250.0 };
            assert_eq!(mean, expect, "square ({}, {})", a, b);
        }
    }
    // Square (0, 0), top-left, is black; border is white; then background.
    assert_eq!(img[10 * w + 10], 10);
    assert_eq!(img[8 * w + 8], 250); // border is 5 px wide: pixels 5..10
    assert_eq!(img[2 * w + 2], 100);
}

#[test]
fn vertical_edge_fraction_is_exact() {
    let board = Board { cols: 3, rows: 3, square: 20.0, margin: 1.0 };
    let (w, h) = (120, 120);
    // Edges shifted by 0.3 px: pixel 10 covers [9.5, 10.5], the outer
    // edge of black square (0, 0) is at 9.8, so 70% black, 30% white border.
    let o = clean(10);
    let img = render_f32(&board, w, h, &fronto(&board, 0.3), &o).unwrap();
    let v = 15;
    let expect = 0.7 * 10.0 + 0.3 * 250.0;
    assert!((img[v * w + 10] as f64 - expect).abs() < 1e-3, "{}", img[v * w + 10]);
    // Edge between square (0,0) black and (1,0) white at 29.8: pixel 30
    // covers [29.5, 30.5]: 30% black, 70% white.
    let expect = 0.3 * 10.0 + 0.7 * 250.0;
    assert!((img[v * w + 30] as f64 - expect).abs() < 1e-3);
}

#[test]
fn blur_is_symmetric_about_edges() {
    let board = Board { cols: 3, rows: 3, square: 20.0, margin: 1.0 };
    let (w, h) = (120, 120);
    // Edge at exactly the centre of pixel 30 (boundary 9.5 + 0.5 + 20).
    let mut o = clean(8);
    o.blur_sigma = 1.7;
    let img = render_f32(&board, w, h, &fronto(&board, 0.5), &o).unwrap();
    let v = 20; // row inside square row 0
    for k in 0..6 {
        let a = img[v * w + 30 - k] as f64;
        let b = img[v * w + 30 + k] as f64;
        assert!((a + b - 260.0).abs() < 1e-3, "k={} {} {}", k, a, b);
    }
}

#[test]
fn deterministic_and_seeded() {
    let board = Board::new(8, 5, 20.0);
    let (w, h) = (300, 200);
    let cam = Pinhole { fx: 300.0, fy: 300.0, cx: 149.5, cy: 99.5, skew: 0.0 };
    let (rvec, t) =
        PoseSampler::new(3).random_pose(&board, w, h, &|p| cam.project(p), 50.0, (300.0, 500.0), 5.0).unwrap();
    let map = cam.plane_map(rvec, t).unwrap();
    let f = |u: f64, v: f64| map.map(u, v);
    let mut o = RenderOptions {
        blur_sigma: 1.2,
        noise_sigma: 4.0,
        gradient: 0.4,
        gradient_angle: 1.0,
        background: Background::Texture,
        seed: 9,
        ..RenderOptions::default()
    };
    let a = render(&board, w, h, &f, &o).unwrap();
    let b = render(&board, w, h, &f, &o).unwrap();
    assert_eq!(a, b);
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let c = one.install(|| render(&board, w, h, &f, &o).unwrap());
    assert_eq!(a, c, "result depends on the thread count");
    o.seed = 10;
    let d = render(&board, w, h, &f, &o).unwrap();
    assert_ne!(a, d);
    let clean = RenderOptions::default();
    assert_eq!(render(&board, w, h, &f, &clean).unwrap(), render(&board, w, h, &f, &clean).unwrap());
}

#[test]
fn noise_has_requested_sigma() {
    let board = Board::new(3, 3, 1.0);
    let (w, h) = (400, 301); // odd pixel count: the last pair is split
    let o =
        RenderOptions { noise_sigma: 5.0, background: Background::Uniform(128), seed: 5, ..RenderOptions::default() };
    let img = render_f32(&board, w, h, &|_, _| None, &o).unwrap();
    let n = img.len() as f64;
    let m = img.iter().map(|&x| x as f64).sum::<f64>() / n;
    let var = img.iter().map(|&x| (x as f64 - m).powi(2)).sum::<f64>() / n;
    assert!((m - 128.0).abs() < 0.05, "{}", m);
    assert!((var.sqrt() - 5.0).abs() < 0.05, "{}", var.sqrt());
    // Neighbours are uncorrelated.
    let cov = img.windows(2).map(|p| (p[0] as f64 - m) * (p[1] as f64 - m)).sum::<f64>() / n;
    assert!(cov.abs() / var < 0.01);
}

#[test]
fn gradient_scales_levels() {
    let board = Board::new(3, 3, 1.0);
    let (w, h) = (64, 48);
    let o = RenderOptions {
        gradient: 0.5,
        gradient_angle: 0.7,
        background: Background::Uniform(200),
        ..RenderOptions::default()
    };
    let img = render_f32(&board, w, h, &|_, _| None, &o).unwrap();
    for v in 0..h {
        for u in 0..w {
            let f = illumination(u as f64, v as f64, w, h, 0.5, 0.7);
            assert!((img[v * w + u] as f64 - 200.0 * f).abs() < 1e-3);
        }
    }
}

#[test]
fn texture_background_is_cluttered_and_in_range() {
    let board = Board::new(3, 3, 1.0);
    let (w, h) = (200, 150);
    let o =
        RenderOptions { background: Background::Texture, black: 30, white: 220, seed: 1, ..RenderOptions::default() };
    let img = render(&board, w, h, &|_, _| None, &o).unwrap();
    assert!(img.iter().all(|&x| (30..=220).contains(&x)));
    let m = img.iter().map(|&x| x as f64).sum::<f64>() / img.len() as f64;
    let sd = (img.iter().map(|&x| (x as f64 - m).powi(2)).sum::<f64>() / img.len() as f64).sqrt();
    assert!(sd > 15.0, "texture too flat: sd {}", sd);
    // Equals the texture's footprint mean, scaled to black..white.
    let f = render_f32(&board, w, h, &|_, _| None, &o).unwrap();
    let tex = camcal_synth::noise::Texture::new(1, w, h);
    for v in 0..h {
        for u in 0..w {
            let want = 30.0 + 190.0 * tex.pixel(u as f64, v as f64);
            assert!((f[v * w + u] as f64 - want).abs() < 1e-3);
        }
    }
    let o2 = RenderOptions { seed: 2, ..o };
    assert_ne!(img, render(&board, w, h, &|_, _| None, &o2).unwrap());
}

#[test]
fn misses_and_nan_are_background() {
    let board = Board::new(3, 3, 10.0);
    let o = clean(4);
    let img = render(
        &board,
        50,
        40,
        &|u, _| {
            if u < 20.0 {
                None
            } else {
                Some((f64::NAN, 0.0))
            }
        },
        &o,
    )
    .unwrap();
    assert!(img.iter().all(|&x| x == 100));
    // Half the image behind the camera (horizon), rest on the board plane.
    let img = render(
        &board,
        50,
        40,
        &|u, v| {
            if v < 20.0 {
                None
            } else {
                Some((u - 10.0, v - 30.0))
            }
        },
        &o,
    )
    .unwrap();
    assert_eq!(img[5 * 50 + 25], 100);
}

#[test]
fn invalid_input_is_an_error_not_a_panic() {
    let board = Board::new(9, 6, 25.0);
    let f = |u: f64, v: f64| Some((u, v));
    let ok = RenderOptions::default();
    let bad = |b: &Board, w: usize, h: usize, o: &RenderOptions| {
        let e = render(b, w, h, &f, o).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::InvalidInput, "{}", e);
        assert!(!e.message().is_empty());
    };
    bad(&board, 0, 10, &ok);
    bad(&board, 10, 0, &ok);
    bad(&board, usize::MAX, 2, &ok);
    bad(&board, 1 << 16, 1 << 16, &ok);
    bad(&Board { cols: 0, ..board }, 10, 10, &ok);
    bad(&Board { cols: 1 << 20, rows: 1 << 20, ..board }, 10, 10, &ok);
    bad(&Board { cols: usize::MAX, rows: 2, ..board }, 10, 10, &ok);
    bad(&Board { square: 0.0, ..board }, 10, 10, &ok);
    bad(&Board { square: f64::NAN, ..board }, 10, 10, &ok);
    bad(&Board { margin: -1.0, ..board }, 10, 10, &ok);
    bad(&board, 10, 10, &RenderOptions { supersample: 0, ..ok });
    bad(&board, 10, 10, &RenderOptions { supersample: 1000, ..ok });
    bad(&board, 10, 10, &RenderOptions { blur_sigma: -1.0, ..ok });
    bad(&board, 10, 10, &RenderOptions { blur_sigma: f64::INFINITY, ..ok });
    bad(&board, 10, 10, &RenderOptions { noise_sigma: f64::NAN, ..ok });
    bad(&board, 10, 10, &RenderOptions { gradient: 1.5, ..ok });
    bad(&board, 10, 10, &RenderOptions { gradient_angle: f64::NAN, ..ok });
    // Degenerate but valid: 1x1 image, tiny sigma, huge coordinates.
    assert_eq!(
        render(&board, 1, 1, &|_, _| Some((1e300, -1e300)), &RenderOptions { blur_sigma: 1e-9, ..ok }).unwrap().len(),
        1
    );
    let e = Pinhole { fx: 0.0, fy: 1.0, cx: 0.0, cy: 0.0, skew: 0.0 }.plane_map([0.0; 3], [0.0, 0.0, 1.0]).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::InvalidInput);
    let e = cam().plane_map([0.0; 3], [0.0; 3]).unwrap_err(); // plane through the centre
    assert_eq!(e.kind(), ErrorKind::InvalidInput);
}

#[test]
fn pose_sampler_keeps_board_in_view() {
    let board = Board::new(9, 6, 25.0);
    let (w, h) = (640, 480);
    let cam = Pinhole { fx: 600.0, fy: 600.0, cx: 319.5, cy: 239.5, skew: 0.0 };
    let project = |p: [f64; 3]| cam.project(p);
    let mut s = PoseSampler::new(1);
    let corners = board_corners(&board);
    let centre = [100.0, 62.5, 0.0];
    let mut max_tilt_seen: f64 = 0.0;
    for _ in 0..300 {
        let (r, t) = s.random_pose(&board, w, h, &project, 50.0, (400.0, 800.0), 20.0).unwrap();
        for &x in &corners {
            let [u, v] = cam.project(transform_point(r, t, x)).unwrap();
            assert!((19.5..=619.5).contains(&u) && (19.5..=459.5).contains(&v));
        }
        let tilt = tilt_deg(r);
        assert!(tilt <= 50.0 + 1e-9);
        max_tilt_seen = max_tilt_seen.max(tilt);
        let c = transform_point(r, t, centre);
        let d = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
        assert!((400.0 - 1e-6..=800.0 + 1e-6).contains(&d), "{}", d);
    }
    assert!(max_tilt_seen > 40.0);
    // Reproducible.
    let a = PoseSampler::new(7).random_pose(&board, w, h, &project, 30.0, (400.0, 800.0), 0.0).unwrap();
    let b = PoseSampler::new(7).random_pose(&board, w, h, &project, 30.0, (400.0, 800.0), 0.0).unwrap();
    assert_eq!(a, b);
    // Impossible: the board is far bigger than the view at this distance.
    let e =
        PoseSampler::new(1).with_attempts(50).random_pose(&board, w, h, &project, 10.0, (50.0, 60.0), 0.0).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::NotInView);
    // Invalid arguments.
    for (tilt, range, margin) in [
        (90.0, (1.0, 2.0), 0.0),
        (-1.0, (1.0, 2.0), 0.0),
        (10.0, (0.0, 2.0), 0.0),
        (10.0, (3.0, 2.0), 0.0),
        (10.0, (1.0, f64::NAN), 0.0),
        (10.0, (1.0, 2.0), -1.0),
        (10.0, (1.0, 2.0), 1000.0),
    ] {
        let e = PoseSampler::new(1).random_pose(&board, w, h, &project, tilt, range, margin).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::InvalidInput);
    }
    // A projection that always fails is NotInView, not a panic.
    let e = PoseSampler::new(1)
        .with_attempts(10)
        .random_pose(&board, w, h, &|_| None, 10.0, (400.0, 800.0), 0.0)
        .unwrap_err();
    assert_eq!(e.kind(), ErrorKind::NotInView);
}

#[test]
fn adaptive_supersampling_equals_brute_force_under_distortion() {
    // A strongly distorted lens: radial warp of the pixel before the
    // pinhole's plane map (barrel at k > 0), misses beyond a radius.
    let board = Board { cols: 9, rows: 6, square: 20.0, margin: 0.7 };
    let (w, h) = (320, 240);
    let cam = Pinhole { fx: 260.0, fy: 260.0, cx: 159.5, cy: 119.5, skew: 0.0 };
    let (rvec, t) =
        PoseSampler::new(21).random_pose(&board, w, h, &|p| cam.project(p), 45.0, (300.0, 500.0), 0.0).unwrap();
    let map = cam.plane_map(rvec, t).unwrap();
    let f = move |u: f64, v: f64| {
        let (x, y) = ((u - 159.5) / 260.0, (v - 119.5) / 260.0);
        let r2 = x * x + y * y;
        if r2 > 0.5 {
            return None;
        }
        let s = 1.0 + 0.35 * r2;
        map.map(159.5 + 260.0 * x * s, 119.5 + 260.0 * y * s)
    };
    let n = 6;
    let o = clean(n);
    let img = render_f32(&board, w, h, &f, &o).unwrap();
    let level = |u: f64, v: f64| match f(u, v) {
        None => 100.0,
        Some((x, y)) => match board.cell(x, y) {
            Cell::Black => 10.0,
            Cell::White => 250.0,
            Cell::Off => 100.0,
        },
    };
    let mut mixed = 0;
    for v in 0..h {
        for u in 0..w {
            let mut acc = 0.0;
            for b in 0..n {
                for a in 0..n {
                    acc += level(
                        u as f64 - 0.5 + (a as f64 + 0.5) / n as f64,
                        v as f64 - 0.5 + (b as f64 + 0.5) / n as f64,
                    );
                }
            }
            let want = acc / (n * n) as f64;
            if ![10.0, 250.0, 100.0].contains(&want) {
                mixed += 1;
            }
            let got = img[v * w + u] as f64;
            assert!((got - want).abs() < 1e-3, "pixel ({}, {}): adaptive {} brute force {}", u, v, got, want);
        }
    }
    assert!(mixed > 1000, "{}", mixed);
}
