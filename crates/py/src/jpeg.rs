//! The luma plane of a JPEG, decoded by libjpeg-turbo's decoder (MozJPEG's
//! build of it, compiled from source by `mozjpeg-sys` with the C compiler
//! only; no system library).
//!
//! Only the luma component is transformed (libjpeg skips the chroma
//! inverse DCTs for a gray output), which is most of a photo set's reading
//! time. Any libjpeg warning stops the decode (except a missing end marker
//! alone, see `warn_is_fatal`). Missing or corrupt
//! compressed data (which libjpeg, like most decoders, would patch over
//! with grey or smeared blocks) makes the file an error that says so:
//! such pixels are not the photo's. Every other warning (extraneous bytes
//! after the image, unknown markers) and every other failure (CMYK, not a
//! JPEG) falls through to the general decoder.

use std::cell::Cell;
use std::os::raw::c_int;

use mozjpeg_sys::{
    jpeg_common_struct, jpeg_error_mgr, jpeg_std_error, JWRN_HIT_MARKER, JWRN_HUFF_BAD_CODE, JWRN_JPEG_EOF,
    JWRN_MUST_RESYNC,
};

use crate::detect::Gray;

/// The largest image decoded here, in pixels (256 MP; a progressive JPEG
/// holds ~2 bytes of coefficients a pixel while it is decoded).
const MAX_PIXELS: usize = 1 << 28;

/// libjpeg's fatal-error exit: unwinds (without the panic hook) to the
/// `catch_unwind` in [`luma`].
extern "C-unwind" fn fail(_cinfo: &mut jpeg_common_struct) {
    std::panic::resume_unwind(Box::new("libjpeg error"));
}

thread_local! {
    /// The code of the warning that stopped the last decode on this thread.
    static WARNING: Cell<c_int> = const { Cell::new(0) };
    /// Whether the last decode on this thread ran past the end of the data.
    static END_OF_DATA: Cell<bool> = const { Cell::new(false) };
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
pub fn luma(bytes: &[u8]) -> Result<Gray, NotDecoded> {
    WARNING.with(|w| w.set(0));
    END_OF_DATA.with(|e| e.set(false));
    let gray = std::panic::catch_unwind(|| {
        let d = mozjpeg::Decompress::with_err(strict_errors()).from_mem(bytes).ok()?;
        // Beyond the general decoder's memory limit: let it refuse (and say so).
        if d.width().saturating_mul(d.height()) > MAX_PIXELS {
            return None;
        }
        let mut d = d.grayscale().ok()?;
        let (width, height) = (d.width(), d.height());
        let data: Vec<u8> = d.read_scanlines().ok()?;
        d.finish().ok()?;
        (width > 0 && height > 0 && data.len() == width * height).then_some(Gray { data, width, height })
    })
    .ok()
    .flatten();
    gray.ok_or_else(|| {
        #[allow(non_upper_case_globals)]
        let ended = END_OF_DATA.with(|e| e.get());
        match WARNING.with(|w| w.get()) {
            JWRN_HIT_MARKER if ended => NotDecoded::Damaged("the JPEG data ends early (a truncated file)"),
            JWRN_HIT_MARKER | JWRN_HUFF_BAD_CODE | JWRN_MUST_RESYNC => {
                NotDecoded::Damaged("the JPEG data is corrupt")
            }
            _ => NotDecoded::Other,
        }
    })
}
