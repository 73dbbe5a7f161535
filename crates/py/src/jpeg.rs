//! The luma plane of a JPEG: its compressed data decoded by libjpeg-turbo's
//! decoder (MozJPEG's build of it, compiled from source by `mozjpeg-sys`
//! with the C compiler only; no system library), its inverse DCT by
//! [`idct`] (libjpeg's integer method bit for bit, with AVX2 where the CPU
//! has it: the C build has no SIMD, and the transform was half of a photo
//! set's reading time).
//!
//! Only the luma component is transformed. libjpeg hands over the
//! dequantization tables and the coefficients of the whole image
//! (`jpeg_read_coefficients`: baseline, progressive or arithmetic-coded); a
//! file whose luma is not its first, full-resolution component (RGB or
//! CMYK coding, or unusual sampling), that is larger than 16.7 MP (see
//! `COEFFICIENT_PIXELS`), or whose progressive scans leave luma
//! coefficients unrefined goes through libjpeg's own grayscale output. A
//! progressive file cut between two scans (libjpeg sees no damage, and
//! would show the image at the precision received) is refused as
//! truncated when the coefficient path reads it.
//! Any libjpeg warning stops the decode (except a missing end marker
//! alone, see `warn_is_fatal`). Missing or corrupt
//! compressed data (which libjpeg, like most decoders, would patch over
//! with gray or smeared blocks) makes the file an error that says so:
//! such pixels are not the photo's. Every other warning (extraneous bytes
//! after the image, unknown markers) and every other failure (CMYK, not a
//! JPEG) falls through to the general decoder.

mod arrays;
mod idct;

pub use arrays::BlockStore;

use std::cell::Cell;
use std::os::raw::{c_int, c_ulong};

use mozjpeg_sys::{
    jpeg_common_struct, jpeg_create_decompress, jpeg_decompress_struct, jpeg_destroy_decompress, jpeg_error_mgr,
    jpeg_finish_decompress, jpeg_has_multiple_scans, jpeg_mem_src, jpeg_progress_mgr, jpeg_read_coefficients,
    jpeg_read_header, jpeg_std_error, JWRN_HIT_MARKER, JWRN_HUFF_BAD_CODE, JWRN_JPEG_EOF, JWRN_MUST_RESYNC,
    J_COLOR_SPACE,
};

use crate::detect::Gray;

/// The largest image decoded here, in pixels (256 MP; a progressive JPEG
/// holds ~2 bytes of coefficients a pixel while it is decoded).
const MAX_PIXELS: usize = 1 << 28;

/// The largest image decoded from its coefficients (16.7 MP: the whole
/// image's coefficients, 2-6 bytes a pixel, are held at once, on every
/// core); larger baseline files stream through libjpeg's own output, a
/// few block rows at a time.
const COEFFICIENT_PIXELS: usize = 1 << 24;

/// libjpeg's fatal-error exit: unwinds (without the panic hook) to the
/// `catch_unwind` in [`luma`] or [`unwound`].
extern "C-unwind" fn fail(_cinfo: &mut jpeg_common_struct) {
    std::panic::resume_unwind(Box::new("libjpeg error"));
}

thread_local! {
    /// The code of the warning that stopped the last decode on this thread.
    static WARNING: Cell<c_int> = const { Cell::new(0) };
    /// Whether the last decode on this thread ran past the end of the data.
    static END_OF_DATA: Cell<bool> = const { Cell::new(false) };
    /// Whether it did so with more than the last row of MCUs of a scan to
    /// go: a file cut short, whichever decoder (the arithmetic one feeds
    /// zeros without a warning).
    static CUT_IN_SCAN: Cell<bool> = const { Cell::new(false) };
}

