//! The coefficient path against libjpeg's own grayscale output, on files
//! libjpeg encodes here (arithmetic coding included, which cv2 cannot
//! write), with either inverse DCT.
use super::*;
use mozjpeg_sys::*;

extern "C" {
    fn free(p: *mut std::os::raw::c_void);
}

/// How to encode a test image.
#[derive(Clone, Copy, Debug)]
struct Encoding {
    size: (usize, usize),
    colour: bool,
    /// The luma's sampling factors (the chroma's are 1x1).
    sampling: (i32, i32),
    progressive: bool,
    arithmetic: bool,
    restart_rows: u32,
    quality: i32,
}

const BASE: Encoding = Encoding {
    size: (203, 149),
    colour: true,
    sampling: (2, 2),
    progressive: false,
    arithmetic: false,
    restart_rows: 0,
    quality: 85,
};

/// A busy test image: gradients, edges and a pseudo-random texture.
fn pixels(e: &Encoding) -> Vec<u8> {
    let (w, h) = e.size;
    let n = if e.colour { 3 } else { 1 };
    let mut state = 12345u32;
    (0..w * h * n)
        .map(|i| {
            state = state.wrapping_mul(1_103_515_245).wrapping_add(12345);
            let (p, c) = (i / n, i % n);
            let (x, y) = (p % w, p / w);
            let edge = if (x / 7 + y / 5) % 2 == 0 { 40 } else { 200 };
            (edge + (x * 3 + y * (c + 1)) % 40 + (state >> 28) as usize) as u8
        })
        .collect()
}

fn encode(e: &Encoding) -> Vec<u8> {
    let data = pixels(e);
    let (w, h) = e.size;
    let n = if e.colour { 3 } else { 1 };
    unsafe {
        let mut err = strict_errors();
        let mut c: jpeg_compress_struct = std::mem::zeroed();
        c.common.err = &mut err;
        jpeg_create_compress(&mut c);
        let (mut buf, mut len): (*mut u8, c_ulong) = (std::ptr::null_mut(), 0);
        jpeg_mem_dest(&mut c, &mut buf, &mut len);
        c.image_width = w as u32;
        c.image_height = h as u32;
        c.input_components = n as c_int;
        c.in_color_space = if e.colour { J_COLOR_SPACE::JCS_RGB } else { J_COLOR_SPACE::JCS_GRAYSCALE };
        // libjpeg-turbo's defaults (baseline), not MozJPEG's.
        jpeg_c_set_int_param(&mut c, J_INT_PARAM::JINT_COMPRESS_PROFILE, JCP_FASTEST as c_int);
        jpeg_set_defaults(&mut c);
        jpeg_set_quality(&mut c, e.quality, 1);
        (*c.comp_info).h_samp_factor = e.sampling.0;
        (*c.comp_info).v_samp_factor = e.sampling.1;
        for k in 1..n {
            (*c.comp_info.add(k)).h_samp_factor = 1;
            (*c.comp_info.add(k)).v_samp_factor = 1;
        }
        if e.progressive {
            jpeg_simple_progression(&mut c);
        }
        c.arith_code = e.arithmetic as boolean;
        c.restart_in_rows = e.restart_rows as c_int;
        jpeg_start_compress(&mut c, 1);
        for y in 0..h {
            let row = data.as_ptr().add(y * w * n);
            jpeg_write_scanlines(&mut c, &row, 1);
        }
        jpeg_finish_compress(&mut c);
        let out = std::slice::from_raw_parts(buf, len as usize).to_vec();
        jpeg_destroy_compress(&mut c);
        free(buf as *mut _);
        out
    }
}

fn decode(bytes: &[u8], idct: idct::Idct) -> Result<Gray, NotDecoded> {
    WARNING.with(|w| w.set(0));
    END_OF_DATA.with(|e| e.set(false));
    let mut store = BlockStore::default();
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| from_coefficients(bytes, &mut store, idct))) {
        Ok(Luma::Decoded(g)) => Ok(g),
        Ok(Luma::CutShort) => Err(NotDecoded::Damaged(TRUNCATED)),
        _ => Err(NotDecoded::Other),
    }
}

fn encodings() -> Vec<Encoding> {
    let mut all = vec![BASE];
    for size in [(1, 1), (7, 5), (8, 8), (17, 9), (64, 48), (641, 33)] {
        all.push(Encoding { size, ..BASE });
    }
    for sampling in [(1, 1), (2, 1), (1, 2), (4, 1)] {
        all.push(Encoding { sampling, ..BASE });
    }
    all.push(Encoding { colour: false, sampling: (1, 1), ..BASE });
    all.push(Encoding { colour: false, sampling: (2, 2), ..BASE });
    for quality in [1, 20, 100] {
        all.push(Encoding { quality, ..BASE });
    }
    let variants: Vec<Encoding> = all.clone();
    for e in variants.iter().take(8) {
        all.push(Encoding { progressive: true, ..*e });
        all.push(Encoding { arithmetic: true, ..*e });
        all.push(Encoding { arithmetic: true, progressive: true, ..*e });
        all.push(Encoding { restart_rows: 1, ..*e });
    }
    all.push(Encoding { restart_rows: 2, progressive: true, arithmetic: true, ..BASE });
    all
}

