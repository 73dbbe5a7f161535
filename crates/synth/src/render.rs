//! The renderer: area-coverage anti-aliasing with adaptive supersampling,
//! illumination gradient, Gaussian blur, Gaussian noise, quantisation.

use rayon::prelude::*;

use crate::board::{cell_of, Board, Cell, RegionId, REGION_MISS};
use crate::error::{check_nonneg, Error};
use crate::noise::{box_muller_f32, hash2, splitmix64, Texture, TextureRow};

/// What shows where a pixel's rays miss the board (off the board or
/// missing the plane).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Background {
    /// One gray level.
    Uniform(u8),
    /// A deterministic procedural texture in image space (blocks with hard
    /// edges over multi-octave value noise, see [`crate::noise::Texture`]),
    /// spanning the levels `black..=white`, seeded by
    /// [`RenderOptions::seed`]: clutter for detectors.
    Texture,
}

/// How to render. [`RenderOptions::default`] gives a clean image: 4x4
/// supersampling, no blur, no noise, no gradient, black 20, white 235,
/// uniform background 128, seed 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderOptions {
    /// Sub-samples per pixel per axis, `1..=32`. A pixel that needs
    /// supersampling averages `supersample^2` samples at the sub-pixel
    /// centres `u - 1/2 + (k + 1/2) / n`, `k = 0..n`, `n = supersample`.
    pub supersample: usize,
    /// Standard deviation of the Gaussian blur in pixels, applied after
    /// sampling; `0` for none; finite, `0..=100`.
    pub blur_sigma: f64,
    /// Standard deviation of the additive Gaussian noise in gray levels,
    /// applied after blur; `0` for none; finite, `>= 0`.
    pub noise_sigma: f64,
    /// Strength `g` of a linear illumination gradient, `0..=1`: every
    /// level is multiplied by `1 - g (1 - d) / 2` (see
    /// [`illumination`]), so the darkest corner of the image gets `1 - g`.
    pub gradient: f64,
    /// Direction of the gradient, radians from `+u` towards `+v`; the
    /// image is brightest in this direction. Finite.
    pub gradient_angle: f64,
    /// Gray level of the black squares.
    pub black: u8,
    /// Gray level of the white squares and the white border.
    pub white: u8,
    /// What shows off the board.
    pub background: Background,
    /// Seed of the noise and the texture. Same inputs and seed, same image,
    /// whatever the number of threads.
    pub seed: u64,
}

impl Default for RenderOptions {
    fn default() -> RenderOptions {
        RenderOptions {
            supersample: 4,
            blur_sigma: 0.0,
            noise_sigma: 0.0,
            gradient: 0.0,
            gradient_angle: 0.0,
            black: 20,
            white: 235,
            background: Background::Uniform(128),
            seed: 0,
        }
    }
}

impl RenderOptions {
    /// Checks the documented domain of every field.
    pub fn validate(&self) -> Result<(), Error> {
        if self.supersample == 0 || self.supersample > 32 {
            return Err(Error::invalid(format!("supersample must be in 1..=32, got {}", self.supersample)));
        }
        check_nonneg("blur_sigma", self.blur_sigma)?;
        if self.blur_sigma > 100.0 {
            return Err(Error::invalid(format!("blur_sigma must be <= 100 px, got {}", self.blur_sigma)));
        }
        check_nonneg("noise_sigma", self.noise_sigma)?;
        if !(self.gradient.is_finite() && (0.0..=1.0).contains(&self.gradient)) {
            return Err(Error::invalid(format!("gradient must be in [0, 1], got {}", self.gradient)));
        }
        if !self.gradient_angle.is_finite() {
            return Err(Error::invalid(format!("gradient_angle must be finite, got {}", self.gradient_angle)));
        }
        Ok(())
    }
}

/// Largest image rendered, in pixels (268 Mpx: its f32 buffers stay near 1 GB).
const MAX_PIXELS: usize = 1 << 28;
/// Rows per parallel band; each band maps its `BAND + 1` rows of pixel
/// corners once.
const BAND: usize = 16;

