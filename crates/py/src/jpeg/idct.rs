//! The inverse DCT of an 8x8 block of JPEG coefficients, bit for bit the
//! integer ("islow") method of libjpeg's `jidctint.c`, which is what
//! `cv2.imread` and libjpeg-turbo's own decoder compute.
//!
//! With the coefficients `F(u, v)` dequantized (`F = coef * q`, natural
//! order; `q` taken as a signed 16-bit value, as libjpeg's multiplier
//! table holds it), each 1-D pass is the Loeffler–Ligtenberg–Moschytz factorisation
//! of
//!
//! ```text
//! f(x) = sum_u c(u) F(u) cos((2x + 1) u pi / 16),   c(0) = 1/sqrt(2), c(u) = 1 else
//! ```
//!
//! in fixed point with 13 fractional bits (`CONST_BITS`): the first pass
//! (down the columns) keeps 2 extra bits (`PASS1_BITS`) and rounds
//! `x -> (x + 2^10) >> 11`; the second (along the rows) rounds
//! `x -> (x + 2^17) >> 18`, which also divides by the 8 of the 2-D
//! transform; then `+ 128` and clamping to 0..255.
//!
//! Arithmetic is 32-bit, wrapping. libjpeg computes in 64 bits and its
//! range limit wraps results beyond ±512 of the centre where this clamps;
//! an encoder's 8-bit output keeps every product far inside 32 bits and its
//! pixels well inside that range (the shared photos and cv2's encodings
//! at qualities 1 to 100 decode bit for bit, see `tests/test_read_image.py`);
//! data no encoder writes gives other wrong pixels, never a panic. [`Idct::new`] picks an AVX2 version where
//! the CPU has it (the same arithmetic, 8 columns at once) and the portable
//! one otherwise; both give the same pixels.

const CONST_BITS: i32 = 13;
const PASS1_BITS: i32 = 2;

/// The first pass's rounding: `x -> (x + ROUND1) >> (CONST_BITS - PASS1_BITS)`
/// (libjpeg's DESCALE).
const ROUND1: i32 = 1 << (CONST_BITS - PASS1_BITS - 1);
/// The second pass's rounding and the level shift of 128 together:
/// `x -> (x + ROUND2) >> (CONST_BITS + PASS1_BITS + 3)`.
const ROUND2: i32 = (1 << (CONST_BITS + PASS1_BITS + 2)) + (128 << (CONST_BITS + PASS1_BITS + 3));

// The rotation constants, FIX(x) = round(x * 2^13).
const FIX_0_298631336: i32 = 2446;
const FIX_0_390180644: i32 = 3196;
const FIX_0_541196100: i32 = 4433;
const FIX_0_765366865: i32 = 6270;
const FIX_0_899976223: i32 = 7373;
const FIX_1_175875602: i32 = 9633;
const FIX_1_501321110: i32 = 12299;
const FIX_1_847759065: i32 = 15137;
const FIX_1_961570560: i32 = 16069;
const FIX_2_053119869: i32 = 16819;
const FIX_2_562915447: i32 = 20995;
const FIX_3_072711026: i32 = 25172;

/// One block: its coefficients and the quantization table (both in natural
/// order) to the 8x8 pixels, row by row.
#[derive(Clone, Copy)]
pub struct Idct {
    #[cfg(target_arch = "x86_64")]
    avx2: bool,
}

impl Idct {
    /// The fastest version this CPU runs.
    pub fn new() -> Idct {
        Idct {
            #[cfg(target_arch = "x86_64")]
            avx2: std::arch::is_x86_feature_detected!("avx2"),
        }
    }

    /// The portable version (for tests).
    #[cfg(test)]
    pub fn portable() -> Idct {
        Idct {
            #[cfg(target_arch = "x86_64")]
            avx2: false,
        }
    }

    /// The pixels of one block.
    #[inline]
    pub fn block(&self, coef: &[i16; 64], quant: &[u16; 64], out: &mut [u8; 64]) {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: the CPU supports AVX2 (checked in `new`).
            unsafe { avx2::block(coef, quant, out) };
            return;
        }
        portable(coef, quant, out);
    }
}

