/*!
Undistortion for camcal's camera models: the map from each pixel of an ideal
pinhole view to the pixel of the real camera that sees the same ray, the
bilinear resampling of an image through such a map, and the choice of the
ideal camera (`new_camera_matrix`) by how much of the source it keeps.

# Model

For an output pixel `(u', v')` of the ideal camera `K'` (no distortion),

```text
(x, y)     = K'^-1 (u', v')                 the ray (x, y, 1)
(u, v)     = K distort(x, y)                the source pixel
```

(OpenCV's `initUndistortRectifyMap` with `R = I`). Resampling (`u8` or
`u16` samples, any number of channels) is bilinear on a 1/32-pixel grid
with integer weights (as OpenCV's `remap`), pixels whose source lies
outside the image are 0. [`undistort_image`] computes each source pixel in
`f64` and rounds it to the grid from there, as OpenCV's fixed-point maps
are (the 8-bit pixels of `cv2.undistort`); [`remap`] resamples through a
given [`Map`] of `f32`.

`new_camera_matrix` undistorts the image border densely: the largest
axis-aligned rectangle inside the undistorted border (`alpha = 0`, every
output pixel valid) and the bounding box of the whole undistorted image
(`alpha = 1`, every source pixel kept) each give a `K'` that maps the
rectangle onto the image; `alpha` interpolates linearly between them. For
the fisheye models `K'` keeps the camera's `fy / fx`: the view is centred
on the rectangle and zoomed to fit inside it (`alpha = 0`) or to hold the
box (`alpha = 1`). [`valid_roi`] gives the pixels of a `K'`'s view inside
that rectangle, each with a source: the crop without black borders
(OpenCV's `validPixROI`).

# Example

```
use camcal_geom::{Camera, DistortionModel, Intrinsics};
use camcal_undistort::{new_camera_matrix, remap, undistort_image, undistort_map};

let k = Intrinsics { fx: 300.0, fy: 300.0, cx: 79.5, cy: 59.5, skew: 0.0 };
let camera = Camera::new(DistortionModel::Brown5, &k, &[-0.3, 0.1, 0.0, 0.0, 0.0])?;
let new_k = new_camera_matrix(&camera, 160, 120, 0.0)?;
let map = undistort_map(&camera, &new_k, 160, 120)?;
let image = vec![200u8; 160 * 120];
let out = remap(&image, 160, 120, 1, &map)?;
// alpha = 0: every output pixel comes from inside the source.
assert!(out.iter().all(|&p| p == 200));
// The same without a map (the source pixels rounded from f64).
assert_eq!(undistort_image(&image, 160, 120, 1, &camera, &new_k)?, out);
# Ok::<(), camcal_geom::Error>(())
```
*/

#![deny(missing_docs)]

use camcal_geom::distortion::fold_radius2;
use camcal_geom::{Camera, DistortionModel, Error, Intrinsics, Result};

use rayon::prelude::*;

/// Source pixel of every output pixel, row-major; `NaN` where the ray has
/// no source (behind the camera or outside the model's valid region).
#[derive(Clone, Debug)]
pub struct Map {
    /// Output width.
    pub width: usize,
    /// Output height.
    pub height: usize,
    /// Source `u` per output pixel.
    pub u: Vec<f32>,
    /// Source `v` per output pixel.
    pub v: Vec<f32>,
}

/// The most samples (pixels x channels) [`remap`] writes: four channels of
/// the largest image size.
const MAX_OUTPUT_SAMPLES: usize = 4 << 27;

fn check_size(width: usize, height: usize) -> Result<()> {
    if width == 0 || height == 0 || width.saturating_mul(height) > (1 << 27) {
        return Err(Error::invalid(format!(
            "image size {width} x {height} is empty or larger than 134 megapixels; give a positive \
             (width, height) of a real image"
        )));
    }
    Ok(())
}

/// The source pixel of output pixel `(col, row)` (module docs), if any.
/// `fold`: [`fold_of`].
fn source(camera: &Camera, new_k: &Intrinsics, fold: f64, col: usize, row: usize) -> Option<[f64; 2]> {
    let [x, y] = new_k.from_pixel(col as f64, row as f64);
    if x * x + y * y < fold {
        camera.project(&nalgebra::Vector3::new(x, y, 1.0))
    } else {
        None
    }
}

