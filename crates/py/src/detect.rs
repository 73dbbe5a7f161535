//! Bindings of the detector and of image loading.

use camcal_detect::{detect_chessboard as detect, DetectOptions, Detection, GrayImage};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyReadonlyArrayDyn};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::Duration;

use crate::arrays::from_rows;
use crate::errors::{from_detect, invalid, raise};
use crate::jpeg::BlockStore;

/// An owned gray image.
pub struct Gray {
    pub data: Vec<u8>,
    pub width: usize,
    pub height: usize,
}

/// Luma of RGB, ITU-R BT.601 weights in fixed point.
#[inline]
fn luma(r: u8, g: u8, b: u8) -> u8 {
    ((299 * r as u32 + 587 * g as u32 + 114 * b as u32 + 500) / 1000) as u8
}

/// Copies a 2-D gray or H x W x 3 colour uint8 array (any strides).
pub fn gray_from_array(a: &PyReadonlyArrayDyn<'_, u8>, name: &str) -> PyResult<Gray> {
    let v = a.as_array();
    let shape = v.shape().to_vec();
    let (h, w) = match shape.as_slice() {
        [h, w] => (*h, *w),
        [h, w, 3] => (*h, *w),
        [_, _, c] if *c <= 4 => {
            return Err(invalid(format!(
                "{name} has {c} channels; pass a gray (H, W) or colour (H, W, 3) uint8 image (drop alpha first)"
            )))
        }
        _ => return Err(invalid(format!("{name} must be (H, W) or (H, W, 3), got shape {shape:?}"))),
    };
    if h == 0 || w == 0 {
        return Err(invalid(format!("{name} is empty ({h} x {w}); pass a real image")));
    }
    // Contiguous arrays (the usual case) are copied as slices: iterating a
    // dynamic-dimension view element by element costs ~2 ns a pixel (27 ms
    // for 12 MP, five times the detection itself).
    let data: Vec<u8> = if shape.len() == 2 {
        let v2 = v.into_dimensionality::<numpy::ndarray::Ix2>().map_err(|e| invalid(e.to_string()))?;
        match v2.as_slice() {
            Some(s) => s.to_vec(),
            None => {
                let mut out = Vec::with_capacity(h * w);
                for row in v2.rows() {
                    match row.as_slice() {
                        Some(r) => out.extend_from_slice(r),
                        None => out.extend(row.iter().copied()),
                    }
                }
                out
            }
        }
    } else {
        let v3 = v.into_dimensionality::<numpy::ndarray::Ix3>().map_err(|e| invalid(e.to_string()))?;
        match v3.as_slice() {
            Some(s) => s.chunks_exact(3).map(|p| luma(p[0], p[1], p[2])).collect(),
            None => {
                let mut out = Vec::with_capacity(h * w);
                for y in 0..h {
                    for x in 0..w {
                        out.push(luma(v3[[y, x, 0]], v3[[y, x, 1]], v3[[y, x, 2]]));
                    }
                }
                out
            }
        }
    };
    Ok(Gray { data, width: w, height: h })
}

fn options(allow_partial: bool) -> DetectOptions {
    DetectOptions { allow_partial, ..DetectOptions::default() }
}

fn run(img: &Gray, pattern: (usize, usize), opts: &DetectOptions) -> Result<Option<Detection>, camcal_detect::Error> {
    let g = GrayImage::new(&img.data, img.width, img.height, img.width)?;
    detect(&g, pattern, opts)
}

fn to_dict<'py>(py: Python<'py>, d: &Detection) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("corners", from_rows(py, &d.corners))?;
    let ids: Vec<i64> = d.ids.iter().flat_map(|i| [i[0] as i64, i[1] as i64]).collect();
    out.set_item("ids", Array2::from_shape_vec((d.ids.len(), 2), ids).expect("shape").into_pyarray(py))?;
    out.set_item("complete", d.complete)?;
    out.set_item("quality", numpy::ndarray::Array1::from_vec(d.quality.clone()).into_pyarray(py))?;
    Ok(out)
}

