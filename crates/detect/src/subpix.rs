//! Sub-pixel corner refinement at full resolution.
//!
//! Two stages, both on the original 8-bit image:
//!
//! 1. **Gradient orthogonality** (the `cornerSubPix` condition): at the true
//!    corner `p`, the image gradient `g(q)` at every pixel `q` near `p` is
//!    orthogonal to `q - p` (a pixel is either inside a flat square, `g = 0`,
//!    or on an edge through `p`). Minimising
//!    `sum_q w(q) (g(q) . (q - p))^2` gives the 2 x 2 linear system
//!    `(sum w g g^T) p = sum w g g^T q`, iterated with the window recentred.
//! 2. **Edge-line model fit**: the window is fitted, by Levenberg-Marquardt,
//!    with a local model of the junction,
//!    `I(x) = m + a E(d1 / s) E(d2 / s)`, where `d_i = n_i . (x - p)` is the
//!    signed distance of `x` to edge line `i` (through `p`, normal
//!    `n_i = (-sin t_i, cos t_i)`), `E ~ tanh` is the blurred step and `s` the
//!    edge width. Seven parameters `(p, t1, t2, m, a, s)`. The model is
//!    point-symmetric about `p` like the blurred junction itself, so its
//!    approximations do not bias `p`; it uses every pixel's value, not only
//!    gradients, which makes it the more precise stage under noise.
//!
//! The window half-size is [`crate::DetectOptions::max_refine_window`],
//! at most 0.4 of the local square size; if the fitted edge width `s`
//! shows stronger blur (`3 s` larger than the window), the fit is repeated
//! with a window of `3 s` (the edge width found at previous corners seeds
//! the next), sampled on a grid of at most ~17 x 17 block means.
//!
//! The quality of a corner is `2 |a| / rms`, the fitted contrast over the
//! root-mean-square residual of the fit (a contrast-to-noise ratio).

use crate::image::GrayImage;

/// The result of refining one corner.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Refined {
    pub pos: [f64; 2],
    pub quality: f64,
    /// Fitted edge width `s` (pixels); NaN if the model fit failed.
    pub edge_width: f64,
    /// Root-mean-square residual of the fit (gray levels); NaN if it failed.
    pub rms: f64,
}

/// Refines the corner near `p0` (full-resolution pixels) whose edge lines
/// run along `u` and `v`, with window half-size `w` pixels. If the fitted
/// edge width `s` shows the image is blurred beyond what the window covers
/// (`3 s > w`), the fit is repeated once with the window enlarged to `3 s`,
/// at most `w_max`.
///
/// `s_hint` (the edge width found at neighbouring corners, or `None`) sets
/// the starting window `max(w, 3 s_hint)` and edge width, which saves the
/// refit on blurred images.
#[allow(clippy::too_many_arguments)]
pub(crate) fn refine(
    img: &GrayImage,
    p0: [f64; 2],
    u: [f64; 2],
    v: [f64; 2],
    w: usize,
    w_max: usize,
    s_hint: Option<f64>,
    min_contrast: f64,
) -> Option<Refined> {
    let (w, s0) = match s_hint {
        Some(s) if s.is_finite() && s > 0.0 => (w.max(((3.0 * s).ceil() as usize).min(w_max)), s),
        _ => (w, 1.2),
    };
    let (iw, ih) = (img.width() as f64, img.height() as f64);
    if !(p0[0].is_finite() && p0[1].is_finite()) {
        return None;
    }
    // Shrink the window to fit into the image (1 px margin for gradients).
    let room = (p0[0] - 1.0).min(p0[1] - 1.0).min(iw - 2.0 - p0[0]).min(ih - 2.0 - p0[1]);
    if room < 2.0 {
        return None;
    }
    let w = (w as f64).min(room.floor()).max(2.0) as usize;
    let mut p = p0;
    // The gradient stage only needs to bring p close: a small window.
    let wg = w.min(8);
    let wts = gaussian_weights(wg);
    let wts = &*wts;
    for _ in 0..3 {
        let Some(q) = gradient_step(img, p, wg, wts) else { break };
        let moved = ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt();
        if moved > w as f64 {
            break;
        }
        p = q;
        if moved < 0.01 {
            break;
        }
    }
    let room = (p[0]).min(p[1]).min(iw - 1.0 - p[0]).min(ih - 1.0 - p[1]);
    if room < 2.0 {
        return None;
    }
    let w_room = room.floor().max(2.0) as usize;
    let w = w.min(w_room).max(2);
    let (first, s) = model_fit(img, p, u, v, w, s0, min_contrast)?;
    let want = (3.0 * s).ceil() as usize;
    let w2 = want.min(w_max).min(w_room);
    if s.is_finite() && want > w && w2 > w {
        // Recentre on the first fit if it succeeded.
        let p2 = if first.quality > 0.0 { first.pos } else { p };
        if let Some((second, _)) = model_fit(img, p2, u, v, w2, s, min_contrast) {
            if second.quality > 0.0 {
                return Some(second);
            }
        }
    }
    Some(first)
}

