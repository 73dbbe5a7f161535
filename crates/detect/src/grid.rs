//! Structure recovery: grows a grid of corners from a seed quadruple.
//!
//! A seed is a candidate `c` with its nearest neighbours `a`, `b` along its
//! two edge directions and the candidate nearest `a + b - c`. The grid then
//! grows a whole border line at a time: every corner of the new line is
//! predicted from the two (or three) corners behind it,
//!
//! `p = p1 + s1 + (s1 - s0)` with `s1 = p1 - p2`, `s0 = p2 - p3`
//!
//! (second-order extrapolation, which follows perspective and lens
//! distortion; first order `p1 + s1` when only two are known or the
//! steps disagree), and matched to the nearest unused candidate within
//! `0.4 |s1|`. A match must pass the X-junction test and have the opposite
//! polarity of the corner behind it. The X test samples the four squares
//! around `p` at `p +- h (u + v)` and `p +- h (u - v)` (`u`, `v` the local
//! grid steps): the two samples of each diagonal must agree and the two
//! diagonals must differ, which L- and T-junctions (a board's outer
//! corners) fail; the sign of the difference is the polarity. A line is accepted when at
//! least half of it (and at least 2) matched; unmatched entries stay as holes
//! at their predicted position.

use crate::image::Plane;
use crate::response::Candidate;

/// A grid of corners on the working level, row-major.
#[derive(Clone, Debug)]
pub(crate) struct Grid {
    pub rows: usize,
    pub cols: usize,
    /// Positions (working pixels): the candidate's, or the prediction for a hole.
    pub pts: Vec<[f32; 2]>,
    /// Candidate matched at each entry, `None` for a hole.
    pub cand: Vec<Option<u32>>,
}

impl Grid {
    #[inline]
    pub fn pt(&self, r: usize, c: usize) -> [f32; 2] {
        self.pts[r * self.cols + c]
    }

    pub fn found(&self) -> usize {
        self.cand.iter().filter(|c| c.is_some()).count()
    }

    fn transpose(&mut self) {
        let mut pts = Vec::with_capacity(self.pts.len());
        let mut cand = Vec::with_capacity(self.pts.len());
        for c in 0..self.cols {
            for r in 0..self.rows {
                pts.push(self.pts[r * self.cols + c]);
                cand.push(self.cand[r * self.cols + c]);
            }
        }
        self.pts = pts;
        self.cand = cand;
        std::mem::swap(&mut self.rows, &mut self.cols);
    }

    fn flip_rows(&mut self) {
        let c = self.cols;
        for r in 0..self.rows / 2 {
            let o = self.rows - 1 - r;
            for k in 0..c {
                self.pts.swap(r * c + k, o * c + k);
                self.cand.swap(r * c + k, o * c + k);
            }
        }
    }
}