#[pyfunction]
fn detect_chessboard<'py>(
    py: Python<'py>,
    image: PyReadonlyArrayDyn<'py, u8>,
    pattern: (usize, usize),
    allow_partial: bool,
) -> PyResult<Option<Bound<'py, PyDict>>> {
    let opts = options(allow_partial);
    // A C-contiguous gray array is read in place (no copy: a fresh 12 MP
    // buffer costs ~3 ms of page faults alone).
    let view = image.as_array();
    if let (&[h, w], Some(data)) = (view.shape(), view.as_slice()) {
        if h > 0 && w > 0 {
            let g = GrayImage::new(data, w, h, w).map_err(from_detect)?;
            let found = py.detach(|| detect(&g, pattern, &opts)).map_err(from_detect)?;
            return found.map(|d| to_dict(py, &d)).transpose();
        }
    }
    let g = gray_from_array(&image, "image")?;
    let found = py.detach(|| run(&g, pattern, &opts)).map_err(from_detect)?;
    found.map(|d| to_dict(py, &d)).transpose()
}

#[pyfunction]
fn detect_chessboards<'py>(
    py: Python<'py>,
    images: Vec<PyReadonlyArrayDyn<'py, u8>>,
    pattern: (usize, usize),
    allow_partial: bool,
) -> PyResult<Vec<Option<Bound<'py, PyDict>>>> {
    let grays: PyResult<Vec<Gray>> =
        images.iter().enumerate().map(|(i, a)| gray_from_array(a, &format!("images[{i}]"))).collect();
    let grays = grays?;
    let opts = options(allow_partial);
    let found: Vec<_> = py.detach(|| grays.par_iter().map(|g| run(g, pattern, &opts)).collect());
    found.into_iter().map(|r| r.map_err(from_detect).and_then(|d| d.map(|d| to_dict(py, &d)).transpose())).collect()
}

/// Reads an image file as 8-bit gray: colour is converted to luma, 16-bit
/// samples are scaled by their significant bits (see [`to_u8`]).
pub fn load_gray(path: &str) -> Result<Gray, String> {
    load_gray_with(path, &mut BlockStore::default()).map(|(g, _)| g)
}

/// [`load_gray`], a JPEG's coefficients held in `store` (which a batch of
/// files reuses), with the file's EXIF orientation (see [`crate::exif`]).
fn load_gray_with(path: &str, store: &mut BlockStore) -> Result<(Gray, u8), String> {
    let bytes = file_bytes(path)?;
    let orientation = crate::exif::orientation(&bytes);
    // JPEG: decode the luma channel only (no chroma upsampling, no colour
    // conversion), the bulk of a photo set's reading time.
    if let Some(g) = jpeg_luma(path, &bytes, store)? {
        return Ok((g, orientation));
    }
    let cut = jpeg_without_end(&bytes);
    let img = decoder(path, bytes)?.decode().map_err(|e| undecodable(path, e, cut))?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    if w == 0 || h == 0 {
        return Err(format!("{path}: the image has no pixels (0 wide or 0 high)"));
    }
    // Colour to luma with BT.601 weights: those of a JPEG's Y, of
    // cv2.imread(..., IMREAD_GRAYSCALE) and of gray_from_array.
    use image::DynamicImage::*;
    let data = match img {
        ImageLuma16(_) | ImageLumaA16(_) | ImageRgb16(_) | ImageRgba16(_) => {
            let colour = img.color().has_color();
            let s = if colour { img.into_rgb16().into_raw() } else { img.into_luma16().into_raw() };
            let shift = shift_of(&s);
            if colour {
                s.chunks_exact(3).map(|p| luma(to_u8(p[0], shift), to_u8(p[1], shift), to_u8(p[2], shift))).collect()
            } else {
                s.iter().map(|&v| to_u8(v, shift)).collect()
            }
        }
        _ if img.color().has_color() => img.into_rgb8().pixels().map(|p| luma(p[0], p[1], p[2])).collect(),
        _ => img.into_luma8().into_raw(),
    };
    Ok((Gray { data, width: w, height: h }, orientation))
}