#[test]
fn coefficient_path_is_libjpegs_grayscale_output() {
    for e in encodings() {
        let bytes = encode(&e);
        let theirs = by_libjpeg(&bytes).unwrap_or_else(|| panic!("libjpeg reads {e:?}"));
        for idct in [idct::Idct::new(), idct::Idct::portable()] {
            let ours = decode(&bytes, idct).unwrap_or_else(|_| panic!("decodes {e:?}"));
            assert_eq!((ours.width, ours.height), e.size, "{e:?}");
            assert!(ours.data == theirs.data, "{e:?}");
        }
    }
}

/// The offset of each scan's start-of-scan marker.
fn scans(bytes: &[u8]) -> Vec<usize> {
    (0..bytes.len() - 1).filter(|&i| bytes[i] == 0xFF && bytes[i + 1] == 0xDA).collect()
}

#[test]
fn progressive_file_cut_between_scans_is_truncated() {
    for e in [Encoding { progressive: true, ..BASE }, Encoding { progressive: true, arithmetic: true, ..BASE }] {
        let bytes = encode(&e);
        let sos = scans(&bytes);
        assert!(sos.len() >= 5, "{} scans", sos.len());
        for &cut in &sos[1..] {
            match luma(&bytes[..cut], &mut BlockStore::default()) {
                Err(NotDecoded::Damaged(m)) => assert_eq!(m, TRUNCATED),
                _ => panic!("{e:?} cut at {cut} is not refused"),
            }
        }
    }
}

#[test]
fn progressive_file_with_unrefined_scans_is_libjpegs_output() {
    // Scans dropped but the end marker kept (an encoder's short scan
    // script): libjpeg smooths the blocks; so does the fallback.
    let bytes = encode(&Encoding { progressive: true, ..BASE });
    let sos = scans(&bytes);
    for &cut in &sos[1..] {
        let mut short = bytes[..cut].to_vec();
        short.extend_from_slice(&[0xFF, 0xD9]);
        let theirs = by_libjpeg(&short).expect("libjpeg reads it");
        let ours = luma(&short, &mut BlockStore::default()).unwrap_or_else(|_| panic!("cut at {cut}"));
        assert!(ours.data == theirs.data, "cut at {cut}");
    }
}

#[test]
fn a_store_is_reused_across_sizes() {
    let mut store = BlockStore::default();
    for e in encodings().into_iter().rev() {
        let bytes = encode(&e);
        let ours = luma(&bytes, &mut store).unwrap_or_else(|_| panic!("{e:?}"));
        assert!(ours.data == by_libjpeg(&bytes).expect("libjpeg").data, "{e:?}");
    }
}

#[test]
fn a_file_of_one_scan_keeps_a_ring_of_rows_and_a_file_of_several_the_whole_image() {
    // (one scan: each block row transformed as it is completed, a few rows held; several: all held)
    let size = (640, 480);
    let full_blocks = 80 * 60 + 2 * 40 * 30; // 4:2:0
    for (progressive, held) in [(false, 2 * 2 * 80 + 2 * 2 * 40), (true, full_blocks)] {
        let bytes = encode(&Encoding { size, progressive, ..BASE });
        let mut store = BlockStore::default();
        let ours = luma(&bytes, &mut store).unwrap_or_else(|_| panic!("progressive {progressive}"));
        assert!(ours.data == by_libjpeg(&bytes).expect("libjpeg").data);
        assert_eq!(store.held_blocks(), held, "progressive {progressive}");
    }
}

#[test]
fn a_file_cut_inside_its_scan_is_truncated_whichever_the_entropy_coding() {
    // (the arithmetic decoder feeds zeros past the end without a warning: the cut is told by where it stopped)
    for arithmetic in [false, true] {
        let bytes = encode(&Encoding { size: (320, 240), arithmetic, ..BASE });
        for share in [0.3, 0.6, 0.9] {
            let cut = &bytes[..(bytes.len() as f64 * share) as usize];
            let said = luma(cut, &mut BlockStore::default());
            assert!(matches!(said, Err(NotDecoded::Damaged(TRUNCATED))), "arithmetic {arithmetic}, {share}");
        }
        // a file lacking only its end marker decodes, as libjpeg decodes it
        let whole = &bytes[..bytes.len() - 2];
        let ours = luma(whole, &mut BlockStore::default()).unwrap_or_else(|_| panic!("arithmetic {arithmetic}"));
        assert!(ours.data == by_libjpeg(&bytes).expect("libjpeg").data);
    }
}
