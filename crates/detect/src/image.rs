//! Images: the borrowed 8-bit input ([`GrayImage`]) and the owned `f32`
//! planes the detector works on (downsampled, blurred).
//!
//! Pixel convention (camcal-wide, OpenCV's): (0, 0) is the centre of the
//! top-left pixel, u grows to the right, v grows down. A pixel of a level
//! downsampled by an integer factor `k` (box average of `k x k` source
//! pixels) with index `i` has its centre at `k * i + (k - 1) / 2` in source
//! coordinates.

use crate::error::Error;
use crate::scratch;

/// A borrowed 8-bit grayscale image: `height` rows of `width` pixels, row
/// `y` starting at byte `y * stride` of `data`.
#[derive(Clone, Copy, Debug)]
pub struct GrayImage<'a> {
    data: &'a [u8],
    width: usize,
    height: usize,
    stride: usize,
}

impl<'a> GrayImage<'a> {
    /// Wraps `data` as a `width x height` image whose rows are `stride`
    /// bytes apart.
    ///
    /// Errors (kind [`crate::ErrorKind::InvalidInput`]) when the image is
    /// empty, `stride < width`, or `data` is shorter than
    /// `(height - 1) * stride + width` bytes.
    pub fn new(data: &'a [u8], width: usize, height: usize, stride: usize) -> Result<Self, Error> {
        if width == 0 || height == 0 {
            return Err(Error::invalid(format!(
                "image is empty (width {width}, height {height}): pass an image with at least one pixel"
            )));
        }
        if stride < width {
            return Err(Error::invalid(format!(
                "stride ({stride}) is smaller than width ({width}): stride is the number of bytes between \
                 the starts of two rows and must be >= width (use stride = width for packed rows)"
            )));
        }
        let need = (height - 1)
            .checked_mul(stride)
            .and_then(|n| n.checked_add(width))
            .ok_or_else(|| Error::invalid("image dimensions overflow: height * stride does not fit in usize"))?;
        if data.len() < need {
            return Err(Error::invalid(format!(
                "data is too short: a {width}x{height} image with stride {stride} needs at least {need} bytes, \
                 got {}; check width, height and stride",
                data.len()
            )));
        }
        Ok(GrayImage { data, width, height, stride })
    }

    /// The sub-image `[x0, x1) x [y0, y1)` (clamped to the image; `None` if
    /// empty), sharing the pixels.
    pub(crate) fn crop(&self, x0: usize, y0: usize, x1: usize, y1: usize) -> Option<GrayImage<'a>> {
        let (x1, y1) = (x1.min(self.width), y1.min(self.height));
        if x0 >= x1 || y0 >= y1 {
            return None;
        }
        let start = y0 * self.stride + x0;
        GrayImage::new(&self.data[start..], x1 - x0, y1 - y0, self.stride).ok()
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Bytes between the starts of two rows.
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// Row `y` (exactly `width` bytes). `y` must be `< height`.
    #[inline]
    pub(crate) fn row(&self, y: usize) -> &'a [u8] {
        let s = y * self.stride;
        &self.data[s..s + self.width]
    }

    /// Pixel value with coordinates clamped into the image.
    #[inline]
    pub(crate) fn get_clamped(&self, x: isize, y: isize) -> f32 {
        let x = x.clamp(0, self.width as isize - 1) as usize;
        let y = y.clamp(0, self.height as isize - 1) as usize;
        self.data[y * self.stride + x] as f32
    }
}

/// An owned `f32` image, packed rows. Its buffer goes back to
/// [`crate::scratch`] when it is dropped.
#[derive(Debug)]
pub(crate) struct Plane {
    pub w: usize,
    pub h: usize,
    pub data: Vec<f32>,
}