/// The shift that brings 16-bit samples to 8 bits: the significant bits of
/// the largest sample less 8 (0 to 8), so 10-bit data (0..1023) shifts by 2
/// and 12-bit data by 4.
pub(crate) fn shift_of(samples: &[u16]) -> u32 {
    let max = samples.iter().copied().max().unwrap_or(0);
    (16 - max.leading_zeros()).saturating_sub(8)
}

/// A 16-bit sample as 8 bits: `v >> shift`, or for full-range data
/// (`shift` 8) `round(v / 257)` as before (the image crate's conversion).
pub(crate) fn to_u8(v: u16, shift: u32) -> u8 {
    if shift >= 8 {
        ((v as u32 + 128) / 257) as u8
    } else {
        (v >> shift) as u8
    }
}

/// libjpeg's luma of a JPEG file; `None` for other files (and JPEGs libjpeg
/// leaves to the general decoder), an error for damaged JPEG data.
fn jpeg_luma(path: &str, bytes: &[u8], store: &mut BlockStore) -> Result<Option<Gray>, String> {
    if !bytes.starts_with(&[0xFF, 0xD8]) {
        return Ok(None);
    }
    match crate::jpeg::luma(bytes, store) {
        Ok(g) => Ok(Some(g)),
        Err(crate::jpeg::NotDecoded::Damaged(why)) => Err(format!("{path}: {why}; copy or export the photo again")),
        Err(crate::jpeg::NotDecoded::Other) => Ok(None),
    }
}

fn decoder(path: &str, bytes: Vec<u8>) -> Result<image::ImageReader<std::io::Cursor<Vec<u8>>>, String> {
    let reader = image::ImageReader::new(std::io::Cursor::new(bytes));
    reader.with_guessed_format().map_err(|e| format!("{path}: cannot read it: {e}"))
}

/// Whether `bytes` start as a JPEG but end before its end-of-image marker:
/// a file cut short (a failed copy, an interrupted download), said as such
/// where the decoder fails on it. The segments before the first scan are
/// walked by their lengths (an EXIF thumbnail holds an end marker of its
/// own); after it, the marker is searched for in the data.
fn jpeg_without_end(bytes: &[u8]) -> bool {
    if !bytes.starts_with(&[0xFF, 0xD8]) {
        return false;
    }
    let mut at = 2;
    loop {
        // (fill bytes 0xFF may precede a marker)
        while bytes.get(at) == Some(&0xFF) && bytes.get(at + 1) == Some(&0xFF) {
            at += 1;
        }
        let (Some(&0xFF), Some(&marker)) = (bytes.get(at), bytes.get(at + 1)) else { return true };
        match marker {
            0xD9 => return false,
            0x01 | 0xD0..=0xD7 => at += 2, // no length
            _ => {
                let Some(len) = bytes.get(at + 2..at + 4).map(|b| usize::from(u16::from_be_bytes([b[0], b[1]]))) else {
                    return true;
                };
                at += 2 + len;
                if marker == 0xDA {
                    return !bytes.get(at..).is_some_and(|rest| rest.windows(2).any(|w| w == [0xFF, 0xD9]));
                }
            }
        }
        if at > bytes.len() {
            return true;
        }
    }
}