/// Rays beyond the pinhole model's fold would land on the folded-back part
/// of the image (content seen at another angle): no source.
fn fold_of(camera: &Camera) -> f64 {
    if camera.model.is_pinhole() {
        fold_radius2(&camera.coefficients())
    } else {
        f64::INFINITY
    }
}

fn check_new_k(new_k: &Intrinsics) -> Result<()> {
    if !(new_k.fx > 0.0 && new_k.fy > 0.0) {
        return Err(Error::invalid("new_K must have positive focal lengths"));
    }
    Ok(())
}

/// The undistortion map of `camera` into the ideal camera `new_k`.
pub fn undistort_map(camera: &Camera, new_k: &Intrinsics, width: usize, height: usize) -> Result<Map> {
    check_size(width, height)?;
    check_new_k(new_k)?;
    let mut u = vec![0f32; width * height];
    let mut v = vec![0f32; width * height];
    let fold = fold_of(camera);
    u.par_chunks_mut(width).zip(v.par_chunks_mut(width)).enumerate().for_each(|(row, (ur, vr))| {
        for col in 0..width {
            let s = source(camera, new_k, fold, col, row);
            // (a source beyond f32's range, of an absurd camera, is none either)
            let (su, sv) = s
                .map(|[a, b]| (a as f32, b as f32))
                .filter(|(a, b)| a.is_finite() && b.is_finite())
                .unwrap_or((f32::NAN, f32::NAN));
            ur[col] = su;
            vr[col] = sv;
        }
    });
    Ok(Map { width, height, u, v })
}

/// Bits of the sub-pixel grid of [`remap`].
const SUB_BITS: i32 = 5;
const SUB: i32 = 1 << SUB_BITS;
/// Bits of the integer interpolation weights.
const WEIGHT_BITS: i32 = 15;

/// A pixel sample [`remap`] resamples: `u8` or `u16`.
pub trait Sample: Copy + Default + Send + Sync {
    /// The largest value.
    const MAX: i64;
    /// The value as an integer.
    fn get(self) -> i64;
    /// The sample of an integer in `0..=MAX`.
    fn of(v: i64) -> Self;
}

impl Sample for u8 {
    const MAX: i64 = u8::MAX as i64;
    fn get(self) -> i64 {
        self as i64
    }
    fn of(v: i64) -> Self {
        v as u8
    }
}

impl Sample for u16 {
    const MAX: i64 = u16::MAX as i64;
    fn get(self) -> i64 {
        self as i64
    }
    fn of(v: i64) -> Self {
        v as u16
    }
}

/// Resamples an image (`channels` interleaved `u8` or `u16` channels, rows
/// of `width * channels`) through `map`, bilinearly; outside pixels are 0.
/// Every channel is resampled alike (alpha too), at the input's depth.
pub fn remap<T: Sample>(image: &[T], width: usize, height: usize, channels: usize, map: &Map) -> Result<Vec<T>> {
    check_image(image, width, height, channels)?;
    if check_size(map.width, map.height).is_err() {
        return Err(Error::invalid(format!(
            "the map is {} x {}: empty or larger than 134 megapixels; make it with undistort_map",
            map.width, map.height
        )));
    }
    let n = map.width * map.height; // (at most 2^27: checked above)
    if map.u.len() != n || map.v.len() != n {
        return Err(Error::invalid("the map's u and v must hold width x height entries; make it with undistort_map"));
    }
    if n.checked_mul(channels).is_none_or(|samples| samples > MAX_OUTPUT_SAMPLES) {
        return Err(Error::invalid(format!(
            "a {} x {} map of an image of {channels} channels gives more than {MAX_OUTPUT_SAMPLES} samples; \
             remap fewer channels at a time",
            map.width, map.height
        )));
    }
    let input = Input { image, width, height, channels };
    Ok(resample(&input, map.width, map.height, |col, row| {
        let i = row * map.width + col;
        Some([f64::from(map.u[i]), f64::from(map.v[i])])
    }))
}