/// One 1-D pass over `v` (before its rounding shift).
#[inline(always)]
fn pass(v: [i32; 8]) -> [i32; 8] {
    let mul = i32::wrapping_mul;
    let (add, sub) = (i32::wrapping_add, i32::wrapping_sub);
    // Even part.
    let z1 = mul(add(v[2], v[6]), FIX_0_541196100);
    let tmp2 = add(z1, mul(v[6], -FIX_1_847759065));
    let tmp3 = add(z1, mul(v[2], FIX_0_765366865));
    let tmp0 = add(v[0], v[4]).wrapping_shl(CONST_BITS as u32);
    let tmp1 = sub(v[0], v[4]).wrapping_shl(CONST_BITS as u32);
    let (tmp10, tmp13) = (add(tmp0, tmp3), sub(tmp0, tmp3));
    let (tmp11, tmp12) = (add(tmp1, tmp2), sub(tmp1, tmp2));
    // Odd part.
    let (t0, t1, t2, t3) = (v[7], v[5], v[3], v[1]);
    let z5 = mul(add(add(t0, t2), add(t1, t3)), FIX_1_175875602);
    let z1 = mul(add(t0, t3), -FIX_0_899976223);
    let z2 = mul(add(t1, t2), -FIX_2_562915447);
    let z3 = add(mul(add(t0, t2), -FIX_1_961570560), z5);
    let z4 = add(mul(add(t1, t3), -FIX_0_390180644), z5);
    let t0 = add(mul(t0, FIX_0_298631336), add(z1, z3));
    let t1 = add(mul(t1, FIX_2_053119869), add(z2, z4));
    let t2 = add(mul(t2, FIX_3_072711026), add(z2, z3));
    let t3 = add(mul(t3, FIX_1_501321110), add(z1, z4));
    [
        add(tmp10, t3),
        add(tmp11, t2),
        add(tmp12, t1),
        add(tmp13, t0),
        sub(tmp13, t0),
        sub(tmp12, t1),
        sub(tmp11, t2),
        sub(tmp10, t3),
    ]
}

/// A second-pass result to its pixel value.
#[inline(always)]
fn level(x: i32) -> u8 {
    (x.wrapping_add(ROUND2) >> (CONST_BITS + PASS1_BITS + 3)).clamp(0, 255) as u8
}