impl Plane {
    /// The box average of `k x k` blocks of `img` (`k >= 1`): a `w / k x h / k`
    /// plane (at least 1 x 1).
    pub fn downsample(img: &GrayImage, k: usize) -> Plane {
        let k = k.max(1);
        let w = (img.width() / k).max(1);
        let h = (img.height() / k).max(1);
        // Every element is written below.
        let mut data = scratch::take(w * h);
        if k > img.width() || k > img.height() {
            // Degenerate (a side shorter than the factor): average whatever
            // part of each block exists.
            for y in 0..h {
                for x in 0..w {
                    let (mut s, mut n) = (0u64, 0u64);
                    for sy in y * k..((y + 1) * k).min(img.height()) {
                        for &p in &img.row(sy)[x * k..((x + 1) * k).min(img.width())] {
                            s += p as u64;
                            n += 1;
                        }
                    }
                    data[y * w + x] = if n > 0 { s as f32 / n as f32 } else { 0.0 };
                }
            }
            return Plane { w, h, data };
        }
        let inv = 1.0 / (k * k) as f32;
        if k == 1 {
            for y in 0..h {
                let out = &mut data[y * w..(y + 1) * w];
                for (o, &p) in out.iter_mut().zip(img.row(y)) {
                    *o = p as f32;
                }
            }
            return Plane { w, h, data };
        }
        if k == 2 {
            // Column sums of the two rows first (a widening add that
            // vectorizes), then pairs of them.
            let mut cs = vec![0u16; 2 * w];
            for y in 0..h {
                let (r0, r1) = (&img.row(2 * y)[..2 * w], &img.row(2 * y + 1)[..2 * w]);
                for ((c, &a), &b) in cs.iter_mut().zip(r0).zip(r1) {
                    *c = a as u16 + b as u16;
                }
                let out = &mut data[y * w..(y + 1) * w];
                for (o, c) in out.iter_mut().zip(cs.chunks_exact(2)) {
                    *o = (c[0] + c[1]) as f32 * 0.25;
                }
            }
            return Plane { w, h, data };
        }
        if k == 4 {
            // Fixed-size blocks (the common 640 x 480 coarsest level): the
            // compiler unrolls and vectorizes the sums.
            for y in 0..h {
                let rows: [&[u8]; 4] = std::array::from_fn(|d| &img.row(4 * y + d)[..4 * w]);
                let out = &mut data[y * w..(y + 1) * w];
                for (x, o) in out.iter_mut().enumerate() {
                    let mut s = 0u32;
                    for r in &rows {
                        let b = &r[4 * x..4 * x + 4];
                        s += b[0] as u32 + b[1] as u32 + b[2] as u32 + b[3] as u32;
                    }
                    *o = s as f32 * inv;
                }
            }
            return Plane { w, h, data };
        }
        // Sum the k rows of a block row over the full width first (a
        // widening add per pixel, which vectorizes), then the k columns of
        // each block.
        let mut acc = vec![0u32; w * k];
        for y in 0..h {
            acc.iter_mut().for_each(|a| *a = 0);
            for dy in 0..k {
                let row = &img.row(y * k + dy)[..w * k];
                for (a, &p) in acc.iter_mut().zip(row) {
                    *a += p as u32;
                }
            }
            let out = &mut data[y * w..(y + 1) * w];
            for (o, c) in out.iter_mut().zip(acc.chunks_exact(k)) {
                *o = c.iter().sum::<u32>() as f32 * inv;
            }
        }
        Plane { w, h, data }
    }

    /// The smallest and the largest value (eight running minima and maxima
    /// side by side, so the loop vectorizes; the values are finite).
    pub fn range(&self) -> (f32, f32) {
        const L: usize = 8;
        let (mut mn, mut mx) = ([f32::INFINITY; L], [f32::NEG_INFINITY; L]);
        let chunks = self.data.chunks_exact(L);
        let rest = chunks.remainder();
        for ch in chunks {
            for l in 0..L {
                mn[l] = if ch[l] < mn[l] { ch[l] } else { mn[l] };
                mx[l] = if ch[l] > mx[l] { ch[l] } else { mx[l] };
            }
        }
        for (l, &x) in rest.iter().enumerate() {
            mn[l] = if x < mn[l] { x } else { mn[l] };
            mx[l] = if x > mx[l] { x } else { mx[l] };
        }
        (mn.iter().fold(f32::INFINITY, |a, &b| a.min(b)), mx.iter().fold(f32::NEG_INFINITY, |a, &b| a.max(b)))
    }

    /// Value at integer coordinates clamped into the plane.
    #[inline]
    pub fn at(&self, x: isize, y: isize) -> f32 {
        let x = x.clamp(0, self.w as isize - 1) as usize;
        let y = y.clamp(0, self.h as isize - 1) as usize;
        self.data[y * self.w + x]
    }

    /// Bilinear interpolation at `(x, y)`, coordinates clamped into the plane.
    #[inline]
    pub fn bilinear(&self, x: f32, y: f32) -> f32 {
        let x = if x.is_finite() { x.clamp(0.0, (self.w - 1) as f32) } else { 0.0 };
        let y = if y.is_finite() { y.clamp(0.0, (self.h - 1) as f32) } else { 0.0 };
        // Non-negative after the clamp: truncation is the floor.
        let x0 = x as usize;
        let y0 = y as usize;
        let x1 = (x0 + 1).min(self.w - 1);
        let y1 = (y0 + 1).min(self.h - 1);
        let fx = x - x0 as f32;
        let fy = y - y0 as f32;
        let r0 = self.data[y0 * self.w + x0] * (1.0 - fx) + self.data[y0 * self.w + x1] * fx;
        let r1 = self.data[y1 * self.w + x0] * (1.0 - fx) + self.data[y1 * self.w + x1] * fx;
        r0 * (1.0 - fy) + r1 * fy
    }

