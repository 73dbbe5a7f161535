//! camcal's chessboard corner detector.
//!
//! Finds the inner corners of a chessboard calibration target in an 8-bit
//! grayscale image, to sub-pixel precision, in a canonical order.
//!
//! ```
//! use camcal_detect::{detect_chessboard, DetectOptions, GrayImage};
//!
//! // Render a 5 x 4 square board (4 x 3 inner corners), 20 px squares,
//! // with its top-left board corner at pixel (40, 30).
//! let (w, h) = (200, 150);
//! let mut px = vec![200u8; w * h];
//! for y in 30..110 {
//!     for x in 40..140 {
//!         if ((x - 40) / 20 + (y - 30) / 20) % 2 == 0 {
//!             px[y * w + x] = 30;
//!         }
//!     }
//! }
//! let image = GrayImage::new(&px, w, h, w)?;
//! let found = detect_chessboard(&image, (4, 3), &DetectOptions::default())?
//!     .expect("a board");
//! assert!(found.complete);
//! assert_eq!(found.corners.len(), 12);
//! // Corner (0, 0) lies between pixels 59 and 60, 49 and 50: the pixel
//! // centre convention puts it at (59.5, 49.5).
//! let [u, v] = found.corners[0];
//! assert!((u - 59.5).abs() < 0.05 && (v - 49.5).abs() < 0.05, "{u} {v}");
//! assert_eq!(found.ids[1], [1, 0]);
//! # Ok::<(), camcal_detect::Error>(())
//! ```
//!
//! # Conventions
//!
//! * Pixel coordinates are OpenCV's: `(0, 0)` is the **centre** of the
//!   top-left pixel, u grows to the right, v down. (Add 0.5 for the
//!   "corner of the top-left pixel" convention.)
//! * `pattern = (cols, rows)` counts **inner** corners: a board of
//!   `(cols + 1) x (rows + 1)` squares.
//! * Corners are returned row-major, column index fastest: `ids[k] = [col,
//!   row]`, and for a complete board `k = row * cols + col`.
//! * The canonical labelling (which corner is the origin, see
//!   [the order rules](#canonical-order)) does not depend on how the board is
//!   rotated in the image as far as the board's colours allow.
//!
//! # Canonical order
//!
//! 1. The ids always refer to the given `(cols, rows)`, also when the board
//!    is seen rotated by 90 degrees (long side vertical).
//! 2. The labelling is right-handed in the image: turning the column axis by
//!    +90 degrees (from u towards v) gives the row axis, as for the image's
//!    own axes. Mirrored labellings are never returned.
//! 3. If exactly one of `cols`, `rows` is even, the board's colours fix the
//!    origin: corner (0, 0) is the corner whose outer diagonal square (the
//!    board's corner square touching it) is **dark**. The result is then
//!    independent of the board's rotation in the image.
//! 4. Otherwise (both odd, both even, or a partial detection) the origin is
//!    chosen so that the column axis points most to the right in the image.
//!
//! # Method
//!
//! 1. A pyramid of box-downsampled levels (factors of two) between
//!    [`DetectOptions::max_working_size`] and
//!    [`DetectOptions::coarse_working_size`]; the search runs from the
//!    coarsest level to finer ones until a board is found. Images without
//!    any contrast are rejected on the coarsest level.
//! 2. Saddle candidates on the blurred level ([`response`] module docs:
//!    `R = Ixy^2 - Ixx Iyy`, non-maximum suppression, a ring test for two
//!    dark and two bright arcs).
//! 3. Structure recovery ([`grid`] module docs): a grid grown line by line
//!    from seed quadruples, each new corner predicted from the two or three
//!    behind it (this follows perspective and lens distortion) and checked
//!    to be an X-junction of the alternating polarity.
//! 4. Every corner is refined at full resolution (gradient orthogonality,
//!    then a fit of a two-edge-line junction model, [`subpix`] module
//!    docs); holes are predicted from refined neighbours, refined and
//!    verified; the squares must alternate in colour; a complete grid with
//!    a further line of junctions beyond any side is a larger board and
//!    is rejected.
//! 5. The labelling ([`order`] module docs).
//!
//! # Quality
//!
//! `Detection::quality[k]` is the contrast-to-noise ratio of the local fit
//! at corner `k`: `2 |a| / rms`, the fitted step between dark and bright
//! squares over the root-mean-square residual of the junction model. Higher
//! is better: clean corners give 20 to 100, blurred, noisy or glared ones
//! 5 to 20. Corners below 3 (noise and texture give 1 to 2) are not
//! reported: they count as not found.
//!
//! # Accuracy and speed (measured December 2026, 2-core AMD EPYC VM)
//!
//! Against OpenCV 5.1 (single thread) on the same inputs:
//!
//! * Rendered 640 x 480 boards (9 x 6, tilt up to 40 degrees, blur 0.5 to
//!   1.5 px, noise 1 to 4 grey levels): RMS corner error 0.017 px, against
//!   0.13 px for `findChessboardCornersSB` with `CALIB_CB_ACCURACY` and
//!   0.055 px for `findChessboardCorners` + `cornerSubPix`.
//! * Time per image relative to `findChessboardCorners` + `cornerSubPix`:
//!   about 0.8 to 1.1 x at 640 x 480, 0.04 to 0.12 x at 1280 x 960, about
//!   0.06 x at 4000 x 3000, and a median of 0.03 x on images without a
//!   board.
//!
//! # Limitations
//!
//! * Partial detections (`allow_partial`) label the visible corners
//!   consistently among themselves, but their origin is the visible grid's
//!   corner (by the geometric rule), not the board's; when exactly one of
//!   `cols`, `rows` is even the ids are shifted by one if needed so that the
//!   square colours follow the complete-board rule (the square between
//!   `(c, r)` and `(c + 1, r + 1)` is dark exactly when `c + r` is even).
//! * Boards whose squares are smaller than about 4 pixels on the finest
//!   searched level, or strongly occluded boards, are missed.
#![deny(missing_docs)]
// `!(x > y)` is used on purpose: it is also true when x or y is NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Small fixed-size linear algebra reads best with index loops.
#![allow(clippy::needless_range_loop)]