/// The block without SIMD: columns, then rows.
fn portable(coef: &[i16; 64], quant: &[u16; 64], out: &mut [u8; 64]) {
    let mut work = [0i32; 64];
    for c in 0..8 {
        let v = std::array::from_fn(|r| (coef[r * 8 + c] as i32).wrapping_mul(quant[r * 8 + c] as i16 as i32));
        for (r, x) in pass(v).into_iter().enumerate() {
            work[r * 8 + c] = x.wrapping_add(ROUND1) >> (CONST_BITS - PASS1_BITS);
        }
    }
    for r in 0..8 {
        let v = std::array::from_fn(|c| work[r * 8 + c]);
        for (c, x) in pass(v).into_iter().enumerate() {
            out[r * 8 + c] = level(x);
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    //! The same passes on eight columns at once: a register holds a row.
    use std::arch::x86_64::*;

    use super::*;

    /// The 1-D pass on eight lanes (before its rounding shift).
    #[inline(always)]
    unsafe fn pass(v: [__m256i; 8]) -> [__m256i; 8] {
        let (add, sub, mul, c) = (_mm256_add_epi32, _mm256_sub_epi32, _mm256_mullo_epi32, _mm256_set1_epi32);
        let z1 = mul(add(v[2], v[6]), c(FIX_0_541196100));
        let tmp2 = add(z1, mul(v[6], c(-FIX_1_847759065)));
        let tmp3 = add(z1, mul(v[2], c(FIX_0_765366865)));
        let tmp0 = _mm256_slli_epi32::<CONST_BITS>(add(v[0], v[4]));
        let tmp1 = _mm256_slli_epi32::<CONST_BITS>(sub(v[0], v[4]));
        let (tmp10, tmp13) = (add(tmp0, tmp3), sub(tmp0, tmp3));
        let (tmp11, tmp12) = (add(tmp1, tmp2), sub(tmp1, tmp2));
        let (t0, t1, t2, t3) = (v[7], v[5], v[3], v[1]);
        let z5 = mul(add(add(t0, t2), add(t1, t3)), c(FIX_1_175875602));
        let z1 = mul(add(t0, t3), c(-FIX_0_899976223));
        let z2 = mul(add(t1, t2), c(-FIX_2_562915447));
        let z3 = add(mul(add(t0, t2), c(-FIX_1_961570560)), z5);
        let z4 = add(mul(add(t1, t3), c(-FIX_0_390180644)), z5);
        let t0 = add(mul(t0, c(FIX_0_298631336)), add(z1, z3));
        let t1 = add(mul(t1, c(FIX_2_053119869)), add(z2, z4));
        let t2 = add(mul(t2, c(FIX_3_072711026)), add(z2, z3));
        let t3 = add(mul(t3, c(FIX_1_501321110)), add(z1, z4));
        [
            add(tmp10, t3),
            add(tmp11, t2),
            add(tmp12, t1),
            add(tmp13, t0),
            sub(tmp13, t0),
            sub(tmp12, t1),
            sub(tmp11, t2),
            sub(tmp10, t3),
        ]
    }

    /// Rows to columns of an 8x8 block of 32-bit lanes.
    #[inline(always)]
    unsafe fn transpose(r: [__m256i; 8]) -> [__m256i; 8] {
        let a0 = _mm256_unpacklo_epi32(r[0], r[1]);
        let a1 = _mm256_unpackhi_epi32(r[0], r[1]);
        let a2 = _mm256_unpacklo_epi32(r[2], r[3]);
        let a3 = _mm256_unpackhi_epi32(r[2], r[3]);
        let a4 = _mm256_unpacklo_epi32(r[4], r[5]);
        let a5 = _mm256_unpackhi_epi32(r[4], r[5]);
        let a6 = _mm256_unpacklo_epi32(r[6], r[7]);
        let a7 = _mm256_unpackhi_epi32(r[6], r[7]);
        let b0 = _mm256_unpacklo_epi64(a0, a2);
        let b1 = _mm256_unpackhi_epi64(a0, a2);
        let b2 = _mm256_unpacklo_epi64(a1, a3);
        let b3 = _mm256_unpackhi_epi64(a1, a3);
        let b4 = _mm256_unpacklo_epi64(a4, a6);
        let b5 = _mm256_unpackhi_epi64(a4, a6);
        let b6 = _mm256_unpacklo_epi64(a5, a7);
        let b7 = _mm256_unpackhi_epi64(a5, a7);
        [
            _mm256_permute2x128_si256::<0x20>(b0, b4),
            _mm256_permute2x128_si256::<0x20>(b1, b5),
            _mm256_permute2x128_si256::<0x20>(b2, b6),
            _mm256_permute2x128_si256::<0x20>(b3, b7),
            _mm256_permute2x128_si256::<0x31>(b0, b4),
            _mm256_permute2x128_si256::<0x31>(b1, b5),
            _mm256_permute2x128_si256::<0x31>(b2, b6),
            _mm256_permute2x128_si256::<0x31>(b3, b7),
        ]
    }

    /// See [`super::portable`].
    #[target_feature(enable = "avx2")]
    pub unsafe fn block(coef: &[i16; 64], quant: &[u16; 64], out: &mut [u8; 64]) {
        let mut v = [_mm256_setzero_si256(); 8];
        for (r, x) in v.iter_mut().enumerate() {
            // SAFETY: elements r * 8 .. r * 8 + 8 of 64-element arrays (r < 8).
            let c = _mm_loadu_si128(coef.as_ptr().add(r * 8) as *const __m128i);
            let q = _mm_loadu_si128(quant.as_ptr().add(r * 8) as *const __m128i);
            *x = _mm256_mullo_epi32(_mm256_cvtepi16_epi32(c), _mm256_cvtepi16_epi32(q));
        }
        let round = _mm256_set1_epi32(ROUND1);
        let mut cols = pass(v);
        for x in cols.iter_mut() {
            *x = _mm256_srai_epi32::<{ CONST_BITS - PASS1_BITS }>(_mm256_add_epi32(*x, round));
        }
        // After the transpose a register holds a column of the work block;
        // the row pass gives a register per output column, transposed back.
        let (round, zero, max) = (_mm256_set1_epi32(ROUND2), _mm256_setzero_si256(), _mm256_set1_epi32(255));
        let mut px = pass(transpose(cols));
        for x in px.iter_mut() {
            let y = _mm256_srai_epi32::<{ CONST_BITS + PASS1_BITS + 3 }>(_mm256_add_epi32(*x, round));
            *x = _mm256_min_epi32(_mm256_max_epi32(y, zero), max);
        }
        // Each lane is 0..255: its low byte, eight to a row.
        let bytes = _mm256_setr_epi8(
            0, 4, 8, 12, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, 0, 4, 8, 12, -1, -1, -1, -1, -1, -1, -1, -1,
            -1, -1, -1, -1,
        );
        let halves = _mm256_setr_epi32(0, 4, 1, 1, 1, 1, 1, 1);
        for (r, x) in transpose(px).into_iter().enumerate() {
            let packed = _mm256_permutevar8x32_epi32(_mm256_shuffle_epi8(x, bytes), halves);
            // SAFETY: bytes r * 8 .. r * 8 + 8 of the 64-byte output.
            _mm_storel_epi64(out.as_mut_ptr().add(r * 8) as *mut __m128i, _mm256_castsi256_si128(packed));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A direct evaluation of the 2-D inverse DCT in floating point.
    fn reference(coef: &[i16; 64], quant: &[u16; 64]) -> [f64; 64] {
        let c = |u: usize| if u == 0 { std::f64::consts::FRAC_1_SQRT_2 } else { 1.0 };
        let basis = |x: usize, u: usize| (((2 * x + 1) * u) as f64 * std::f64::consts::PI / 16.0).cos();
        std::array::from_fn(|i| {
            let (y, x) = (i / 8, i % 8);
            let mut s = 0.0;
            for v in 0..8 {
                for u in 0..8 {
                    let f = coef[v * 8 + u] as f64 * quant[v * 8 + u] as f64;
                    s += c(u) * c(v) * f * basis(x, u) * basis(y, v);
                }
            }
            s / 4.0 + 128.0
        })
    }

    /// Deterministic blocks like a photo's: a DC term, decaying AC terms,
    /// a third of them zero.
    fn blocks() -> Vec<([i16; 64], [u16; 64])> {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        (0..2000u16)
            .map(|k| {
                let quant = std::array::from_fn(|i| 1 + (i / 8 + i % 8) as u16 * (1 + k % 4));
                let coef = std::array::from_fn(|i| {
                    let freq = i / 8 + i % 8;
                    let span = if i == 0 { 512 } else { 128 >> (freq / 2) } as u64;
                    if i > 0 && next() % 3 == 0 {
                        return 0;
                    }
                    ((next() % (2 * span + 1)) as i64 - span as i64) as i16 / (1 + (k % 4) as i16)
                });
                (coef, quant)
            })
            .collect()
    }

    #[test]
    fn matches_the_floating_point_transform_to_a_gray_level() {
        let idct = Idct::portable();
        let (mut off, mut total) = (0usize, 0usize);
        for (coef, quant) in blocks() {
            let exact = reference(&coef, &quant);
            let mut out = [0u8; 64];
            idct.block(&coef, &quant, &mut out);
            for (o, e) in out.iter().zip(exact) {
                let e = e.round().clamp(0.0, 255.0);
                assert!((*o as f64 - e).abs() <= 1.0, "{o} vs {e}");
                off += (*o as f64 != e) as usize;
                total += 1;
            }
        }
        // islow is accurate: most pixels are the correctly rounded value.
        assert!((off as f64) < 0.05 * total as f64, "{off} of {total} differ");
    }

    #[test]
    fn simd_and_portable_agree_bit_for_bit() {
        let (fast, plain) = (Idct::new(), Idct::portable());
        let mut cases = blocks();
        // Far beyond the pixel range (and 32 bits) in both directions.
        cases.push(([i16::MAX; 64], [1; 64]));
        cases.push(([i16::MIN; 64], [u16::MAX; 64]));
        // Flat blocks, in and far beyond the pixel range.
        for dc in [-30000i16, -1000, -129, -128, -64, -1, 0, 1, 37, 127, 128, 1000, 30000] {
            let mut coef = [0i16; 64];
            coef[0] = dc;
            cases.push((coef, [1; 64]));
            cases.push((coef, [16; 64]));
            cases.push((coef, [u16::MAX; 64]));
        }
        for (coef, quant) in cases {
            let (mut a, mut b) = ([0u8; 64], [0u8; 64]);
            fast.block(&coef, &quant, &mut a);
            plain.block(&coef, &quant, &mut b);
            assert_eq!(a, b, "{coef:?}");
        }
    }

    #[test]
    fn a_flat_block_is_its_dc_level() {
        let mut coef = [0i16; 64];
        for (dc, want) in [(0i16, 128u8), (-128, 0), (127, 255), (-200, 0), (200, 255), (10, 138)] {
            coef[0] = dc;
            let mut out = [0u8; 64];
            Idct::new().block(&coef, &[8; 64], &mut out);
            assert_eq!(out, [want; 64], "dc {dc}");
        }
    }
}