/// Undistorts an image (as [`remap`]) into the ideal camera `new_k`, of
/// the image's size, with each source pixel computed in `f64` and put on
/// the 1/32 grid from there: the pixels of OpenCV's `cv2.undistort`, whose
/// fixed-point maps are rounded from `double` too (a map of `f32`, as
/// [`undistort_map`] gives, can round the other way where a coordinate
/// lies within `f32` precision of a half step).
pub fn undistort_image<T: Sample>(
    image: &[T],
    width: usize,
    height: usize,
    channels: usize,
    camera: &Camera,
    new_k: &Intrinsics,
) -> Result<Vec<T>> {
    check_image(image, width, height, channels)?;
    check_new_k(new_k)?;
    let fold = fold_of(camera);
    let input = Input { image, width, height, channels };
    Ok(resample(&input, width, height, |col, row| source(camera, new_k, fold, col, row)))
}

fn check_image<T>(image: &[T], width: usize, height: usize, channels: usize) -> Result<()> {
    check_size(width, height)?;
    if channels == 0 || (width * height).checked_mul(channels) != Some(image.len()) {
        return Err(Error::invalid(format!(
            "image has {} samples, expected {width} x {height} x {channels}",
            image.len()
        )));
    }
    Ok(())
}

/// A source image of [`resample`].
struct Input<'a, T> {
    image: &'a [T],
    width: usize,
    height: usize,
    channels: usize,
}

/// The `out_width x out_height` image whose pixel `(col, row)` is the
/// bilinear sample of `input` at `source(col, row)` (0 where `None`, not
/// finite or outside).
fn resample<T: Sample>(
    input: &Input<'_, T>,
    out_width: usize,
    out_height: usize,
    source: impl Fn(usize, usize) -> Option<[f64; 2]> + Sync,
) -> Vec<T> {
    let (ch, width) = (input.channels, input.width);
    let mut out = vec![T::default(); out_width * out_height * ch];
    let (w, h) = (input.width as i64, input.height as i64);
    out.par_chunks_mut(out_width * ch).enumerate().for_each(|(row, dst)| {
        for col in 0..out_width {
            let Some([su, sv]) = source(col, row) else { continue };
            if !(su.is_finite() && sv.is_finite()) || su.abs() > 1e9 || sv.abs() > 1e9 {
                continue;
            }
            // Fixed point: position on the 1/32 grid (rounded half to
            // even, as OpenCV's cvRound), then integer weights.
            let qu = (su * f64::from(SUB)).round_ties_even() as i64;
            let qv = (sv * f64::from(SUB)).round_ties_even() as i64;
            let (x0, y0) = (qu >> SUB_BITS, qv >> SUB_BITS);
            let (fx, fy) = ((qu & (SUB as i64 - 1)) as i32, (qv & (SUB as i64 - 1)) as i32);
            let scale = (1 << WEIGHT_BITS) / (SUB * SUB);
            let weights =
                [(SUB - fx) * (SUB - fy) * scale, fx * (SUB - fy) * scale, (SUB - fx) * fy * scale, fx * fy * scale];
            let taps = [(x0, y0), (x0 + 1, y0), (x0, y0 + 1), (x0 + 1, y0 + 1)];
            for c in 0..ch {
                let mut acc: i64 = 0;
                for ((x, y), wt) in taps.iter().zip(weights) {
                    if *x >= 0 && *x < w && *y >= 0 && *y < h && wt != 0 {
                        acc += wt as i64 * input.image[((*y as usize) * width + *x as usize) * ch + c].get();
                    }
                }
                dst[col * ch + c] = T::of(((acc + (1 << (WEIGHT_BITS - 1))) >> WEIGHT_BITS).clamp(0, T::MAX));
            }
        }
    });
    out
}

/// The undistorted image border in normalised coordinates `(x, y)`: the
/// largest axis-aligned box inside it (`inner`) and the box around the
/// whole undistorted image (`outer`), each `[left, right, top, bottom]`.
///
/// The border is that of the pixel centres (`0 ..= width - 1`, `0 ..=
/// height - 1`), 65 points a side; where a border pixel lies outside the
/// lens model's valid region, the edge of that region on the line from the
/// principal point (by bisection) replaces it.
struct Boxes {
    inner: [f64; 4],
    outer: [f64; 4],
}