/// libjpeg's message hook: warnings (`level < 0`) are failures (their code
/// kept in [`WARNING`]), except the end of the data (libjpeg then supplies
/// the end marker): if the compressed data was all there (a file that only
/// lacks its end marker, as some grabbers write) the decode completes; if
/// not, the entropy decoder then warns that it hit the marker early, which
/// fails. Trace messages are dropped.
extern "C-unwind" fn warn_is_fatal(cinfo: &mut jpeg_common_struct, level: c_int) {
    if level < 0 {
        // SAFETY: libjpeg calls the hook with `err` pointing to the error
        // manager installed by `strict_errors`, alive for the decode.
        let code = unsafe { cinfo.err.as_ref() }.map_or(0, |e| e.msg_code);
        if code == JWRN_JPEG_EOF {
            END_OF_DATA.with(|e| e.set(true));
            // SAFETY: the hook is installed on decompressors only (whose
            // common part comes first); these fields are plain numbers.
            let d = unsafe { &*(cinfo as *const jpeg_common_struct as *const jpeg_decompress_struct) };
            let rows = (d.image_height as usize).div_ceil(8 * d.max_v_samp_factor.max(1) as usize);
            if (d.input_iMCU_row as usize) + 1 < rows {
                CUT_IN_SCAN.with(|c| c.set(true));
            }
            return;
        }
        WARNING.with(|w| w.set(code));
        fail(cinfo);
    }
}

/// Why [`luma`] gave no image.
pub enum NotDecoded {
    /// The compressed data is cut short or corrupt: what to tell the user.
    Damaged(&'static str),
    /// Anything else: let the general decoder try (and name the problem).
    Other,
}

/// An error manager that fails on any error or warning.
fn strict_errors() -> jpeg_error_mgr {
    // SAFETY: jpeg_error_mgr is a plain C struct for which all-zero is a
    // valid (empty) value; jpeg_std_error fills in its default methods.
    let mut err: jpeg_error_mgr = unsafe { std::mem::zeroed() };
    unsafe { jpeg_std_error(&mut err) };
    err.error_exit = Some(fail);
    err.emit_message = Some(warn_is_fatal);
    err
}

/// The luma plane of a baseline or progressive gray/YCbCr JPEG;
/// [`NotDecoded::Damaged`] for truncated or corrupt compressed data,
/// [`NotDecoded::Other`] where libjpeg cannot decode it otherwise (CMYK,
/// not a JPEG, a harmless warning) or it is larger than `MAX_PIXELS`.
/// The coefficients are held in `store` (reused by the next call).
pub fn luma(bytes: &[u8], store: &mut BlockStore) -> Result<Gray, NotDecoded> {
    WARNING.with(|w| w.set(0));
    END_OF_DATA.with(|e| e.set(false));
    CUT_IN_SCAN.with(|c| c.set(false));
    let idct = idct::Idct::new();
    let decoded =
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| match from_coefficients(bytes, store, idct) {
            Luma::Decoded(g) => Some(Ok(g)),
            Luma::CutShort => Some(Err(NotDecoded::Damaged(TRUNCATED))),
            Luma::Failed => None,
            Luma::ByLibjpeg => by_libjpeg(bytes).map(Ok),
        }));
    if CUT_IN_SCAN.with(|c| c.get()) {
        return Err(NotDecoded::Damaged(TRUNCATED));
    }
    decoded.ok().flatten().unwrap_or_else(|| {
        #[allow(non_upper_case_globals)]
        let ended = END_OF_DATA.with(|e| e.get());
        Err(match WARNING.with(|w| w.get()) {
            JWRN_HIT_MARKER if ended => NotDecoded::Damaged(TRUNCATED),
            JWRN_HIT_MARKER | JWRN_HUFF_BAD_CODE | JWRN_MUST_RESYNC => NotDecoded::Damaged("the JPEG data is corrupt"),
            _ => NotDecoded::Other,
        })
    })
}

/// What a file whose compressed data ends early is told.
pub(crate) const TRUNCATED: &str = "the JPEG data ends early (a truncated file)";

/// What [`from_coefficients`] made of a file.
enum Luma {
    Decoded(Gray),
    /// A progressive file whose data ends before the luma is complete (cut
    /// between two scans: libjpeg sees no damage).
    CutShort,
    /// Not decodable here (see [`luma`]'s fall-throughs).
    Failed,
    /// Decodable, but not here: the luma is not the first full-resolution
    /// component, the image is larger than `COEFFICIENT_PIXELS`, or its
    /// scans leave some luma coefficients unrefined (libjpeg's own output
    /// then smooths the blocks).
    ByLibjpeg,
}

/// A libjpeg decompressor, destroyed however the decode ends (libjpeg's
/// errors unwind through it).
struct Decompressor {
    cinfo: Box<jpeg_decompress_struct>,
    err: Box<jpeg_error_mgr>,
}

