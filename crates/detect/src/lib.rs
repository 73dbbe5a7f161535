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
//!    verified (a fit must be about as sharp and as close as its
//!    neighbours', or else stay put in a window of half the size: at a
//!    board's cut, a fisheye's rim or an occluder, a fit settles on the
//!    cut); every link between grid neighbours must run
//!    along an edge between a dark and a light square, else the group of
//!    corners it ties to the rest goes (a covered row is not bridged);
//!    every corner must agree with its predictions from its grid
//!    neighbours (interpolation, extrapolation, parallelogram, within a
//!    fraction of the local step), no two corners may share a junction and
//!    every cell must turn the same way, else the corner is dropped (so a
//!    board with such a corner is not complete); the squares must
//!    alternate in colour; a complete grid with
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
//! # Accuracy and speed (measured December 2026, 2-core VMs)
//!
//! Against OpenCV 5.1 (single thread) on the same inputs (accuracy on an
//! AMD EPYC VM, speed on an Intel Xeon VM):
//!
//! * Rendered 640 x 480 boards (9 x 6 inner corners, blur 0.5 to 1.5 px,
//!   noise 1 to 4 gray levels; 20 to 30 images per row), RMS corner error
//!   in pixels:
//!
//!   | scene                      | camcal | SB + ACCURACY | classic + cornerSubPix |
//!   |----------------------------|--------|---------------|------------------------|
//!   | tilt up to 10 degrees      | 0.022  | 0.049         | 0.056                  |
//!   | tilt up to 40 degrees      | 0.017  | 0.122         | 0.055                  |
//!   | tilt up to 60 degrees      | 0.019  | 0.209         | 0.058                  |
//!   | tilt 30, barrel k1 = -0.25 | 0.018  | 0.083         | 0.055                  |
//!   | 1600 x 1200, tilt 40       | 0.026  | 0.037         | 0.065                  |
//!
//! * Time per image relative to `findChessboardCorners` (`ADAPTIVE_THRESH |
//!   NORMALIZE_IMAGE`) + `cornerSubPix` (11 x 11), one thread each, called
//!   from Python, median over images (`bench/bench_detect.py`, rendered 9 x 6
//!   boards; 2-core Intel Xeon VM, December 15; `docs/benchmarks.md`):
//!   0.35 x at 640 x 480 (about 1 ms), 0.08 x at 1920 x 1080, 0.04 x at
//!   4000 x 3000 (about 4.5 ms), and 0.04 x on 640 x 480 images without a
//!   board (textured clutter, about 2.5 ms; 0.01 x on noise and blank
//!   images).
//! * No position- or scale-dependent bias was found on photo-like renders
//!   (640 x 480, 4 x 6 inner corners, squares 25 to 40 px, tilt up to 40
//!   degrees, 40 images per case, JPEG quality 85 to 95): with a Gaussian
//!   blur of 1.2 px, an anisotropic blur (1.6 x 0.8 px), or vignetting
//!   (45% at the image corners) plus a 25% gradient, camcal's mean error
//!   stays below 0.001 px in every direction, the mean radial component
//!   below 0.001 px and the RMS error 0.012 to 0.016 px (SB: 0.04 to 0.07
//!   px RMS and a radial bias of -0.04 px under vignetting; classic: 0.04
//!   px). Calibrating (brown5, p1 = p2 = k3 = 0) from these corners gives
//!   fx within 0.1 px of the truth (700), SB's corners 1 to 2 px above it.
//!   A point-asymmetric lens blur (a radially ramped defocus disc) shifts
//!   every detector's corners alike (by the blur's centroid): that is the
//!   image, not a detector bias.
//!
//! # Limitations
//!
//! * With `allow_partial`, a partial board found on one level is returned
//!   only if no finer level gives the complete board.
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

mod board;
mod error;
pub mod grid;
mod image;
mod maxima;
pub mod order;
pub mod response;
mod ring;
mod scratch;
pub mod subpix;

pub use crate::error::{Error, ErrorKind};
pub use crate::image::GrayImage;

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
    /// Gaussian blur (working-level pixels) before the corner response,
    /// used within 0 to 16 (1 if not finite). Default 1.0.
    pub blur_sigma: f32,
    /// Minimum gray-level difference between dark and bright squares.
    /// Default 8.
    pub min_contrast: f32,
    /// Half-size (full-resolution pixels) of the refinement window, at
    /// most 0.4 of the local square size. Blurred images (fitted edge width
    /// `s` with `3 s` above this) are refitted with a window of `3 s`, still
    /// at most 0.4 of the square size; used within 2 to 64. Default 6.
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

/// Images smaller than this (either side) hold no detectable board:
/// `Ok(None)`.
pub(crate) const MIN_SIDE: usize = 8;

/// Detects the chessboard with `pattern = (cols, rows)` inner corners.
///
/// Returns `Ok(None)` when no board (or, unless `allow_partial`, no
/// complete board) is found; images smaller than 8 pixels on a side give
/// `Ok(None)`.
///
/// Errors (kind [`ErrorKind::InvalidInput`]) when a pattern dimension is below
/// 2, or the pattern could not fit into the image even with squares of 2
/// pixels.
pub fn detect_chessboard(
    image: &GrayImage,
    pattern: (usize, usize),
    options: &DetectOptions,
) -> Result<Option<Detection>, Error> {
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
    while w.max(h) / factors[factors.len() - 1] > coarse && w.min(h) / (2 * factors[factors.len() - 1]) >= 2 * MIN_SIDE
    {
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
    let (mn, mx) = coarsest.range();
    if !(mx - mn >= options.min_contrast) {
        return Ok(None);
    }
    // A partial board (allow_partial) may be complete on a finer level: it
    // is kept while the finer levels are searched, and returned (the one
    // with the most corners) only if none gives a complete board.
    let mut partial: Option<Detection> = None;
    let keep = |d: Detection, partial: &mut Option<Detection>| -> Option<Detection> {
        if d.complete {
            return Some(d);
        }
        if partial.as_ref().is_none_or(|b| b.corners.len() < d.corners.len()) {
            *partial = Some(d);
        }
        None
    };
    if let Some(d) = board::detect_at(image, &coarsest, pattern, options, factors[0]) {
        if let Some(d) = keep(d, &mut partial) {
            return Ok(Some(d));
        }
    }
    if !options.try_finer_level || factors.len() == 1 {
        return Ok(partial);
    }
    // Finer levels, each straight from the image and only when needed (the
    // finest, full-size one is the most expensive to build).
    for &k in &factors[1..] {
        let plane = Plane::downsample(image, k);
        if let Some(d) = board::detect_at(image, &plane, pattern, options, k) {
            if let Some(d) = keep(d, &mut partial) {
                return Ok(Some(d));
            }
        }
    }
    Ok(partial)
}

/// Runs [`detect_chessboard`] on every image, in parallel (rayon).
pub fn detect_chessboards(
    images: &[GrayImage],
    pattern: (usize, usize),
    options: &DetectOptions,
) -> Vec<Result<Option<Detection>, Error>> {
    images.par_iter().map(|im| detect_chessboard(im, pattern, options)).collect()
}