fn undistorted_boxes(camera: &Camera, width: usize, height: usize) -> Result<Boxes> {
    check_size(width, height)?;
    let (w, h) = ((width - 1) as f64, (height - 1) as f64);
    let n = 64;
    let ray = |u: f64, v: f64| camera.unproject([u, v]).map(|r| [r.x, r.y]);
    let k = camera.intrinsics();
    let (pu, pv) = (k.cx.clamp(0.0, w), k.cy.clamp(0.0, h));
    if ray(pu, pv).is_none() {
        return Err(Error::degenerate(
            "the image point nearest the principal point lies outside the lens model's valid region; \
             check the calibration",
        ));
    }
    // A border pixel, or the edge of the valid region on the way to it.
    let border_ray = |u: f64, v: f64| -> Option<[f64; 2]> {
        if let Some(r) = ray(u, v) {
            return Some(r);
        }
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        for _ in 0..40 {
            let t = 0.5 * (lo + hi);
            if ray(pu + t * (u - pu), pv + t * (v - pv)).is_some() {
                lo = t;
            } else {
                hi = t;
            }
        }
        ray(pu + lo * (u - pu), pv + lo * (v - pv))
    };
    let mut left = f64::NEG_INFINITY;
    let mut right = f64::INFINITY;
    let mut top = f64::NEG_INFINITY;
    let mut bottom = f64::INFINITY;
    let (mut ol, mut or, mut ot, mut ob) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for k in 0..=n {
        let s = k as f64 / n as f64;
        for (u, v, side) in [(0.0, s * h, 0), (w, s * h, 1), (s * w, 0.0, 2), (s * w, h, 3)] {
            let Some([x, y]) = border_ray(u, v) else { continue };
            match side {
                0 => left = left.max(x),
                1 => right = right.min(x),
                2 => top = top.max(y),
                _ => bottom = bottom.min(y),
            }
            ol = ol.min(x);
            or = or.max(x);
            ot = ot.min(y);
            ob = ob.max(y);
        }
    }
    // The outer box: the border is the extreme for barrel/pincushion lenses,
    // but check the interior too.
    for i in 0..=16 {
        for j in 0..=16 {
            if let Some([x, y]) = ray(w * i as f64 / 16.0, h * j as f64 / 16.0) {
                ol = ol.min(x);
                or = or.max(x);
                ot = ot.min(y);
                ob = ob.max(y);
            }
        }
    }
    if !(right > left && bottom > top) {
        return Err(Error::degenerate(
            "the undistorted image has no valid interior; check the distortion coefficients",
        ));
    }
    Ok(Boxes { inner: [left, right, top, bottom], outer: [ol, or, ot, ob] })
}