/// Renders `board` into a `width x height` 8-bit gray image, row-major
/// (`image[v * width + u]`).
///
/// `pixel_to_board(u, v)` maps an image point (pixel `(0, 0)` is the centre
/// of the top-left pixel, `u` right, `v` down) to the board-plane point
/// `(X, Y)` its ray hits, or `None` where the ray misses the plane (behind
/// the camera, outside the lens model's domain). Non-finite results count
/// as misses. Any lens model works.
///
/// Pipeline, per pixel `(u, v)` with footprint
/// `[u - 1/2, u + 1/2] x [v - 1/2, v + 1/2]`:
///
/// 1. **Coverage.** `L(u, v) = (1 / n^2) sum_{a, b} level(pixel_to_board(
///    u - 1/2 + (a + 1/2)/n, v - 1/2 + (b + 1/2)/n))`, the mean level over
///    the sub-pixel centres: an estimate of the area-weighted mean of the
///    board's colours over the footprint, exact up to `1/n` of the contrast
///    along an edge. **Adaptive:** the four footprint corners are mapped
///    first; if all four land in the same convex region of one colour (one
///    checker square, one border strip), the pixel takes that level with no
///    sub-samples; if all four miss the board, it takes the background's
///    footprint mean.
/// 2. **Illumination.** `L *= illumination(u, v)`.
/// 3. **Blur.** Separable Gaussian, `w_k ~ exp(-k^2 / (2 sigma^2))`,
///    `|k| <= ceil(4 sigma)`, normalised, edges replicated.
/// 4. **Noise.** `L += noise_sigma * N(0, 1)`, Box-Muller from a hash of
///    `(seed, pixel index)`.
/// 5. **Quantisation.** `round(L)` clamped to `0..=255`.
///
/// With an ideal pinhole (a homography) and no blur the edges are straight
/// and the inner corners sit exactly at the projections of
/// [`crate::board_corners`], up to the sampling error of step 1; symmetric
/// blur does not move them.
///
/// # Errors
///
/// [`crate::ErrorKind::InvalidInput`] for a zero or too large (> 2^28 px)
/// image, an invalid board ([`Board::validate`]) or options
/// ([`RenderOptions::validate`]).
pub fn render(
    board: &Board,
    width: usize,
    height: usize,
    pixel_to_board: &(dyn Fn(f64, f64) -> Option<(f64, f64)> + Sync),
    options: &RenderOptions,
) -> Result<Vec<u8>, Error> {
    let img = render_f32(board, width, height, pixel_to_board, options)?;
    Ok(img.par_iter().map(|&x| quantise(x)).collect())
}

/// Like [`render`] but stops before quantisation: the gray levels as
/// `f32`, neither rounded nor clamped (noise included).
pub fn render_f32(
    board: &Board,
    width: usize,
    height: usize,
    pixel_to_board: &(dyn Fn(f64, f64) -> Option<(f64, f64)> + Sync),
    options: &RenderOptions,
) -> Result<Vec<f32>, Error> {
    board.validate()?;
    options.validate()?;
    if width == 0 || height == 0 {
        return Err(Error::invalid(format!("image size must be at least 1x1, got {}x{}", width, height)));
    }
    match width.checked_mul(height) {
        Some(n) if n <= MAX_PIXELS => {}
        _ => {
            return Err(Error::invalid(format!(
                "image of {}x{} exceeds the limit of 2^28 pixels (16384 x 16384)",
                width, height
            )))
        }
    }
    let mut img = vec![0f32; width * height];
    let sampler = Sampler::new(board, width, height, pixel_to_board, options);
    img.par_chunks_mut(BAND * width).enumerate().for_each(|(band, chunk)| sampler.band(band * BAND, chunk));
    if options.blur_sigma > 0.0 {
        gaussian_blur(&mut img, width, height, options.blur_sigma);
    }
    if options.noise_sigma > 0.0 {
        add_noise(&mut img, options.noise_sigma as f32, options.seed);
    }
    Ok(img)
}

/// The illumination factor at `(u, v)` for gradient strength `g` and
/// direction `theta` in a `width x height` image:
/// `1 - g (1 - d) / 2`, with
/// `d = ((u - cx) cos theta + (v - cy) sin theta) / r`,
/// `(cx, cy) = ((width - 1) / 2, (height - 1) / 2)` and
/// `r = sqrt(width^2 + height^2) / 2`, so `d` is in `[-1, 1]` over the image
/// and the factor in `[1 - g, 1]`.
pub fn illumination(u: f64, v: f64, width: usize, height: usize, g: f64, theta: f64) -> f64 {
    let cx = (width as f64 - 1.0) * 0.5;
    let cy = (height as f64 - 1.0) * 0.5;
    let (w, h) = (width as f64, height as f64); // (in f64: no overflow; exact below 2^26)
    let r = 0.5 * (w * w + h * h).sqrt();
    let (s, c) = theta.sin_cos();
    let d = ((u - cx) * c + (v - cy) * s) / r;
    1.0 - g * (1.0 - d) * 0.5
}

#[inline]
fn quantise(x: f32) -> u8 {
    // NaN maps to 0 through the saturating cast.
    x.round().clamp(0.0, 255.0) as u8
}