/// The message for an image the general decoder cannot read (`cut`: a JPEG
/// without its end, [`jpeg_without_end`]).
fn undecodable(path: &str, e: image::ImageError, cut: bool) -> String {
    use image::error::{ImageFormatHint, UnsupportedErrorKind};
    if cut && !matches!(e, image::ImageError::Limits(_)) {
        return format!("{path}: {}; copy or export the photo again", crate::jpeg::TRUNCATED);
    }
    match e {
        image::ImageError::Limits(_) => format!(
            "{path}: cannot decode it: its header claims more pixels than camcal decodes (512 MB of samples; a \
             corrupt header, or an image too large: scale it down)"
        ),
        image::ImageError::Unsupported(u) if !matches!(u.kind(), UnsupportedErrorKind::Format(_)) => format!(
            "{path}: cannot decode it: {u}; camcal reads 8- and 16-bit gray or colour JPEG, PNG, TIFF and BMP \
             (convert it, e.g. to a 16-bit PNG)"
        ),
        image::ImageError::Unsupported(u)
            if matches!(u.kind(), UnsupportedErrorKind::Format(ImageFormatHint::Unknown)) =>
        {
            format!(
                "{path}: not an image camcal reads: its content is not JPEG, PNG, TIFF or BMP (a file of another \
                 kind, or damaged from its first bytes)"
            )
        }
        image::ImageError::IoError(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => {
            format!("{path}: the image data ends early (a truncated file); copy or export the photo again")
        }
        e => format!(
            "{path}: cannot decode it (corrupt or unsupported image; camcal reads JPEG, PNG, TIFF, BMP): {}",
            without_chunk_structs(&e.to_string())
        ),
    }
}

/// The PNG decoder's message with its chunk types as their names: `IDAT`
/// for `ChunkType { type: IDAT, critical: true, private: false, .. }`.
fn without_chunk_structs(message: &str) -> String {
    const OPEN: &str = "ChunkType { type: ";
    let mut out = String::with_capacity(message.len());
    let mut rest = message;
    while let Some(at) = rest.find(OPEN) {
        let after = &rest[at + OPEN.len()..];
        let Some(end) = after.find('}') else { break };
        out.push_str(&rest[..at]);
        out.push_str(after[..end].split(',').next().unwrap_or("").trim());
        rest = &after[end + 1..];
    }
    out.push_str(rest);
    out
}

/// The largest image file camcal reads: above what a decodable image
/// (512 MB of samples) takes even uncompressed, so that a device, a
/// sparse file or a wrong file is refused before it fills the memory.
const MAX_FILE_BYTES: u64 = 1 << 30;

/// The bytes of an image file. Only a regular file (or a link to one) is
/// read, of at most [`MAX_FILE_BYTES`]: a pipe would block the read for
/// ever and `/dev/zero` never ends. An empty file is an error (no decoder
/// would say why).
pub(crate) fn file_bytes(path: &str) -> Result<Vec<u8>, String> {
    use std::io::Read;
    let open = |e: std::io::Error| format!("{path}: cannot open it: {e}");
    let meta = std::fs::metadata(path).map_err(open)?;
    if !meta.is_file() {
        let what = if meta.is_dir() { "a folder" } else { "not a regular file (a device, pipe or socket)" };
        return Err(format!("{path}: cannot read it as an image: it is {what}; give the path of an image file"));
    }
    let too_large = || {
        format!(
            "{path}: the file is larger than {} GiB, more than any image camcal decodes (512 MB of samples) takes; \
             is it an image? (scale it down if it is)",
            MAX_FILE_BYTES >> 30
        )
    };
    if meta.len() > MAX_FILE_BYTES {
        return Err(too_large());
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    // At most one byte past the limit, in case the file grew since.
    std::fs::File::open(path).and_then(|f| f.take(MAX_FILE_BYTES + 1).read_to_end(&mut bytes)).map_err(open)?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(too_large());
    }
    if bytes.is_empty() {
        return Err(format!("{path}: the file is empty (0 bytes); copy or export the photo again"));
    }
    Ok(bytes)
}

/// The EXIF orientation of an image file (1 to 8; 1 without one).
#[pyfunction]
fn read_orientation(py: Python<'_>, path: &str) -> PyResult<u8> {
    py.detach(|| file_bytes(path).map(|b| crate::exif::orientation(&b))).map_err(|m| raise("ImageError", m))
}

#[pyfunction]
fn read_image<'py>(py: Python<'py>, path: &str) -> PyResult<Bound<'py, numpy::PyArray2<u8>>> {
    let g = py.detach(|| load_gray(path)).map_err(|m| raise("ImageError", m))?;
    Ok(Array2::from_shape_vec((g.height, g.width), g.data).expect("shape").into_pyarray(py))
}

