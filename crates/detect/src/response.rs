//! The saddle-point corner response and candidate extraction.
//!
//! An inner chessboard corner (an "X-junction") is, after smoothing, a
//! saddle of the intensity surface. With the Hessian
//! `H = [[Ixx, Ixy], [Ixy, Iyy]]` of the blurred image, the response is
//!
//! `R = Ixy^2 - Ixx * Iyy = -det H`,
//!
//! positive at saddles, zero on straight edges (rank-one Hessian), negative
//! on blobs. Candidates are local maxima of `R` in a 5 x 5 neighbourhood above
//! `max(min_response, rel * max R)`, located to sub-pixel precision by a
//! parabola through the response in x and in y.
//!
//! Each maximum must also pass a ring test: 16 samples on a circle of
//! radius 3 around it must form two bright and two dark arcs, nearly
//! point-symmetric, as around an X-junction (edges, L- and T-junctions,
//! blobs fail).
//!
//! (The maxima and the ring test live in the private `maxima` and `ring`
//! modules; both are written so that their loops vectorize: on images
//! without a board, texture gives some ten thousand maxima at 640 x 480.)
//!
//! The quadratic form `Q(t) = Ixx cos^2 t + 2 Ixy cos t sin t + Iyy sin^2 t =
//! M + K cos(2t - phi)` (with `M = (Ixx + Iyy) / 2`, `K = hypot((Ixx - Iyy) / 2,
//! Ixy)`, `phi = atan2(Ixy, (Ixx - Iyy) / 2)`) vanishes along the two edge
//! lines through the junction: `t = (phi +- acos(-M / K)) / 2`. These give
//! the search directions for grid neighbours.

use crate::image::Plane;
use crate::maxima;
use crate::ring::{ring_test, RING_LANES, RING_RADIUS};

/// A corner candidate on the working level.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Candidate {
    /// Sub-pixel position (working-level pixels).
    pub pos: [f32; 2],
    /// The saddle response `R` at the candidate.
    pub score: f32,
    /// Unit directions of the two edge lines through the candidate.
    pub dirs: [[f32; 2]; 2],
}

/// Finds saddle candidates in `blurred`, strongest first, at most `max_count`.
pub(crate) fn find_candidates(blurred: &Plane, min_response: f32, rel: f32, max_count: usize) -> Vec<Candidate> {
    let (w, h) = (blurred.w, blurred.h);
    if w < 7 || h < 7 {
        return Vec::new();
    }
    let d = &blurred.data;
    let hess = |i: usize| -> [f32; 3] {
        let c = d[i];
        let ixx = d[i + 1] - 2.0 * c + d[i - 1];
        let iyy = d[i + w] - 2.0 * c + d[i - w];
        let ixy = 0.25 * (d[i + w + 1] - d[i + w - 1] - d[i - w + 1] + d[i - w - 1]);
        [ixx, ixy, iyy]
    };
    let mut resp = crate::scratch::zeros(w * h);
    let mut lanes = [0f32; 8];
    for y in 1..h - 1 {
        let (rm, r0, rp) = ((y - 1) * w, y * w, (y + 1) * w);
        let (up, mid, dn) = (&d[rm..rm + w], &d[r0..r0 + w], &d[rp..rp + w]);
        let n = w - 2;
        let out = &mut resp[r0 + 1..r0 + 1 + n];
        // Column x + 1 of the row for out[x]; slices of exactly n elements
        // keep the loop free of bounds checks so it vectorizes.
        let (u1, d1) = (&up[1..1 + n], &dn[1..1 + n]);
        let (u0, u2, d0, d2) = (&up[..n], &up[2..2 + n], &dn[..n], &dn[2..2 + n]);
        let (m0, m1, m2) = (&mid[..n], &mid[1..1 + n], &mid[2..2 + n]);
        for x in 0..n {
            let c = m1[x];
            let ixx = m2[x] - 2.0 * c + m0[x];
            let iyy = d1[x] - 2.0 * c + u1[x];
            let ixy = 0.25 * (d2[x] - d0[x] - u2[x] + u0[x]);
            out[x] = ixy * ixy - ixx * iyy;
        }
        let chunks = out.chunks_exact(8);
        let rest = chunks.remainder();
        for ch in chunks {
            for (l, &v) in lanes.iter_mut().zip(ch) {
                *l = max2(v, *l);
            }
        }
        for (l, &v) in lanes.iter_mut().zip(rest) {
            *l = max2(v, *l);
        }
    }
    let rmax = lanes.iter().fold(0f32, |a, &b| if b > a { b } else { a });
    let thr = min_response.max(rel * rmax);
    if !(rmax > thr) && rmax <= min_response {
        crate::scratch::release(resp);
        return Vec::new();
    }
    let maxima = maxima::local_maxima(&resp, w, h, thr);
    let mut out = Vec::new();
    // The ring test on batches of maxima (raster order is kept).
    for batch in maxima.chunks(RING_LANES) {
        let pts: [[f32; 2]; RING_LANES] = std::array::from_fn(|l| batch.get(l).map_or(batch[0].1, |m| m.1));
        let pass = ring_test(blurred, &pts, RING_RADIUS);
        for (&(i, pos), ok) in batch.iter().zip(pass) {
            if !ok {
                continue;
            }
            // Hessian averaged over 3x3 for stable edge directions.
            let mut hs = [0f32; 3];
            for dy in -1isize..=1 {
                for dx in -1isize..=1 {
                    let j = (i as isize + dy * w as isize + dx) as usize;
                    let hj = hess(j);
                    for k in 0..3 {
                        hs[k] += hj[k];
                    }
                }
            }
            let Some(dirs) = edge_dirs(hs[0], hs[1], hs[2]) else { continue };
            out.push(Candidate { pos, score: resp[i], dirs });
        }
    }
    out.sort_by(|a, b| b.score.total_cmp(&a.score));
    let out = suppress_weak(out, w, h);
    let mut out = out;
    out.truncate(max_count);
    crate::scratch::release(resp);
    out
}