impl Decompressor {
    /// A decompressor reading `bytes`, with [`strict_errors`].
    fn new(bytes: &[u8]) -> Decompressor {
        // SAFETY: all-zero is libjpeg's state before jpeg_create_decompress
        // (and jpeg_destroy_decompress accepts it: no memory manager yet).
        let mut d = Decompressor { cinfo: Box::new(unsafe { std::mem::zeroed() }), err: Box::new(strict_errors()) };
        d.cinfo.common.err = &mut *d.err;
        // SAFETY: cinfo and its error manager are boxed (their addresses are
        // stable) and live together; libjpeg reads `bytes` in place, and
        // they outlive the decompressor (see `from_coefficients`).
        unsafe {
            jpeg_create_decompress(&mut *d.cinfo);
            jpeg_mem_src(&mut d.cinfo, bytes.as_ptr(), bytes.len() as c_ulong);
        }
        d
    }
}

impl Drop for Decompressor {
    fn drop(&mut self) {
        // SAFETY: cinfo was zeroed or created, and is destroyed once.
        unsafe { jpeg_destroy_decompress(&mut self.cinfo) };
    }
}

/// The luma plane from the file's coefficients: libjpeg decodes the
/// compressed data of every component (it cannot skip the chroma's),
/// [`idct`] transforms the luma's blocks. In a file of one scan each block
/// row is transformed as soon as the decoder has completed it (libjpeg's
/// progress hook runs between two rows), its coefficients still in the
/// cache, and the arrays are rings of a few rows ([`arrays`]); in a file of
/// several scans, once all are read. libjpeg's errors unwind (see
/// [`luma`]).
fn from_coefficients(bytes: &[u8], store: &mut BlockStore, idct: idct::Idct) -> Luma {
    // Declared first, dropped last: libjpeg reaches them until destroyed.
    let mut arrays = arrays::Arrays::new(store);
    let mut out = LumaRows::default();
    let mut progress = Progress {
        mgr: jpeg_progress_mgr {
            progress_monitor: Some(transform_completed_rows),
            pass_counter: 0,
            pass_limit: 0,
            completed_passes: 0,
            total_passes: 0,
        },
        rows: &mut out,
    };
    let mut d = Decompressor::new(bytes);
    let cinfo = &mut *d.cinfo;
    // SAFETY: a created decompressor with a data source.
    if unsafe { jpeg_read_header(cinfo, 1) } != 1 {
        return Luma::Failed;
    }
    let (width, height) = (cinfo.image_width as usize, cinfo.image_height as usize);
    if width == 0 || height == 0 || width.saturating_mul(height) > MAX_PIXELS || cinfo.comp_info.is_null() {
        return Luma::Failed;
    }
    // SAFETY: after the header, comp_info holds num_components entries (>= 1).
    let first = unsafe { &*cinfo.comp_info };
    let coding = matches!(
        (cinfo.jpeg_color_space, cinfo.num_components),
        (J_COLOR_SPACE::JCS_GRAYSCALE, 1) | (J_COLOR_SPACE::JCS_YCbCr, 3)
    );
    let full = first.h_samp_factor == cinfo.max_h_samp_factor && first.v_samp_factor == cinfo.max_v_samp_factor;
    if !coding || !full || width * height > COEFFICIENT_PIXELS {
        return Luma::ByLibjpeg;
    }
    // (the luma's blocks cover the image, as the transform takes them: before the hook can run)
    if first.width_in_blocks as usize != width.div_ceil(8) || first.height_in_blocks as usize != height.div_ceil(8) {
        return Luma::Failed;
    }
    // SAFETY: the header was read.
    let one_scan = unsafe { jpeg_has_multiple_scans(cinfo) } == 0;
    *progress.rows = LumaRows {
        data: vec![0u8; width * height],
        width,
        height,
        cols: width.div_ceil(8),
        rows: height.div_ceil(8),
        per_row: first.v_samp_factor.max(1) as usize,
        done: 0,
        idct: Some(idct),
    };
    // SAFETY: the header was read; `arrays` and `progress` outlive the
    // decompressor and stay in place; libjpeg fills the arrays it requests
    // there, and calls the hook between the rows it decodes.
    let handles = unsafe {
        arrays.set_rings(one_scan);
        arrays.install(cinfo);
        if one_scan {
            // (a pointer to the whole, whose first field is the manager: the hook reaches `rows` through it)
            cinfo.common.progress = (&mut progress as *mut Progress).cast::<jpeg_progress_mgr>();
        }
        jpeg_read_coefficients(cinfo)
    };
    // SAFETY: comp_info stays valid for the decompressor's life.
    let first = unsafe { &*cinfo.comp_info };
    let (cols, rows) = (first.width_in_blocks as usize, first.height_in_blocks as usize);
    if handles.is_null()
        || unsafe { *handles } != arrays::handle(0)
        || cols != width.div_ceil(8)
        || rows != height.div_ceil(8)
    {
        return Luma::Failed;
    }
    if !luma_complete(cinfo) {
        return if END_OF_DATA.with(|e| e.get()) { Luma::CutShort } else { Luma::ByLibjpeg };
    }
    // (the rows the hook has not transformed: all of a file of several scans, the last of one scan)
    if progress.rows.transform(cinfo, rows).is_none() {
        return Luma::Failed;
    }
    // SAFETY: after jpeg_read_coefficients: reads to the end marker.
    unsafe { jpeg_finish_decompress(cinfo) };
    let LumaRows { data, .. } = std::mem::take(progress.rows);
    Luma::Decoded(Gray { data, width, height })
}