/// An image at its file's channels (1 to 4) and depth.
pub(crate) enum Native {
    /// 8-bit samples, interleaved, and the number of channels.
    U8(Vec<u8>, usize),
    /// 16-bit samples, interleaved, and the number of channels.
    U16(Vec<u16>, usize),
}

/// Reads an image file at its own channels (gray, gray + alpha, RGB, RGBA)
/// and depth (8 or 16 bits; other decoded types, e.g. 32-bit float, become
/// 16 bits where the decoder reads them at all). Gray JPEGs are
/// libjpeg's luma, as [`load_gray`] reads them, and colour JPEGs libjpeg's
/// RGB; damaged JPEG data is an error. Also returns the file's EXIF
/// orientation (from the same bytes).
fn load_native(path: &str) -> Result<(Native, usize, usize, u8), String> {
    let bytes = file_bytes(path)?;
    let orientation = crate::exif::orientation(&bytes);
    decode_native(path, bytes).map(|(img, w, h)| (img, w, h, orientation))
}

pub(crate) fn decode_native(path: &str, bytes: Vec<u8>) -> Result<(Native, usize, usize), String> {
    use image::DynamicImage::*;
    use image::ImageDecoder;
    // libjpeg's luma also checks a colour JPEG for damage.
    let gray = jpeg_luma(path, &bytes, &mut BlockStore::default())?;
    if gray.is_some() {
        if let Some((rgb, w, h)) = crate::jpeg::rgb(&bytes) {
            return Ok((Native::U8(rgb, 3), w, h));
        }
    }
    let cut = jpeg_without_end(&bytes);
    let palette = has_palette(&bytes);
    let dec = decoder(path, bytes)?.into_decoder().map_err(|e| undecodable(path, e, cut))?;
    if let (Some(g), image::ColorType::L8) = (gray, dec.color_type()) {
        return Ok((Native::U8(g.data, 1), g.width, g.height));
    }
    // The allocation limit that ImageReader::decode applies (load_gray's
    // path), before the decoder allocates what the header claims.
    image::Limits::default().reserve(dec.total_bytes()).map_err(|e| undecodable(path, e, cut))?;
    let img = image::DynamicImage::from_decoder(dec).map_err(|e| undecodable(path, e, cut))?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    if w == 0 || h == 0 {
        return Err(format!("{path}: the image has no pixels (0 wide or 0 high)"));
    }
    let native = match img {
        ImageLuma8(b) => Native::U8(b.into_raw(), 1),
        ImageLumaA8(b) => Native::U8(b.into_raw(), 2),
        ImageRgb8(b) => Native::U8(b.into_raw(), 3),
        ImageRgba8(b) => Native::U8(b.into_raw(), 4),
        ImageLuma16(b) => Native::U16(b.into_raw(), 1),
        ImageLumaA16(b) => Native::U16(b.into_raw(), 2),
        ImageRgb16(b) => Native::U16(b.into_raw(), 3),
        ImageRgba16(b) => Native::U16(b.into_raw(), 4),
        other if other.color().has_alpha() => Native::U16(other.into_rgba16().into_raw(), 4),
        other => Native::U16(other.into_rgb16().into_raw(), 3),
    };
    Ok((if palette { gray_palette_as_gray(native) } else { native }, w, h))
}

/// Whether the file stores palette indices: a BMP of 8 bits or fewer a
/// pixel, or a PNG of colour type 3. The decoder gives their colours.
fn has_palette(bytes: &[u8]) -> bool {
    let u16_at = |i: usize| bytes.get(i..i + 2).map(|b| u16::from_le_bytes([b[0], b[1]]));
    if bytes.starts_with(b"BM") {
        let header = bytes.get(14..18).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]));
        let bits = if header == Some(12) { u16_at(24) } else { u16_at(28) }; // OS/2's core header, or Windows'
        return bits.is_some_and(|b| b <= 8);
    }
    bytes.starts_with(b"\x89PNG\r\n\x1a\n") && bytes.get(25) == Some(&3)
}

