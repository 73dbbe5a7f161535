//! The EXIF orientation of an image file: how a viewer turns (and
//! mirrors) the stored pixels to show them.
//!
//! camcal calibrates the pixels as stored, the sensor's own grid (for JPEG
//! and PNG files as `cv2.imread(path, cv2.IMREAD_IGNORE_ORIENTATION)`
//! reads them; OpenCV turns a TIFF by its tag even then); a photo
//! whose file asks to be shown turned is seen turned in a viewer and by
//! `cv2.imread`'s default, and the calibration does not fit that turned
//! image. This module only reads the tag, so that the caller can say so.
//!
//! The tag (TIFF tag 274, `Orientation`, a SHORT 1 to 8; a LONG from some
//! writers) sits in the first image file directory of a TIFF structure:
//!
//! - in a JPEG, the `Exif\0\0` APP1 segment before the scan;
//! - in a PNG, the `eXIf` chunk, before or after the image data;
//! - in a TIFF file, its own first directory.
//!
//! Values (EXIF 2.32, table of tag 274), as the displayed image's top row
//! and left column: 1 the stored image, 2 mirrored left to right, 3 turned
//! by 180°, 4 mirrored top to bottom, 5 mirrored about the main diagonal
//! (transposed), 6 turned 90° clockwise, 7 mirrored about the other
//! diagonal, 8 turned 90° counter-clockwise. A file without the tag, or
//! with a value outside 1..8 or a damaged structure, counts as 1: the
//! stored image is the image.

/// The orientation of the stored pixels (1 to 8, see the module docs); 1
/// when the file has none or it cannot be read.
pub fn orientation(bytes: &[u8]) -> u8 {
    let tiff = if bytes.starts_with(&[0xFF, 0xD8]) {
        jpeg_exif(bytes)
    } else if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
        png_exif(bytes)
    } else {
        Some(bytes)
    };
    tiff.and_then(tiff_orientation).filter(|o| (1..=8).contains(o)).unwrap_or(1)
}

/// The TIFF structure of a JPEG's `Exif` APP1 segment, if any before the
/// first scan.
fn jpeg_exif(bytes: &[u8]) -> Option<&[u8]> {
    let mut at = 2;
    loop {
        // Markers are 0xFF, any fill bytes 0xFF, then the code; bytes
        // between segments are skipped, as libjpeg skips them (warning).
        while *bytes.get(at)? != 0xFF {
            at += 1;
        }
        while *bytes.get(at)? == 0xFF {
            at += 1;
        }
        let code = *bytes.get(at)?;
        at += 1;
        match code {
            0xD9 | 0xDA => return None,     // end of image, start of scan
            0x01 | 0xD0..=0xD7 => continue, // no length
            _ => {}
        }
        let len = usize::from(u16::from_be_bytes([*bytes.get(at)?, *bytes.get(at + 1)?]));
        let data = bytes.get(at + 2..at + len.max(2))?;
        if code == 0xE1 {
            if let Some(tiff) = data.strip_prefix(b"Exif\0\0") {
                return Some(tiff);
            }
        }
        at += len.max(2);
    }
}

/// The TIFF structure of a PNG's `eXIf` chunk (before or after the image
/// data: PNG allows either).
fn png_exif(bytes: &[u8]) -> Option<&[u8]> {
    let mut at = 8;
    loop {
        let len = u32::from_be_bytes(bytes.get(at..at + 4)?.try_into().ok()?) as usize;
        let kind = bytes.get(at + 4..at + 8)?;
        let data = bytes.get(at + 8..(at + 8).checked_add(len)?)?;
        match kind {
            b"eXIf" => return Some(data),
            b"IEND" => return None,
            _ => at += 12 + len,
        }
    }
}

/// Tag 274 of the first image file directory of a TIFF structure.
fn tiff_orientation(tiff: &[u8]) -> Option<u8> {
    let big = match tiff.get(..4)? {
        b"II*\0" => false,
        b"MM\0*" => true,
        _ => return None,
    };
    let u16_at = |i: usize| -> Option<u16> {
        let b: [u8; 2] = tiff.get(i..i + 2)?.try_into().ok()?;
        Some(if big { u16::from_be_bytes(b) } else { u16::from_le_bytes(b) })
    };
    let u32_at = |i: usize| -> Option<u32> {
        let b: [u8; 4] = tiff.get(i..i + 4)?.try_into().ok()?;
        Some(if big { u32::from_be_bytes(b) } else { u32::from_le_bytes(b) })
    };
    let ifd = u32_at(4)? as usize;
    let count = usize::from(u16_at(ifd)?);
    (0..count).find_map(|k| {
        let entry = ifd + 2 + 12 * k;
        if u16_at(entry)? != 274 {
            return None;
        }
        // Tag 274: a SHORT by the standard (3), a LONG (4) from some
        // writers; the first value, where the values fit in the entry's
        // four bytes (beyond that they are an offset).
        let value = match (u16_at(entry + 2)?, u32_at(entry + 4)?) {
            (3, 1 | 2) => u32::from(u16_at(entry + 8)?),
            (4, 1) => u32_at(entry + 8)?,
            _ => return None,
        };
        u8::try_from(value).ok()
    })
}

#[cfg(test)]
mod tests {
    use super::orientation;