struct Sampler<'a> {
    board: &'a Board,
    width: usize,
    p2b: &'a (dyn Fn(f64, f64) -> Option<(f64, f64)> + Sync),
    n: usize,
    black: f64,
    white: f64,
    background: Background,
    texture: Option<Texture>,
    gradient: f64,
    /// `(cx, cy, cos theta / r, sin theta / r)` of [`illumination`].
    grad: (f64, f64, f64, f64),
}

impl<'a> Sampler<'a> {
    fn new(
        board: &'a Board,
        width: usize,
        height: usize,
        p2b: &'a (dyn Fn(f64, f64) -> Option<(f64, f64)> + Sync),
        o: &RenderOptions,
    ) -> Sampler<'a> {
        Sampler {
            board,
            width,
            p2b,
            n: o.supersample,
            black: o.black as f64,
            white: o.white as f64,
            background: o.background,
            texture: match o.background {
                Background::Texture => Some(Texture::new(o.seed, width, height)),
                Background::Uniform(_) => None,
            },
            gradient: o.gradient,
            grad: {
                let (w, h) = (width as f64, height as f64); // (in f64: no overflow; exact below 2^26)
                let r = 0.5 * (w * w + h * h).sqrt();
                let (s, c) = o.gradient_angle.sin_cos();
                ((width as f64 - 1.0) * 0.5, (height as f64 - 1.0) * 0.5, c / r, s / r)
            },
        }
    }

    #[inline]
    fn region(&self, u: f64, v: f64) -> RegionId {
        match (self.p2b)(u, v) {
            Some((x, y)) => self.board.region(x, y),
            None => REGION_MISS,
        }
    }

    #[inline]
    fn background_point(&self, u: f64, v: f64) -> f64 {
        match (&self.texture, self.background) {
            (Some(t), _) => self.black + (self.white - self.black) * t.point(u, v),
            (None, Background::Uniform(g)) => g as f64,
            (None, Background::Texture) => 0.5 * (self.black + self.white),
        }
    }

    #[inline]
    fn background_pixel(&self, u: f64, v: f64) -> f64 {
        match (&self.texture, self.background) {
            (Some(t), _) => self.black + (self.white - self.black) * t.pixel(u, v),
            (None, Background::Uniform(g)) => g as f64,
            (None, Background::Texture) => 0.5 * (self.black + self.white),
        }
    }

    #[inline]
    fn level(&self, region: RegionId, u: f64, v: f64) -> f64 {
        match cell_of(self.board, region) {
            Cell::Black => self.black,
            Cell::White => self.white,
            Cell::Off => self.background_point(u, v),
        }
    }

    fn supersampled(&self, u: f64, v: f64) -> f64 {
        let n = self.n;
        let step = 1.0 / n as f64;
        let mut acc = 0.0;
        for b in 0..n {
            let sv = v - 0.5 + (b as f64 + 0.5) * step;
            for a in 0..n {
                let su = u - 0.5 + (a as f64 + 0.5) * step;
                acc += self.level(self.region(su, sv), su, sv);
            }
        }
        acc / (n * n) as f64
    }

    /// Renders rows `r0 .. r0 + chunk.len() / width` into `chunk`.
    fn band(&self, r0: usize, chunk: &mut [f32]) {
        let w = self.width;
        let nr = chunk.len() / w;
        let lw = w + 1;
        let mut lattice = vec![REGION_MISS; (nr + 1) * lw];
        for lr in 0..=nr {
            let v = (r0 + lr) as f64 - 0.5;
            let row = &mut lattice[lr * lw..(lr + 1) * lw];
            for (c, id) in row.iter_mut().enumerate() {
                *id = self.region(c as f64 - 0.5, v);
            }
        }
        for r in 0..nr {
            let v = (r0 + r) as f64;
            let top = &lattice[r * lw..(r + 1) * lw];
            let bot = &lattice[(r + 1) * lw..(r + 2) * lw];
            let out = &mut chunk[r * w..(r + 1) * w];
            // Texture values of this row, made on first use.
            let mut trow: Option<TextureRow> = None;
            for c in 0..w {
                let u = c as f64;
                let id = top[c];
                let level = if id == top[c + 1] && id == bot[c] && id == bot[c + 1] {
                    match cell_of(self.board, id) {
                        Cell::Black => self.black,
                        Cell::White => self.white,
                        Cell::Off => match &self.texture {
                            Some(t) => {
                                let t = trow.get_or_insert_with(|| t.row(v, w));
                                self.black + (self.white - self.black) * t.pixel(u)
                            }
                            None => self.background_pixel(u, v),
                        },
                    }
                } else {
                    self.supersampled(u, v)
                };
                let f = if self.gradient > 0.0 {
                    // illumination(u, v, ..) with the constants hoisted.
                    let (cx, cy, c, s) = self.grad;
                    let d = (u - cx) * c + (v - cy) * s;
                    1.0 - self.gradient * (1.0 - d) * 0.5
                } else {
                    1.0
                };
                out[c] = (level * f) as f32;
            }
        }
    }
}