/// A bucket grid over candidate positions for radius queries.
pub(crate) struct Index {
    cell: f32,
    gw: usize,
    gh: usize,
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Index {
    pub fn new(cands: &[Candidate], w: usize, h: usize, cell: f32) -> Index {
        let gw = (w as f32 / cell).ceil().max(1.0) as usize;
        let gh = (h as f32 / cell).ceil().max(1.0) as usize;
        let key = |p: [f32; 2]| -> usize {
            let x = ((p[0] / cell).max(0.0) as usize).min(gw - 1);
            let y = ((p[1] / cell).max(0.0) as usize).min(gh - 1);
            y * gw + x
        };
        let mut count = vec![0u32; gw * gh + 1];
        for c in cands {
            count[key(c.pos) + 1] += 1;
        }
        for i in 1..count.len() {
            count[i] += count[i - 1];
        }
        let mut fill = count.clone();
        let mut items = vec![0u32; cands.len()];
        for (i, c) in cands.iter().enumerate() {
            let k = key(c.pos);
            items[fill[k] as usize] = i as u32;
            fill[k] += 1;
        }
        Index { cell, gw, gh, start: count, items }
    }

    /// The unused candidate nearest to `p` within `radius`.
    pub fn nearest(&self, cands: &[Candidate], p: [f32; 2], radius: f32, used: &[bool]) -> Option<u32> {
        if !(radius > 0.0) || !p[0].is_finite() || !p[1].is_finite() {
            return None;
        }
        // Cells of the query square; `max(0) as usize` is the floor there
        // (a call to `floorf` without SSE4.1).
        let cell = |v: f32| (v / self.cell).max(0.0) as usize;
        let (x0, y0) = (cell(p[0] - radius), cell(p[1] - radius));
        let (x1, y1) = (cell(p[0] + radius).min(self.gw - 1), cell(p[1] + radius).min(self.gh - 1));
        let mut best = None;
        let mut bd = radius * radius;
        for gy in y0..=y1 {
            for gx in x0..=x1 {
                let k = gy * self.gw + gx;
                for &i in &self.items[self.start[k] as usize..self.start[k + 1] as usize] {
                    if used[i as usize] {
                        continue;
                    }
                    let q = cands[i as usize].pos;
                    let d = (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2);
                    if d <= bd {
                        bd = d;
                        best = Some(i);
                    }
                }
            }
        }
        best
    }
}

#[inline]
fn sub(a: [f32; 2], b: [f32; 2]) -> [f32; 2] {
    [a[0] - b[0], a[1] - b[1]]
}
#[inline]
fn add(a: [f32; 2], b: [f32; 2]) -> [f32; 2] {
    [a[0] + b[0], a[1] + b[1]]
}
#[inline]
fn norm(a: [f32; 2]) -> f32 {
    (a[0] * a[0] + a[1] * a[1]).sqrt()
}

/// The X-junction test at `p` with local grid steps `u` (along a row) and
/// `v` (along a column): with `a+-` the intensities at `p +- h (u + v)` and
/// `b+-` at `p +- h (u - v)` (`h = 0.3`, inside the four squares around
/// `p`), a chessboard corner has `a+ ~ a-`, `b+ ~ b-` and a clear contrast
/// `c = (a+ + a-)/2 - (b+ + b-)/2`: accepted when `|a+ - a-|` and `|b+ - b-|`
/// are both below `0.5 |c|` and `|c| >= min_contrast`. An L- or T-junction
/// (a board's outer corner) fails. Returns the polarity `c > 0`. Where the
/// squares shrink quickly (lens distortion near the image border) the test
/// is repeated closer to `p`, with `h = 0.18`.
pub(crate) fn x_test(img: &Plane, p: [f32; 2], u: [f32; 2], v: [f32; 2], min_contrast: f32) -> Option<bool> {
    x_test_at(img, p, u, v, min_contrast, 0.3).or_else(|| x_test_at(img, p, u, v, min_contrast, 0.18))
}

fn x_test_at(img: &Plane, p: [f32; 2], u: [f32; 2], v: [f32; 2], min_contrast: f32, h: f32) -> Option<bool> {
    let d1 = [h * (u[0] + v[0]), h * (u[1] + v[1])];
    let d2 = [h * (u[0] - v[0]), h * (u[1] - v[1])];
    let s = |d: [f32; 2], sg: f32| img.bilinear(p[0] + sg * d[0], p[1] + sg * d[1]);
    let (a1, a2, b1, b2) = (s(d1, 1.0), s(d1, -1.0), s(d2, 1.0), s(d2, -1.0));
    let c = 0.5 * (a1 + a2) - 0.5 * (b1 + b2);
    let ac = c.abs();
    if ac >= min_contrast && (a1 - a2).abs() < 0.5 * ac && (b1 - b2).abs() < 0.5 * ac {
        Some(c > 0.0)
    } else {
        None
    }
}

/// A weaker X test for corners whose position the grid already predicts
/// (holes): both diagonal samples of one pair brighter than both of the
/// other by a margin, `min(a+, a-) > max(b+, b-) + |c| / 4` (or the
/// reverse), at `h = 0.18`, with `|c| >= min_contrast`. Tolerates glare and
/// strong shading; an L-junction (one dark quadrant) fails. Returns the
/// polarity.
pub(crate) fn x_test_weak(img: &Plane, p: [f32; 2], u: [f32; 2], v: [f32; 2], min_contrast: f32) -> Option<bool> {
    let h = 0.18;
    let d1 = [h * (u[0] + v[0]), h * (u[1] + v[1])];
    let d2 = [h * (u[0] - v[0]), h * (u[1] - v[1])];
    let s = |d: [f32; 2], sg: f32| img.bilinear(p[0] + sg * d[0], p[1] + sg * d[1]);
    let (a1, a2, b1, b2) = (s(d1, 1.0), s(d1, -1.0), s(d2, 1.0), s(d2, -1.0));
    let c = 0.5 * (a1 + a2) - 0.5 * (b1 + b2);
    if c.abs() < min_contrast {
        return None;
    }
    let margin = 0.25 * c.abs();
    if a1.min(a2) > b1.max(b2) + margin {
        Some(true)
    } else if b1.min(b2) > a1.max(a2) + margin {
        Some(false)
    } else {
        None
    }
}

/// Tunables of structure recovery.
pub(crate) struct GrowParams {
    pub min_contrast: f32,
    /// The largest grid dimension allowed (the larger pattern dimension).
    pub max_dim: usize,
    /// The larger of the two dimensions may exceed neither; both may not
    /// exceed `min_dim`.
    pub min_dim: usize,
}

/// Context shared by all growth attempts on one image.
pub(crate) struct Grower<'a> {
    pub img: &'a Plane,
    pub cands: &'a [Candidate],
    pub index: Index,
    pub params: GrowParams,
}

