//! The luma plane of a JPEG, decoded by libjpeg-turbo's decoder (MozJPEG's
//! build of it, compiled from source by `mozjpeg-sys` with the C compiler
//! only; no system library).
//!
//! Only the luma component is transformed (libjpeg skips the chroma
//! inverse DCTs for a gray output), which is most of a photo set's reading
//! time. Any libjpeg warning (corrupt or truncated data, which libjpeg would
//! otherwise patch over with grey) is treated as a failure, so that such a
//! file falls through to the general decoder, which names the problem.

use std::os::raw::c_int;

use mozjpeg_sys::{jpeg_common_struct, jpeg_error_mgr, jpeg_std_error};

use crate::detect::Gray;

/// The largest image decoded here, in pixels (256 MP; a progressive JPEG
/// holds ~2 bytes of coefficients a pixel while it is decoded).
const MAX_PIXELS: usize = 1 << 28;

/// libjpeg's fatal-error exit: unwinds (without the panic hook) to the
/// `catch_unwind` in [`luma`].
extern "C-unwind" fn fail(_cinfo: &mut jpeg_common_struct) {
    std::panic::resume_unwind(Box::new("libjpeg error"));
}

/// libjpeg's message hook: warnings (`level < 0`) are failures; trace
/// messages are dropped.
extern "C-unwind" fn warn_is_fatal(cinfo: &mut jpeg_common_struct, level: c_int) {
    if level < 0 {
        fail(cinfo);
    }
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

/// The luma plane of a baseline or progressive gray/YCbCr JPEG; `None`
/// where libjpeg cannot decode it cleanly (CMYK, corrupt or truncated data,
/// not a JPEG) or it is larger than `MAX_PIXELS`.
pub fn luma(bytes: &[u8]) -> Option<Gray> {
    std::panic::catch_unwind(|| {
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
    .flatten()
}