/// The ideal camera whose view keeps the valid pixels only (`alpha = 0`),
/// every source pixel (`alpha = 1`), or in between.
///
/// "Source pixels" are those inside the lens model's valid region. Where a
/// border pixel lies outside it (a polynomial that folds back before the
/// image corner, a fisheye whose `theta_d` turns), the border is replaced
/// by the edge of the valid region along the line from the principal point
/// (found by bisection), so that `alpha = 0` still gives a view without
/// black borders, of the part of the image the model describes. For the
/// fisheye models the focal lengths keep the camera's ratio `fy / fx` and
/// the view is centred on the border's box (see the code's comment).
pub fn new_camera_matrix(camera: &Camera, width: usize, height: usize, alpha: f64) -> Result<Intrinsics> {
    check_size(width, height)?;
    if !(0.0..=1.0).contains(&alpha) {
        return Err(Error::invalid(format!("alpha must be in [0, 1], got {alpha}")));
    }
    let Boxes { inner: [left, right, top, bottom], outer: [ol, or, ot, ob] } =
        undistorted_boxes(camera, width, height)?;
    let (w, h) = ((width - 1) as f64, (height - 1) as f64);
    let k = camera.intrinsics();
    // Normalised coordinates beyond 1e6 (89.99994 degrees from the axis):
    // the border reaches 90 degrees, where an undistorted view is infinite.
    let huge = |v: f64| !(v.abs() < 1e6);
    if [left, right, top, bottom].iter().any(|&v| huge(v)) || (alpha > 0.0 && [ol, or, ot, ob].iter().any(|&v| huge(v)))
    {
        return Err(Error::degenerate(
            "the undistorted border is infinite: the lens sees 90 degrees or more from the axis within the image",
        ));
    }
    // Pinhole models: each axis fills its side (OpenCV's
    // getOptimalNewCameraMatrix). Fisheye models: the undistorted border
    // is far from the image's proportions, so the focal lengths keep the
    // camera's ratio fy / fx (squares stay square, as cv2.fisheye's
    // estimate does) and the view is centred on the box, zoomed in until it
    // fits inside it (alpha 0) or out until it holds it (alpha 1).
    let fisheye = matches!(camera.model, DistortionModel::Fisheye4 | DistortionModel::DoubleSphere);
    let aspect = k.fy / k.fx;
    let fit = |l: f64, r: f64, t: f64, b: f64, inside: bool| {
        let (fx, fy) = (w / (r - l), h / (b - t));
        if !fisheye || !(aspect.is_finite() && aspect > 0.0) {
            return (fx, fy, -fx * l, -fy * t);
        }
        let f = if inside { fx.max(fy / aspect) } else { fx.min(fy / aspect) };
        let (fx, fy) = (f, f * aspect);
        (fx, fy, 0.5 * w - fx * 0.5 * (l + r), 0.5 * h - fy * 0.5 * (t + b))
    };
    let inner = fit(left, right, top, bottom, true);
    let outer = if alpha > 0.0 { fit(ol, or, ot, ob, false) } else { inner };
    let mix = |a: f64, b: f64| a * (1.0 - alpha) + b * alpha;
    Ok(Intrinsics {
        fx: mix(inner.0, outer.0),
        fy: mix(inner.1, outer.1),
        cx: mix(inner.2, outer.2),
        cy: mix(inner.3, outer.3),
        skew: 0.0,
    })
}

/// A rectangle of pixels: columns `x .. x + width`, rows `y .. y + height`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Roi {
    /// First column.
    pub x: usize,
    /// First row.
    pub y: usize,
    /// Columns (0: no pixel).
    pub width: usize,
    /// Rows (0: no pixel).
    pub height: usize,
}