mod error;
pub mod grid;
mod image;
pub mod order;
pub mod response;
pub mod subpix;

pub use crate::error::{Error, ErrorKind};
pub use crate::image::GrayImage;

use crate::grid::{GrowParams, Grower, Index};
use crate::image::Plane;
use rayon::prelude::*;

/// Detector options. `DetectOptions::default()` suits most photos.
#[derive(Clone, Debug)]
pub struct DetectOptions {
    /// Also return boards of which only a part is visible (then
    /// `Detection::complete == false`; at least 30% of the corners, and at
    /// least 6). Default `false`: only complete boards are returned.
    pub allow_partial: bool,
    /// The larger side (pixels) of the level the board is searched on; the
    /// image is halved until it fits. Default 1024.
    pub max_working_size: usize,
    /// The search starts on the pyramid level whose larger side is at most
    /// this (pixels), which is fast and suits boards with squares of 8
    /// pixels or more there; small patterns start coarser, down to
    /// `max(160, 20 (max(cols, rows) + 1))` pixels. Default 400.
    pub coarse_working_size: usize,
    /// If nothing is found on a level, search the next finer one, down to
    /// `max_working_size` (costs time on images without a board). Default
    /// true.
    pub try_finer_level: bool,
    /// Gaussian blur (working-level pixels) before the corner response.
    /// Default 1.0.
    pub blur_sigma: f32,
    /// Minimum grey-level difference between dark and bright squares.
    /// Default 8.
    pub min_contrast: f32,
    /// Half-size (full-resolution pixels) of the refinement window, at
    /// most 0.4 of the local square size. Blurred images (fitted edge width
    /// `s` with `3 s` above this) are refitted with a window of `3 s`, still
    /// at most 0.4 of the square size. Default 6.
    pub max_refine_window: usize,
}

impl Default for DetectOptions {
    fn default() -> Self {
        DetectOptions {
            allow_partial: false,
            max_working_size: 1024,
            coarse_working_size: 400,
            try_finer_level: true,
            blur_sigma: 1.0,
            min_contrast: 8.0,
            max_refine_window: 6,
        }
    }
}

