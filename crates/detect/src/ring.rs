//! The ring test of corner candidates (see [`ring_test`]).

use crate::image::Plane;
use crate::response::max2;

/// Radius (working pixels) of the ring of [`ring_test`].
pub(crate) const RING_RADIUS: f32 = 3.0;

/// Maxima tested at once by [`ring_test`].
pub(crate) const RING_LANES: usize = 8;

/// Ring test: the 16 samples `I(p + r (cos t, sin t))` around an
/// X-junction form two bright and two dark arcs (exactly four sign changes
/// of `I - mean`, counted with a dead band of 15% of the range) and are
/// nearly point-symmetric (`sum |I(t) - I(t + pi)| < 0.6 sum |I(t) - mean|`).
/// Straight edges (two arcs), L- and T-junctions fail.
///
/// Runs on [`RING_LANES`] points at once, one lane each: the statistics
/// are chains of dependent additions, which the lanes run side by side.
pub(crate) fn ring_test(img: &Plane, pts: &[[f32; 2]; RING_LANES], r: f32) -> [bool; RING_LANES] {
    const N: usize = 16;
    const L: usize = RING_LANES;
    // cos(2 pi i / 16), i = 0..16 (sin is the cosine shifted by 4).
    const C: [f32; 16] = [
        1.0,
        0.9238795,
        0.70710677,
        0.38268343,
        0.0,
        -0.38268343,
        -0.70710677,
        -0.9238795,
        -1.0,
        -0.9238795,
        -0.70710677,
        -0.38268343,
        0.0,
        0.38268343,
        0.70710677,
        0.9238795,
    ];
    // v[i][l]: sample i around point l.
    let mut v = [[0f32; L]; N];
    for (l, p) in pts.iter().enumerate() {
        let xs: [f32; N] = std::array::from_fn(|i| p[0] + r * C[i]);
        let ys: [f32; N] = std::array::from_fn(|i| p[1] + r * C[(i + 12) % 16]);
        for (i, s) in ring_samples(img, &xs, &ys).into_iter().enumerate() {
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

/// [`Plane::bilinear_n`] at the 16 ring points, with identical results.
/// Inside the plane (all but the outermost pixels), the floors, fractions
/// and offsets are branch-free `f32` arithmetic over the points, and
/// the samples are read from a copy of the 8 x 8 pixels around the ring
/// (no clamping, no bounds checks); elsewhere `bilinear_n`.
#[inline]
fn ring_samples(img: &Plane, xs: &[f32; 16], ys: &[f32; 16]) -> [f32; 16] {
    const N: usize = 16;
    const B: usize = 8;
    // Adding 2^23 rounds a float in [0, 2^22) to an integer, whose bits
    // then hold it in the low mantissa bits.
    const MAGIC: f32 = 8_388_608.0;
    const MAGIC_BITS: u32 = 0x4B00_0000;
    let floor = |v: f32| {
        let t = (v + MAGIC) - MAGIC;
        if t > v {
            t - 1.0
        } else {
            t
        }
    };
    // The block's corner: the floor of the smallest coordinates (minima
    // by halving, not a chain of 16 dependent steps).
    let smallest = |v: &[f32; N]| {
        let mut m: [f32; 8] = std::array::from_fn(|k| min2(v[k], v[k + 8]));
        for half in [4, 2, 1] {
            for k in 0..half {
                m[k] = min2(m[k], m[k + half]);
            }
        }
        m[0]
    };
    let (bx, by) = (floor(smallest(xs)), floor(smallest(ys)));
    // Inside: the block fits and every point has its right and lower
    // neighbour (then `bilinear`'s clamps change nothing).
    let lim = 4_194_304.0;
    if !((bx >= 0.0)
        & (by >= 0.0)
        & (bx + B as f32 <= img.w as f32)
        & (by + B as f32 <= img.h as f32)
        & (bx < lim)
        & (by < lim))
    {
        return img.bilinear_n(xs, ys);
    }
    let mut fx = [0f32; N];
    let mut fy = [0f32; N];
    let mut off = [0u32; N];
    let mut fits = true;
    for k in 0..N {
        let (x0, y0) = (floor(xs[k]), floor(ys[k]));
        fx[k] = xs[k] - x0;
        fy[k] = ys[k] - y0;
        let (lx, ly) = (x0 - bx, y0 - by);
        fits &= (lx < (B - 1) as f32) & (ly < (B - 1) as f32);
        off[k] = ((ly * B as f32 + lx) + MAGIC).to_bits().wrapping_sub(MAGIC_BITS);
    }
    if !fits {
        return img.bilinear_n(xs, ys);
    }
    let (bx, by) = (bx as usize, by as usize);
    let mut blk = [0f32; B * B];
    for (r, row) in blk.chunks_exact_mut(B).enumerate() {
        let s = (by + r) * img.w + bx;
        let Some(src) = img.data.get(s..s + B) else { return img.bilinear_n(xs, ys) };
        row.copy_from_slice(src);
    }
    let m = B * B - 1;
    let mut out = [0f32; N];
    for k in 0..N {
        let i = off[k] as usize;
        let (a0, a1, b0, b1) = (blk[i & m], blk[(i + 1) & m], blk[(i + B) & m], blk[(i + B + 1) & m]);
        let r0 = a0 * (1.0 - fx[k]) + a1 * fx[k];
        let r1 = b0 * (1.0 - fx[k]) + b1 * fx[k];
        out[k] = r0 * (1.0 - fy[k]) + r1 * fy[k];
    }
    out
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ring_samples_equal_bilinear() {
        let (w, h) = (23, 17);
        // A deterministic pseudo-random plane.
        let mut s = 12345u32;
        let data: Vec<f32> = (0..w * h)
            .map(|_| {
                s = s.wrapping_mul(1_103_515_245).wrapping_add(12345);
                (s >> 16) as f32 / 257.0
            })
            .collect();
        let img = Plane { w, h, data };
        const C: [f32; 16] = [
            1.0,
            0.9238795,
            0.70710677,
            0.38268343,
            0.0,
            -0.38268343,
            -0.70710677,
            -0.9238795,
            -1.0,
            -0.9238795,
            -0.70710677,
            -0.38268343,
            0.0,
            0.38268343,
            0.70710677,
            0.9238795,
        ];
        for py in 0..40 {
            for px in 0..50 {
                let p = [px as f32 * 0.5 - 1.3, py as f32 * 0.5 - 1.1];
                let xs: [f32; 16] = std::array::from_fn(|i| p[0] + RING_RADIUS * C[i]);
                let ys: [f32; 16] = std::array::from_fn(|i| p[1] + RING_RADIUS * C[(i + 12) % 16]);
                let a = ring_samples(&img, &xs, &ys);
                let b: [f32; 16] = std::array::from_fn(|k| img.bilinear(xs[k], ys[k]));
                assert_eq!(a.map(f32::to_bits), b.map(f32::to_bits), "{p:?}");
            }
        }
    }
}
