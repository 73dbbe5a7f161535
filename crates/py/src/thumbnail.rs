//! Thumbnails of photos, for the report: read small, shrunk by box means.
//!
//! A thumbnail is 8-bit gray `(h, w)` or RGB `(h, w, 3)` whose longer
//! side is at most `max_side`. A JPEG is decoded at `m / 8` of its size by
//! libjpeg (`jpeg::scaled`); other files (and JPEGs libjpeg leaves to the
//! general decoder) are decoded whole, brought to 8 bits as for detection
//! (16-bit samples shifted by the significant bits of the largest less 8),
//! their alpha dropped. Then [`shrink`]: with `k = ceil(max(h, w) /
//! max_side)` and `n' = ceil(n / k)` along each axis of `n` pixels, output
//! pixel `i` is the mean of source pixels `[b_i, b_{i+1})`, `b_i = round(i n
//! / n')` (halves up), rounded: the thumbnail spans the whole image, each of
//! its pixels within half a source pixel of a uniform grid.

use numpy::{IntoPyArray, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::detect::{decode_native, file_bytes, shift_of, to_u8, Native};
use crate::errors::raise;

/// Box means of an 8-bit image of `c` interleaved channels (module docs):
/// `(samples, height, width)`.
pub fn shrink(data: &[u8], h: usize, w: usize, c: usize, max_side: usize) -> (Vec<u8>, usize, usize) {
    let k = h.max(w).div_ceil(max_side.max(1));
    if k <= 1 || h == 0 || w == 0 {
        return (data.to_vec(), h, w);
    }
    let (h2, w2) = (h.div_ceil(k), w.div_ceil(k));
    let bounds = |n: usize, m: usize| -> Vec<usize> { (0..=m).map(|i| (2 * i * n + m) / (2 * m)).collect() };
    let (rows, cols) = (bounds(h, h2), bounds(w, w2));
    let mut out = Vec::with_capacity(h2 * w2 * c);
    let mut acc = vec![0u32; w * c];
    for i in 0..h2 {
        acc.iter_mut().for_each(|a| *a = 0);
        for row in data[rows[i] * w * c..rows[i + 1] * w * c].chunks_exact(w * c) {
            acc.iter_mut().zip(row).for_each(|(a, &v)| *a += u32::from(v));
        }
        let height = (rows[i + 1] - rows[i]) as u32;
        for j in 0..w2 {
            let count = height * (cols[j + 1] - cols[j]) as u32;
            for ch in 0..c {
                let sum: u32 = (cols[j]..cols[j + 1]).map(|x| acc[x * c + ch]).sum();
                out.push(((sum + count / 2) / count) as u8);
            }
        }
    }
    (out, h2, w2)
}

/// A decoded image as 8-bit gray or RGB: `(samples, channels)`.
fn eight_bit(native: Native) -> (Vec<u8>, usize) {
    fn colour_of<T: Copy>(v: &[T], c: usize) -> (Vec<T>, usize) {
        let keep = if c >= 3 { 3 } else { 1 }; // alpha dropped
        (v.chunks_exact(c).flat_map(|p| p[..keep].iter().copied()).collect(), keep)
    }
    match native {
        Native::U8(v, c) => colour_of(&v, c),
        Native::U16(v, c) => {
            let (v, keep) = colour_of(&v, c);
            let shift = shift_of(&v);
            (v.iter().map(|&s| to_u8(s, shift)).collect(), keep)
        }
    }
}

/// The thumbnail of the image file at `path` (module docs), as numpy.
#[pyfunction]
fn read_thumbnail<'py>(py: Python<'py>, path: &str, max_side: usize) -> PyResult<Bound<'py, PyAny>> {
    let read = || -> Result<(Vec<u8>, usize, usize, usize), String> {
        let bytes = file_bytes(path)?;
        if let Some(small) = crate::jpeg::scaled(&bytes, max_side) {
            return Ok(small);
        }
        let (native, w, h) = decode_native(path, bytes)?;
        let (v, c) = eight_bit(native);
        Ok((v, w, h, c))
    };
    let (v, h, w, c) = py
        .detach(|| {
            read().map(|(v, w, h, c)| {
                let (v, h, w) = shrink(&v, h, w, c, max_side);
                (v, h, w, c)
            })
        })
        .map_err(|m| raise("ImageError", m))?;
    let shape = if c == 1 { vec![h, w] } else { vec![h, w, c] };
    let array = numpy::ndarray::ArrayD::from_shape_vec(shape, v).map_err(|e| raise("ImageError", e.to_string()))?;
    Ok(array.into_pyarray(py).into_any())
}

/// [`shrink`] of a uint8 array `(h, w)` or `(h, w, c)`.
#[pyfunction]
fn shrink_image<'py>(
    py: Python<'py>,
    image: PyReadonlyArrayDyn<'py, u8>,
    max_side: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let shape = image.shape().to_vec();
    let (h, w, c) = match shape[..] {
        [h, w] => (h, w, 1),
        [h, w, c] => (h, w, c),
        _ => return Err(raise("InvalidInputError", format!("image has shape {shape:?}; pass (H, W) or (H, W, C)"))),
    };
    let copy;
    let data: &[u8] = match image.as_slice() {
        Ok(data) => data,
        Err(_) => {
            copy = image.as_array().iter().copied().collect::<Vec<u8>>(); // (row-major, whatever the strides)
            &copy
        }
    };
    let (v, h2, w2) = py.detach(|| shrink(data, h, w, c, max_side));
    let out = if shape.len() == 2 { vec![h2, w2] } else { vec![h2, w2, c] };
    let array =
        numpy::ndarray::ArrayD::from_shape_vec(out, v).map_err(|e| raise("InvalidInputError", e.to_string()))?;
    Ok(array.into_pyarray(py).into_any())
}

/// Adds the functions to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(read_thumbnail, m)?)?;
    m.add_function(wrap_pyfunction!(shrink_image, m)?)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::shrink;

    #[test]
    fn boxes_span_the_image() {
        // 5 x 7, one channel, to at most 3 a side: k = 3, 2 x 3 pixels; rows [0, 3), [3, 5) (2.5 rounds up)
        let data: Vec<u8> = (0..35).collect();
        let (out, h, w) = shrink(&data, 5, 7, 1, 3);
        assert_eq!((h, w), (2, 3));
        let mean = |r: std::ops::Range<usize>, c: std::ops::Range<usize>| {
            let v: Vec<u32> = r.flat_map(|y| c.clone().map(move |x| (y * 7 + x) as u32)).collect();
            ((v.iter().sum::<u32>() as f64 / v.len() as f64) + 0.5).floor() as u8
        };
        // columns: b = round(i 7 / 3) = 0, 2 (2.33), 5 (4.67), 7
        assert_eq!(
            out,
            vec![
                mean(0..3, 0..2),
                mean(0..3, 2..5),
                mean(0..3, 5..7),
                mean(3..5, 0..2),
                mean(3..5, 2..5),
                mean(3..5, 5..7)
            ]
        );
        let (same, h, w) = shrink(&data, 5, 7, 1, 7);
        assert_eq!((same, h, w), (data.clone(), 5, 7));
        let rgb: Vec<u8> = (0..2 * 4 * 3).map(|i| if i % 3 == 0 { 200 } else { 10 }).collect();
        assert_eq!(shrink(&rgb, 2, 4, 3, 2), (vec![200, 10, 10, 200, 10, 10], 1, 2));
        assert_eq!(shrink(&[], 0, 0, 1, 4), (vec![], 0, 0));
    }
}