/// A detected board.
#[derive(Clone, Debug, PartialEq)]
pub struct Detection {
    /// Sub-pixel corner positions `[u, v]` (pixel-centre convention), ordered
    /// row-major by `ids`.
    pub corners: Vec<[f64; 2]>,
    /// `[col, row]` of each corner in the pattern.
    pub ids: Vec<[u32; 2]>,
    /// Whether all `cols * rows` corners were found.
    pub complete: bool,
    /// Per-corner contrast-to-noise ratio of the sub-pixel fit (see the
    /// crate docs); higher is better.
    pub quality: Vec<f64>,
}

fn check_pattern(w: usize, h: usize, pattern: (usize, usize)) -> Result<(), Error> {
    let (pc, pr) = pattern;
    if pc < 2 || pr < 2 {
        return Err(Error::invalid(format!(
            "pattern ({pc}, {pr}) is too small: pattern counts inner corners (cols, rows) and both must be \
             at least 2 (a board of 3 x 3 squares has pattern (2, 2))"
        )));
    }
    let big = pc.max(pr).saturating_add(1).saturating_mul(2);
    let small = pc.min(pr).saturating_add(1).saturating_mul(2);
    if w >= MIN_SIDE && h >= MIN_SIDE && (big > w.max(h) || small > w.min(h)) {
        return Err(Error::invalid(format!(
            "pattern ({pc}, {pr}) cannot fit into a {w}x{h} image even with 2-pixel squares: check that \
             pattern counts inner corners (cols, rows), not squares or pixels"
        )));
    }
    Ok(())
}

/// The fewest corners a partial detection must have: 30% of the pattern,
/// at least 6 (small chance checkers in clutter stay unreported).
fn min_partial(pattern: (usize, usize)) -> usize {
    (pattern.0 * pattern.1 * 3).div_ceil(10).max(6).min(pattern.0 * pattern.1)
}

/// Corners whose junction-model fit has a lower contrast-to-noise ratio
/// are treated as not found (noise and texture give values near 1 to 2).
const MIN_QUALITY: f64 = 3.0;

/// Images smaller than this (either side) hold no detectable board:
/// `Ok(None)`.
const MIN_SIDE: usize = 8;

/// Detects the chessboard with `pattern = (cols, rows)` inner corners.
///
/// Returns `Ok(None)` when no board (or, unless `allow_partial`, no
/// complete board) is found; images smaller than 8 pixels on a side give
/// `Ok(None)`.
///
/// Errors (kind [`ErrorKind::InvalidInput`]) when a pattern dimension is below
/// 2, or the pattern could not fit into the image even with squares of 2
/// pixels.
pub fn detect_chessboard(image: &GrayImage, pattern: (usize, usize), options: &DetectOptions) -> Result<Option<Detection>, Error> {
    let (w, h) = (image.width(), image.height());
    check_pattern(w, h, pattern)?;
    if w < MIN_SIDE || h < MIN_SIDE {
        return Ok(None);
    }
    // Pyramid: from the finest level allowed (larger side <= limit) by
    // halvings down to the coarse size; search coarse to fine.
    let mut k = 1usize;
    let limit = options.max_working_size.max(64);
    while w.max(h) / k > limit {
        k *= 2;
    }
    // Factors from coarse (first) to fine (last).
    let coarse = options.coarse_working_size.clamp(64, limit);
    let mut factors = vec![k];
    while w.max(h) / factors[factors.len() - 1] > coarse && w.min(h) / (2 * factors[factors.len() - 1]) >= 2 * MIN_SIDE {
        let f = 2 * factors[factors.len() - 1];
        factors.push(f);
    }
    // Small patterns can start coarser still: down to squares of about 10
    // pixels for a board spanning half of the larger side (never below
    // 160 pixels).
    let enough = (20 * (pattern.0.max(pattern.1) + 1)).max(160);
    loop {
        let f = factors[factors.len() - 1];
        if w.max(h) / (2 * f) < enough || w.min(h) / (2 * f) < 2 * MIN_SIDE {
            break;
        }
        factors.push(2 * f);
    }
    factors.reverse();
    // The coarsest level straight from the image (one pass over it).
    let coarsest = Plane::downsample(image, factors[0]);
    // Fast rejection: no contrast at all on the coarsest level.
    let (mn, mx) = coarsest.data.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
    if !(mx - mn >= options.min_contrast) {
        return Ok(None);
    }
    if let Some(d) = detect_at(image, &coarsest, pattern, options, factors[0]) {
        return Ok(Some(d));
    }
    if !options.try_finer_level || factors.len() == 1 {
        return Ok(None);
    }
    // Finer levels: the finest from the image, the others by halving it.
    let finest = Plane::downsample(image, factors[factors.len() - 1]);
    let mut levels = vec![finest];
    for _ in 2..factors.len() {
        let next = levels[levels.len() - 1].half();
        levels.push(next);
    }
    levels.reverse();
    for (plane, k) in levels.iter().zip(&factors[1..]) {
        if let Some(d) = detect_at(image, plane, pattern, options, *k) {
            return Ok(Some(d));
        }
    }
    Ok(None)
}