/// A palette image whose pixels are all gray as gray (+ alpha), as
/// OpenCV reads a gray-palette BMP: `cv2.imwrite` stores gray as such, and
/// gray in should stay gray out.
fn gray_palette_as_gray(native: Native) -> Native {
    match native {
        Native::U8(v, c @ (3 | 4)) if v.chunks_exact(c).all(|p| p[0] == p[1] && p[1] == p[2]) => {
            let mut gray = Vec::with_capacity(v.len() / c * (c - 2));
            for p in v.chunks_exact(c) {
                gray.push(p[0]);
                if c == 4 {
                    gray.push(p[3]); // alpha
                }
            }
            Native::U8(gray, c - 2)
        }
        other => other,
    }
}

/// The image at its own channels and depth; with `with_orientation`, as
/// `(image, EXIF orientation)` from one read of the file.
#[pyfunction]
#[pyo3(signature = (path, with_orientation = false))]
fn read_image_native<'py>(py: Python<'py>, path: &str, with_orientation: bool) -> PyResult<Bound<'py, PyAny>> {
    fn array<'py, T: numpy::Element>(py: Python<'py>, v: Vec<T>, h: usize, w: usize, c: usize) -> Bound<'py, PyAny> {
        let shape = if c == 1 { vec![h, w] } else { vec![h, w, c] };
        numpy::ndarray::ArrayD::from_shape_vec(shape, v).expect("shape").into_pyarray(py).into_any()
    }
    let (img, w, h, orientation) = py.detach(|| load_native(path)).map_err(|m| raise("ImageError", m))?;
    let image = match img {
        Native::U8(v, c) => array(py, v, h, w, c),
        Native::U16(v, c) => array(py, v, h, w, c),
    };
    if with_orientation {
        return Ok((image, orientation).into_pyobject(py)?.into_any());
    }
    Ok(image)
}

/// One file's outcome: unreadable (`Err(message)`), or the detector's
/// answer with the image size and EXIF orientation.
type FileResult = Result<Result<(Option<Detection>, (usize, usize), u8), camcal_detect::Error>, String>;

/// Reads and detects every file on rayon's pool, one task per file (decode
/// and detection of an image in the same task, so both cores stay busy to
/// the end); `done` counts finished files. With `keep`, each read image is
/// returned too.
fn detect_files(
    paths: &[String],
    pattern: (usize, usize),
    opts: &DetectOptions,
    done: &Progress,
    keep: bool,
) -> Vec<(FileResult, Option<Gray>)> {
    paths
        .par_iter()
        // A coefficient store per rayon split of the list (a few per
        // thread), reused by its files and freed when the split is done.
        .map_init(BlockStore::default, |store, p| {
            if done.is_cancelled() {
                return (Err(format!("{p}: not read (the detection was cancelled)")), None);
            }
            let r = match load_gray_with(p, store) {
                Ok((g, orientation)) => {
                    let r = Ok(run(&g, pattern, opts).map(|d| (d, (g.width, g.height), orientation)));
                    (r, keep.then_some(g))
                }
                Err(m) => (Err(m), None),
            };
            done.advance();
            r
        })
        .collect()
}

/// A counter of finished files that a waiting thread can sleep on, and a
/// flag that stops the files not yet started.
#[derive(Default)]
struct Progress {
    count: Mutex<usize>,
    changed: Condvar,
    cancelled: AtomicBool,
}

impl Progress {
    fn cancel(&self) {
        self.cancelled.store(true, Ordering::Relaxed);
    }

    fn is_cancelled(&self) -> bool {
        self.cancelled.load(Ordering::Relaxed)
    }

    fn advance(&self) {
        let mut n = self.count.lock().unwrap_or_else(|e| e.into_inner());
        *n += 1;
        self.changed.notify_all();
    }

