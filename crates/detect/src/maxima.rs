//! Local maxima of the corner response, to sub-pixel precision.

use crate::response::max2;

/// The local maxima of `resp` (a `w x h` plane, `w, h >= 7`) above `thr`
/// in 5 x 5 neighbourhoods, at least 3 pixels from the border: per
/// maximum its pixel index and its position refined by a parabola through
/// the response in x and in y. Ties go to the first pixel in raster order;
/// the maxima come in raster order.
///
/// A vectorizable pre-pass flags the pixels above the threshold that are
/// not below any neighbour (from running 5-maxima of the rows); only those
/// are looked at one by one. The values must be finite.
pub(crate) fn local_maxima(resp: &[f32], w: usize, h: usize, thr: f32) -> Vec<(usize, [f32; 2])> {
    if w < 7 || h < 7 || resp.len() < w * h {
        return Vec::new();
    }
    // `hmax[k]` holds the horizontal 5-maxima of row `y - 2 + k`.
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
                // No neighbour is larger; an equal one earlier in raster
                // order (the two rows above, the two pixels to the left)
                // wins.
                let earlier = [&resp[i - 2 * w - 2..=i - 2 * w + 2], &resp[i - w - 2..=i - w + 2], &resp[i - 2..i]];
                if earlier.iter().any(|s| s.contains(&r)) {
                    continue;
                }
                let sx = parabola_peak(resp[i - 1], r, resp[i + 1]);
                let sy = parabola_peak(resp[i - w], r, resp[i + w]);
                maxima.push((i, [x as f32 + sx, y as f32 + sy]));
            }
        }
    }
    maxima
}

/// The offset (within +-0.5) of the peak of the parabola through
/// `(-1, a), (0, b), (1, c)`; 0 if it does not open downwards.
fn parabola_peak(a: f32, b: f32, c: f32) -> f32 {
    let den = a - 2.0 * b + c;
    if den < 0.0 {
        (0.5 * (a - c) / den).clamp(-0.5, 0.5)
    } else {
        0.0
    }
}