/// The normalised Gaussian kernel `w_k ~ exp(-k^2 / (2 sigma^2))`,
/// `k = -r..=r`, `r = ceil(4 sigma)`.
fn gaussian_kernel(sigma: f64) -> Vec<f32> {
    let r = (4.0 * sigma).ceil().max(1.0) as i64;
    let mut k: Vec<f64> = (-r..=r).map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp()).collect();
    let s: f64 = k.iter().sum();
    k.iter_mut().for_each(|x| *x /= s);
    k.into_iter().map(|x| x as f32).collect()
}

/// Separable Gaussian blur with replicated edges, in place (one temporary
/// image).
fn gaussian_blur(img: &mut [f32], w: usize, h: usize, sigma: f64) {
    let k = gaussian_kernel(sigma);
    let r = (k.len() / 2) as isize;
    let mut tmp = vec![0f32; w * h];
    tmp.par_chunks_mut(w).enumerate().for_each(|(y, out)| {
        let row = &img[y * w..(y + 1) * w];
        let last = w as isize - 1;
        for (x, o) in out.iter_mut().enumerate() {
            let x = x as isize;
            let mut acc = 0f32;
            if x - r >= 0 && x + r <= last {
                let s = &row[(x - r) as usize..=(x + r) as usize];
                for (a, b) in s.iter().zip(&k) {
                    acc += a * b;
                }
            } else {
                for (i, kw) in k.iter().enumerate() {
                    let xx = (x + i as isize - r).clamp(0, last) as usize;
                    acc += row[xx] * kw;
                }
            }
            *o = acc;
        }
    });
    img.par_chunks_mut(w).enumerate().for_each(|(y, o)| {
        o.iter_mut().for_each(|x| *x = 0.0);
        let last = h as isize - 1;
        for (i, kw) in k.iter().enumerate() {
            let yy = (y as isize + i as isize - r).clamp(0, last) as usize;
            let src = &tmp[yy * w..(yy + 1) * w];
            for (a, b) in o.iter_mut().zip(src) {
                *a += kw * b;
            }
        }
    });
}

/// Adds `sigma * N(0, 1)` to every pixel; pixels `2q` and `2q + 1` take
/// the two outputs of one Box-Muller pair drawn from `hash(seed', q)`
/// ([`box_muller_f32`]).
fn add_noise(img: &mut [f32], sigma: f32, seed: u64) {
    const CHUNK: usize = 1 << 14; // even, so pairs never straddle chunks
    let seed = splitmix64(seed ^ 0x6E6F_6973_6521);
    img.par_chunks_mut(CHUNK).enumerate().for_each(|(ci, chunk)| {
        let base = (ci * CHUNK) as u64;
        for (pi, pair) in chunk.chunks_mut(2).enumerate() {
            let q = base / 2 + pi as u64;
            let (n0, n1) = box_muller_f32(hash2(seed, q));
            pair[0] += sigma * n0;
            if pair.len() > 1 {
                pair[1] += sigma * n1;
            }
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernel_normalised_and_symmetric() {
        for &s in &[0.3, 1.0, 2.7] {
            let k = gaussian_kernel(s);
            let sum: f32 = k.iter().sum();
            assert!((sum - 1.0).abs() < 1e-5);
            for i in 0..k.len() {
                assert_eq!(k[i], k[k.len() - 1 - i]);
            }
        }
    }

    #[test]
    fn blur_keeps_constant_and_mean() {
        let (w, h) = (37, 23);
        let mut img = vec![100f32; w * h];
        gaussian_blur(&mut img, w, h, 2.0);
        assert!(img.iter().all(|&x| (x - 100.0).abs() < 1e-3));
    }

    #[test]
    fn illumination_range() {
        let (w, h) = (100, 50);
        let g = 0.6;
        let mut lo = f64::MAX;
        let mut hi = f64::MIN;
        for v in 0..h {
            for u in 0..w {
                let f = illumination(u as f64, v as f64, w, h, g, 0.3);
                lo = lo.min(f);
                hi = hi.max(f);
            }
        }
        assert!(lo >= 1.0 - g - 1e-12 && hi <= 1.0 + 1e-12);
        assert!(illumination(99.0, 25.0, w, h, g, 0.0) > illumination(0.0, 25.0, w, h, g, 0.0));
    }
}