/// Runs [`detect_chessboard`] on every image, in parallel (rayon).
pub fn detect_chessboards(images: &[GrayImage], pattern: (usize, usize), options: &DetectOptions) -> Vec<Result<Option<Detection>, Error>> {
    images.par_iter().map(|im| detect_chessboard(im, pattern, options)).collect()
}

fn detect_at(image: &GrayImage, work: &Plane, pattern: (usize, usize), options: &DetectOptions, k: usize) -> Option<Detection> {
    let (pc, pr) = pattern;
    if work.w < MIN_SIDE || work.h < MIN_SIDE {
        return None;
    }
    let blurred = work.gaussian(options.blur_sigma);
    let cands = response::find_candidates(&blurred, 0.2, 0.005, 4000);
    let need = if options.allow_partial { 4 } else { (pc * pr * 3).div_ceil(4) };
    if cands.len() < need {
        return None;
    }
    let grower = Grower {
        img: &blurred,
        cands: &cands,
        index: Index::new(&cands, work.w, work.h, 8.0),
        params: GrowParams { min_contrast: options.min_contrast, max_dim: pc.max(pr), min_dim: pc.min(pr) },
    };
    let mut tried = vec![false; cands.len()];
    let mut best: Option<grid::Grid> = None;
    let max_seeds = 80.min(cands.len());
    let mut seeds = 0;
    for s in 0..cands.len() {
        if seeds >= max_seeds {
            break;
        }
        if tried[s] {
            continue;
        }
        seeds += 1;
        let mut used = vec![false; cands.len()];
        let Some(mut g) = grower.seed(s, &used) else { continue };
        for c in g.cand.iter().flatten() {
            used[*c as usize] = true;
        }
        let fits = grower.grow(&mut g, &mut used);
        tried[s] = true;
        if !fits {
            // Larger than the pattern: a different board, or clutter.
            for c in g.cand.iter().flatten() {
                tried[*c as usize] = true;
            }
            continue;
        }
        let full_shape = (g.cols == pc && g.rows == pr) || (g.cols == pr && g.rows == pc);
        if full_shape && g.found() >= need {
            for c in g.cand.iter().flatten() {
                tried[*c as usize] = true;
            }
            if let Some(d) = finish(image, &blurred, &g, pattern, options, k) {
                if d.complete {
                    return Some(d);
                }
            }
            if options.allow_partial && best.as_ref().is_none_or(|b| b.found() < g.found()) {
                best = Some(g);
            }
            continue;
        }
        if options.allow_partial && g.found() >= 4 && best.as_ref().is_none_or(|b| b.found() < g.found()) {
            best = Some(g);
        }
    }
    let g = best?;
    finish(image, &blurred, &g, pattern, options, k).filter(|d| options.allow_partial || d.complete)
}