    fn get(&self) -> usize {
        *self.count.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Blocks until the count exceeds `seen` or `timeout` passes; returns the count.
    fn wait_past(&self, seen: usize, timeout: Duration) -> usize {
        let n = self.count.lock().unwrap_or_else(|e| e.into_inner());
        let (n, _) = self.changed.wait_timeout_while(n, timeout, |n| *n <= seen).unwrap_or_else(|e| e.into_inner());
        *n
    }
}

type FileOut = (String, Py<PyAny>, Option<(usize, usize)>, Option<u8>);

/// The background thread of a `DetectFilesJob`: per file, its result and (with `keep_images`) its image.
type Worker = std::thread::JoinHandle<Vec<(FileResult, Option<Gray>)>>;

/// The Python form of the results (see `detect_chessboard_files`).
fn files_to_py(py: Python<'_>, paths: &[String], results: Vec<FileResult>) -> PyResult<Vec<FileOut>> {
    // A detector error (an image too small for the pattern) is that file's
    // result, unless every file that was read has it: then the pattern is
    // what is wrong, and the caller's argument is refused.
    let read = results.iter().filter(|r| r.is_ok()).count();
    let misfits = results.iter().filter(|r| matches!(r, Ok(Err(_)))).count();
    let mut out = Vec::with_capacity(results.len());
    for (path, r) in paths.iter().zip(results) {
        let r = match r {
            Ok(Err(e)) if misfits == read => return Err(invalid(format!("{path}: {}", e.message()))),
            Ok(Err(e)) => {
                let message = format!("{path}: {}", e.message()).into_pyobject(py)?.into_any().unbind();
                out.push(("misfit".to_string(), message, None, None));
                continue;
            }
            Ok(Ok(v)) => Ok(v),
            Err(m) => Err(m),
        };
        match r {
            Ok((d, size, orientation)) => {
                let obj: Py<PyAny> = match d {
                    Some(d) => to_dict(py, &d)?.into_any().unbind(),
                    None => py.None(),
                };
                out.push(("ok".to_string(), obj, Some(size), Some(orientation)));
            }
            Err(m) => out.push(("error".to_string(), m.into_pyobject(py)?.into_any().unbind(), None, None)),
        }
    }
    Ok(out)
}

/// Per file: `("ok", detection dict or None, (width, height), EXIF
/// orientation)`, `("error", message, None, None)` or `("misfit", message,
/// None, None)`.
#[pyfunction]
fn detect_chessboard_files(
    py: Python<'_>,
    paths: Vec<String>,
    pattern: (usize, usize),
    allow_partial: bool,
) -> PyResult<Vec<FileOut>> {
    let opts = options(allow_partial);
    // Unreadable files are reported per file.
    let results = py.detach(|| detect_files(&paths, pattern, &opts, &Progress::default(), false));
    files_to_py(py, &paths, results.into_iter().map(|(r, _)| r).collect())
}

/// `detect_chessboard_files` running in the background (the caller goes on
/// with other work, e.g. its imports, and can show progress):
/// `start_detect_chessboard_files(...)` returns at once; `done()`, `wait()`
/// and `results()` (the same list as `detect_chessboard_files`).
#[pyclass(module = "camcal._camcal", frozen)]
struct DetectFilesJob {
    paths: Arc<Vec<String>>,
    progress: Arc<Progress>,
    handle: Mutex<Option<Worker>>,
    images: Mutex<Vec<Option<Gray>>>,
}

#[pymethods]
impl DetectFilesJob {
    /// Number of files.
    fn total(&self) -> usize {
        self.paths.len()
    }

    /// Number of files finished so far.
    fn done(&self) -> usize {
        self.progress.get()
    }

    /// Whether the background work is still going (false once it ended,
    /// also if it failed).
    fn running(&self) -> bool {
        self.handle.lock().unwrap_or_else(|e| e.into_inner()).as_ref().is_some_and(|h| !h.is_finished())
    }