/// The luma plane being transformed, block row by block row.
#[derive(Default)]
struct LumaRows {
    data: Vec<u8>,
    width: usize,
    height: usize,
    /// Blocks per row and block rows of the image.
    cols: usize,
    rows: usize,
    /// Block rows per row of MCUs (the luma's vertical sampling factor).
    per_row: usize,
    /// Block rows transformed so far.
    done: usize,
    idct: Option<idct::Idct>,
}

impl LumaRows {
    /// Transforms the block rows `done..end` (the decoder has completed
    /// them); `None` where libjpeg's state lacks what it needs.
    fn transform(&mut self, cinfo: &mut jpeg_decompress_struct, end: usize) -> Option<()> {
        let end = end.min(self.rows);
        if end <= self.done {
            return Some(());
        }
        let idct = self.idct?;
        // SAFETY: a decompressor past its header: its memory manager and
        // components are set; the quantization table of a component is
        // latched once its scan has started.
        let access = unsafe { cinfo.common.mem.as_ref() }.and_then(|m| m.access_virt_barray)?;
        let quant = unsafe { (*cinfo.comp_info).quant_table.as_ref() }.map(|q| q.quantval)?;
        let mut block = [0u8; 64];
        let (width, height) = (self.width, self.height);
        for by in self.done..end {
            // SAFETY: the luma's array has `rows` block rows of at least
            // `cols` blocks each (checked against the component's size by
            // the caller, rounded up to its sampling factor), and row `by`
            // is complete and still held; each block covers pixels inside
            // the image.
            let blocks = unsafe {
                let row = access(&mut cinfo.common, arrays::handle(0), by as u32, 1, 0);
                std::slice::from_raw_parts(*row, self.cols)
            };
            let (y0, h) = (by * 8, (height - by * 8).min(8));
            for (bx, coef) in blocks.iter().enumerate() {
                idct.block(coef, &quant, &mut block);
                let (x0, w) = (bx * 8, (width - bx * 8).min(8));
                for r in 0..h {
                    self.data[(y0 + r) * width + x0..][..w].copy_from_slice(&block[r * 8..r * 8 + w]);
                }
            }
        }
        self.done = end;
        Some(())
    }
}

/// libjpeg's progress manager with the luma being transformed (the
/// manager first: libjpeg's pointer to it is one to the whole).
#[repr(C)]
struct Progress<'a> {
    mgr: jpeg_progress_mgr,
    rows: &'a mut LumaRows,
}

/// libjpeg's progress hook, called before each row of MCUs is decoded:
/// transforms the luma's block rows completed so far.
extern "C-unwind" fn transform_completed_rows(cinfo: &mut jpeg_common_struct) {
    // SAFETY: installed by `from_coefficients` on a decompressor (whose
    // common part comes first), with `progress` pointing to a `Progress`
    // that outlives the decode.
    let d = unsafe { &mut *(cinfo as *mut jpeg_common_struct as *mut jpeg_decompress_struct) };
    let p = unsafe { &mut *(d.common.progress as *mut Progress) };
    let completed = d.input_iMCU_row as usize * p.rows.per_row;
    if p.rows.transform(d, completed).is_none() {
        fail(&mut d.common);
    }
}