/// Whether a complete `gr x gc` grid (working-level positions `wp`) is
/// part of a larger board: for each side, the next line is predicted by
/// second-order extrapolation, pulled onto the nearest junction by
/// [`subpix::coarse_refine`] and checked with the weak X test and the
/// alternating polarity; a side where at least 60% of the line passes
/// means more board lies beyond.
fn extends_beyond(work: &Plane, wp: &[Option<[f32; 2]>], gr: usize, gc: usize, min_contrast: f32) -> bool {
    let Some(pts): Option<Vec<[f32; 2]>> = wp.iter().copied().collect() else { return false };
    // Each side as (line length, point at (line index i, depth d)) with depth
    // 0 the border line.
    let at = |side: usize, i: usize, d: usize| -> [f32; 2] {
        match side {
            0 => pts[d * gc + i],
            1 => pts[(gr - 1 - d) * gc + i],
            2 => pts[i * gc + d],
            _ => pts[i * gc + gc - 1 - d],
        }
    };
    for side in 0..4 {
        let (len, depth) = if side < 2 { (gc, gr) } else { (gr, gc) };
        let mut hits = 0;
        let need = (3 * len.max(2)).div_ceil(5);
        for i in 0..len {
            if hits + (len - i) < need {
                break;
            }
            let p1 = at(side, i, 0);
            let p2 = at(side, i, 1);
            let s1 = [p1[0] - p2[0], p1[1] - p2[1]];
            let mut step = s1;
            if depth >= 3 {
                let p3 = at(side, i, 2);
                let s0 = [p2[0] - p3[0], p2[1] - p3[1]];
                let dd = [s1[0] - s0[0], s1[1] - s0[1]];
                if dd[0].hypot(dd[1]) < 0.4 * s1[0].hypot(s1[1]) {
                    step = [s1[0] + dd[0], s1[1] + dd[1]];
                }
            }
            let pred = [p1[0] + step[0], p1[1] + step[1]];
            if pred[0] < 1.0 || pred[1] < 1.0 || pred[0] > work.w as f32 - 2.0 || pred[1] > work.h as f32 - 2.0 {
                continue;
            }
            // Axis along the line at the border.
            let q = if i + 1 < len { at(side, i + 1, 0) } else { at(side, i - 1, 0) };
            let u = if i + 1 < len { [q[0] - p1[0], q[1] - p1[1]] } else { [p1[0] - q[0], p1[1] - q[1]] };
            let ns = step[0].hypot(step[1]);
            let cw = ((0.35 * ns.min(u[0].hypot(u[1]))).round() as usize).clamp(2, 8);
            let Some(c) = subpix::coarse_refine(work, pred, cw) else { continue };
            if (c[0] - pred[0]).hypot(c[1] - pred[1]) > 0.4 * ns {
                continue;
            }
            let (Some(pn), Some(po)) = (grid::x_test_weak(work, c, u, step, min_contrast), grid::x_test_weak(work, p1, u, step, min_contrast)) else {
                continue;
            };
            if pn != po {
                hits += 1;
            }
        }
        if hits >= need {
            return true;
        }
    }
    false
}