/// The pixels of the `width x height` undistorted image of the ideal
/// camera `new_k` that all have a source pixel: those whose centres lie in
/// the largest axis-aligned box inside the undistorted border (as
/// [`new_camera_matrix`] finds it), seen through `new_k`; an empty
/// rectangle where none does. OpenCV's `validPixROI` of
/// `getOptimalNewCameraMatrix` is the same box rounded to the nearest
/// pixel; this one takes only the pixels inside it, so that cropping to it
/// leaves no black border (the border is sampled at 65 points a side, so a
/// strongly curved one can still cross a corner pixel by a fraction).
pub fn valid_roi(camera: &Camera, new_k: &Intrinsics, width: usize, height: usize) -> Result<Roi> {
    check_new_k(new_k)?;
    let [l, r, t, b] = undistorted_boxes(camera, width, height)?.inner;
    // u = fx x + skew y + cx, v = fy y + cy: with skew the box's image
    // leans, and the rectangle is the part of it that every row holds (the
    // image's rows, where the box reaches beyond them).
    let (lean_lo, lean_hi) = {
        let rows = [(0.0 - new_k.cy) / new_k.fy, ((height - 1) as f64 - new_k.cy) / new_k.fy];
        let (a, b) = (new_k.skew * t.max(rows[0]), new_k.skew * b.min(rows[1]));
        (a.max(b), a.min(b))
    };
    let span = |lo: f64, hi: f64, size: usize| -> (usize, usize) {
        // (a tolerance for the box that new_camera_matrix maps onto the
        // image exactly, up to rounding)
        let (first, last) = ((lo - 1e-6).ceil().max(0.0), (hi + 1e-6).floor().min((size - 1) as f64));
        if last >= first {
            (first as usize, (last - first) as usize + 1)
        } else {
            (0, 0)
        }
    };
    let (x, w) = span(new_k.fx * l + lean_lo + new_k.cx, new_k.fx * r + lean_hi + new_k.cx, width);
    let (y, h) = span(new_k.fy * t + new_k.cy, new_k.fy * b + new_k.cy, height);
    Ok(if w == 0 || h == 0 { Roi { x: 0, y: 0, width: 0, height: 0 } } else { Roi { x, y, width: w, height: h } })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn remap_u16_matches_u8_scaled_and_checks_sizes() {
        let map = Map { width: 3, height: 1, u: vec![0.5, 1.25, f32::NAN], v: vec![0.0; 3] };
        let img8 = [10u8, 200, 30, 40, 50, 60];
        let img16: Vec<u16> = img8.iter().map(|&p| p as u16 * 257).collect();
        let out8 = remap(&img8, 2, 1, 3, &map).unwrap();
        let out16 = remap(&img16, 2, 1, 3, &map).unwrap();
        assert_eq!(out8.len(), 9);
        for (a, b) in out8.iter().zip(&out16) {
            assert!((*a as f64 * 257.0 - *b as f64).abs() <= 257.0, "{a} {b}");
        }
        assert_eq!(&out16[6..], &[0, 0, 0]);
        assert!(remap(&img16, 2, 1, usize::MAX, &map).is_err());
        assert!(remap(&img16, 2, 1, 4, &map).is_err());
    }

    #[test]
    fn valid_roi_holds_the_pixels_with_a_source_and_no_more() {
        let k = Intrinsics { fx: 300.0, fy: 300.0, cx: 79.5, cy: 59.5, skew: 0.0 };
        let camera = Camera::new(DistortionModel::Brown5, &k, &[-0.3, 0.1, 0.0, 0.0, 0.0]).unwrap();
        let inner = new_camera_matrix(&camera, 160, 120, 0.0).unwrap();
        assert_eq!(valid_roi(&camera, &inner, 160, 120).unwrap(), Roi { x: 0, y: 0, width: 160, height: 120 });
        let all = new_camera_matrix(&camera, 160, 120, 1.0).unwrap();
        let roi = valid_roi(&camera, &all, 160, 120).unwrap();
        let map = undistort_map(&camera, &all, 160, 120).unwrap();
        // how far outside the source's pixel centres output pixel (col, row) maps
        let beyond = |col: usize, row: usize| {
            let (u, v) = (f64::from(map.u[row * 160 + col]), f64::from(map.v[row * 160 + col]));
            (-u).max(u - 159.0).max(-v).max(v - 119.0)
        };
        let (x1, y1) = (roi.x + roi.width, roi.y + roi.height);
        assert!(roi.x > 0 && roi.y > 0 && x1 < 160 && y1 < 120, "{roi:?}");
        assert!((roi.y..y1).all(|row| (roi.x..x1).all(|col| beyond(col, row) < 0.01)));
        // one more column or row on any side takes a pixel without a source
        assert!((roi.y..y1).any(|row| beyond(roi.x - 1, row) > 0.0));
        assert!((roi.y..y1).any(|row| beyond(x1, row) > 0.0));
        assert!((roi.x..x1).any(|col| beyond(col, roi.y - 1) > 0.0));
        assert!((roi.x..x1).any(|col| beyond(col, y1) > 0.0));
        let flat = Intrinsics { fx: -1.0, ..all };
        assert!(valid_roi(&camera, &flat, 160, 120).is_err());
    }

    #[test]
    fn remap_refuses_empty_huge_and_too_many_channel_maps() {
        let img = [1u8; 16 * 12];
        for (width, height) in [(0, 5), (0, 0), (1 << 32, 1 << 32)] {
            let map = Map { width, height, u: vec![], v: vec![] };
            assert!(remap(&img, 16, 12, 1, &map).is_err(), "{width} x {height}");
        }
        // a 1 x 1 image of 2^20 channels through a 1024 x 1024 map: 2^40 samples out
        let wide = vec![0u8; 1 << 20];
        let map = Map { width: 1024, height: 1024, u: vec![0.0; 1 << 20], v: vec![0.0; 1 << 20] };
        let e = remap(&wide, 1, 1, 1 << 20, &map).unwrap_err();
        assert!(e.to_string().contains("fewer channels"), "{e}");
        assert_eq!(remap(&[7u8, 9, 11], 1, 1, 3, &map).unwrap().len(), 3 << 20);
        // 3 channels are fine
    }
}
