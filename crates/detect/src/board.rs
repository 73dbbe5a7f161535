//! From candidates to a verified, labelled board: seeds and growth
//! ([`crate::grid`]), full-resolution refinement ([`crate::subpix`]), hole
//! filling, the colour and larger-board checks, and the labelling
//! ([`crate::order`]).

use crate::grid::{self, GrowParams, Grower, Index};
use crate::image::{GrayImage, Plane};
use crate::{order, response, subpix, DetectOptions, Detection, MIN_SIDE};

/// The fewest corners a partial detection must have: 30% of the pattern,
/// at least 6 (small chance checkers in clutter stay unreported).
fn min_partial(pattern: (usize, usize)) -> usize {
    (pattern.0 * pattern.1 * 3).div_ceil(10).max(6).min(pattern.0 * pattern.1)
}

/// Corners whose junction-model fit has a lower contrast-to-noise ratio
/// are treated as not found (noise and texture give values near 1 to 2).
const MIN_QUALITY: f64 = 3.0;

/// Searches one pyramid level `work` (factor `k`): candidates, seeds
/// (strongest first, at most 80), growth, and [`finish`] for grids of the
/// pattern's shape; the first complete board wins, else (with
/// `allow_partial`) the grid with the most corners.
pub(crate) fn detect_at(
    image: &GrayImage,
    work: &Plane,
    pattern: (usize, usize),
    options: &DetectOptions,
    k: usize,
) -> Option<Detection> {
    let (pc, pr) = pattern;
    if work.w < MIN_SIDE || work.h < MIN_SIDE {
        return None;
    }
    // Option values are user input: keep them in a sane range.
    let blurred = work.gaussian(if options.blur_sigma.is_finite() { options.blur_sigma.clamp(0.0, 16.0) } else { 1.0 });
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
    // Each side as (line length, point at (line index i, depth d)) with depth
    // 0 the border line; `None` where a corner is missing.
    let at = |side: usize, i: usize, d: usize| -> Option<[f32; 2]> {
        match side {
            0 => wp[d * gc + i],
            1 => wp[(gr - 1 - d) * gc + i],
            2 => wp[i * gc + d],
            _ => wp[i * gc + gc - 1 - d],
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
            let (Some(p1), Some(p2)) = (at(side, i, 0), at(side, i, 1)) else { continue };
            let s1 = [p1[0] - p2[0], p1[1] - p2[1]];
            let mut step = s1;
            if let Some(p3) = if depth >= 3 { at(side, i, 2) } else { None } {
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
            let Some(q) = (if i + 1 < len { at(side, i + 1, 0) } else { at(side, i - 1, 0) }) else { continue };
            let u = if i + 1 < len { [q[0] - p1[0], q[1] - p1[1]] } else { [p1[0] - q[0], p1[1] - q[1]] };
            let ns = step[0].hypot(step[1]);
            let cw = ((0.35 * ns.min(u[0].hypot(u[1]))).round() as usize).clamp(2, 8);
            let Some(c) = subpix::coarse_refine(work, pred, cw) else { continue };
            if (c[0] - pred[0]).hypot(c[1] - pred[1]) > 0.4 * ns {
                continue;
            }
            let (Some(pn), Some(po)) =
                (grid::x_test_weak(work, c, u, step, min_contrast), grid::x_test_weak(work, p1, u, step, min_contrast))
            else {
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

/// How far corner `i` (of a `gr x gc` grid of refined positions) is from
/// the best of its predictions from grid neighbours, each as a fraction of
/// that prediction's tolerance; above 1 the corner is inconsistent. The
/// predictions and their tolerances (relative to the step between the
/// neighbours used), along each grid axis: the cubic interpolation
/// `(-p(-2) + 4 p(-1) + 4 p(1) - p(2)) / 6` (0.15), the midpoint of
/// `p(+-1)` (0.35), and from either side the second-order extrapolation
/// `3 p1 - 3 p2 + p3` (0.25) or the first-order `2 p1 - p2` (0.5); and the
/// parallelogram rule from the three other corners of each cell (0.4).
/// On exactly rendered boards 84 to 102 degrees off-axis in a 194-degree
/// fisheye the true corners stay within 0.003, 0.28, 0.055, 0.78 (first
/// order, in the bends: only used without better) and 0.30 of the step
/// (99th percentiles 0.002, 0.12, 0.047, 0.24, 0.15); a corner on a
/// neighbour's junction is a whole step off. `None` when no prediction is
/// possible.
fn inconsistency(pts: &[Option<[f64; 2]>], gr: usize, gc: usize, i: usize) -> Option<f64> {
    let p = pts[i]?;
    let (r, c) = ((i / gc) as isize, (i % gc) as isize);
    let get = |r: isize, c: isize| -> Option<[f64; 2]> {
        if r < 0 || c < 0 || r >= gr as isize || c >= gc as isize {
            None
        } else {
            pts[r as usize * gc + c as usize]
        }
    };
    let d = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
    let mut best: Option<f64> = None;
    let mut push = |pred: [f64; 2], step: f64, tol: f64| {
        if step > 1e-9 {
            let e = d(p, pred) / (tol * step);
            best = Some(best.map_or(e, |b: f64| b.min(e)));
        }
    };
    for (dr, dc) in [(0isize, 1isize), (1, 0)] {
        let at = |k: isize| get(r + k * dr, c + k * dc);
        if let (Some(a), Some(b)) = (at(-1), at(1)) {
            let step = 0.5 * d(a, b);
            push([0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])], step, 0.35);
            if let (Some(a2), Some(b2)) = (at(-2), at(2)) {
                let pred = [
                    (-a2[0] + 4.0 * a[0] + 4.0 * b[0] - b2[0]) / 6.0,
                    (-a2[1] + 4.0 * a[1] + 4.0 * b[1] - b2[1]) / 6.0,
                ];
                push(pred, step, 0.15);
            }
        }
        for s in [-1isize, 1] {
            if let (Some(p1), Some(p2)) = (at(s), at(2 * s)) {
                match at(3 * s) {
                    Some(p3) => {
                        push([3.0 * p1[0] - 3.0 * p2[0] + p3[0], 3.0 * p1[1] - 3.0 * p2[1] + p3[1]], d(p1, p2), 0.25)
                    }
                    None => push([2.0 * p1[0] - p2[0], 2.0 * p1[1] - p2[1]], d(p1, p2), 0.5),
                }
            }
        }
    }
    for (dr, dc) in [(1isize, 1isize), (1, -1), (-1, 1), (-1, -1)] {
        if let (Some(a), Some(b), Some(o)) = (get(r + dr, c), get(r, c + dc), get(r + dr, c + dc)) {
            push([a[0] + b[0] - o[0], a[1] + b[1] - o[1]], d(a, o).min(d(b, o)), 0.4);
        }
    }
    best
}

/// Drops corners that disagree with their grid neighbours (see
/// [`inconsistency`]), worst first, until every remaining corner is
/// consistent; also corners without any found neighbour to check against,
/// the worse of two corners on the same junction (closer than 1 pixel), and
/// the worst corner of a cell whose four corners turn the other way than
/// the majority of cells (a swap). Returns the number dropped.
fn drop_inconsistent(full: &mut [Option<([f64; 2], f64)>], gr: usize, gc: usize) -> usize {
    let mut dropped = 0;
    loop {
        let pts: Vec<Option<[f64; 2]>> = full.iter().map(|f| f.map(|x| x.0)).collect();
        let mut e: Vec<f64> = (0..gr * gc)
            .map(|i| if pts[i].is_some() { inconsistency(&pts, gr, gc, i).unwrap_or(f64::INFINITY) } else { 0.0 })
            .collect();
        // Two corners on one junction: the worse one goes.
        let found: Vec<usize> = (0..gr * gc).filter(|&i| pts[i].is_some()).collect();
        for (i, j) in close_pairs(&pts, &found) {
            let worse = if e[i] > e[j] { i } else { j };
            e[worse] = f64::INFINITY;
        }
        // Cells turning the wrong way: their worst corner goes.
        let mut turn = Vec::new();
        for r in 0..gr.saturating_sub(1) {
            for c in 0..gc.saturating_sub(1) {
                let q = [r * gc + c, r * gc + c + 1, (r + 1) * gc + c + 1, (r + 1) * gc + c];
                let [Some(a), Some(b), Some(cc), Some(d)] = q.map(|i| pts[i]) else { continue };
                // Signed area and the turn at every vertex.
                let v = [a, b, cc, d];
                let mut signs = [0f64; 4];
                for k in 0..4 {
                    let (p0, p1, p2) = (v[k], v[(k + 1) % 4], v[(k + 2) % 4]);
                    signs[k] = (p1[0] - p0[0]) * (p2[1] - p1[1]) - (p1[1] - p0[1]) * (p2[0] - p1[0]);
                }
                turn.push((q, signs));
            }
        }
        let pos = turn.iter().filter(|t| t.1.iter().all(|&x| x > 0.0)).count();
        let neg = turn.iter().filter(|t| t.1.iter().all(|&x| x < 0.0)).count();
        let sign = if pos >= neg { 1.0 } else { -1.0 };
        for (q, signs) in &turn {
            if !signs.iter().all(|&x| x * sign > 0.0) {
                let worst = *q.iter().max_by(|&&i, &&j| e[i].total_cmp(&e[j])).unwrap();
                e[worst] = f64::INFINITY;
            }
        }
        let mut worst: Option<(usize, f64)> = None;
        for i in found {
            if e[i] > 1.0 && worst.is_none_or(|w| e[i] > w.1) {
                worst = Some((i, e[i]));
            }
        }
        let Some((i, _)) = worst else { return dropped };
        full[i] = None;
        dropped += 1;
    }
}

/// The pairs `(i, j)`, `i < j`, of the points `found` (indices into `pts`,
/// ascending) closer than 1 pixel, in the order of `i`, then `j`: a sweep
/// along `u` (sorted once) instead of all pairs, which cost a board of
/// thousands of corners seconds for every corner it dropped.
fn close_pairs(pts: &[Option<[f64; 2]>], found: &[usize]) -> Vec<(usize, usize)> {
    let at = |i: usize| pts[i].unwrap_or([f64::NAN; 2]);
    let mut by_u = found.to_vec();
    by_u.sort_by(|&a, &b| at(a)[0].total_cmp(&at(b)[0]));
    let mut pairs = Vec::new();
    for (k, &i) in by_u.iter().enumerate() {
        let p = at(i);
        for &j in &by_u[k + 1..] {
            let q = at(j);
            if !(q[0] - p[0] < 1.0) {
                break; // sorted: every later point is at least 1 px further along u
            }
            if (p[0] - q[0]).hypot(p[1] - q[1]) < 1.0 {
                pairs.push((i.min(j), i.max(j)));
            }
        }
    }
    pairs.sort_unstable();
    pairs
}

/// Whether a refined corner (grid index `i`, fitted edge width and residual
/// rms `fit`) fits like the refined corners around it (its eight
/// neighbours in `full`, with `fits` theirs): an edge width at most twice
/// their median (or, with none known, the board's running width `s_hint`)
/// plus 0.25 px, and a residual at most twice their median plus one gray
/// level.
///
/// Blur and noise vary slowly over a board (focus, motion, light), so a
/// true junction is fitted as sharply and as closely as its neighbours. A
/// fit that settled elsewhere is not: beside the cut of a board (a circular
/// fisheye's rim, an occluder) a hole's start, a prediction, can be several
/// pixels off, and the junction model then explains the cut and an edge
/// with a wide junction on neither; or the cut covers part of the window,
/// which the point-symmetric model cannot fit. A corner that does not pass
/// must then keep its place in a window of half the size ([`stays_put`]),
/// because near a fisheye's rim, where squares are small and curved,
/// correct corners fit up to 6 times worse than their neighbours. On the
/// photos of ../shared/data cut by circular masks and by rectangles of any
/// gray (30 thousand corners), 50 corners were reported 0.5 to 25 px off
/// before these checks (widths up to 50 times their neighbours', residuals
/// 1.8 to 5.8 times); with them, none, and under 0.1 % of the correct
/// corners fewer; the uncut photos give the same corners as before.
fn like_neighbours(fit: [f64; 2], neighbours: Neighbours, s_hint: Option<f64>) -> bool {
    let [width, rms] = fit;
    // Unknown values (a failed model fit) have quality 0, refused anyway.
    let sharp = match neighbours.width.or(s_hint) {
        Some(w) if width.is_finite() && w.is_finite() => width <= 2.0 * w + 0.25,
        _ => true,
    };
    let close = match neighbours.rms {
        Some(m) if rms.is_finite() => rms <= 2.0 * m + 1.0,
        _ => true,
    };
    sharp && close
}

/// The median edge width and residual rms of the fits of corner `i`'s (up
/// to 8) refined grid neighbours.
#[derive(Clone, Copy)]
struct Neighbours {
    width: Option<f64>,
    rms: Option<f64>,
}

impl Neighbours {
    fn of(fits: &[[f64; 2]], full: &[Option<([f64; 2], f64)>], gr: usize, gc: usize, i: usize) -> Neighbours {
        let (r, c) = ((i / gc) as isize, (i % gc) as isize);
        let (mut widths, mut residuals) = (Vec::with_capacity(8), Vec::with_capacity(8));
        for dr in -1isize..=1 {
            for dc in -1isize..=1 {
                let (rr, cc) = (r + dr, c + dc);
                if (dr, dc) == (0, 0) || rr < 0 || cc < 0 || rr >= gr as isize || cc >= gc as isize {
                    continue;
                }
                let j = rr as usize * gc + cc as usize;
                if full[j].is_none() {
                    continue;
                }
                let [width, rms] = fits[j];
                if width.is_finite() {
                    widths.push(width);
                }
                if rms.is_finite() {
                    residuals.push(rms);
                }
            }
        }
        let median = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v.get(v.len() / 2).copied()
        };
        Neighbours { width: median(&mut widths), rms: median(&mut residuals) }
    }

    /// The edge width that sizes a corner's second window
    /// ([`stays_put`]): its own, or its neighbours' where smaller (a
    /// shadow's edge or a cut in the window widens the fitted edge, and a
    /// window widened by it would take in the cause again).
    fn blur(self, own: f64, s_hint: Option<f64>) -> f64 {
        match self.width.or(s_hint) {
            Some(w) if w.is_finite() && w < own => w,
            _ => own,
        }
    }
}

/// Whether the corner refined to `pos` (edge width `s`, with a window of
/// half-size `win` at most `w_max`, see [`subpix::refine`]) stays within
/// 0.25 px when refined again in a window of half that size (at least
/// 2 px): a cut reaching into the window moves it, the curvature of the
/// squares near a fisheye's rim does not. `s` is the smaller of the
/// corner's and its neighbours' ([`Neighbours::blur`]): a shadow's edge a
/// few pixels from a corner widened its fitted edge (8.6 px against its
/// neighbours' 2-3 on a GoPro photo), and a window sized by that took the
/// shadow in again and kept the corner 3 px off. On the photos of
/// ../shared/data under a straight shadow at a random angle (6 a photo,
/// 23 800 corners) this took the corners 0.5 px or more off from 31 (up
/// to 16 px) to 18 (up to 1.5 px, all within 4 px of the shadow's edge).
#[allow(clippy::too_many_arguments)]
fn stays_put(
    image: &GrayImage,
    pos: [f64; 2],
    s: f64,
    u: [f64; 2],
    v: [f64; 2],
    win: usize,
    w_max: usize,
    min_contrast: f64,
) -> bool {
    // The window the fit used: widened to 3 s where the edges are blurred.
    let used = if s.is_finite() { win.max(((3.0 * s).ceil() as usize).min(w_max)) } else { win };
    let half = (used / 2).max(2);
    subpix::refine(image, pos, u, v, half, half, None, min_contrast)
        .is_some_and(|a| a.quality > 0.0 && (a.pos[0] - pos[0]).hypot(a.pos[1] - pos[1]) <= 0.25)
}

/// Whether the link from corner `a` to its grid neighbour `b` (working
/// level) runs along an edge between a dark and a light square, as every
/// link of a chessboard does: at 20, 35, 50, 65 and 80 % of the way, the
/// levels a quarter of the other grid step `across` to either side differ
/// by at least `min_contrast` (the median of the five), everywhere by at
/// least a fifth of the largest difference or twice `min_contrast` (a
/// shadow's edge across the link lowers the contrast beyond it, but leaves
/// an edge), and never by `min_contrast` with the dark side on the other
/// side. `across`, not the normal, keeps
/// the samples inside the two squares on a foreshortened board. A link
/// across two rows of squares finds the colours swapped halfway, or, a
/// column over, a covered line in between: on the links of the photos of
/// ../shared/data and of the rendered fisheye boards of the tests, the
/// smallest difference is at least 0.39 of the largest; across a covered
/// line, 0.05.
fn link_on_edge(work: &Plane, a: [f32; 2], b: [f32; 2], across: [f32; 2], min_contrast: f32) -> bool {
    let n = [0.25 * across[0], 0.25 * across[1]];
    let mut c = [0f32; 5];
    for (k, t) in [0.2f32, 0.35, 0.5, 0.65, 0.8].into_iter().enumerate() {
        let m = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
        c[k] = work.bilinear(m[0] + n[0], m[1] + n[1]) - work.bilinear(m[0] - n[0], m[1] - n[1]);
    }
    let swapped = c.iter().any(|&x| x >= min_contrast) && c.iter().any(|&x| x <= -min_contrast);
    let mut size = c.map(f32::abs);
    size.sort_by(f32::total_cmp);
    size[2] >= min_contrast && (size[0] >= 0.2 * size[4] || size[0] >= 2.0 * min_contrast) && !swapped
}

/// Drops the corners taken across a covered line: the links between grid
/// neighbours that do not run along an edge ([`link_on_edge`]) are cut,
/// and every group of corners that the remaining links join, other than
/// the largest, goes if a cut link ties it to the largest. (A group apart
/// from it, beyond corners not found, stays.) On a covered row, the growth
/// can take the next visible row for it, a column over where the lens
/// bends the lines; those corners' links to the row before run across
/// squares, not along edges. `axis(i)` gives the grid steps `(u, v)` at
/// corner `i`; `to_work` maps full-resolution positions to `work`.
fn drop_edgeless(
    full: &mut [Option<([f64; 2], f64)>],
    work: &Plane,
    gr: usize,
    gc: usize,
    axis: impl Fn(usize) -> ([f32; 2], [f32; 2]),
    to_work: impl Fn([f64; 2]) -> [f32; 2],
    min_contrast: f32,
) {
    // Union-find over the links that run along an edge.
    let mut parent: Vec<usize> = (0..gr * gc).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    let mut cut = Vec::new();
    for i in 0..gr * gc {
        let Some((p, _)) = full[i] else { continue };
        let (u, v) = axis(i);
        // Each link once: to the right (across: v) and down (across: u).
        for (j, across) in [((i % gc + 1 < gc).then(|| i + 1), v), ((i / gc + 1 < gr).then(|| i + gc), u)] {
            let Some(j) = j else { continue };
            let Some((q, _)) = full[j] else { continue };
            if link_on_edge(work, to_work(p), to_work(q), across, min_contrast) {
                let (a, b) = (root(&mut parent, i), root(&mut parent, j));
                parent[a] = b;
            } else {
                cut.push((i, j));
            }
        }
    }
    if cut.is_empty() {
        return;
    }
    let mut size = vec![0usize; gr * gc];
    for i in 0..gr * gc {
        if full[i].is_some() {
            let r = root(&mut parent, i);
            size[r] += 1;
        }
    }
    // (Of equal groups, the last. Which group is right cannot be told from
    // here; the one kept is consistent in itself, which the ids of a
    // partial board, counted from its own corner, are made from.)
    let largest = (0..gr * gc).max_by_key(|&r| size[r]).unwrap_or(0);
    let mut tied = vec![false; gr * gc];
    for (i, j) in cut {
        let (a, b) = (root(&mut parent, i), root(&mut parent, j));
        if a == largest && b != largest {
            tied[b] = true;
        } else if b == largest && a != largest {
            tied[a] = true;
        }
    }
    for i in 0..gr * gc {
        if full[i].is_some() && tied[root(&mut parent, i)] {
            full[i] = None;
        }
    }
}

/// Fills holes, refines at full resolution, validates and labels.
fn finish(
    image: &GrayImage,
    work: &Plane,
    g: &grid::Grid,
    pattern: (usize, usize),
    options: &DetectOptions,
    k: usize,
) -> Option<Detection> {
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
    let base_window = options.max_refine_window.clamp(2, 64);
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
    // Each refined corner's fitted edge width and residual rms.
    let mut fits = vec![[f64::NAN; 2]; gr * gc];
    for i in 0..gr * gc {
        let Some(p) = wp[i] else { continue };
        let (uf, vf, win, w_max) = window(i / gc, i % gc);
        if let Some(rf) = subpix::refine(image, to_full(p), uf, vf, win, w_max, s_hint, min_c) {
            if rf.quality >= MIN_QUALITY {
                full[i] = Some((rf.pos, rf.quality));
                fits[i] = [rf.edge_width, rf.rms];
                if rf.edge_width.is_finite() {
                    s_hint = Some(s_hint.map_or(rf.edge_width, |h| 0.7 * h + 0.3 * rf.edge_width));
                }
            }
        }
    }
    // Matched corners that fit unlike their neighbours and move in a
    // smaller window go (judged all at once, so the order does not matter).
    let moved: Vec<usize> = (0..gr * gc)
        .filter(|&i| {
            let Some((pos, _)) = full[i] else { return false };
            let (uf, vf, win, w_max) = window(i / gc, i % gc);
            let nb = Neighbours::of(&fits, &full, gr, gc, i);
            !like_neighbours(fits[i], nb, s_hint)
                && !stays_put(image, pos, nb.blur(fits[i][0], s_hint), uf, vf, win, w_max, min_c)
        })
        .collect();
    for i in moved {
        full[i] = None;
    }
    drop_inconsistent(&mut full, gr, gc);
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
            let Some(rf) = subpix::refine(image, to_full(pw), uf, vf, win, w_max, s_hint, min_c) else { continue };
            let nb = Neighbours::of(&fits, &full, gr, gc, i);
            if !like_neighbours([rf.edge_width, rf.rms], nb, s_hint)
                && !stays_put(image, rf.pos, nb.blur(rf.edge_width, s_hint), uf, vf, win, w_max, min_c)
            {
                continue;
            }
            // Measured from the prediction itself: the coarse step may
            // have run onto a neighbouring junction.
            let moved = (rf.pos[0] - pred[0]).hypot(rf.pos[1] - pred[1]);
            if moved > 0.4 * (uf[0].hypot(uf[1])).min(vf[0].hypot(vf[1])) {
                continue;
            }
            // The refined corner must agree with its refined neighbours.
            let mut trial: Vec<Option<[f64; 2]>> = full.iter().map(|f| f.map(|x| x.0)).collect();
            trial[i] = Some(rf.pos);
            if inconsistency(&trial, gr, gc, i).is_some_and(|e| e > 1.0) {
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
                fits[i] = [rf.edge_width, rf.rms];
                wp[i] = Some(q);
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    drop_inconsistent(&mut full, gr, gc);
    drop_edgeless(&mut full, work, gr, gc, |i| axis(&g.pts, i / gc, i % gc), to_work, 0.5 * options.min_contrast);
    drop_inconsistent(&mut full, gr, gc);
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
    let larger = {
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
    };
    if larger {
        // More board than the pattern (or, for a partial grid, a visible
        // line the growth missed): a board of another size.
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

#[cfg(test)]
mod tests {
    use super::{close_pairs, link_on_edge};
    use crate::image::Plane;

    /// A horizontal edge along y = 20 between a dark (40) and a light (160)
    /// square, from x = 0 to 60, with `level(x, y, value)` changing it.
    fn edge(level: impl Fn(usize, usize, f32) -> f32) -> Plane {
        let (w, h) = (60, 40);
        let data = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                level(x, y, if y < 20 { 40.0 } else { 160.0 })
            })
            .collect();
        Plane { w, h, data }
    }

    #[test]
    fn a_link_runs_along_an_edge_under_a_shadow_but_not_across_a_cover_or_a_swap() {
        let (a, b, across) = ([5.0f32, 19.5], [55.0f32, 19.5], [0.0f32, 16.0]);
        let min_contrast = 4.0;
        assert!(link_on_edge(&edge(|_, _, v| v), a, b, across, min_contrast));
        // a shadow over the right half: the contrast falls to 0.18 of itself
        let shadow = edge(|x, _, v| if x > 30 { 100.0 + 0.18 * (v - 100.0) } else { v });
        assert!(link_on_edge(&shadow, a, b, across, min_contrast));
        // a gray band over the middle: no edge under it
        let covered = edge(|x, _, v| if (20..40).contains(&x) { 110.0 } else { v });
        assert!(!link_on_edge(&covered, a, b, across, min_contrast));
        // the squares swap halfway: the link runs across two rows of squares
        let swapped = edge(|x, _, v| if x > 30 { 200.0 - v } else { v });
        assert!(!link_on_edge(&swapped, a, b, across, min_contrast));
        // too faint everywhere
        assert!(!link_on_edge(&edge(|_, _, v| 100.0 + 0.02 * (v - 100.0)), a, b, across, min_contrast));
    }

    #[test]
    fn close_pairs_are_those_of_all_pairs_in_their_order() {
        let mut state = 12345u64;
        let mut next = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for n in [0, 1, 2, 50, 400] {
            // clusters of points within a pixel or two, some missing, one NaN
            let pts: Vec<Option<[f64; 2]>> = (0..n)
                .map(|k| match k % 17 {
                    3 => None,
                    5 => Some([f64::NAN, 1.0]),
                    _ => Some([(k % 40) as f64 * 0.7 + next() * 1.5, (k / 40) as f64 * 0.9 + next()]),
                })
                .collect();
            let found: Vec<usize> = (0..n).filter(|&i| pts[i].is_some()).collect();
            let mut brute = Vec::new();
            for (k, &i) in found.iter().enumerate() {
                for &j in &found[k + 1..] {
                    let (p, q) = (pts[i].unwrap(), pts[j].unwrap());
                    if (p[0] - q[0]).hypot(p[1] - q[1]) < 1.0 {
                        brute.push((i, j));
                    }
                }
            }
            assert_eq!(close_pairs(&pts, &found), brute, "n = {n}");
            assert!(n < 50 || !brute.is_empty());
        }
    }
}