impl<'a> Grower<'a> {
    fn inside(&self, p: [f32; 2]) -> bool {
        p[0] >= 1.0 && p[1] >= 1.0 && p[0] <= self.img.w as f32 - 2.0 && p[1] <= self.img.h as f32 - 2.0
    }

    /// The (up to) three candidates nearest to candidate `s` along
    /// direction `d` (within 30 degrees), nearest first.
    fn along(&self, s: usize, d: [f32; 2], used: &[bool], out: &mut Vec<usize>) {
        let p = self.cands[s].pos;
        let cos_tol = 0.866f32;
        let mut best: [(f32, usize); 3] = [(f32::INFINITY, usize::MAX); 3];
        for (i, c) in self.cands.iter().enumerate() {
            if i == s || used[i] {
                continue;
            }
            let v = sub(c.pos, p);
            let n = norm(v);
            if n < 3.0 || n >= best[2].0 {
                continue;
            }
            if v[0] * d[0] + v[1] * d[1] >= cos_tol * n {
                best[2] = (n, i);
                best.sort_by(|a, b| a.0.total_cmp(&b.0));
            }
        }
        out.extend(best.iter().filter(|b| b.1 != usize::MAX).map(|b| b.1));
    }

    /// Builds a 2 x 2 seed around candidate `s`.
    pub fn seed(&self, s: usize, used: &[bool]) -> Option<Grid> {
        let c = self.cands[s];
        let [e1, e2] = c.dirs;
        let neg = |d: [f32; 2]| [-d[0], -d[1]];
        let mut n1 = Vec::with_capacity(6);
        let mut n2 = Vec::with_capacity(6);
        self.along(s, e1, used, &mut n1);
        self.along(s, neg(e1), used, &mut n1);
        self.along(s, e2, used, &mut n2);
        self.along(s, neg(e2), used, &mut n2);
        for a in n1.iter() {
            for b in n2.iter() {
                if a == b {
                    continue;
                }
                let pa = self.cands[*a].pos;
                let pb = self.cands[*b].pos;
                let u = sub(pa, c.pos);
                let v = sub(pb, c.pos);
                let (nu, nv) = (norm(u), norm(v));
                if nu > 4.0 * nv || nv > 4.0 * nu {
                    continue;
                }
                if (u[0] * v[0] + u[1] * v[1]).abs() > 0.9 * nu * nv {
                    continue;
                }
                let pd = add(pa, v);
                let Some(d) = self.index.nearest(self.cands, pd, 0.3 * nu.min(nv), used) else { continue };
                if d as usize == s || d as usize == *a || d as usize == *b {
                    continue;
                }
                let pdd = self.cands[d as usize].pos;
                // All four must be X-junctions, `a` and `b` of the other
                // polarity than `c` and `d`; the first failure ends it.
                let mc = self.params.min_contrast;
                let Some(x0) = x_test(self.img, c.pos, u, v, mc) else { continue };
                if x_test(self.img, pa, u, v, mc) != Some(!x0)
                    || x_test(self.img, pb, u, v, mc) != Some(!x0)
                    || x_test(self.img, pdd, u, v, mc) != Some(x0)
                {
                    continue;
                }
                return Some(Grid {
                    rows: 2,
                    cols: 2,
                    pts: vec![c.pos, pa, pb, pdd],
                    cand: vec![Some(s as u32), Some(*a as u32), Some(*b as u32), Some(d)],
                });
            }
        }
        None
    }