/// Gaussian weights `exp(-r^2 / (2 (w/2 + 1/2)^2))` over the
/// `(2w + 1)^2` window, row-major; computed once per `w` and thread.
fn gaussian_weights(w: usize) -> std::rc::Rc<Vec<f64>> {
    use std::cell::RefCell;
    use std::rc::Rc;
    thread_local! {
        static CACHE: RefCell<Vec<Option<Rc<Vec<f64>>>>> = const { RefCell::new(Vec::new()) };
    }
    CACHE.with(|c| {
        let mut c = c.borrow_mut();
        if c.len() <= w {
            c.resize(w + 1, None);
        }
        c[w].get_or_insert_with(|| {
            let wi = w as isize;
            let sig2 = 2.0 * (0.5 * w as f64 + 0.5).powi(2);
            let mut wts = Vec::with_capacity((2 * w + 1) * (2 * w + 1));
            for dy in -wi..=wi {
                for dx in -wi..=wi {
                    wts.push((-((dx * dx + dy * dy) as f64) / sig2).exp());
                }
            }
            Rc::new(wts)
        })
        .clone()
    })
}

/// One gradient-orthogonality step in a window of half-size `w` around `p`.
fn gradient_step(img: &GrayImage, p: [f64; 2], w: usize, wts: &[f64]) -> Option<[f64; 2]> {
    let cx = p[0].round() as isize;
    let cy = p[1].round() as isize;
    let wi = w as isize;
    if cx - wi - 1 < 0 || cy - wi - 1 < 0 || cx + wi + 1 >= img.width() as isize || cy + wi + 1 >= img.height() as isize
    {
        return None;
    }
    let (mut a11, mut a12, mut a22, mut b1, mut b2) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let x0 = (cx - wi) as usize;
    let n = 2 * w + 1;
    for (j, y) in (cy - wi..=cy + wi).enumerate() {
        let yu = y as usize;
        let (up, mid, dn) = (img.row(yu - 1), img.row(yu), img.row(yu + 1));
        let wrow = &wts[j * n..(j + 1) * n];
        let (mut r11, mut r12, mut r22, mut rb1x, mut rb2x, mut rb1y, mut rb2y) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        for (i, &wt) in wrow.iter().enumerate() {
            let x = x0 + i;
            let gx = 0.5 * (mid[x + 1] as f64 - mid[x - 1] as f64);
            let gy = 0.5 * (dn[x] as f64 - up[x] as f64);
            let (gxx, gxy, gyy) = (gx * gx * wt, gx * gy * wt, gy * gy * wt);
            let xf = x as f64;
            r11 += gxx;
            r12 += gxy;
            r22 += gyy;
            rb1x += gxx * xf;
            rb2x += gxy * xf;
            rb1y += gxy;
            rb2y += gyy;
        }
        let yf = y as f64;
        a11 += r11;
        a12 += r12;
        a22 += r22;
        b1 += rb1x + rb1y * yf;
        b2 += rb2x + rb2y * yf;
    }
    let det = a11 * a22 - a12 * a12;
    if !(det > 1e-9 * (a11 + a22).powi(2)) || !(det > 0.0) {
        return None;
    }
    let q = [(a22 * b1 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det];
    if q[0].is_finite() && q[1].is_finite() {
        Some(q)
    } else {
        None
    }
}

/// The edge-line model fit (see the module docs) in a disc of radius `w`
/// around `p`, starting from edge width `s0`. Returns the result and the
/// fitted edge width.
fn model_fit(
    img: &GrayImage,
    p: [f64; 2],
    u: [f64; 2],
    v: [f64; 2],
    w: usize,
    s0: f64,
    min_contrast: f64,
) -> Option<(Refined, f64)> {
    let cx = p[0].round() as isize;
    let cy = p[1].round() as isize;
    let wi = w as isize;
    let r2max = (w as f64 + 0.5).powi(2);
    // Large windows (blurred images) are sampled on a grid of step `st`
    // (at most ~17 samples across), each sample the mean of its `st x st`
    // block at the block's centre: the cost stays bounded while every pixel
    // still contributes (a blurred image is smooth over a block).
    let st = (2 * w + 1).div_ceil(17).max(1);
    let half = (st as isize - 1) / 2;
    let shift = if st.is_multiple_of(2) { 0.5f32 } else { 0.0 };
    // Pixel coordinates relative to the window centre `o`.
    let o = [cx as f64, cy as f64];
    let pr = [p[0] - o[0], p[1] - o[1]];
    let mut xs: Vec<[f32; 3]> = Vec::with_capacity((2 * w / st + 1).pow(2));
    let inv = 1.0 / (st * st) as f32;
    for y in (cy - wi..=cy + wi).step_by(st) {
        for x in (cx - wi..=cx + wi).step_by(st) {
            let dx = x as f64 - p[0];
            let dy = y as f64 - p[1];
            if dx * dx + dy * dy <= r2max {
                let v = if st == 1 {
                    img.get_clamped(x, y)
                } else {
                    // Block [x - half, x - half + st) (centre x + shift).
                    let mut acc = 0.0;
                    for by in y - half..y - half + st as isize {
                        for bx in x - half..x - half + st as isize {
                            acc += img.get_clamped(bx, by);
                        }
                    }
                    acc * inv
                };
                xs.push([(x - cx) as f32 + shift, (y - cy) as f32 + shift, v]);
            }
        }
    }
    let n = xs.len();
    if n < 12 {
        return None;
    }
    let t1 = u[1].atan2(u[0]);
    let t2 = v[1].atan2(v[0]);
    // Linear least squares for m and a given the geometry.
    let (mut sb, mut sbb, mut si, mut sib) = (0.0, 0.0, 0.0, 0.0);
    let (st1, ct1) = t1.sin_cos();
    let (st2, ct2) = t2.sin_cos();
    for q in &xs {
        let b = basis(q, pr, [st1, ct1, st2, ct2], s0);
        let i = q[2] as f64;
        sb += b;
        sbb += b * b;
        si += i;
        sib += i * b;
    }
    let nf = n as f64;
    let den = nf * sbb - sb * sb;
    if !(den.abs() > 1e-12) {
        return None;
    }
    let a0 = (nf * sib - sb * si) / den;
    let m0 = (si - a0 * sb) / nf;
    let mut th = [pr[0], pr[1], t1, t2, m0, a0, s0];
    let samples = Samples::new(&xs);
    let (mut cost, mut jtj, mut jtr) = normal_equations(&samples, &th);
    let mut lambda = 1e-4;
    let mut tries = 0;
    for _ in 0..20 {
        let mut a_ = jtj;
        for i in 0..7 {
            a_[i][i] *= 1.0 + lambda;
            a_[i][i] += 1e-12;
        }
        let Some(delta) = solve7(a_, jtr) else { break };
        let mut cand = th;
        for i in 0..7 {
            cand[i] += delta[i];
        }
        let step = (delta[0] * delta[0] + delta[1] * delta[1]).sqrt();
        if cand[6] > 0.05 {
            // The cost first (cheap); the normal equations only where the
            // step is taken and the iteration goes on.
            let c = cost_at(&samples, &cand);
            if c < cost {
                th = cand;
                cost = c;
                lambda = (lambda * 0.3).max(1e-9);
                tries = 0;
                if step < 2e-3 {
                    break;
                }
                let (_, j2, r2) = normal_equations(&samples, &th);
                jtj = j2;
                jtr = r2;
                continue;
            }
        }
        lambda *= 10.0;
        tries += 1;
        if tries > 5 || step < 1e-4 {
            break;
        }
    }
    th[0] += o[0];
    th[1] += o[1];
    Some((finish(&th, cost, nf, p, w, min_contrast)?, th[6]))
}

/// The window pixels in lanes of [`LANES`]: coordinates relative to the
/// window centre, intensity and a 0/1 mask for the padding.
struct Samples {
    x: Vec<f32>,
    y: Vec<f32>,
    i: Vec<f32>,
    mask: Vec<f32>,
}

const LANES: usize = 8;

impl Samples {
    fn new(xs: &[[f32; 3]]) -> Samples {
        let n = xs.len().div_ceil(LANES) * LANES;
        let mut s = Samples { x: vec![0.0; n], y: vec![0.0; n], i: vec![0.0; n], mask: vec![0.0; n] };
        for (k, q) in xs.iter().enumerate() {
            s.x[k] = q[0];
            s.y[k] = q[1];
            s.i[k] = q[2];
            s.mask[k] = 1.0;
        }
        s
    }
}

/// Cost `sum r^2`, `J^T J` and `J^T r` of the junction model at `th` over
/// the window samples, in single precision lanes (coordinates are
/// relative to the window, sums run over a few hundred pixels).
fn normal_equations(xs: &Samples, th: &[f64; 7]) -> (f64, [[f64; 7]; 7], [f64; 7]) {
    let (s1, c1) = th[2].sin_cos();
    let (s2, c2) = th[3].sin_cos();
    let (s1, c1, s2, c2) = (s1 as f32, c1 as f32, s2 as f32, c2 as f32);
    let (m, a, inv_s) = (th[4] as f32, th[5] as f32, (1.0 / th[6]) as f32);
    let (px, py) = (th[0] as f32, th[1] as f32);
    // 28 entries of the upper triangle of J^T J, 7 of J^T r, the cost.
    let mut acc = [[0f32; LANES]; 36];
    let chunks = xs.x.len() / LANES;
    for c in 0..chunks {
        let o = c * LANES;
        let (qx, qy, qi, qm) = (&xs.x[o..o + LANES], &xs.y[o..o + LANES], &xs.i[o..o + LANES], &xs.mask[o..o + LANES]);
        let mut j = [[0f32; LANES]; 7];
        let mut r = [0f32; LANES];
        for l in 0..LANES {
            let dx = qx[l] - px;
            let dy = qy[l] - py;
            let d1 = -s1 * dx + c1 * dy;
            let d2 = -s2 * dx + c2 * dy;
            let (e1, de1) = step_profile(d1 * inv_s);
            let (e2, de2) = step_profile(d2 * inv_s);
            let (de1, de2) = (de1 * inv_s, de2 * inv_s);
            let mk = qm[l];
            r[l] = mk * (qi[l] - (m + a * e1 * e2));
            // d d_i / d p = -n_i; d d_i / d t_i = -(dir_i . (x - p)).
            let g1 = mk * a * de1 * e2;
            let g2 = mk * a * e1 * de2;
            j[0][l] = g1 * s1 + g2 * s2;
            j[1][l] = -g1 * c1 - g2 * c2;
            j[2][l] = -g1 * (c1 * dx + s1 * dy);
            j[3][l] = -g2 * (c2 * dx + s2 * dy);
            j[4][l] = mk;
            j[5][l] = mk * e1 * e2;
            j[6][l] = -(g1 * d1 + g2 * d2) * inv_s;
        }
        let mut idx = 0;
        for p in 0..7 {
            for q in p..7 {
                for l in 0..LANES {
                    acc[idx][l] += j[p][l] * j[q][l];
                }
                idx += 1;
            }
        }
        for p in 0..7 {
            for l in 0..LANES {
                acc[28 + p][l] += j[p][l] * r[l];
            }
        }
        for l in 0..LANES {
            acc[35][l] += r[l] * r[l];
        }
    }
    let sum = |v: &[f32; LANES]| v.iter().map(|&x| x as f64).sum::<f64>();
    let mut jtj = [[0f64; 7]; 7];
    let mut idx = 0;
    for p in 0..7 {
        for q in p..7 {
            let v = sum(&acc[idx]);
            jtj[p][q] = v;
            jtj[q][p] = v;
            idx += 1;
        }
    }
    let mut jtr = [0f64; 7];
    for p in 0..7 {
        jtr[p] = sum(&acc[28 + p]);
    }
    (sum(&acc[35]), jtj, jtr)
}

/// The cost `sum r^2` of [`normal_equations`] alone (the same arithmetic,
/// so the same value).
fn cost_at(xs: &Samples, th: &[f64; 7]) -> f64 {
    let (s1, c1) = th[2].sin_cos();
    let (s2, c2) = th[3].sin_cos();
    let (s1, c1, s2, c2) = (s1 as f32, c1 as f32, s2 as f32, c2 as f32);
    let (m, a, inv_s) = (th[4] as f32, th[5] as f32, (1.0 / th[6]) as f32);
    let (px, py) = (th[0] as f32, th[1] as f32);
    let mut acc = [0f32; LANES];
    let chunks = xs.x.len() / LANES;
    for c in 0..chunks {
        let o = c * LANES;
        let (qx, qy, qi, qm) = (&xs.x[o..o + LANES], &xs.y[o..o + LANES], &xs.i[o..o + LANES], &xs.mask[o..o + LANES]);
        for l in 0..LANES {
            let dx = qx[l] - px;
            let dy = qy[l] - py;
            let d1 = -s1 * dx + c1 * dy;
            let d2 = -s2 * dx + c2 * dy;
            let (e1, _) = step_profile(d1 * inv_s);
            let (e2, _) = step_profile(d2 * inv_s);
            let r = qm[l] * (qi[l] - (m + a * e1 * e2));
            acc[l] += r * r;
        }
    }
    acc.iter().map(|&x| x as f64).sum::<f64>()
}

fn finish(th: &[f64; 7], cost: f64, n: f64, p: [f64; 2], w: usize, min_contrast: f64) -> Option<Refined> {
    let moved = ((th[0] - p[0]).powi(2) + (th[1] - p[1]).powi(2)).sqrt();
    let contrast = 2.0 * th[5].abs();
    let rms = (cost / n).sqrt();
    let angle = (th[2] - th[3]).sin().abs();
    if !moved.is_finite()
        || moved > 0.5 * w as f64 + 0.5
        || th[6] > 2.0 * w as f64
        || contrast < min_contrast
        || angle < 0.2
    {
        // The model did not fit: keep the gradient estimate, low quality.
        return Some(Refined { pos: p, quality: 0.0, edge_width: f64::NAN, rms: f64::NAN });
    }
    Some(Refined { pos: [th[0], th[1]], quality: contrast / rms.max(1e-3), edge_width: th[6], rms })
}

/// The blurred-step profile `E(z)` of the model and its derivative: the
/// Pade approximant `z (27 + z^2) / (27 + 9 z^2)` of `tanh`, clamped to
/// `[-1, 1]` (odd, like every blurred step, and cheap).
#[inline]
fn step_profile(z: f32) -> (f32, f32) {
    // Exactly +-1 with zero slope at |z| = 3, so clamping is smooth.
    let z = z.clamp(-3.0, 3.0);
    let z2 = z * z;
    let den = 27.0 + 9.0 * z2;
    let inv = 1.0 / den;
    let e = z * (27.0 + z2) * inv;
    // d/dz [z (27 + z^2) / (27 + 9 z^2)] = 9 (9 - z^2)^2 / (27 + 9 z^2)^2
    let t = 9.0 - z2;
    (e, 9.0 * t * t * inv * inv)
}

#[inline]
/// `E(d1 / s) E(d2 / s)` at pixel `q` for lines through `p` with
/// `sc = [sin t1, cos t1, sin t2, cos t2]`.
fn basis(q: &[f32; 3], p: [f64; 2], sc: [f64; 4], s: f64) -> f64 {
    let dx = q[0] as f64 - p[0];
    let dy = q[1] as f64 - p[1];
    let d1 = -sc[0] * dx + sc[1] * dy;
    let d2 = -sc[2] * dx + sc[3] * dy;
    (step_profile((d1 / s) as f32).0 * step_profile((d2 / s) as f32).0) as f64
}

/// Solves the 7 x 7 system by Gaussian elimination with partial pivoting.
fn solve7(mut a: [[f64; 7]; 7], mut b: [f64; 7]) -> Option<[f64; 7]> {
    for col in 0..7 {
        let mut piv = col;
        for r in col + 1..7 {
            if a[r][col].abs() > a[piv][col].abs() {
                piv = r;
            }
        }
        if !(a[piv][col].abs() > 1e-300) {
            return None;
        }
        a.swap(col, piv);
        b.swap(col, piv);
        for r in col + 1..7 {
            let f = a[r][col] / a[col][col];
            for k in col..7 {
                a[r][k] -= f * a[col][k];
            }
            b[r] -= f * b[col];
        }
    }
    let mut x = [0f64; 7];
    for r in (0..7).rev() {
        let mut s = b[r];
        for k in r + 1..7 {
            s -= a[r][k] * x[k];
        }
        x[r] = s / a[r][r];
    }
    if x.iter().all(|v| v.is_finite()) {
        Some(x)
    } else {
        None
    }
}

/// Gradient-orthogonality iterations on a working-level plane, window
/// half-size `w`: a coarse step with a wide basin, used to pull predicted
/// positions of unmatched corners onto the junction.
pub(crate) fn coarse_refine(img: &crate::image::Plane, p0: [f32; 2], w: usize) -> Option<[f32; 2]> {
    let mut p = p0;
    let wi = w as isize;
    let n = 2 * w + 1;
    // Gaussian weights around the (integer) window centre.
    let wts = gaussian_weights(w);
    for _ in 0..6 {
        let cx = p[0].round() as isize;
        let cy = p[1].round() as isize;
        let (mut a11, mut a12, mut a22, mut b1, mut b2) = (0f32, 0f32, 0f32, 0f32, 0f32);
        for (j, y) in (cy - wi..=cy + wi).enumerate() {
            for (i, x) in (cx - wi..=cx + wi).enumerate() {
                let gx = 0.5 * (img.at(x + 1, y) - img.at(x - 1, y));
                let gy = 0.5 * (img.at(x, y + 1) - img.at(x, y - 1));
                let wt = wts[j * n + i] as f32;
                let (gxx, gxy, gyy) = (gx * gx * wt, gx * gy * wt, gy * gy * wt);
                a11 += gxx;
                a12 += gxy;
                a22 += gyy;
                b1 += gxx * x as f32 + gxy * y as f32;
                b2 += gxy * x as f32 + gyy * y as f32;
            }
        }
        let det = a11 * a22 - a12 * a12;
        if !(det > 1e-6 * (a11 + a22).powi(2)) {
            return None;
        }
        let q = [(a22 * b1 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det];
        if !(q[0].is_finite() && q[1].is_finite()) {
            return None;
        }
        let moved = (q[0] - p[0]).hypot(q[1] - p[1]);
        p = q;
        if (p[0] - p0[0]).hypot(p[1] - p0[1]) > 1.5 * w as f32 {
            return None;
        }
        if moved < 0.05 {
            break;
        }
    }
    Some(p)
}