/// Whether every luma coefficient is known to full precision: always for a
/// sequential file; for a progressive one, when its scans refined each
/// coefficient to the last bit (libjpeg's `coef_bits`: -1 before any data,
/// else the last scan's point transform, 0 at the end).
fn luma_complete(cinfo: &jpeg_decompress_struct) -> bool {
    let bits = cinfo.coef_bits as *const [c_int; 64];
    // SAFETY: for a progressive file, after the data was read, coef_bits
    // holds one row of 64 ints per component (the luma's first); NULL for a
    // sequential file.
    unsafe { bits.as_ref() }.is_none_or(|luma| luma.iter().all(|&b| b == 0))
}

/// libjpeg's RGB output of a three-component (YCbCr or RGB) JPEG: its
/// integer inverse DCT, fancy upsampling and colour conversion, as
/// `cv2.imread` decodes colour (the general decoder's differ by up to a few
/// gray levels). `None` for other files, and where libjpeg warns.
pub fn rgb(bytes: &[u8]) -> Option<(Vec<u8>, usize, usize)> {
    unwound(|| rgb_of(bytes))
}

fn rgb_of(bytes: &[u8]) -> Option<(Vec<u8>, usize, usize)> {
    let d = mozjpeg::Decompress::with_err(strict_errors()).from_mem(bytes).ok()?;
    if !matches!(d.color_space(), J_COLOR_SPACE::JCS_YCbCr | J_COLOR_SPACE::JCS_RGB) {
        return None;
    }
    let mut d = d.rgb().ok()?;
    let (width, height) = (d.width(), d.height());
    let data: Vec<u8> = d.read_scanlines().ok()?;
    d.finish().ok()?;
    (width > 0 && height > 0 && data.len() == 3 * width * height).then_some((data, width, height))
}

/// A JPEG decoded by libjpeg at `m / 8` of its size, `m` (1 to 8) the
/// largest that keeps its longer side within `max_side` (where 1/8 is
/// not small enough, at 1/8): the inverse DCT's own scaling, an area-like
/// filter, and 5-20 times faster than the whole image. Returns `(samples,
/// width, height, channels)`, RGB for a three-component file and gray for
/// a one-component one; `None` for other files and where libjpeg warns.
pub fn scaled(bytes: &[u8], max_side: usize) -> Option<(Vec<u8>, usize, usize, usize)> {
    if !bytes.starts_with(&[0xFF, 0xD8]) {
        return None;
    }
    unwound(|| scaled_of(bytes, max_side))
}

fn scaled_of(bytes: &[u8], max_side: usize) -> Option<(Vec<u8>, usize, usize, usize)> {
    let mut d = mozjpeg::Decompress::with_err(strict_errors()).from_mem(bytes).ok()?;
    if d.width().saturating_mul(d.height()) > MAX_PIXELS {
        return None;
    }
    let longer = d.width().max(d.height()).max(1);
    d.scale((max_side.saturating_mul(8) / longer).clamp(1, 8) as u8);
    let channels = match d.color_space() {
        J_COLOR_SPACE::JCS_YCbCr | J_COLOR_SPACE::JCS_RGB => 3,
        J_COLOR_SPACE::JCS_GRAYSCALE => 1,
        _ => return None,
    };
    let mut d = if channels == 3 { d.rgb().ok()? } else { d.grayscale().ok()? };
    let (width, height) = (d.width(), d.height());
    let data: Vec<u8> = d.read_scanlines().ok()?;
    d.finish().ok()?;
    (width > 0 && height > 0 && data.len() == channels * width * height).then_some((data, width, height, channels))
}

/// `decode()`, or `None` where libjpeg failed (its error exit unwinds,
/// without the panic hook, to here).
fn unwound<T>(decode: impl FnOnce() -> Option<T>) -> Option<T> {
    WARNING.with(|w| w.set(0));
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(decode)).ok().flatten()
}

/// libjpeg's own grayscale output (its colour conversion and upsampling).
fn by_libjpeg(bytes: &[u8]) -> Option<Gray> {
    let mut d = mozjpeg::Decompress::with_err(strict_errors()).from_mem(bytes).ok()?.grayscale().ok()?;
    let (width, height) = (d.width(), d.height());
    let data: Vec<u8> = d.read_scanlines().ok()?;
    d.finish().ok()?;
    (width > 0 && height > 0 && data.len() == width * height).then_some(Gray { data, width, height })
}

#[cfg(test)]
mod tests;