/// Fills holes, refines at full resolution, validates and labels.
fn finish(image: &GrayImage, work: &Plane, g: &grid::Grid, pattern: (usize, usize), options: &DetectOptions, k: usize) -> Option<Detection> {
    let (w_img, h_img) = (image.width(), image.height());
    let (gr, gc) = (g.rows, g.cols);
    let kf = k as f64;
    let off = (kf - 1.0) / 2.0;
    let to_full = |p: [f32; 2]| [kf * p[0] as f64 + off, kf * p[1] as f64 + off];
    let to_work = |p: [f64; 2]| [((p[0] - off) / kf) as f32, ((p[1] - off) / kf) as f32];
    // Working-level positions with holes re-predicted from found neighbours.
    let mut wp: Vec<Option<[f32; 2]>> = (0..gr * gc).map(|i| g.cand[i].map(|_| g.pts[i])).collect();
    let axis = |pts: &[[f32; 2]], r: usize, c: usize| -> ([f32; 2], [f32; 2]) {
        let p = |r: usize, c: usize| pts[r * gc + c];
        let u = if c + 1 < gc && c > 0 {
            let (a, b) = (p(r, c + 1), p(r, c - 1));
            [(a[0] - b[0]) / 2.0, (a[1] - b[1]) / 2.0]
        } else if c + 1 < gc {
            let (a, b) = (p(r, c + 1), p(r, c));
            [a[0] - b[0], a[1] - b[1]]
        } else {
            let (a, b) = (p(r, c), p(r, c - 1));
            [a[0] - b[0], a[1] - b[1]]
        };
        let v = if r + 1 < gr && r > 0 {
            let (a, b) = (p(r + 1, c), p(r - 1, c));
            [(a[0] - b[0]) / 2.0, (a[1] - b[1]) / 2.0]
        } else if r + 1 < gr {
            let (a, b) = (p(r + 1, c), p(r, c));
            [a[0] - b[0], a[1] - b[1]]
        } else {
            let (a, b) = (p(r, c), p(r - 1, c));
            [a[0] - b[0], a[1] - b[1]]
        };
        (u, v)
    };
    // Refine the matched corners at full resolution.
    let mut full: Vec<Option<([f64; 2], f64)>> = vec![None; gr * gc];
    let base_window = options.max_refine_window.max(2);
    let window = |r: usize, c: usize| -> ([f64; 2], [f64; 2], usize, usize) {
        let (u, v) = axis(&g.pts, r, c);
        let (uf, vf) = ([u[0] as f64 * kf, u[1] as f64 * kf], [v[0] as f64 * kf, v[1] as f64 * kf]);
        let sp = (uf[0].hypot(uf[1])).min(vf[0].hypot(vf[1]));
        let w_max = ((0.4 * sp).round() as usize).max(2);
        let win = w_max.min(base_window);
        (uf, vf, win, w_max)
    };
    let min_c = options.min_contrast as f64 * 0.5;
    // The edge width (blur) is similar over the board: carry it over.
    let mut s_hint: Option<f64> = None;
    for i in 0..gr * gc {
        let Some(p) = wp[i] else { continue };
        let (uf, vf, win, w_max) = window(i / gc, i % gc);
        if let Some(rf) = subpix::refine(image, to_full(p), uf, vf, win, w_max, s_hint, min_c) {
            if rf.quality >= MIN_QUALITY {
                full[i] = Some((rf.pos, rf.quality));
                if rf.edge_width.is_finite() {
                    s_hint = Some(s_hint.map_or(rf.edge_width, |h| 0.7 * h + 0.3 * rf.edge_width));
                }
            }
        }
    }
    // Fill holes: predict from refined neighbours (midpoints, else second
    // order extrapolation), refine, and keep what passes the X test.
    for _pass in 0..3 {
        let mut changed = false;
        for i in 0..gr * gc {
            if full[i].is_some() {
                continue;
            }
            let (r, c) = ((i / gc) as isize, (i % gc) as isize);
            let get = |r: isize, c: isize| -> Option<[f64; 2]> {
                if r < 0 || c < 0 || r >= gr as isize || c >= gc as isize {
                    None
                } else {
                    full[r as usize * gc + c as usize].map(|f| f.0)
                }
            };
            let mut mids = Vec::new();
            let mut extr = Vec::new();
            for (dr, dc) in [(0isize, 1isize), (1, 0)] {
                if let (Some(p), Some(q)) = (get(r - dr, c - dc), get(r + dr, c + dc)) {
                    mids.push([0.5 * (p[0] + q[0]), 0.5 * (p[1] + q[1])]);
                }
            }
            for (dr, dc) in [(0isize, 1isize), (0, -1), (1, 0), (-1, 0)] {
                if let (Some(p1), Some(p2)) = (get(r + dr, c + dc), get(r + 2 * dr, c + 2 * dc)) {
                    let e = match get(r + 3 * dr, c + 3 * dc) {
                        Some(p3) => [3.0 * p1[0] - 3.0 * p2[0] + p3[0], 3.0 * p1[1] - 3.0 * p2[1] + p3[1]],
                        None => [2.0 * p1[0] - p2[0], 2.0 * p1[1] - p2[1]],
                    };
                    extr.push(e);
                }
            }
            let src = if mids.is_empty() { &extr } else { &mids };
            if src.is_empty() {
                continue;
            }
            let n = src.len() as f64;
            let pred = [src.iter().map(|p| p[0]).sum::<f64>() / n, src.iter().map(|p| p[1]).sum::<f64>() / n];
            let (uf, vf, win, w_max) = window(r as usize, c as usize);
            let (u, v) = axis(&g.pts, r as usize, c as usize);
            let spw = (u[0].hypot(u[1])).min(v[0].hypot(v[1]));
            let cw = ((0.35 * spw).round() as usize).clamp(2, 12);
            let Some(pw) = subpix::coarse_refine(work, to_work(pred), cw) else { continue };
            let pred = to_full(pw);
            let Some(rf) = subpix::refine(image, pred, uf, vf, win, w_max, s_hint, min_c) else { continue };
            let moved = (rf.pos[0] - pred[0]).hypot(rf.pos[1] - pred[1]);
            if moved > 0.4 * (uf[0].hypot(uf[1])).min(vf[0].hypot(vf[1])) {
                continue;
            }
            let q = to_work(rf.pos);
            if q[0] < 1.0 || q[1] < 1.0 || q[0] > work.w as f32 - 2.0 || q[1] > work.h as f32 - 2.0 {
                continue;
            }
            // Expected polarity: opposite to that of the row/column neighbours.
            let pol = grid::x_test_weak(work, q, u, v, options.min_contrast);
            let mut agree = pol.is_some() && rf.quality >= MIN_QUALITY;
            if let Some(pn) = pol {
                for (dr, dc) in [(0isize, 1isize), (0, -1), (1, 0), (-1, 0)] {
                    let (rr, cc) = (r + dr, c + dc);
                    if rr < 0 || cc < 0 || rr >= gr as isize || cc >= gc as isize {
                        continue;
                    }
                    if let Some(nq) = wp[rr as usize * gc + cc as usize] {
                        if grid::x_test_weak(work, nq, u, v, options.min_contrast) == Some(pn) {
                            agree = false;
                        }
                    }
                }
            }
            if agree {
                full[i] = Some((rf.pos, rf.quality));
                wp[i] = Some(q);
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    // Colour check: cells alternate.
    let mut cells = [Vec::new(), Vec::new()];
    for r in 0..gr - 1 {
        for c in 0..gc - 1 {
            let q = [wp[r * gc + c], wp[r * gc + c + 1], wp[(r + 1) * gc + c], wp[(r + 1) * gc + c + 1]];
            if let [Some(a), Some(b), Some(cc), Some(d)] = q {
                let m = [(a[0] + b[0] + cc[0] + d[0]) / 4.0, (a[1] + b[1] + cc[1] + d[1]) / 4.0];
                cells[(r + c) % 2].push(work.bilinear(m[0], m[1]));
            }
        }
    }
    if !cells[0].is_empty() && !cells[1].is_empty() {
        let m0 = cells[0].iter().sum::<f32>() / cells[0].len() as f32;
        let m1 = cells[1].iter().sum::<f32>() / cells[1].len() as f32;
        let mid = 0.5 * (m0 + m1);
        let bad0 = cells[0].iter().filter(|&&x| (x > mid) != (m0 > mid)).count();
        let bad1 = cells[1].iter().filter(|&&x| (x > mid) != (m1 > mid)).count();
        let total = cells[0].len() + cells[1].len();
        if (m0 - m1).abs() < options.min_contrast || (bad0 + bad1) * 10 > total {
            return None;
        }
    }
    let found = full.iter().filter(|f| f.is_some()).count();
    let complete = found == pattern.0 * pattern.1;
    if complete && {
        // Check on the next finer level when the squares are small on this
        // one (a further line of small squares may have been missed).
        let min_step = (0..gr * gc)
            .filter_map(|i| {
                let (r, c) = (i / gc, i % gc);
                let p = wp[i]?;
                let q = if c + 1 < gc { wp[i + 1]? } else { wp[i - 1]? };
                let e = if r + 1 < gr { wp[i + gc]? } else { wp[i - gc]? };
                Some((p[0] - q[0]).hypot(p[1] - q[1]).min((p[0] - e[0]).hypot(p[1] - e[1])))
            })
            .fold(f32::INFINITY, f32::min);
        let mut kc = if min_step < 16.0 { (k / 2).max(1) } else { k };
        while w_img.max(h_img) / kc > 2048 {
            kc *= 2;
        }
        // Only the region around the board (plus 1.6 squares) is needed.
        let pts: Vec<[f64; 2]> = full.iter().flatten().map(|f| f.0).collect();
        let (mut x0, mut y0, mut x1, mut y1) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
        for p in &pts {
            x0 = x0.min(p[0]);
            y0 = y0.min(p[1]);
            x1 = x1.max(p[0]);
            y1 = y1.max(p[1]);
        }
        let span = (x1 - x0).max(y1 - y0) / (gr.min(gc).max(2) - 1) as f64;
        let m = 1.6 * span.max(1.0);
        let align = |v: f64| ((v.max(0.0) as usize) / kc) * kc;
        let (cx0, cy0) = (align(x0 - m), align(y0 - m));
        let (cx1, cy1) = ((x1 + m).max(0.0) as usize + 1, (y1 + m).max(0.0) as usize + 1);
        let kcf = kc as f64;
        let offc = (kcf - 1.0) / 2.0;
        let to_c = |p: [f64; 2]| [((p[0] - cx0 as f64 - offc) / kcf) as f32, ((p[1] - cy0 as f64 - offc) / kcf) as f32];
        let wpc: Vec<Option<[f32; 2]>> = full.iter().map(|f| f.map(|(p, _)| to_c(p))).collect();
        match image.crop(cx0, cy0, cx1, cy1) {
            Some(_) if kc == k && cx0 == 0 && cy0 == 0 => extends_beyond(work, &wpc, gr, gc, options.min_contrast),
            Some(sub) => {
                let plane = Plane::downsample(&sub, kc);
                plane.w >= MIN_SIDE && plane.h >= MIN_SIDE && extends_beyond(&plane, &wpc, gr, gc, options.min_contrast)
            }
            None => false,
        }
    } {
        // More board than the pattern: a board of another size.
        return None;
    }
    if !complete && (!options.allow_partial || found < min_partial(pattern)) {
        return None;
    }
    let pts: Vec<Option<[f64; 2]>> = full.iter().map(|f| f.map(|x| x.0)).collect();
    let lab = order::choose(&pts, gr, gc, pattern, complete, work, to_work)?;
    // Partial boards whose colours fix the origin of complete ones: shift
    // the ids by one column (or row) if needed so that, as on a complete
    // board, the square between (c, r) and (c + 1, r + 1) is dark exactly
    // when c + r is even.
    let (mut dc, mut dr) = (0u32, 0u32);
    if !complete && pattern.0.is_multiple_of(2) != pattern.1.is_multiple_of(2) {
        let at = |i: usize, j: usize| {
            let (r, c) = lab.map(i, j, gr, gc);
            pts[r * gc + c]
        };
        let (mut sum, mut n) = ([0f64; 2], [0usize; 2]);
        for i in 0..lab.rows - 1 {
            for j in 0..lab.cols - 1 {
                if let (Some(a), Some(b), Some(c), Some(d)) = (at(i, j), at(i, j + 1), at(i + 1, j), at(i + 1, j + 1)) {
                    let q = to_work([(a[0] + b[0] + c[0] + d[0]) / 4.0, (a[1] + b[1] + c[1] + d[1]) / 4.0]);
                    sum[(i + j) % 2] += work.bilinear(q[0], q[1]) as f64;
                    n[(i + j) % 2] += 1;
                }
            }
        }
        if n[0] > 0 && n[1] > 0 && sum[0] / n[0] as f64 > sum[1] / n[1] as f64 {
            if lab.cols < pattern.0 {
                dc = 1;
            } else if lab.rows < pattern.1 {
                dr = 1;
            }
        }
    }
    let mut det = Detection { corners: Vec::new(), ids: Vec::new(), complete, quality: Vec::new() };
    for i in 0..lab.rows {
        for j in 0..lab.cols {
            let (r, c) = lab.map(i, j, gr, gc);
            if let Some((p, q)) = full[r * gc + c] {
                det.corners.push(p);
                det.ids.push([j as u32 + dc, i as u32 + dr]);
                det.quality.push(q);
            }
        }
    }
    Some(det)
}