    /// A TIFF structure whose first directory holds a filler tag, then
    /// `Orientation = value` as `kind` (3 SHORT, 4 LONG) with `count`
    /// values.
    fn tiff_as(value: u16, big: bool, kind: u16, count: u32) -> Vec<u8> {
        let (u16b, u32b): (fn(u16) -> [u8; 2], fn(u32) -> [u8; 4]) =
            if big { (u16::to_be_bytes, u32::to_be_bytes) } else { (u16::to_le_bytes, u32::to_le_bytes) };
        let mut t = if big { b"MM\0*".to_vec() } else { b"II*\0".to_vec() };
        t.extend(u32b(8));
        t.extend(u16b(2));
        for (tag, kind, count, v) in [(256u16, 3, 1, 640u16), (274, kind, count, value)] {
            t.extend(u16b(tag));
            t.extend(u16b(kind));
            t.extend(u32b(count));
            if kind == 4 {
                t.extend(u32b(u32::from(v)));
            } else {
                t.extend(u16b(v));
                t.extend(u16b(v)); // a second SHORT where count is 2
            }
        }
        t.extend(u32b(0));
        t
    }

    fn tiff(value: u16, big: bool) -> Vec<u8> {
        tiff_as(value, big, 3, 1)
    }

    /// A JPEG's header with an APP0, then (after `junk` stray bytes) the
    /// Exif APP1 holding `tiff`.
    fn jpeg_with(tiff: &[u8], junk: usize) -> Vec<u8> {
        let mut j = vec![0xFF, 0xD8, 0xFF, 0xE0, 0, 4, 0, 0]; // an APP0 first, as JFIF files have
        j.extend(std::iter::repeat_n(0x00, junk));
        let mut app1 = b"Exif\0\0".to_vec();
        app1.extend(tiff);
        j.extend([0xFF, 0xE1]);
        j.extend(u16::try_from(app1.len() + 2).unwrap().to_be_bytes());
        j.extend(app1);
        j.extend([0xFF, 0xDA, 0, 2, 0xFF, 0xD9]);
        j
    }

    fn jpeg(tiff: &[u8]) -> Vec<u8> {
        jpeg_with(tiff, 0)
    }

    /// A PNG's chunks, the eXIf one before or after the image data.
    fn png_with(tiff: &[u8], after_idat: bool) -> Vec<u8> {
        let mut p = b"\x89PNG\r\n\x1a\n".to_vec();
        let mut chunks = vec![(&b"IHDR"[..], &[0u8; 13][..]), (b"eXIf", tiff), (b"IDAT", &[7u8; 9][..])];
        if after_idat {
            chunks.swap(1, 2);
        }
        chunks.push((b"IEND", &[][..]));
        for (kind, data) in chunks {
            p.extend(u32::try_from(data.len()).unwrap().to_be_bytes());
            p.extend(kind);
            p.extend(data);
            p.extend([0; 4]); // CRC, not checked here
        }
        p
    }

    fn png(tiff: &[u8]) -> Vec<u8> {
        png_with(tiff, false)
    }

    #[test]
    fn reads_the_tag_in_each_container_and_byte_order() {
        for value in 1..=8 {
            for big in [false, true] {
                let t = tiff(value, big);
                assert_eq!(orientation(&t), value as u8);
                assert_eq!(orientation(&jpeg(&t)), value as u8);
                assert_eq!(orientation(&png(&t)), value as u8);
            }
        }
    }

    #[test]
    fn reads_what_other_writers_put_where_viewers_find_it() {
        // As cv2.imread (libjpeg, libpng, its Exif reader) finds them: stray
        // bytes between JPEG segments, eXIf after the image data, the value
        // as a LONG or with a count of 2.
        let t = tiff(6, false);
        assert_eq!(orientation(&jpeg_with(&t, 3)), 6);
        assert_eq!(orientation(&png_with(&t, true)), 6);
        for big in [false, true] {
            assert_eq!(orientation(&tiff_as(8, big, 4, 1)), 8);
            assert_eq!(orientation(&tiff_as(3, big, 3, 2)), 3);
            assert_eq!(orientation(&tiff_as(3, big, 3, 0)), 1); // no value
            assert_eq!(orientation(&tiff_as(3, big, 2, 1)), 1); // ASCII: not an orientation
            assert_eq!(orientation(&tiff_as(3, big, 4, 2)), 1); // two LONGs: the entry holds an offset
        }
    }

    #[test]
    fn no_tag_or_a_damaged_one_is_the_stored_image() {
        let t = tiff(6, false);
        assert_eq!(orientation(&tiff(0, false)), 1);
        assert_eq!(orientation(&tiff(9, true)), 1);
        assert_eq!(orientation(b""), 1);
        assert_eq!(orientation(b"BM not a tiff"), 1);
        assert_eq!(orientation(&[0xFF, 0xD8, 0xFF, 0xDA, 0, 2]), 1); // scan before any APP1
        for cut in 0..t.len() {
            // The value is bytes 30..32: the structure is read as far as it goes.
            assert_eq!(orientation(&t[..cut]), if cut < 32 { 1 } else { 6 }, "cut at {cut}");
        }
        for whole in [jpeg(&t), jpeg_with(&t, 2), png(&t), png_with(&t, true)] {
            for cut in 0..whole.len() {
                assert!(matches!(orientation(&whole[..cut]), 1 | 6), "cut at {cut}");
                // never panics
            }
        }
        let mut huge = tiff(6, false);
        huge[4..8].copy_from_slice(&u32::MAX.to_le_bytes()); // directory offset past the end
        assert_eq!(orientation(&huge), 1);
    }
}
