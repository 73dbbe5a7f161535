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