/// `max(a, b)` as one `maxps` instruction (no NaN handling: the response
/// is finite).
#[inline(always)]
pub(crate) fn max2(a: f32, b: f32) -> f32 {
    if a > b {
        a
    } else {
        b
    }
}

/// Drops every candidate that lies within `SUPPRESS_RADIUS` of a candidate
/// with more than `1 / SUPPRESS_RATIO` times its response (spurious maxima
/// along the edges next to a strong junction). `sorted` is strongest first.
fn suppress_weak(sorted: Vec<Candidate>, w: usize, h: usize) -> Vec<Candidate> {
    const SUPPRESS_RADIUS: f32 = 7.0;
    const SUPPRESS_RATIO: f32 = 0.3;
    let cell = SUPPRESS_RADIUS;
    let gw = (w as f32 / cell).ceil() as usize + 1;
    let gh = (h as f32 / cell).ceil() as usize + 1;
    let mut buckets: Vec<Vec<u32>> = vec![Vec::new(); gw * gh];
    let mut kept: Vec<Candidate> = Vec::with_capacity(sorted.len());
    for c in sorted {
        let gx = ((c.pos[0] / cell).max(0.0) as usize).min(gw - 1);
        let gy = ((c.pos[1] / cell).max(0.0) as usize).min(gh - 1);
        let mut weak = false;
        'scan: for by in gy.saturating_sub(1)..=(gy + 1).min(gh - 1) {
            for bx in gx.saturating_sub(1)..=(gx + 1).min(gw - 1) {
                for &j in &buckets[by * gw + bx] {
                    let o = &kept[j as usize];
                    let d2 = (o.pos[0] - c.pos[0]).powi(2) + (o.pos[1] - c.pos[1]).powi(2);
                    if d2 < SUPPRESS_RADIUS * SUPPRESS_RADIUS && c.score < SUPPRESS_RATIO * o.score {
                        weak = true;
                        break 'scan;
                    }
                }
            }
        }
        if !weak {
            buckets[gy * gw + gx].push(kept.len() as u32);
            kept.push(c);
        }
    }
    kept
}

/// The two zero directions of the quadratic form `[[a, b], [b, c]]`, or
/// `None` if it is not indefinite.
fn edge_dirs(a: f32, b: f32, c: f32) -> Option<[[f32; 2]; 2]> {
    let m = 0.5 * (a + c);
    let hx = 0.5 * (a - c);
    let k = (hx * hx + b * b).sqrt();
    if !(k > m.abs()) {
        return None;
    }
    let phi = b.atan2(hx);
    let delta = (-m / k).clamp(-1.0, 1.0).acos();
    let t1 = 0.5 * (phi + delta);
    let t2 = 0.5 * (phi - delta);
    Some([[t1.cos(), t1.sin()], [t2.cos(), t2.sin()]])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edge_dirs_of_xy_saddle() {
        // f = x * y: Hessian [[0, 1], [1, 0]]; zero lines are the axes.
        let d = edge_dirs(0.0, 1.0, 0.0).unwrap();
        for v in d {
            assert!(v[0].abs() < 1e-5 || v[1].abs() < 1e-5, "{v:?}");
        }
        assert!(edge_dirs(1.0, 0.0, 1.0).is_none());
    }
}