    /// Grows `g` until no side extends or it gets larger than allowed.
    /// Returns `false` if it got too large.
    pub fn grow(&self, g: &mut Grid, used: &mut [bool]) -> bool {
        loop {
            let mut any = false;
            for side in 0..4 {
                // Map the side to the bottom, extend, map back.
                match side {
                    0 => {}
                    1 => g.transpose(),
                    2 => g.flip_rows(),
                    _ => {
                        g.transpose();
                        g.flip_rows();
                    }
                }
                let ok = self.extend_bottom(g, used);
                match side {
                    0 => {}
                    1 => g.transpose(),
                    2 => g.flip_rows(),
                    _ => {
                        g.flip_rows();
                        g.transpose();
                    }
                }
                if ok {
                    any = true;
                    let (big, small) = (g.rows.max(g.cols), g.rows.min(g.cols));
                    if big > self.params.max_dim || small > self.params.min_dim {
                        return false;
                    }
                }
            }
            if !any {
                return true;
            }
        }
    }

    fn extend_bottom(&self, g: &mut Grid, used: &mut [bool]) -> bool {
        if g.rows < 2 {
            return false;
        }
        let (rows, cols) = (g.rows, g.cols);
        let mut new_pts = Vec::with_capacity(cols);
        let mut new_cand: Vec<Option<u32>> = Vec::with_capacity(cols);
        let mut matched = 0usize;
        for c in 0..cols {
            let p1 = g.pt(rows - 1, c);
            let p2 = g.pt(rows - 2, c);
            let s1 = sub(p1, p2);
            let mut step = s1;
            if rows >= 3 {
                let s0 = sub(p2, g.pt(rows - 3, c));
                let dd = sub(s1, s0);
                if norm(dd) < 0.4 * norm(s1) {
                    step = add(s1, dd);
                }
            }
            let pred = add(p1, step);
            new_pts.push(pred);
            let ns = norm(s1);
            if !self.inside(pred) || ns < 2.0 {
                new_cand.push(None);
                continue;
            }
            let Some(i) = self.index.nearest(self.cands, pred, 0.4 * ns.min(norm(step)), used) else {
                new_cand.push(None);
                continue;
            };
            let q = self.cands[i as usize].pos;
            // Local row step at the border line.
            let u = if c + 1 < cols { sub(g.pt(rows - 1, c + 1), p1) } else { sub(p1, g.pt(rows - 1, c - 1)) };
            let mc = self.params.min_contrast;
            let pol_new = x_test(self.img, q, u, step, mc);
            let ok = match pol_new {
                None => false,
                Some(pn) => match g.cand[(rows - 1) * cols + c] {
                    Some(_) => x_test(self.img, p1, u, s1, mc).is_none_or(|po| po != pn),
                    None => true,
                },
            };
            if ok {
                new_pts[c] = q;
                new_cand.push(Some(i));
                matched += 1;
            } else {
                new_cand.push(None);
            }
        }
        let need = if cols <= 3 { cols } else { cols.div_ceil(2) };
        // Reject duplicates (one candidate matched twice).
        let mut ids: Vec<u32> = new_cand.iter().flatten().copied().collect();
        ids.sort_unstable();
        ids.dedup();
        if matched < need || ids.len() != matched {
            return false;
        }
        for i in ids {
            used[i as usize] = true;
        }
        g.pts.extend(new_pts);
        g.cand.extend(new_cand);
        g.rows += 1;
        true
    }
}