    /// [`Plane::bilinear`] at `N` points at once, with identical results:
    /// the coordinate arithmetic and the interpolation run as loops over
    /// the points (which vectorize), only the four loads per point are
    /// scalar.
    #[inline]
    pub fn bilinear_n<const N: usize>(&self, xs: &[f32; N], ys: &[f32; N]) -> [f32; N] {
        let (wm, hm) = ((self.w - 1) as f32, (self.h - 1) as f32);
        let mut fx = [0f32; N];
        let mut fy = [0f32; N];
        let mut ix = [0i32; N];
        let mut iy = [0i32; N];
        for k in 0..N {
            let x = if xs[k].is_finite() { xs[k].clamp(0.0, wm) } else { 0.0 };
            let y = if ys[k].is_finite() { ys[k].clamp(0.0, hm) } else { 0.0 };
            // Non-negative and below the side after the clamp: truncation
            // is the floor and fits an i32 (planes are far smaller).
            ix[k] = x as i32;
            iy[k] = y as i32;
            fx[k] = x - ix[k] as f32;
            fy[k] = y - iy[k] as f32;
        }
        let mut q = [[0f32; 4]; N];
        for k in 0..N {
            let (x0, y0) = (ix[k] as usize, iy[k] as usize);
            let x1 = (x0 + 1).min(self.w - 1);
            let y1 = (y0 + 1).min(self.h - 1);
            q[k] = [
                self.data[y0 * self.w + x0],
                self.data[y0 * self.w + x1],
                self.data[y1 * self.w + x0],
                self.data[y1 * self.w + x1],
            ];
        }
        let mut out = [0f32; N];
        for k in 0..N {
            let r0 = q[k][0] * (1.0 - fx[k]) + q[k][1] * fx[k];
            let r1 = q[k][2] * (1.0 - fx[k]) + q[k][3] * fx[k];
            out[k] = r0 * (1.0 - fy[k]) + r1 * fy[k];
        }
        out
    }

    /// Separable Gaussian blur with standard deviation `sigma` (pixels),
    /// kernel radius `ceil(3 sigma)`, borders replicated. `sigma <= 0`
    /// returns a copy.
    pub fn gaussian(&self, sigma: f32) -> Plane {
        if !(sigma > 0.0) {
            let mut data = scratch::take(self.data.len());
            data.copy_from_slice(&self.data);
            return Plane { w: self.w, h: self.h, data };
        }
        let r = (3.0 * sigma).ceil() as usize;
        let mut k: Vec<f32> = (0..=2 * r)
            .map(|i| {
                let d = i as f32 - r as f32;
                (-d * d / (2.0 * sigma * sigma)).exp()
            })
            .collect();
        let s: f32 = k.iter().sum();
        k.iter_mut().for_each(|v| *v /= s);
        let (w, h) = (self.w, self.h);
        // Horizontal pass into tmp, using a padded row; accumulate shifted
        // copies of the row (vectorizes well).
        let mut tmp = scratch::take(w * h);
        let mut pad = vec![0f32; w + 2 * r];
        for y in 0..h {
            let row = &self.data[y * w..(y + 1) * w];
            pad[r..r + w].copy_from_slice(row);
            let (first, last) = (row[0], row[w - 1]);
            pad[..r].iter_mut().for_each(|p| *p = first);
            pad[r + w..].iter_mut().for_each(|p| *p = last);
            let src: Vec<&[f32]> = (0..k.len()).map(|i| &pad[i..i + w]).collect();
            convolve_row(&mut tmp[y * w..(y + 1) * w], &k, &src);
        }
        // Vertical pass: whole rows (clamped at the borders).
        let mut out = scratch::take(w * h);
        for y in 0..h {
            let src: Vec<&[f32]> = (0..k.len())
                .map(|i| {
                    let sy = (y as isize + i as isize - r as isize).clamp(0, h as isize - 1) as usize;
                    &tmp[sy * w..(sy + 1) * w]
                })
                .collect();
            convolve_row(&mut out[y * w..(y + 1) * w], &k, &src);
        }
        scratch::release(tmp);
        Plane { w, h, data: out }
    }
}

/// `out[x] = sum_i k[i] src[i][x]`, the taps added in order from zero
/// (as `out += k[i] * src[i]` tap by tap, the same arithmetic), eight
/// outputs at a time kept in registers. Each `src[i]` has `out.len()`
/// elements.
#[inline]
fn convolve_row(out: &mut [f32], k: &[f32], src: &[&[f32]]) {
    const L: usize = 8;
    let n = out.len();
    let full = n / L * L;
    for x0 in (0..full).step_by(L) {
        let mut acc = [0f32; L];
        for (&kv, s) in k.iter().zip(src) {
            let s = &s[x0..x0 + L];
            for l in 0..L {
                acc[l] += kv * s[l];
            }
        }
        out[x0..x0 + L].copy_from_slice(&acc);
    }
    for x in full..n {
        let mut acc = 0f32;
        for (&kv, s) in k.iter().zip(src) {
            acc += kv * s[x];
        }
        out[x] = acc;
    }
}

impl Drop for Plane {
    fn drop(&mut self) {
        scratch::release(std::mem::take(&mut self.data));
    }
}