    /// Waits (GIL released) until more than `seen` files are finished or
    /// `timeout` seconds pass; returns the number finished.
    #[pyo3(signature = (seen, timeout))]
    fn wait(&self, py: Python<'_>, seen: usize, timeout: f64) -> usize {
        let timeout = Duration::from_secs_f64(if timeout.is_nan() { 0.0 } else { timeout.clamp(0.0, 3600.0) });
        py.detach(|| self.progress.wait_past(seen, timeout))
    }

    /// Stops the files not yet started (those started finish); their
    /// results say so. Dropping the job does the same.
    fn cancel(&self) {
        self.progress.cancel();
    }

    /// Waits for the end and returns the per-file results (once).
    fn results(&self, py: Python<'_>) -> PyResult<Vec<FileOut>> {
        let handle = self.handle.lock().unwrap_or_else(|e| e.into_inner()).take();
        let handle = handle.ok_or_else(|| invalid("results() was already taken".to_string()))?;
        let results = py
            .detach(|| handle.join())
            .map_err(|_| pyo3::exceptions::PyRuntimeError::new_err("chessboard detection panicked"))?;
        let (results, images): (Vec<_>, Vec<_>) = results.into_iter().unzip();
        *self.images.lock().unwrap_or_else(|e| e.into_inner()) = images;
        files_to_py(py, &self.paths, results)
    }

    /// After `results()`, with `keep_images`: the gray image of each file
    /// (None where unreadable), as `read_image` gives it; handed over once.
    fn images<'py>(&self, py: Python<'py>) -> Vec<Option<Bound<'py, numpy::PyArray2<u8>>>> {
        let images = std::mem::take(&mut *self.images.lock().unwrap_or_else(|e| e.into_inner()));
        images
            .into_iter()
            .map(|g| g.map(|g| Array2::from_shape_vec((g.height, g.width), g.data).expect("shape").into_pyarray(py)))
            .collect()
    }
}

impl Drop for DetectFilesJob {
    fn drop(&mut self) {
        self.progress.cancel();
    }
}

#[pyfunction]
#[pyo3(signature = (paths, pattern, allow_partial, keep_images = false))]
fn start_detect_chessboard_files(
    paths: Vec<String>,
    pattern: (usize, usize),
    allow_partial: bool,
    keep_images: bool,
) -> PyResult<DetectFilesJob> {
    let opts = options(allow_partial);
    let paths = Arc::new(paths);
    let progress = Arc::new(Progress::default());
    let (p, g) = (Arc::clone(&paths), Arc::clone(&progress));
    let handle = std::thread::Builder::new()
        .name("camcal-detect".into())
        .spawn(move || detect_files(&p, pattern, &opts, &g, keep_images))
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(format!("cannot start the detection thread: {e}")))?;
    Ok(DetectFilesJob { paths, progress, handle: Mutex::new(Some(handle)), images: Mutex::new(Vec::new()) })
}

/// Registers the functions.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(detect_chessboard, m)?)?;
    m.add_function(wrap_pyfunction!(detect_chessboards, m)?)?;
    m.add_function(wrap_pyfunction!(detect_chessboard_files, m)?)?;
    m.add_function(wrap_pyfunction!(start_detect_chessboard_files, m)?)?;
    m.add_class::<DetectFilesJob>()?;
    m.add_function(wrap_pyfunction!(read_image, m)?)?;
    m.add_function(wrap_pyfunction!(read_image_native, m)?)?;
    m.add_function(wrap_pyfunction!(read_orientation, m)?)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::without_chunk_structs;

    #[test]
    fn chunk_types_are_named_plainly() {
        let one = "CRC error while decoding ChunkType { type: IDAT, critical: true, private: false } chunk.";
        assert_eq!(without_chunk_structs(one), "CRC error while decoding IDAT chunk.");
        let two = "ChunkType { type: PLTE, critical: true } after ChunkType { type: IDAT, critical: true }";
        assert_eq!(without_chunk_structs(two), "PLTE after IDAT");
        let open = "cut: ChunkType { type: IEND, no end";
        assert_eq!(without_chunk_structs(open), open);
        assert_eq!(without_chunk_structs("plain"), "plain");
    }
}
