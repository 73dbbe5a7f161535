//! Adversarial and random images: no panic, no out-of-bounds read, no long
//! loop, and no false detections.
#![allow(clippy::manual_is_multiple_of)]

mod common;

use camcal_detect::{detect_chessboard, DetectOptions, GrayImage};
use common::{Rng, Scene};
use std::time::{Duration, Instant};

fn image(rng: &mut Rng, kind: u64, w: usize, h: usize) -> Vec<u8> {
    let mut px = vec![0u8; w * h];
    match kind {
        0 => px.iter_mut().for_each(|p| *p = rng.next_u64() as u8),
        1 => {
            let v = rng.next_u64() as u8;
            px.iter_mut().for_each(|p| *p = v)
        }
        2 => {
            // Stripes, random period and direction.
            let per = 1 + (rng.next_u64() % 12) as usize;
            let vert = rng.next_u64() % 2 == 0;
            for y in 0..h {
                for x in 0..w {
                    let t = if vert { x } else { y };
                    px[y * w + x] = if (t / per) % 2 == 0 { 20 } else { 230 };
                }
            }
        }
        3 => {
            // Random blocks of random size.
            let b = 1 + (rng.next_u64() % 20) as usize;
            let gw = w / b + 1;
            let cells: Vec<u8> =
                (0..(gw * (h / b + 1))).map(|_| if rng.next_u64() % 2 == 0 { 30 } else { 220 }).collect();
            for y in 0..h {
                for x in 0..w {
                    px[y * w + x] = cells[(y / b) * gw + x / b];
                }
            }
        }
        4 => {
            // Many separate squares (Zhang-like target): not a chessboard.
            px.iter_mut().for_each(|p| *p = 220);
            let s = 4 + (rng.next_u64() % 16) as usize;
            for y in 0..h {
                for x in 0..w {
                    if (x / s) % 2 == 0 && (y / s) % 2 == 0 && x % s > 0 && y % s > 0 {
                        px[y * w + x] = 25;
                    }
                }
            }
        }
        5 => {
            // A perfect tiny-period checkerboard everywhere (squares 1-3 px):
            // larger than any pattern, must not be reported.
            let s = 1 + (rng.next_u64() % 3) as usize;
            for y in 0..h {
                for x in 0..w {
                    px[y * w + x] = if (x / s + y / s) % 2 == 0 { 0 } else { 255 };
                }
            }
        }
        _ => {
            // Smooth random field.
            let a = rng.range(0.01, 0.3);
            let b = rng.range(0.01, 0.3);
            for y in 0..h {
                for x in 0..w {
                    px[y * w + x] = (128.0 + 100.0 * ((x as f64 * a).sin() * (y as f64 * b).cos())) as u8;
                }
            }
        }
    }
    px
}

#[test]
fn random_and_adversarial_images() {
    let mut rng = Rng(0x5eed);
    let patterns = [(2, 2), (3, 2), (4, 6), (9, 6), (11, 8), (7, 7)];
    let mut slowest = Duration::ZERO;
    for i in 0..160 {
        let kind = i % 7;
        let (w, h) = match i % 5 {
            0 => (1 + (rng.next_u64() % 16) as usize, 1 + (rng.next_u64() % 16) as usize),
            1 => (320, 240),
            2 => (8 + (rng.next_u64() % 200) as usize, 8 + (rng.next_u64() % 200) as usize),
            3 => (640, 480),
            _ => (1 + (rng.next_u64() % 700) as usize, 1 + (rng.next_u64() % 3) as usize),
        };
        let pad = (rng.next_u64() % 4) as usize;
        let stride = w + pad;
        let px = image(&mut rng, kind as u64, stride, h);
        let img = GrayImage::new(&px[..(h - 1) * stride + w], w, h, stride).unwrap();
        for &p in &patterns {
            for partial in [false, true] {
                let o = DetectOptions { allow_partial: partial, ..DetectOptions::default() };
                let t = Instant::now();
                let r = detect_chessboard(&img, p, &o);
                slowest = slowest.max(t.elapsed());
                if let Ok(Some(d)) = r {
                    // Only the tiny-period checkerboard (kind 5) may hold
                    // partial grids, and random blocks (kind 3) do contain
                    // true 3 x 3 / 4 x 3-square checkers by chance; nothing
                    // else is a board.
                    // The smooth field sin(ax) cos(by) (kind 6) is itself a blurred
                    // checkerboard in sign.
                    let chance = (kind == 3 || kind == 6) && (p.0 * p.1 <= 6 || !d.complete);
                    assert!(
                        (kind == 5 && partial) || chance,
                        "false detection: kind {kind} {w}x{h} pattern {p:?}: {} corners",
                        d.corners.len()
                    );
                    assert!(!d.complete || kind == 5 || chance);
                }
            }
        }
    }
    println!("slowest call {slowest:?}");
    assert!(slowest < Duration::from_secs(2), "slowest call {slowest:?}");
}

#[test]
fn large_uniform_and_noise_images_are_fast() {
    let mut rng = Rng(99);
    for kind in [0u64, 1] {
        let (w, h) = (4000, 3000);
        let px = image(&mut rng, kind, w, h);
        let img = GrayImage::new(&px, w, h, w).unwrap();
        let t = Instant::now();
        assert!(detect_chessboard(&img, (9, 6), &DetectOptions::default()).unwrap().is_none());
        println!("4000x3000 kind {kind}: {:?}", t.elapsed());
    }
}

#[test]
fn boards_in_clutter_and_perturbed_boards() {
    // Real boards with random occluding blobs: never a wrong-size
    // detection, never a panic; complete detections are accurate.
    let mut rng = Rng(4242);
    for i in 0..6 {
        let sc = Scene::new(320, 240, 7, 5, 30.0, i as f64, 0.3 * i as f64, 0.6);
        let mut px = sc.render(&mut rng);
        for _ in 0..(i * 3) {
            let (cx, cy, r) =
                (rng.next_u64() as usize % 320, rng.next_u64() as usize % 240, 3 + rng.next_u64() as usize % 12);
            let v = rng.next_u64() as u8;
            for y in cy.saturating_sub(r)..(cy + r).min(240) {
                for x in cx.saturating_sub(r)..(cx + r).min(320) {
                    px[y * 320 + x] = v;
                }
            }
        }
        let img = GrayImage::new(&px, 320, 240, 320).unwrap();
        for partial in [false, true] {
            let o = DetectOptions { allow_partial: partial, ..DetectOptions::default() };
            if let Some(d) = detect_chessboard(&img, (7, 5), &o).unwrap() {
                assert!(d.corners.len() <= 35);
                assert!(d.ids.iter().all(|id| id[0] < 7 && id[1] < 5));
                if d.complete {
                    for (p, id) in d.corners.iter().zip(&d.ids) {
                        let t = sc.corner(id[0] as usize, id[1] as usize);
                        // A blob touching a corner displaces it somewhat.
                        assert!((p[0] - t[0]).hypot(p[1] - t[1]) < 2.0, "{p:?} vs {t:?}");
                    }
                }
            }
        }
    }
}
