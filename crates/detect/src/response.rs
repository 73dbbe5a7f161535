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
//! The quadratic form `Q(t) = Ixx cos^2 t + 2 Ixy cos t sin t + Iyy sin^2 t =
//! M + K cos(2t - phi)` (with `M = (Ixx + Iyy) / 2`, `K = hypot((Ixx - Iyy) / 2,
//! Ixy)`, `phi = atan2(Ixy, (Ixx - Iyy) / 2)`) vanishes along the two edge
//! lines through the junction: `t = (phi +- acos(-M / K)) / 2`. These give
//! the search directions for grid neighbours.

use crate::image::Plane;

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
    let mut out = Vec::new();
    // Local maxima of `R` in 5 x 5 neighbourhoods, ties going to the first
    // in raster order. A vectorizable pre-pass flags the pixels above the
    // threshold that are not below any neighbour; only those are looked at
    // one by one. `hmax[k]` holds the horizontal 5-maxima of row `y - 2 + k`.
    let mut hmax: [Vec<f32>; 5] = std::array::from_fn(|_| vec![0f32; w]);
    let row_max = |y: usize, o: &mut [f32]| {
        let r = &resp[y * w..(y + 1) * w];
        for (o, t) in o[2..w - 2].iter_mut().zip(r.windows(5)) {
            *o = max2(max2(max2(t[0], t[1]), max2(t[2], t[3])), t[4]);
        }
    };
    for k in 1..5 {
        row_max(k, &mut hmax[k]);
    }
    // Flags as bytes, padded to whole 8-byte words.
    let mut flags = vec![0u8; w.div_ceil(8) * 8];
    // (pixel index, sub-pixel position) of each maximum, raster order.
    let mut maxima: Vec<(usize, [f32; 2])> = Vec::new();
    for y in 3..h - 3 {
        hmax.rotate_left(1);
        row_max(y + 2, &mut hmax[4]);
        let r = &resp[y * w..(y + 1) * w];
        let [h0, h1, h2, h3, h4] = &hmax;
        let it = flags.iter_mut().zip(r).zip(h0.iter().zip(h1).zip(h2.iter().zip(h3).zip(h4)));
        for ((f, &v), ((&a, &b), ((&c, &d), &e))) in it {
            // Branch-free (`max2`, `&`) so that the loop vectorizes.
            *f = ((v > thr) & (v >= max2(max2(max2(a, b), max2(c, d)), e))) as u8;
        }
        // Flags are rare: scan them a word (eight) at a time.
        for (ci, ch) in flags.chunks_exact(8).enumerate() {
            let Ok(bytes) = <[u8; 8]>::try_from(ch) else { continue };
            let mut word = u64::from_le_bytes(bytes);
            while word != 0 {
                let j = (word.trailing_zeros() / 8) as usize;
                word &= !(0xffu64 << (8 * j));
                let x = 8 * ci + j;
                if x < 3 || x >= w - 3 {
                    continue;
                }
            let i = y * w + x;
            let r = resp[i];
            // No neighbour is larger; an equal one earlier in raster order
            // (the two rows above, the two pixels to the left) wins.
            let earlier = [&resp[i - 2 * w - 2..=i - 2 * w + 2], &resp[i - w - 2..=i - w + 2], &resp[i - 2..i]];
            if earlier.iter().any(|s| s.contains(&r)) {
                continue;
            }
            let sub = |a: f32, b: f32, c: f32| -> f32 {
                let den = a - 2.0 * b + c;
                if den < 0.0 {
                    (0.5 * (a - c) / den).clamp(-0.5, 0.5)
                } else {
                    0.0
                }
            };
            let sx = sub(resp[i - 1], r, resp[i + 1]);
            let sy = sub(resp[i - w], r, resp[i + w]);
                maxima.push((i, [x as f32 + sx, y as f32 + sy]));
            }
        }
    }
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
fn max2(a: f32, b: f32) -> f32 {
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

/// Radius (working pixels) of the ring of [`ring_test`].
const RING_RADIUS: f32 = 3.0;

/// Maxima tested at once by [`ring_test`].
const RING_LANES: usize = 8;

/// Ring test: the 16 samples `I(p + r (cos t, sin t))` around an
/// X-junction form two bright and two dark arcs (exactly four sign changes
/// of `I - mean`, counted with a dead band of 15% of the range) and are
/// nearly point-symmetric (`sum |I(t) - I(t + pi)| < 0.6 sum |I(t) - mean|`).
/// Straight edges (two arcs), L- and T-junctions fail.
///
/// Runs on [`RING_LANES`] points at once, one lane each: the statistics
/// are chains of dependent additions, which the lanes run side by side.
fn ring_test(img: &Plane, pts: &[[f32; 2]; RING_LANES], r: f32) -> [bool; RING_LANES] {
    const N: usize = 16;
    const L: usize = RING_LANES;
    // cos(2 pi i / 16), i = 0..16 (sin is the cosine shifted by 4).
    const C: [f32; 16] = [
        1.0, 0.9238795, 0.70710677, 0.38268343, 0.0, -0.38268343, -0.70710677, -0.9238795, -1.0, -0.9238795,
        -0.70710677, -0.38268343, 0.0, 0.38268343, 0.70710677, 0.9238795,
    ];
    // v[i][l]: sample i around point l.
    let mut v = [[0f32; L]; N];
    for (l, p) in pts.iter().enumerate() {
        let xs: [f32; N] = std::array::from_fn(|i| p[0] + r * C[i]);
        let ys: [f32; N] = std::array::from_fn(|i| p[1] + r * C[(i + 12) % 16]);
        for (i, s) in img.bilinear_n(&xs, &ys).into_iter().enumerate() {
            v[i][l] = s;
        }
    }
    let mut mean = [0f32; L];
    let (mut mn, mut mx) = ([f32::INFINITY; L], [f32::NEG_INFINITY; L]);
    for vi in &v {
        for l in 0..L {
            mean[l] += vi[l];
            mn[l] = min2(mn[l], vi[l]);
            mx[l] = max2(mx[l], vi[l]);
        }
    }
    let mut band = [0f32; L];
    for l in 0..L {
        mean[l] /= N as f32;
        band[l] = 0.15 * (mx[l] - mn[l]);
    }
    // Signs with hysteresis: each sample is +1 above the band, -1 below it,
    // 0 inside it; a change is a decided sample of the other sign than the
    // last decided one before it, cyclically (so the scan starts from the
    // last decided sample of the ring).
    let mut sign = [[0i8; L]; N];
    for (si, vi) in sign.iter_mut().zip(&v) {
        for l in 0..L {
            let x = vi[l] - mean[l];
            si[l] = (x > band[l]) as i8 - (x < -band[l]) as i8;
        }
    }
    let mut state = [0i8; L];
    for si in &sign {
        for l in 0..L {
            state[l] = if si[l] != 0 { si[l] } else { state[l] };
        }
    }
    let mut changes = [0u8; L];
    for si in &sign {
        for l in 0..L {
            changes[l] += ((si[l] != 0) & (si[l] != state[l])) as u8;
            state[l] = if si[l] != 0 { si[l] } else { state[l] };
        }
    }
    let (mut asym, mut dev) = ([0f32; L], [0f32; L]);
    for i in 0..N / 2 {
        for l in 0..L {
            asym[l] += (v[i][l] - v[i + N / 2][l]).abs();
        }
    }
    for vi in &v {
        for l in 0..L {
            dev[l] += (vi[l] - mean[l]).abs();
        }
    }
    std::array::from_fn(|l| (mx[l] - mn[l] > 1.0) & (changes[l] == 4) & (asym[l] < 0.6 * 0.5 * dev[l]))
}

/// `min(a, b)` as one `minps` instruction (no NaN handling).
#[inline(always)]
fn min2(a: f32, b: f32) -> f32 {
    if a < b {
        a
    } else {
        b
    }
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
